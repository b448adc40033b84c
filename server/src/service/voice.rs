//! Which speech engine serves which language, chosen once at start-up from
//! what is built in and installed, and said in the log.
//!
//! Invariant: the engines' cargo features are tested here and in `speech`
//! only: [`BUILT_IN_ENGINES`], and one loader per engine that answers
//! [`SpeechError::NotBuiltIn`] when its feature is off. The rest of the
//! server sees a language with no engine, as when no model is installed:
//! the session's `voice` is null, and `/listen` and `/audio` answer 409.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::interpret::Vocabulary;
use crate::speech::{Engine, SpeechError};

/// The speech engines compiled into this build. Each is a cargo feature of
/// its name, on by default; `--no-default-features` builds none, and the
/// server then takes transcripts only.
pub const BUILT_IN_ENGINES: &[&str] = &[
    #[cfg(feature = "vosk")]
    "vosk",
    #[cfg(feature = "pocketsphinx")]
    "pocketsphinx",
];

/// Why nothing can be heard at all in this build, when it has no engine:
/// for the commands that need one to stop with.
pub fn no_engine_built_in() -> Option<&'static str> {
    BUILT_IN_ENGINES.is_empty().then_some(
        "this teachbot was built without speech engines (cargo features `vosk` and \
         `pocketsphinx`, on by default: build without --no-default-features)",
    )
}

/// Loads the Vosk model in `model_dir` for `language`, through an overlay in
/// `cache_dir` with endpointing for short commands (the model as it is if
/// the overlay cannot be made).
#[cfg(feature = "vosk")]
fn load_vosk(
    language: &str,
    model_dir: &Path,
    cache_dir: Option<&Path>,
) -> Result<Arc<dyn Engine>, SpeechError> {
    use crate::speech::vosk::VoskEngine;
    use crate::speech::vosk_endpointing::{endpoint_tuned_model, COMMAND_TRAILING_SILENCE_S};
    let tuned = cache_dir.and_then(|cache| {
        endpoint_tuned_model(
            model_dir,
            &cache.join("vosk-endpointing"),
            COMMAND_TRAILING_SILENCE_S,
        )
        .map_err(
            |error| tracing::warn!(%language, %error, "vosk endpointing left at the model's own"),
        )
        .ok()
    });
    let engine = VoskEngine::load(language, tuned.as_deref().unwrap_or(model_dir))?;
    tracing::info!(%language, path = %model_dir.display(), trailing_silence_s = COMMAND_TRAILING_SILENCE_S, "voice: vosk");
    Ok(Arc::new(engine))
}

#[cfg(not(feature = "vosk"))]
fn load_vosk(
    _language: &str,
    _model_dir: &Path,
    _cache_dir: Option<&Path>,
) -> Result<Arc<dyn Engine>, SpeechError> {
    Err(SpeechError::NotBuiltIn { engine: "vosk" })
}

/// Loads PocketSphinx with Debian's en-us model for `language`: English, or
/// Spanish by pronunciation rules on the English acoustic model.
#[cfg(feature = "pocketsphinx")]
fn load_pocketsphinx(language: &str) -> Result<Arc<dyn Engine>, SpeechError> {
    use crate::speech::pocketsphinx::{PocketSphinxEngine, DEBIAN_EN_US_MODEL};
    let model = Path::new(DEBIAN_EN_US_MODEL);
    let engine = if language == "es" {
        let engine = PocketSphinxEngine::load_spanish(model)?;
        tracing::info!(
            language,
            "voice: pocketsphinx (Debian's en-us acoustic model, Spanish pronunciations by rule)"
        );
        engine
    } else {
        let engine = PocketSphinxEngine::load(model)?;
        tracing::info!(language, "voice: pocketsphinx (Debian's en-us model)");
        engine
    };
    Ok(Arc::new(engine))
}

#[cfg(not(feature = "pocketsphinx"))]
fn load_pocketsphinx(_language: &str) -> Result<Arc<dyn Engine>, SpeechError> {
    Err(SpeechError::NotBuiltIn {
        engine: "pocketsphinx",
    })
}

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

impl VoiceConfig {
    /// Refuses a set-up that asks by name for an engine this build lacks
    /// (`--recognizer vosk`, or a `--vosk-model`, without the `vosk`
    /// feature): the operator asked for voice, so starting without it
    /// would be a surprise. `auto` takes what the build has.
    pub fn check_built_in(&self) -> Result<(), String> {
        let named = match self.recognizer {
            RecognizerChoice::Vosk => Some("vosk"),
            RecognizerChoice::PocketSphinx => Some("pocketsphinx"),
            RecognizerChoice::Auto | RecognizerChoice::None => None,
        };
        let not_built_in = |engine: &str| !BUILT_IN_ENGINES.contains(&engine);
        if let Some(engine) = named.filter(|engine| not_built_in(engine)) {
            return Err(format!(
                "--recognizer {engine}: this teachbot was built without the `{engine}` \
                 cargo feature (on by default: build without --no-default-features)"
            ));
        }
        let uses_vosk = self.recognizer != RecognizerChoice::None;
        if uses_vosk && !self.vosk_models.is_empty() && not_built_in("vosk") {
            return Err(
                "--vosk-model: this teachbot was built without the `vosk` cargo feature \
                 (on by default: build without --no-default-features)"
                    .to_string(),
            );
        }
        Ok(())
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

/// Says why an engine did not load for `language`: a build without it is a
/// choice, a model that would not load a fault.
fn log_not_loaded(language: &str, error: &SpeechError) {
    match error {
        SpeechError::NotBuiltIn { .. } => {
            tracing::info!(%language, %error, "voice: engine not built in")
        }
        _ => tracing::warn!(%language, %error, "speech engine not loaded"),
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
            match load_vosk(language, path, config.cache_dir.as_deref()) {
                Ok(engine) => engines.insert(engine),
                Err(error) => log_not_loaded(language, &error),
            }
        }
    }
    // English, and Spanish on the English acoustic model, when no Vosk
    // model serves them.
    for language in ["en", "es"] {
        if use_sphinx
            && engines.engine(language).is_none()
            && languages.iter().any(|l| l == language)
        {
            match load_pocketsphinx(language) {
                Ok(engine) => engines.insert(engine),
                Err(error) => log_not_loaded(language, &error),
            }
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
            let why = match (config.recognizer, no_engine_built_in()) {
                (RecognizerChoice::None, _) => "--recognizer none",
                (_, Some(why)) => why,
                _ => "no engine or model for it (give --vosk-model LANG=DIR)",
            };
            tracing::info!(%language, why, "voice unavailable; transcripts only");
        }
    }
    engines
}

// Each test is of a build without an engine: `cargo test --no-default-features`
// (.ci/run runs them).
#[cfg(all(test, not(all(feature = "vosk", feature = "pocketsphinx"))))]
mod tests {
    use super::*;

    #[cfg(not(any(feature = "vosk", feature = "pocketsphinx")))]
    #[test]
    fn a_build_without_engines_serves_every_language_transcripts_only() {
        // A cache holding a Korean Vosk model and a Spanish one on the
        // command line: a default build would try Vosk for both, and
        // PocketSphinx for English.
        let cache = tempfile::tempdir().expect("a temporary folder");
        let korean_am = cache.path().join("models/vosk-model-small-ko/am");
        std::fs::create_dir_all(&korean_am).expect("model folder");
        std::fs::write(korean_am.join("final.mdl"), b"").expect("model file");
        let config = VoiceConfig {
            recognizer: RecognizerChoice::Auto,
            vosk_models: vec![("es".to_string(), cache.path().join("vosk-model-es"))],
            cache_dir: Some(cache.path().to_path_buf()),
        };
        let vocabularies = Vocabulary::BUILTIN_LANGUAGES
            .iter()
            .map(|language| {
                let vocabulary = Vocabulary::builtin(language).expect("a built-in vocabulary");
                (language.to_string(), Arc::new(vocabulary))
            })
            .collect();
        let engines = load_voice_engines(&config, &vocabularies);
        for language in Vocabulary::BUILTIN_LANGUAGES {
            assert_eq!(engines.engine_name(language), None, "{language}");
        }
        assert!(BUILT_IN_ENGINES.is_empty());
        let why = no_engine_built_in().expect("a reason");
        assert!(why.contains("--no-default-features"), "{why}");
    }

    #[cfg(not(feature = "vosk"))]
    #[test]
    fn a_set_up_that_names_vosk_is_refused_without_its_feature() {
        let named = VoiceConfig {
            recognizer: RecognizerChoice::Vosk,
            vosk_models: Vec::new(),
            cache_dir: None,
        };
        let why = named.check_built_in().expect_err("refused");
        assert!(why.contains("`vosk` cargo feature"), "{why}");
        let with_model = VoiceConfig {
            recognizer: RecognizerChoice::Auto,
            vosk_models: vec![("es".to_string(), "/models/es".into())],
            cache_dir: None,
        };
        let why = with_model.check_built_in().expect_err("refused");
        assert!(why.contains("--vosk-model"), "{why}");
        let automatic = VoiceConfig {
            recognizer: RecognizerChoice::Auto,
            vosk_models: Vec::new(),
            cache_dir: None,
        };
        assert_eq!(automatic.check_built_in(), Ok(()));
    }

    #[cfg(not(feature = "vosk"))]
    #[test]
    fn without_its_feature_vosk_answers_not_built_in() {
        let error = load_vosk("ko", Path::new("/nonexistent"), None)
            .err()
            .expect("no engine");
        assert!(matches!(error, SpeechError::NotBuiltIn { engine: "vosk" }));
        assert!(
            error.to_string().contains("cargo feature `vosk`"),
            "{error}"
        );
    }

    #[cfg(not(feature = "pocketsphinx"))]
    #[test]
    fn without_its_feature_pocketsphinx_answers_not_built_in() {
        for language in ["en", "es"] {
            let error = load_pocketsphinx(language).err().expect("no engine");
            assert!(matches!(
                error,
                SpeechError::NotBuiltIn {
                    engine: "pocketsphinx"
                }
            ));
        }
    }
}
