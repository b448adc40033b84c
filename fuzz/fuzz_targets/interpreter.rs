//! Transcripts in every built-in language, and fuzzed vocabulary files.
//! The body and its assertions are `teachbot::fuzz_entry::interpreter`, which
//! `server/tests/fuzz_regressions.rs` also runs on every committed input.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| teachbot::fuzz_entry::interpreter(data));
