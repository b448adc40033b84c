//! Which speech engine serves which language, chosen once at start-up from
//! what is installed, and said in the log.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::interpret::Vocabulary;
use crate::speech::pocketsphinx::{PocketSphinxEngine, DEBIAN_EN_US_MODEL};
use crate::speech::vosk::VoskEngine;
use crate::speech::vosk_endpointing::{endpoint_tuned_model, COMMAND_TRAILING_SILENCE_S};
use crate::speech::Engine;

/// The `--recognizer` choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecognizerChoice {
    /// Vosk where a model is given or cached, PocketSphinx for English and
    /// Spanish otherwise.
    Auto,
    /// Vosk only.
    Vosk,
    /// PocketSphinx only (English, Spanish).
    PocketSphinx,
    /// No voice: transcripts only.
    None,
}

impl RecognizerChoice {
    /// Parses `auto`, `vosk`, `pocketsphinx` or `none`.
    pub fn from_name(name: &str) -> Option<RecognizerChoice> {
        match name {
            "auto" => Some(RecognizerChoice::Auto),
            "vosk" => Some(RecognizerChoice::Vosk),
            "pocketsphinx" => Some(RecognizerChoice::PocketSphinx),
            "none" => Some(RecognizerChoice::None),
            _ => None,
        }
    }
}

/// How voice is set up.
#[derive(Clone, Debug)]
pub struct VoiceConfig {
    /// Which engines may be used.
    pub recognizer: RecognizerChoice,
    /// Vosk model folders by language (`--vosk-model es=/path`).
    pub vosk_models: Vec<(String, PathBuf)>,
    /// The download cache, where set-up unpacks the Korean Vosk model.
    pub cache_dir: Option<PathBuf>,
}

impl Default for VoiceConfig {
    fn default() -> Self {
        VoiceConfig {
            recognizer: RecognizerChoice::Auto,
            vosk_models: Vec::new(),
            cache_dir: default_cache_dir(),
        }
    }
}

/// `$TEACHBOT_CACHE`, else `~/.cache/teachbot`.
pub fn default_cache_dir() -> Option<PathBuf> {
    std::env::var_os("TEACHBOT_CACHE")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|home| Path::new(&home).join(".cache/teachbot")))
}

/// The engine of each language that has one.
#[derive(Clone, Default)]
pub struct VoiceEngines {
    engines: HashMap<String, Arc<dyn Engine>>,
}

impl VoiceEngines {
    /// No voice at all.
    pub fn none() -> VoiceEngines {
        VoiceEngines::default()
    }

    /// The engine for `language`, if any.
    pub fn engine(&self, language: &str) -> Option<Arc<dyn Engine>> {
        self.engines.get(language).cloned()
    }

    /// The engine's name for `language`, if any.
    pub fn engine_name(&self, language: &str) -> Option<&'static str> {
        self.engines.get(language).map(|engine| engine.name())
    }

    /// Adds an engine for its language.
    pub fn insert(&mut self, engine: Arc<dyn Engine>) {
        self.engines.insert(engine.language().to_string(), engine);
    }
}

/// Loads the engines `config` allows, for the languages sessions may use
/// (those with a vocabulary), and logs for each language which engine serves
/// it, or why none does, and the vocabulary words its model does not know.
pub fn load_voice_engines(
    config: &VoiceConfig,
    vocabularies: &HashMap<String, Arc<Vocabulary>>,
) -> VoiceEngines {
    let mut languages: Vec<String> = vocabularies.keys().cloned().collect();
    languages.sort();
    let languages = &languages[..];
    let mut engines = VoiceEngines::none();
    let use_vosk = matches!(
        config.recognizer,
        RecognizerChoice::Auto | RecognizerChoice::Vosk
    );
    let use_sphinx = matches!(
        config.recognizer,
        RecognizerChoice::Auto | RecognizerChoice::PocketSphinx
    );
    let mut vosk_models = config.vosk_models.clone();
    if let Some(cache) = &config.cache_dir {
        let korean = cache.join("models/vosk-model-small-ko");
        if korean.join("am/final.mdl").is_file() && !vosk_models.iter().any(|(l, _)| l == "ko") {
            vosk_models.push(("ko".to_string(), korean));
        }
    }
    if use_vosk {
        for (language, path) in &vosk_models {
            if !languages.contains(language) {
                tracing::warn!(%language, path = %path.display(), "no vocabulary for this Vosk model's language; skipped");
                continue;
            }
            // The model through an overlay with endpointing for short
            // commands; the model as it is if the overlay cannot be made.
            let tuned = config.cache_dir.as_ref().and_then(|cache| {
                endpoint_tuned_model(path, &cache.join("vosk-endpointing"), COMMAND_TRAILING_SILENCE_S)
                    .map_err(|error| tracing::warn!(%language, %error, "vosk endpointing left at the model's own"))
                    .ok()
            });
            match VoskEngine::load(language, tuned.as_deref().unwrap_or(path)) {
                Ok(engine) => {
                    tracing::info!(%language, path = %path.display(), trailing_silence_s = COMMAND_TRAILING_SILENCE_S, "voice: vosk");
                    engines.insert(Arc::new(engine));
                }
                Err(error) => tracing::warn!(%language, %error, "vosk model not loaded"),
            }
        }
    }
    if use_sphinx && engines.engine("en").is_none() && languages.iter().any(|l| l == "en") {
        match PocketSphinxEngine::load(Path::new(DEBIAN_EN_US_MODEL)) {
            Ok(engine) => {
                tracing::info!(
                    language = "en",
                    "voice: pocketsphinx (Debian's en-us model)"
                );
                engines.insert(Arc::new(engine));
            }
            Err(error) => tracing::warn!(%error, "pocketsphinx not available for en"),
        }
    }
    // Spanish on the English acoustic model, when no Vosk model serves it.
    if use_sphinx && engines.engine("es").is_none() && languages.iter().any(|l| l == "es") {
        match PocketSphinxEngine::load_spanish(Path::new(DEBIAN_EN_US_MODEL)) {
            Ok(engine) => {
                tracing::info!(
                    language = "es",
                    "voice: pocketsphinx (Debian's en-us acoustic model, Spanish pronunciations by rule)"
                );
                engines.insert(Arc::new(engine));
            }
            Err(error) => tracing::warn!(%error, "pocketsphinx not available for es"),
        }
    }
    for language in languages {
        if let (Some(engine), Some(vocabulary)) =
            (engines.engine(language), vocabularies.get(language))
        {
            let unknown = engine.unknown_words(&vocabulary.grammar_phrases());
            if !unknown.is_empty() {
                tracing::warn!(%language, engine = engine.name(), unknown = %unknown.join(", "),
                    "vocabulary words the model does not know cannot be recognized");
            }
        }
        if engines.engine(language).is_none() {
            let why = match config.recognizer {
                RecognizerChoice::None => "--recognizer none",
                _ => "no engine or model for it (give --vosk-model LANG=DIR)",
            };
            tracing::info!(%language, why, "voice unavailable; transcripts only");
        }
    }
    engines
}
