//! `/listen`'s binary s16le frames: conversion, resampling, pace.
//! The body and its assertions are `teachbot::fuzz_entry::audio_frames`, which
//! `server/tests/fuzz_regressions.rs` also runs on every committed input.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| teachbot::fuzz_entry::audio_frames(data));
