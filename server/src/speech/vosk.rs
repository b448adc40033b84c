//! Vosk through the `vosk` crate (filled in by the Vosk work).
#![allow(missing_docs)]
use super::*;
pub struct VoskEngine;
impl VoskEngine {
    pub fn load(_l: &str, _p: &std::path::Path) -> Result<VoskEngine, SpeechError> {
        Err(SpeechError::Grammar {
            engine: "vosk",
            reason: "stub".into(),
        })
    }
}
impl Engine for VoskEngine {
    fn name(&self) -> &'static str {
        "vosk"
    }
    fn language(&self) -> &str {
        "ko"
    }
    fn recognizer(&self, _p: &[String]) -> Result<Box<dyn Recognizer>, SpeechError> {
        Err(SpeechError::Grammar {
            engine: "vosk",
            reason: "stub".into(),
        })
    }
    fn unknown_words(&self, _p: &[String]) -> Vec<String> {
        vec![]
    }
}
