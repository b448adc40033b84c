//! `--set key=value` overrides of the learner, teacher and schedule tunables,
//! so an experiment can vary one parameter without a rebuild.

use super::spec::{AloneProfile, ExperimentSpec};
use crate::learn::blend::{BlendRule, OppositeRule};
use crate::learn::learner::ScanTransform;
use crate::learn::novelty::NoveltyParams;
use crate::learn::shield::ShieldParams;
use crate::learn::states::StateRepresentation;

/// Why an override was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum OverrideError {
    /// Not of the form key=value.
    #[error("override {0:?} is not of the form key=value")]
    NotKeyValue(String),
    /// The key names no tunable.
    #[error("unknown parameter {key:?}; known parameters: {known}")]
    UnknownKey {
        /// The key given.
        key: String,
        /// Every key accepted.
        known: String,
    },
    /// The value does not parse or is out of range.
    #[error("parameter {key}: {reason} (got {value:?})")]
    BadValue {
        /// The key.
        key: String,
        /// The value given.
        value: String,
        /// What is expected.
        reason: &'static str,
    },
}

/// Every key `apply_override` accepts, with what it sets.
pub const OVERRIDE_KEYS: [(&str, &str); 32] = [
    (
        "states",
        "pearson or gaussian: the state representation (Eq. 4 or Eq. 3)",
    ),
    (
        "threshold",
        "similarity at which a scan is an existing state, in (0, 1]",
    ),
    (
        "nearest_reading_tolerance",
        "ratio gate on the nearest reading for Pearson states; 0 turns it off",
    ),
    ("alpha", "SARSA step size, in (0, 1]"),
    (
        "gamma",
        "discount rate, in [0, 1], per decision (per control step with discount_by_duration)",
    ),
    ("lambda", "trace decay, in [0, 1]"),
    ("replacing_traces", "true or false"),
    ("cut_traces_after_random_actions", "true or false"),
    (
        "discount_by_duration",
        "true or false: discount a decision of k control steps by gamma^k",
    ),
    (
        "weighted_traces",
        "true (the default) or false (the paper): Eq. 8 raises a blend's traces by its weights, not by 1 each",
    ),
    ("epsilon", "exploration rate, in [0, 1]"),
    ("blend", "proportional or as-printed: the reading of Eq. 5"),
    (
        "opposite_rule",
        "next-compatible (the default) or coin (the paper): what a blend does when the two best actions are opposite",
    ),
    (
        "similar_q_tolerance",
        "Q spread under which an action is drawn at random, >= 0",
    ),
    ("inherit_q_from_nearest", "true or false"),
    (
        "initial_q",
        "Q-value every action of a new state starts with (0 in the paper)",
    ),
    (
        "scan_transform",
        "raw, log or inverse: how a scan is transformed before matching",
    ),
    (
        "near_wall_m",
        "clearance under which a step earns the near-wall reward, >= 0",
    ),
    (
        "commanded_reward",
        "R_U of a step whose action the teacher commanded",
    ),
    (
        "new_state_bonus",
        "reward for a decision that reaches a never-seen state",
    ),
    (
        "feedback_fraction",
        "share of learning steps the teacher qualifies, in [0, 1]",
    ),
    (
        "wrong_command_rate",
        "share of the teacher's commands that are wrong, in [0, 1]",
    ),
    (
        "wrong_qualifier_rate",
        "share of the teacher's qualifiers that are flipped, in [0, 1]",
    ),
    ("traces", "initial traces in rl-t-f, >= 0"),
    (
        "max_hold_steps",
        "control steps a decision may last in one state, >= 1",
    ),
    (
        "evaluations",
        "consecutive greedy successes that count as learned, >= 1",
    ),
    ("max_steps", "step limit of a training episode, >= 1"),
    ("laser_noise_m", "standard deviation of laser noise, >= 0"),
    (
        "shield",
        "true (the default) or false (the paper): draw random actions only among those the sensors show to be safe",
    ),
    (
        "shield_chosen",
        "true or false (the default): the shield also replaces a chosen action that is unsafe",
    ),
    (
        "alone_profile",
        "true (the default) or false: learning alone (rl) uses its own learner (coarse states, directed exploration, full shield); false gives it the teaching modes' learner",
    ),
    (
        "novelty",
        "true or false (the default): random actions head for the place the robot's odometry has visited least",
    ),
];

fn parse_number(
    key: &str,
    value: &str,
    min: f64,
    max: f64,
    reason: &'static str,
) -> Result<f64, OverrideError> {
    match value.parse::<f64>() {
        Ok(number) if number.is_finite() && number >= min && number <= max => Ok(number),
        _ => Err(OverrideError::BadValue {
            key: key.to_string(),
            value: value.to_string(),
            reason,
        }),
    }
}

/// One of a fixed set of named values.
fn parse_choice<T: Copy>(
    key: &str,
    value: &str,
    choices: &[(&str, T)],
    reason: &'static str,
) -> Result<T, OverrideError> {
    choices
        .iter()
        .find(|(name, _)| *name == value)
        .map(|&(_, choice)| choice)
        .ok_or_else(|| OverrideError::BadValue {
            key: key.to_string(),
            value: value.to_string(),
            reason,
        })
}

fn parse_bool(key: &str, value: &str) -> Result<bool, OverrideError> {
    parse_choice(
        key,
        value,
        &[("true", true), ("false", false)],
        "expected true or false",
    )
}

/// Applies one `key=value` override to `spec`: to the teaching modes'
/// learner and, the same way, to learning alone's (`spec.alone`), so that
/// `threshold=0.5` means that threshold in every mode.
pub fn apply_override(spec: &mut ExperimentSpec, assignment: &str) -> Result<(), OverrideError> {
    let key = assignment.split_once('=').map(|(key, _)| key.trim());
    apply_override_to_teaching(spec, assignment)?;
    if key == Some("alone_profile") {
        return Ok(());
    }
    if let Some(mut alone) = spec.alone.take() {
        std::mem::swap(&mut spec.learner, &mut alone.learner);
        std::mem::swap(&mut spec.schedule.max_hold_steps, &mut alone.max_hold_steps);
        let applied = apply_override_to_teaching(spec, assignment);
        std::mem::swap(&mut spec.learner, &mut alone.learner);
        std::mem::swap(&mut spec.schedule.max_hold_steps, &mut alone.max_hold_steps);
        spec.alone = Some(alone);
        applied?;
    }
    Ok(())
}

/// Applies one override to `spec.learner` and the rest of `spec`.
fn apply_override_to_teaching(
    spec: &mut ExperimentSpec,
    assignment: &str,
) -> Result<(), OverrideError> {
    let (key, value) = assignment
        .split_once('=')
        .map(|(k, v)| (k.trim(), v.trim()))
        .ok_or_else(|| OverrideError::NotKeyValue(assignment.to_string()))?;
    let unit = |reason| parse_number(key, value, 0.0, 1.0, reason);
    let learner = &mut spec.learner;
    match key {
        "states" => {
            let threshold = match learner.representation {
                StateRepresentation::Pearson { threshold, .. }
                | StateRepresentation::Gaussian { threshold, .. } => threshold,
            };
            let gaussian = parse_choice(
                key,
                value,
                &[("pearson", false), ("gaussian", true)],
                "expected pearson or gaussian",
            )?;
            learner.representation = if gaussian {
                StateRepresentation::Gaussian {
                    threshold,
                    min_sigma_m: 0.5,
                }
            } else {
                StateRepresentation::Pearson {
                    threshold,
                    nearest_reading_tolerance: Some(0.3),
                }
            };
        }
        "threshold" => {
            let new = parse_number(key, value, 1e-9, 1.0, "expected a number in (0, 1]")?;
            match &mut learner.representation {
                StateRepresentation::Pearson { threshold, .. }
                | StateRepresentation::Gaussian { threshold, .. } => *threshold = new,
            }
        }
        "nearest_reading_tolerance" => {
            let new = parse_number(key, value, 0.0, 100.0, "expected a ratio >= 0")?;
            if let StateRepresentation::Pearson {
                nearest_reading_tolerance,
                ..
            } = &mut learner.representation
            {
                *nearest_reading_tolerance = (new > 0.0).then_some(new as f32);
            }
        }
        "alpha" => {
            learner.sarsa.alpha =
                parse_number(key, value, 1e-9, 1.0, "expected a number in (0, 1]")?
        }
        "gamma" => learner.sarsa.gamma = unit("expected a number in [0, 1]")?,
        "lambda" => learner.sarsa.lambda = unit("expected a number in [0, 1]")?,
        "replacing_traces" => learner.sarsa.replacing_traces = parse_bool(key, value)?,
        "cut_traces_after_random_actions" => {
            learner.sarsa.cut_traces_after_random_actions = parse_bool(key, value)?
        }
        "discount_by_duration" => learner.sarsa.discount_by_duration = parse_bool(key, value)?,
        "weighted_traces" => learner.sarsa.weighted_traces = parse_bool(key, value)?,
        "epsilon" => learner.exploration_rate = unit("expected a number in [0, 1]")?,
        "blend" => {
            learner.blend.rule = parse_choice(
                key,
                value,
                &[
                    ("proportional", BlendRule::Proportional),
                    ("as-printed", BlendRule::AsPrinted),
                ],
                "expected proportional or as-printed",
            )?
        }
        "opposite_rule" => {
            learner.blend.opposite = parse_choice(
                key,
                value,
                &[
                    ("next-compatible", OppositeRule::NextCompatible),
                    ("coin", OppositeRule::Coin),
                ],
                "expected next-compatible or coin",
            )?
        }
        "similar_q_tolerance" => {
            learner.blend.similar_q_tolerance =
                parse_number(key, value, 0.0, 1e6, "expected a number >= 0")?
        }
        "inherit_q_from_nearest" => learner.inherit_q_from_nearest = parse_bool(key, value)?,
        "initial_q" => {
            learner.initial_q =
                parse_number(key, value, -1e6, 1e6, "expected a number in [-1e6, 1e6]")?
        }
        "scan_transform" => {
            learner.scan_transform = parse_choice(
                key,
                value,
                &[
                    ("raw", ScanTransform::Raw),
                    ("log", ScanTransform::Log),
                    ("inverse", ScanTransform::Inverse),
                ],
                "expected raw, log or inverse",
            )?
        }
        "near_wall_m" => {
            learner.rewards.near_wall_clearance_m =
                parse_number(key, value, 0.0, 10.0, "expected metres >= 0")? as f32
        }
        "commanded_reward" => {
            learner.rewards.commanded_step =
                parse_number(key, value, -1e6, 1e6, "expected a number")?
        }
        "new_state_bonus" => {
            learner.rewards.new_state_bonus =
                parse_number(key, value, -1e6, 1e6, "expected a number")?
        }
        "feedback_fraction" => {
            spec.teacher.feedback_fraction = unit("expected a number in [0, 1]")?
        }
        "wrong_command_rate" => {
            spec.teacher.wrong_command_rate = unit("expected a number in [0, 1]")?
        }
        "wrong_qualifier_rate" => {
            spec.teacher.wrong_qualifier_rate = unit("expected a number in [0, 1]")?
        }
        "traces" => {
            spec.schedule.n_traces =
                parse_number(key, value, 0.0, 1000.0, "expected a count >= 0")? as u32
        }
        "max_hold_steps" => {
            spec.schedule.max_hold_steps =
                parse_number(key, value, 1.0, 1e6, "expected a count >= 1")? as u32
        }
        "evaluations" => {
            spec.schedule.evaluations_to_pass =
                parse_number(key, value, 1.0, 1000.0, "expected a count >= 1")? as u32
        }
        "max_steps" => {
            spec.schedule.max_steps_per_episode =
                parse_number(key, value, 1.0, 1e7, "expected a count >= 1")? as u32
        }
        "laser_noise_m" => {
            spec.sim.laser.noise_std_m =
                parse_number(key, value, 0.0, 10.0, "expected metres >= 0")? as f32
        }
        "shield" => {
            learner.shield = parse_bool(key, value)?.then(ShieldParams::default);
        }
        "shield_chosen" => {
            let chosen_actions = parse_bool(key, value)?;
            learner.shield = Some(ShieldParams {
                chosen_actions,
                ..learner.shield.unwrap_or_default()
            });
        }
        "alone_profile" => {
            spec.alone = parse_bool(key, value)?.then(AloneProfile::default);
        }
        "novelty" => {
            learner.novelty = parse_bool(key, value)?.then(NoveltyParams::default);
        }
        _ => {
            return Err(OverrideError::UnknownKey {
                key: key.to_string(),
                known: OVERRIDE_KEYS
                    .iter()
                    .map(|(k, _)| *k)
                    .collect::<Vec<_>>()
                    .join(", "),
            })
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::spec::TeachingMode;
    use crate::learn::ActionMode;

    fn spec() -> ExperimentSpec {
        ExperimentSpec::new(
            Vec::new(),
            vec![TeachingMode::Rl],
            vec![ActionMode::Continuous],
            1,
        )
    }

    #[test]
    fn overrides_set_the_named_tunables() {
        let mut spec = spec();
        apply_override(&mut spec, "alpha=0.5").unwrap();
        apply_override(&mut spec, "threshold = 0.9").unwrap();
        apply_override(&mut spec, "traces=4").unwrap();
        apply_override(&mut spec, "blend=as-printed").unwrap();
        apply_override(&mut spec, "opposite_rule=coin").unwrap();
        assert_eq!(spec.learner.blend.opposite, OppositeRule::Coin);
        assert!(apply_override(&mut spec, "opposite_rule=maybe").is_err());
        apply_override(&mut spec, "nearest_reading_tolerance=0").unwrap();
        apply_override(&mut spec, "scan_transform=log").unwrap();
        assert_eq!(spec.learner.scan_transform, ScanTransform::Log);
        assert_eq!(spec.learner.sarsa.alpha, 0.5);
        assert_eq!(spec.schedule.n_traces, 4);
        assert_eq!(spec.learner.blend.rule, BlendRule::AsPrinted);
        assert_eq!(
            spec.learner.representation,
            StateRepresentation::Pearson {
                threshold: 0.9,
                nearest_reading_tolerance: None
            }
        );
        apply_override(&mut spec, "states=gaussian").unwrap();
        assert!(matches!(
            spec.learner.representation,
            StateRepresentation::Gaussian { threshold, .. } if threshold == 0.9
        ));
    }

    #[test]
    fn learning_alone_has_its_own_learner_and_overrides_reach_both() {
        use crate::experiment::TeachingMode;
        let mut spec = spec();
        let alone = *spec.learner_for(TeachingMode::Rl);
        assert_ne!(alone, spec.learner);
        assert_eq!(*spec.learner_for(TeachingMode::RlF), spec.learner);
        assert!(alone.novelty.is_some() && alone.shield.is_some_and(|s| s.chosen_actions));
        assert_eq!(spec.schedule_for(TeachingMode::Rl).max_hold_steps, 12);
        assert_eq!(spec.schedule_for(TeachingMode::RlTF).max_hold_steps, 8);
        // An override means the same in every mode.
        apply_override(&mut spec, "alpha=0.4").unwrap();
        apply_override(&mut spec, "max_hold_steps=4").unwrap();
        for mode in TeachingMode::ALL {
            assert_eq!(spec.learner_for(mode).sarsa.alpha, 0.4, "{mode:?}");
            assert_eq!(spec.schedule_for(mode).max_hold_steps, 4, "{mode:?}");
        }
        // What the override does not touch keeps each mode's own value.
        assert_eq!(spec.learner_for(TeachingMode::Rl).exploration_rate, 0.3);
        assert_eq!(spec.learner_for(TeachingMode::RlF).exploration_rate, 0.05);
        // A refused value changes neither learner.
        let before = spec.clone();
        assert!(apply_override(&mut spec, "epsilon=2").is_err());
        assert_eq!(spec.alone, before.alone);
        assert_eq!(spec.learner, before.learner);
        // Off, learning alone uses the teaching modes' learner.
        apply_override(&mut spec, "alone_profile=false").unwrap();
        assert_eq!(*spec.learner_for(TeachingMode::Rl), spec.learner);
        assert_eq!(spec.schedule_for(TeachingMode::Rl), spec.schedule);
    }

    #[test]
    fn rejects_unknown_keys_bad_values_and_missing_equals() {
        let mut spec = spec();
        assert!(matches!(
            apply_override(&mut spec, "alpah=0.5"),
            Err(OverrideError::UnknownKey { .. })
        ));
        assert!(matches!(
            apply_override(&mut spec, "alpha=2"),
            Err(OverrideError::BadValue { .. })
        ));
        assert!(matches!(
            apply_override(&mut spec, "gamma=NaN"),
            Err(OverrideError::BadValue { .. })
        ));
        assert!(matches!(
            apply_override(&mut spec, "alpha"),
            Err(OverrideError::NotKeyValue(_))
        ));
        assert!(matches!(
            apply_override(&mut spec, "replacing_traces=yes"),
            Err(OverrideError::BadValue { .. })
        ));
        // Nothing changed.
        assert_eq!(
            spec.learner,
            ExperimentSpec::new(Vec::new(), vec![], vec![], 1).learner
        );
    }
}
