//! Replays every committed fuzz input through the same entry point its
//! `cargo fuzz` target calls (`teachbot::fuzz_entry`), on stable: the seed
//! corpus (`fuzz/corpus/<target>/`) and every input that once broke
//! something (`fuzz/regressions/<target>/`). A file that fails is named.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use teachbot::fuzz_entry;

/// The `fuzz/` folder of the repository.
fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz")
}

/// Every file of `fuzz/<folder>/<target>/`, sorted; none if it is missing.
fn files_in(folder: &str, target: &str) -> Vec<PathBuf> {
    let dir = fuzz_dir().join(folder).join(target);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .map(|entry| entry.expect("list a fuzz input folder").path())
        .filter(|path| path.is_file())
        .collect();
    files.sort();
    files
}

/// Runs `entry` on every committed input of `target` and fails naming every
/// file that panicked. A target must have seeds, so a renamed folder cannot
/// silently replay nothing.
fn replay(target: &str, entry: fn(&[u8])) {
    let seeds = files_in("corpus", target);
    assert!(
        !seeds.is_empty(),
        "fuzz/corpus/{target}/ has no seed inputs"
    );
    let inputs = seeds.into_iter().chain(files_in("regressions", target));
    let mut failures = Vec::new();
    for path in inputs {
        let bytes = std::fs::read(&path).expect("read a fuzz input");
        if catch_unwind(AssertUnwindSafe(|| entry(&bytes))).is_err() {
            failures.push(path.display().to_string());
        }
    }
    assert!(failures.is_empty(), "{target} failed on {failures:#?}");
}

#[test]
fn every_committed_audio_frames_input_holds() {
    replay("audio_frames", fuzz_entry::audio_frames);
}

#[test]
fn every_committed_wav_reader_input_holds() {
    replay("wav_reader", fuzz_entry::wav_reader);
}

#[test]
fn every_committed_interpreter_input_holds() {
    replay("interpreter", fuzz_entry::interpreter);
}

#[test]
fn every_committed_world_file_input_holds() {
    replay("world_file", fuzz_entry::world_file);
}

#[test]
fn every_committed_floorplan_png_input_holds() {
    replay("floorplan_png", fuzz_entry::floorplan_png);
}

#[test]
fn every_committed_json_messages_input_holds() {
    replay("json_messages", fuzz_entry::json_messages);
}
