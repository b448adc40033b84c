//! Gives the fuzz targets the rpath to `libvosk.so` that `server/build.rs`
//! gives teachbot's own binaries: a `cargo:rustc-link-arg` reaches only the
//! package that prints it, and teachbot links libvosk whether or not a
//! target speaks.

use std::path::PathBuf;

/// The vosk version `server/build.rs` links.
const VOSK_VERSION: &str = "0.3.45";

fn main() {
    println!("cargo:rerun-if-env-changed=TEACHBOT_VOSK_LIB_DIR");
    println!("cargo:rerun-if-env-changed=TEACHBOT_CACHE");
    let vosk_dir = match std::env::var_os("TEACHBOT_VOSK_LIB_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => match std::env::var_os("TEACHBOT_CACHE") {
            Some(cache) => PathBuf::from(cache),
            None => {
                PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache/teachbot")
            }
        }
        .join(format!("vosk-{VOSK_VERSION}")),
    };
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", vosk_dir.display());
}
