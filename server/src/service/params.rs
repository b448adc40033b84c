//! A session's tunables, given as a JSON object at creation
//! (`"params": {"alpha": 0.3, "actions": "discrete"}`), checked against the
//! learner's table of tunables ([`LEARNER_TUNABLES`]), and stored resolved:
//! every tunable's value, with a version, so a restarted server rebuilds the
//! same learner whatever its defaults have become since.

use serde_json::{Map, Number, Value};

use crate::experiment::spec::action_mode_from_name;
use crate::learn::profile::LearnerProfile;
use crate::learn::tunables::{
    apply_tunables, find_tunable, known_keys, resolved_tunables, GivenValue, LearnerSetup,
    TunableError, TunableValue, LEARNER_TUNABLES,
};
use crate::learn::{ActionMode, LearnerParams};
use crate::sim::SimParams;

/// Everything a session's robot and learner are built from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SessionParams {
    /// The robot and its sensors.
    pub sim: SimParams,
    /// The learner.
    pub learner: LearnerParams,
    /// Control steps a decision may last while the state stays the same.
    pub max_hold_steps: u32,
    /// Seed of the session's random numbers (exploration, sensor noise).
    pub seed: u64,
    /// The profile the tunables were applied on top of.
    pub profile: LearnerProfile,
}

/// The version of the stored form written by [`stored_params_json`]: every
/// tunable of [`LEARNER_TUNABLES`] with `profile`, `actions` and `seed`. A
/// stored object without `params_version` is what a client sent, from before
/// sessions kept their resolved parameters: it is read against today's
/// defaults, as it was then.
pub const PARAMS_VERSION: u64 = 1;

/// The largest seed a session takes: 2^53 - 1, the largest integer every
/// JSON reader (JavaScript's numbers, the page's) holds exactly, so a seed
/// read back from an answer is the seed that was given.
pub const MAX_SEED: u64 = (1 << 53) - 1;

/// The keys a session takes besides the tunables, with their meaning.
pub const SESSION_ONLY_KEYS: [(&str, &str); 3] = [
    ("actions", "continuous or discrete"),
    (
        "seed",
        "an integer from 0 to 2^53 - 1: the session's random seed",
    ),
    (
        "profile",
        "teachbot (the default) or paper: the learner the other parameters apply on top of",
    ),
];

/// The names `actions` takes.
pub const ACTION_MODE_NAMES: [&str; 2] = ["continuous", "discrete"];

/// Why a session's parameters were refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParamsError {
    /// The key is not a session parameter.
    #[error("unknown parameter {key:?}; session parameters: actions, seed, profile, {known}")]
    UnknownKey {
        /// The key given.
        key: String,
        /// The keys accepted.
        known: String,
    },
    /// A value of the wrong type or out of range.
    #[error("{0}")]
    BadValue(String),
}

impl From<TunableError> for ParamsError {
    fn from(error: TunableError) -> Self {
        match error {
            TunableError::UnknownKey { key, known } => ParamsError::UnknownKey { key, known },
            other => ParamsError::BadValue(other.to_string()),
        }
    }
}

fn given(value: &Value) -> Option<GivenValue<'_>> {
    match value {
        Value::Number(number) => number.as_f64().map(GivenValue::Number),
        Value::Bool(flag) => Some(GivenValue::Flag(*flag)),
        Value::String(text) => Some(GivenValue::Text(text)),
        _ => None,
    }
}

/// A non-negative integer, written `7` or `7.0`: JSON Schema counts both as
/// the integer 7, and so do clients that hold every number as a float.
fn whole_number(value: &Value) -> Option<u64> {
    value.as_u64().or_else(|| {
        value
            .as_f64()
            .filter(|number| number.fract() == 0.0 && (0.0..=MAX_SEED as f64).contains(number))
            .map(|number| number as u64)
    })
}

/// Builds a session's parameters from its JSON object (`None`: the defaults).
pub fn session_params_from_json(
    params: Option<&Map<String, Value>>,
) -> Result<SessionParams, ParamsError> {
    // The profile first, whatever the keys' order: the rest apply on top.
    let profile = match params.and_then(|params| params.get("profile")) {
        None => LearnerProfile::Teachbot,
        Some(profile) => profile
            .as_str()
            .and_then(LearnerProfile::from_name)
            .ok_or_else(|| {
                ParamsError::BadValue(format!(
                    "parameter profile: expected \"teachbot\" or \"paper\" (got {profile})"
                ))
            })?,
    };
    let mut setup = LearnerSetup::for_profile(profile);
    let mut seed = 0u64;
    let mut action_mode = None;
    let mut values = Vec::new();
    for (key, value) in params.into_iter().flatten() {
        match key.as_str() {
            "profile" => {}
            "actions" => {
                action_mode = Some(value.as_str().and_then(action_mode_from_name).ok_or_else(
                    || {
                        ParamsError::BadValue(format!(
                            "parameter actions: expected continuous or discrete (got {value})"
                        ))
                    },
                )?);
            }
            "seed" => {
                seed = whole_number(value)
                    .filter(|seed| *seed <= MAX_SEED)
                    .ok_or_else(|| {
                        ParamsError::BadValue(format!(
                            "parameter seed: expected an integer from 0 to {MAX_SEED} (got {value})"
                        ))
                    })?;
            }
            _ => {
                let row = find_tunable(&LEARNER_TUNABLES, key).ok_or_else(|| {
                    ParamsError::UnknownKey {
                        key: key.clone(),
                        known: known_keys(&LEARNER_TUNABLES),
                    }
                })?;
                let given = given(value).ok_or_else(|| {
                    ParamsError::BadValue(format!(
                        "parameter {key}: expected {} (got {value})",
                        row.kind.describe()
                    ))
                })?;
                values.push((row.key, row.accept(given)?));
            }
        }
    }
    apply_tunables(&LEARNER_TUNABLES, &mut setup, &values)?;
    if let Some(action_mode) = action_mode {
        setup.learner.action_mode = action_mode;
    }
    Ok(SessionParams {
        sim: setup.sim,
        learner: setup.learner,
        max_hold_steps: setup.max_hold_steps,
        seed,
        profile,
    })
}

fn action_mode_name(mode: ActionMode) -> &'static str {
    match mode {
        ActionMode::Continuous => "continuous",
        ActionMode::Discrete => "discrete",
    }
}

/// A tunable's value as JSON, as a client sends it.
pub fn json_of(value: TunableValue) -> Value {
    match value {
        TunableValue::Number(number) => Number::from_f64(number).map_or(Value::Null, Value::Number),
        TunableValue::Count(count) => Value::from(count),
        TunableValue::Flag(flag) => Value::Bool(flag),
        TunableValue::Choice(name) => Value::from(name),
    }
}

/// The session's parameters resolved: every tunable's value, as a client
/// could send them, so they mean the same under any defaults.
pub fn resolved_params_json(params: &SessionParams) -> Map<String, Value> {
    let setup = LearnerSetup {
        learner: params.learner,
        sim: params.sim,
        max_hold_steps: params.max_hold_steps,
    };
    let mut map = Map::new();
    map.insert("profile".into(), params.profile.name().into());
    map.insert(
        "actions".into(),
        action_mode_name(params.learner.action_mode).into(),
    );
    map.insert("seed".into(), params.seed.into());
    for (key, value) in resolved_tunables(&LEARNER_TUNABLES, &setup) {
        map.insert(key.into(), json_of(value));
    }
    map
}

/// What a session stores: its resolved parameters and [`PARAMS_VERSION`].
pub fn stored_params_json(params: &SessionParams) -> Map<String, Value> {
    let mut map = resolved_params_json(params);
    map.insert("params_version".into(), PARAMS_VERSION.into());
    map
}

/// Reads a session's stored parameters back: resolved ones (with
/// `params_version`) or, from before versions, the object its client sent.
pub fn session_params_from_stored(
    stored: &Map<String, Value>,
) -> Result<SessionParams, ParamsError> {
    let mut params = stored.clone();
    match params.remove("params_version") {
        None => {}
        Some(version) if version.as_u64() == Some(PARAMS_VERSION) => {}
        Some(version) => {
            return Err(ParamsError::BadValue(format!(
                "stored parameters of version {version}; this server reads version {PARAMS_VERSION}"
            )))
        }
    }
    session_params_from_json(Some(&params))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::blend::OppositeRule;
    use crate::learn::ActionMode;
    use serde_json::json;

    fn params(value: Value) -> Result<SessionParams, ParamsError> {
        session_params_from_json(value.as_object())
    }

    #[test]
    fn the_paper_profile_applies_first_whatever_the_order() {
        let paper = params(json!({"alpha": 0.3, "profile": "paper"})).expect("paper");
        let mut expected = crate::learn::profile::LearnerProfile::Paper.learner();
        expected.sarsa.alpha = 0.3;
        assert_eq!(paper.learner, expected);
        assert_eq!(paper.max_hold_steps, 1);
        assert!(matches!(
            params(json!({"profile": "alone"})),
            Err(ParamsError::BadValue(message)) if message.contains("teachbot")
        ));
    }

    #[test]
    fn no_params_give_the_experiment_defaults() {
        let defaults = params(json!({})).expect("defaults");
        let spec = crate::experiment::ExperimentSpec::new(Vec::new(), Vec::new(), Vec::new(), 1);
        assert_eq!(defaults.learner, spec.learner);
        assert_eq!(defaults.sim, spec.sim);
        assert_eq!(defaults.max_hold_steps, spec.schedule.max_hold_steps);
        assert_eq!(defaults.seed, 0);
    }

    #[test]
    fn a_session_stored_under_other_defaults_keeps_its_learner() {
        // Stored today with the paper's profile and two changes...
        let created =
            params(json!({"profile": "paper", "alpha": 0.2, "actions": "discrete", "seed": 9}))
                .expect("valid");
        let stored = stored_params_json(&created);
        assert_eq!(stored["params_version"], json!(PARAMS_VERSION));
        assert_eq!(stored["alpha"], json!(0.2));
        assert_eq!(stored["epsilon"], json!(0.05));
        // ...and read back by a server whose defaults differ: every stored
        // value wins over them, so the learner is the same.
        let mut under_other_defaults = stored.clone();
        under_other_defaults.remove("profile");
        let loaded = session_params_from_stored(&under_other_defaults).expect("stored");
        assert_eq!(loaded.learner, created.learner);
        assert_eq!(loaded.sim, created.sim);
        assert_eq!(loaded.max_hold_steps, created.max_hold_steps);
        assert_eq!(loaded.seed, 9);
        // The object a client sent, stored before versions, still loads,
        // against today's defaults.
        let legacy = session_params_from_stored(json!({"alpha": 0.1}).as_object().unwrap())
            .expect("a legacy row");
        assert_eq!(legacy.learner.sarsa.alpha, 0.1);
        assert_eq!(
            legacy.learner.exploration_rate,
            LearnerProfile::Teachbot.learner().exploration_rate
        );
        // A version this server does not know is refused, not guessed at.
        let mut future = stored;
        future.insert("params_version".into(), json!(PARAMS_VERSION + 1));
        assert!(session_params_from_stored(&future).is_err());
    }

    #[test]
    fn the_resolved_params_are_what_a_client_could_send() {
        let created = params(json!({"novelty": false, "max_hold_steps": 4})).expect("valid");
        let resolved = resolved_params_json(&created);
        assert!(resolved.get("params_version").is_none());
        assert_eq!(resolved["max_hold_steps"], json!(4));
        assert_eq!(resolved["novelty"], json!(false));
        assert_eq!(resolved["laser_noise_m"], json!(0.01));
        assert_eq!(
            params(Value::Object(resolved)).expect("sent again"),
            created
        );
    }

    #[test]
    fn named_params_change_the_learner() {
        let set = params(json!({"alpha": 0.3, "actions": "discrete", "seed": 7})).expect("valid");
        assert_eq!(set.learner.sarsa.alpha, 0.3);
        assert_eq!(set.learner.action_mode, ActionMode::Discrete);
        assert_eq!(set.seed, 7);
    }

    #[test]
    fn out_of_range_and_unknown_params_are_refused_with_their_name() {
        let error = params(json!({"alpha": 3.0})).expect_err("alpha > 1");
        assert!(error.to_string().contains("alpha"), "{error}");
        let error = params(json!({"feedback_fraction": 0.5})).expect_err("a teacher key");
        assert!(matches!(error, ParamsError::UnknownKey { .. }), "{error}");
        let set = params(json!({"discount_by_duration": true})).expect("a session key");
        assert!(set.learner.sarsa.discount_by_duration);
        let set = params(json!({"weighted_traces": false})).expect("a session key");
        assert!(!set.learner.sarsa.weighted_traces);
        let set = params(json!({"opposite_rule": "coin"})).expect("a session key");
        assert_eq!(set.learner.blend.opposite, OppositeRule::Coin);
        let set = params(json!({"shield": false})).expect("a session key");
        assert_eq!(set.learner.shield, None);
        let set = params(json!({"novelty": true, "shield_chosen": true})).expect("session keys");
        assert!(set.learner.novelty.is_some());
        assert!(set
            .learner
            .shield
            .is_some_and(|shield| shield.chosen_actions));
        // A session is taught by a person: the simulated teacher's pace
        // means nothing there.
        let error = params(json!({"utterances_per_minute": 10})).expect_err("a runner key");
        assert!(matches!(error, ParamsError::UnknownKey { .. }), "{error}");
        let set = params(json!({"initial_q": -2.5})).expect("a session key");
        assert_eq!(set.learner.initial_q, -2.5);
        let error = params(json!({"initial_q": "high"})).expect_err("not a number");
        assert!(error.to_string().contains("initial_q"), "{error}");
        let error = params(json!({"alpha": "0.3"})).expect_err("a number as text");
        assert!(error.to_string().contains("a number in (0, 1]"), "{error}");
        let error = params(json!({"gamma": [1]})).expect_err("an array");
        assert!(error.to_string().contains("gamma"), "{error}");
        let error = params(json!({"seed": -1})).expect_err("negative seed");
        assert!(error.to_string().contains("seed"), "{error}");
    }
}
