//! Links the speech engines and embeds the migrations.
//!
//! Each engine is a cargo feature, on by default; a build without it
//! (`--no-default-features`) neither looks for nor links its library.
//!
//! - Vosk (feature `vosk`): `libvosk.so` comes from the `vosk` wheel on
//!   PyPI, unpacked by `scripts/setup.sh` into `$TEACHBOT_CACHE/vosk-0.3.45`
//!   (default `~/.cache/teachbot`), or from `TEACHBOT_VOSK_LIB_DIR`. The
//!   binaries get an rpath to that folder, so nobody sets `LD_LIBRARY_PATH`.
//! - PocketSphinx (feature `pocketsphinx`): Debian's `libpocketsphinx-dev`,
//!   found with pkg-config.
//! - `sqlx::migrate!` embeds `migrations/`: rebuild when a migration is added.

use std::path::PathBuf;

const VOSK_VERSION: &str = "0.3.45";

fn vosk_lib_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("TEACHBOT_VOSK_LIB_DIR") {
        return PathBuf::from(dir);
    }
    let cache = match std::env::var_os("TEACHBOT_CACHE") {
        Some(dir) => PathBuf::from(dir),
        None => PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache/teachbot"),
    };
    cache.join(format!("vosk-{VOSK_VERSION}"))
}

fn main() {
    println!("cargo:rerun-if-changed=../migrations");
    // Cargo sets CARGO_FEATURE_<NAME> for each feature that is on.
    if std::env::var_os("CARGO_FEATURE_VOSK").is_some() {
        link_vosk();
    }
    if std::env::var_os("CARGO_FEATURE_POCKETSPHINX").is_some() {
        link_pocketsphinx();
    }
}

fn link_vosk() {
    println!("cargo:rerun-if-env-changed=TEACHBOT_VOSK_LIB_DIR");
    println!("cargo:rerun-if-env-changed=TEACHBOT_CACHE");
    let vosk_dir = vosk_lib_dir();
    let library = vosk_dir.join("libvosk.so");
    println!("cargo:rerun-if-changed={}", library.display());
    if !library.is_file() {
        panic!(
            "libvosk.so not found at {}: run scripts/setup.sh (it unpacks the vosk=={VOSK_VERSION} \
             wheel from PyPI into the cache), or set TEACHBOT_VOSK_LIB_DIR to a folder holding libvosk.so, \
             or build without Vosk (--no-default-features, or --no-default-features --features pocketsphinx)",
            library.display()
        );
    }
    println!("cargo:rustc-link-search=native={}", vosk_dir.display());
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", vosk_dir.display());
}

fn link_pocketsphinx() {
    if let Err(error) = pkg_config::Config::new().probe("pocketsphinx") {
        panic!(
            "PocketSphinx not found through pkg-config ({error}): run scripts/setup.sh, which \
             installs Debian's libpocketsphinx-dev, or build without PocketSphinx \
             (--no-default-features, or --no-default-features --features vosk)"
        );
    }
}
