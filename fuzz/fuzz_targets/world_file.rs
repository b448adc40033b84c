//! TOML world files (bitmaps served from memory).
//! The body and its assertions are `teachbot::fuzz_entry::world_file`, which
//! `server/tests/fuzz_regressions.rs` also runs on every committed input.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| teachbot::fuzz_entry::world_file(data));
