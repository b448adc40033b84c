//! PocketSphinx through Debian's libpocketsphinx (filled in by the PocketSphinx work).
#![allow(missing_docs)]
use super::*;
pub const DEBIAN_EN_US_MODEL: &str = "/usr/share/pocketsphinx/model/en-us";
pub struct PocketSphinxEngine;
impl PocketSphinxEngine {
    pub fn load(_p: &std::path::Path) -> Result<PocketSphinxEngine, SpeechError> {
        Err(SpeechError::Grammar {
            engine: "ps",
            reason: "stub".into(),
        })
    }
}
impl Engine for PocketSphinxEngine {
    fn name(&self) -> &'static str {
        "pocketsphinx"
    }
    fn language(&self) -> &str {
        "en"
    }
    fn recognizer(&self, _p: &[String]) -> Result<Box<dyn Recognizer>, SpeechError> {
        Err(SpeechError::Grammar {
            engine: "ps",
            reason: "stub".into(),
        })
    }
    fn unknown_words(&self, _p: &[String]) -> Vec<String> {
        vec![]
    }
}
