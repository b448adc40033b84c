//! Vosk's endpointing tuned for short commands. A teacher says one or two
//! words and waits for the robot; Vosk's models end an utterance only after
//! 0.5 s of trailing silence (Kaldi's endpoint rule 2, in the model's
//! `conf/model.conf`), and libvosk 0.3.45 has no call to change it. So the
//! server loads the model through an overlay folder in its cache: links to
//! every file of the user's model, and a `conf/model.conf` whose rule 2 asks
//! for less silence. The user's folder is never written to.

use std::io;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

/// Kaldi's option for the trailing silence of endpoint rule 2: the
/// utterance ends after this much silence when the decoder is in a state
/// its grammar can end in.
const RULE2_OPTION: &str = "--endpoint.rule2.min-trailing-silence";

/// The trailing silence the server asks for, seconds: the models' 0.5 s
/// halved, measured to keep every phrase of the vocabularies whole (the
/// phrases are one or two words spoken without a pause).
pub const COMMAND_TRAILING_SILENCE_S: f64 = 0.25;

/// `model.conf` with rule 2's trailing silence set to `seconds` (replacing
/// the line, or added when the model leaves it at Kaldi's default).
pub fn model_conf_with_trailing_silence(original: &str, seconds: f64) -> String {
    let tuned = format!("{RULE2_OPTION}={seconds}");
    let mut found = false;
    let mut lines: Vec<String> = original
        .lines()
        .map(|line| {
            if line.trim_start().starts_with(&format!("{RULE2_OPTION}=")) {
                found = true;
                tuned.clone()
            } else {
                line.to_string()
            }
        })
        .collect();
    if !found {
        lines.push(tuned);
    }
    lines.join("\n") + "\n"
}

/// The overlay of `model_dir` under `overlays_dir` with rule 2's trailing
/// silence set to `seconds`. A model without `conf/model.conf` (the old
/// layout) is returned as it is.
///
/// The overlay's name is a digest of the model's path, its file names and
/// the tuned `model.conf`, so a changed model gets a new overlay, and an
/// existing one is reused as it is: servers and tests sharing a cache may
/// load the same model at once. A new overlay is built under a private name
/// and renamed into place, so nobody ever sees half of one.
pub fn endpoint_tuned_model(
    model_dir: &Path,
    overlays_dir: &Path,
    seconds: f64,
) -> io::Result<PathBuf> {
    let model_dir = model_dir.canonicalize()?;
    let Ok(original_conf) = std::fs::read_to_string(model_dir.join("conf/model.conf")) else {
        return Ok(model_dir);
    };
    let tuned_conf = model_conf_with_trailing_silence(&original_conf, seconds);
    let top_entries = sorted_names(&model_dir)?;
    let conf_entries = sorted_names(&model_dir.join("conf"))?;
    let mut digest = Sha256::new();
    digest.update(model_dir.to_string_lossy().as_bytes());
    for name in top_entries.iter().chain(&conf_entries) {
        digest.update([0]);
        digest.update(name.as_encoded_bytes());
    }
    digest.update([0]);
    digest.update(tuned_conf.as_bytes());
    let name: String = digest.finalize()[..8]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let overlay = overlays_dir.join(name);
    if overlay.join("conf/model.conf").is_file() {
        return Ok(overlay);
    }
    let building = overlays_dir.join(format!(
        ".building-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |elapsed| elapsed.as_nanos())
    ));
    std::fs::create_dir_all(building.join("conf"))?;
    for name in top_entries.iter().filter(|name| *name != "conf") {
        std::os::unix::fs::symlink(model_dir.join(name), building.join(name))?;
    }
    for name in conf_entries.iter().filter(|name| *name != "model.conf") {
        std::os::unix::fs::symlink(
            model_dir.join("conf").join(name),
            building.join("conf").join(name),
        )?;
    }
    std::fs::write(building.join("conf/model.conf"), tuned_conf)?;
    if std::fs::rename(&building, &overlay).is_err() {
        // Another process put the same overlay in place first.
        std::fs::remove_dir_all(&building)?;
        if !overlay.join("conf/model.conf").is_file() {
            return Err(io::Error::other(format!(
                "cannot put the overlay in place at {}",
                overlay.display()
            )));
        }
    }
    Ok(overlay)
}

/// The names in a folder, sorted.
fn sorted_names(dir: &Path) -> io::Result<Vec<std::ffi::OsString>> {
    let mut names = std::fs::read_dir(dir)?
        .map(|entry| entry.map(|entry| entry.file_name()))
        .collect::<io::Result<Vec<_>>>()?;
    names.sort();
    Ok(names)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rule2_is_replaced_and_every_other_line_kept() {
        let original = "--beam=10.0\n--endpoint.rule2.min-trailing-silence=0.5\n--endpoint.rule3.min-trailing-silence=1.0\n";
        assert_eq!(
            model_conf_with_trailing_silence(original, 0.25),
            "--beam=10.0\n--endpoint.rule2.min-trailing-silence=0.25\n--endpoint.rule3.min-trailing-silence=1.0\n"
        );
    }

    #[test]
    fn rule2_is_added_when_the_model_leaves_it_out() {
        assert_eq!(
            model_conf_with_trailing_silence("--beam=10.0", 0.3),
            "--beam=10.0\n--endpoint.rule2.min-trailing-silence=0.3\n"
        );
    }

    #[test]
    fn the_overlay_links_the_model_and_rewrites_only_model_conf() {
        let dir = tempfile::tempdir().expect("temp dir");
        let model = dir.path().join("model");
        std::fs::create_dir_all(model.join("am")).expect("am");
        std::fs::create_dir_all(model.join("conf")).expect("conf");
        std::fs::write(model.join("am/final.mdl"), "acoustic").expect("mdl");
        std::fs::write(model.join("conf/mfcc.conf"), "--use-energy=false").expect("mfcc");
        std::fs::write(
            model.join("conf/model.conf"),
            "--endpoint.rule2.min-trailing-silence=0.5\n",
        )
        .expect("model.conf");
        let overlays = dir.path().join("overlays");
        let overlay = endpoint_tuned_model(&model, &overlays, 0.25).expect("overlay");
        assert!(overlay.starts_with(&overlays));
        assert_eq!(
            std::fs::read_to_string(overlay.join("am/final.mdl")).unwrap(),
            "acoustic"
        );
        assert_eq!(
            std::fs::read_to_string(overlay.join("conf/mfcc.conf")).unwrap(),
            "--use-energy=false"
        );
        assert_eq!(
            std::fs::read_to_string(overlay.join("conf/model.conf")).unwrap(),
            "--endpoint.rule2.min-trailing-silence=0.25\n"
        );
        // The user's model is untouched, and a second load remakes the overlay.
        assert_eq!(
            std::fs::read_to_string(model.join("conf/model.conf")).unwrap(),
            "--endpoint.rule2.min-trailing-silence=0.5\n"
        );
        assert_eq!(
            endpoint_tuned_model(&model, &overlays, 0.25).expect("again"),
            overlay
        );
    }

    #[test]
    fn a_model_without_model_conf_is_used_as_it_is() {
        let dir = tempfile::tempdir().expect("temp dir");
        let overlay = endpoint_tuned_model(dir.path(), &dir.path().join("o"), 0.25).expect("as is");
        assert_eq!(overlay, dir.path().canonicalize().unwrap());
    }
}
