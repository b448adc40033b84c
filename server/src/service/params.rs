//! A session's tunables, given as a JSON object at creation
//! (`"params": {"alpha": 0.3, "actions": "discrete"}`) and stored with it, so
//! a restarted server rebuilds the same learner.

use serde_json::{Map, Value};

use crate::experiment::overrides::{apply_overrides, OverrideError, OVERRIDE_KEYS};
use crate::experiment::spec::action_mode_from_name;
use crate::experiment::ExperimentSpec;
use crate::learn::profile::LearnerProfile;
use crate::learn::LearnerParams;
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
}

/// Keys of the experiment's overrides that describe the robot or the learner;
/// the rest (the simulated teacher, the experiment's schedule) mean nothing
/// for a session taught by a person.
const SESSION_OVERRIDE_KEYS: [&str; 26] = [
    "states",
    "threshold",
    "nearest_reading_tolerance",
    "alpha",
    "gamma",
    "lambda",
    "replacing_traces",
    "cut_traces_after_random_actions",
    "discount_by_duration",
    "weighted_traces",
    "epsilon",
    "blend",
    "opposite_rule",
    "similar_q_tolerance",
    "inherit_q_from_nearest",
    "initial_q",
    "shield",
    "shield_chosen",
    "novelty",
    "scan_transform",
    "near_wall_m",
    "commanded_reward",
    "new_state_bonus",
    "max_hold_steps",
    "laser_noise_m",
    "credit",
];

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

/// Every key a session accepts, with its meaning, for documentation.
pub fn session_param_keys() -> Vec<(&'static str, &'static str)> {
    let mut keys = vec![
        ("actions", "continuous or discrete"),
        ("seed", "a non-negative integer: the session's random seed"),
        (
            "profile",
            "teachbot (the default) or paper: the learner the other parameters apply on top of",
        ),
    ];
    keys.extend(
        OVERRIDE_KEYS
            .iter()
            .filter(|(key, _)| SESSION_OVERRIDE_KEYS.contains(key))
            .copied(),
    );
    keys
}

/// Builds a session's parameters from its JSON object (`None`: the defaults).
pub fn session_params_from_json(
    params: Option<&Map<String, Value>>,
) -> Result<SessionParams, ParamsError> {
    let mut spec = ExperimentSpec::new(Vec::new(), Vec::new(), Vec::new(), 1);
    let mut seed = 0u64;
    // The profile first, whatever the keys' order: the rest apply on top.
    if let Some(profile) = params.and_then(|params| params.get("profile")) {
        let name = profile.as_str().unwrap_or_default();
        let profile = LearnerProfile::from_name(name).ok_or_else(|| {
            ParamsError::BadValue(format!(
                "parameter profile: expected \"teachbot\" or \"paper\" (got {profile})"
            ))
        })?;
        spec.set_profile(profile);
    }
    let mut assignments = Vec::new();
    let mut action_mode = None;
    for (key, value) in params.into_iter().flatten() {
        let text = match value {
            Value::String(text) => text.clone(),
            Value::Number(number) => number.to_string(),
            Value::Bool(flag) => flag.to_string(),
            _ => {
                return Err(ParamsError::BadValue(format!(
                    "parameter {key}: expected a number, a string or a boolean"
                )))
            }
        };
        match key.as_str() {
            "profile" => {}
            "actions" => {
                action_mode = Some(action_mode_from_name(&text).ok_or_else(|| {
                    ParamsError::BadValue(format!(
                        "parameter actions: expected continuous or discrete (got {text:?})"
                    ))
                })?);
            }
            "seed" => {
                seed = value.as_u64().ok_or_else(|| {
                    ParamsError::BadValue(format!(
                        "parameter seed: expected a non-negative integer (got {text})"
                    ))
                })?;
            }
            key if SESSION_OVERRIDE_KEYS.contains(&key) => {
                assignments.push(format!("{key}={text}"))
            }
            _ => {
                return Err(ParamsError::UnknownKey {
                    key: key.clone(),
                    known: SESSION_OVERRIDE_KEYS.join(", "),
                })
            }
        }
    }
    apply_overrides(&mut spec, &assignments)
        .map_err(|error: OverrideError| ParamsError::BadValue(error.to_string()))?;
    if let Some(action_mode) = action_mode {
        spec.learner.action_mode = action_mode;
    }
    Ok(SessionParams {
        sim: spec.sim,
        learner: spec.learner,
        max_hold_steps: spec.schedule.max_hold_steps,
        seed,
    })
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
        let spec = ExperimentSpec::new(Vec::new(), Vec::new(), Vec::new(), 1);
        assert_eq!(defaults.learner, spec.learner);
        assert_eq!(defaults.sim, spec.sim);
        assert_eq!(defaults.seed, 0);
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
        let error = params(json!({"gamma": [1]})).expect_err("an array");
        assert!(error.to_string().contains("gamma"), "{error}");
        let error = params(json!({"seed": -1})).expect_err("negative seed");
        assert!(error.to_string().contains("seed"), "{error}");
    }
}
