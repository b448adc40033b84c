//! Vosk through the `vosk` crate (filled in by the Vosk work).
