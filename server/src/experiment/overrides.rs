//! `--set key=value` overrides of the learner, teacher and schedule tunables,
//! so an experiment can vary one parameter without a rebuild.

use super::spec::{ExperimentSpec, TeacherKind};
use crate::learn::blend::{BlendRule, OppositeRule};
use crate::learn::credit::CreditRule;
use crate::learn::learner::ScanTransform;
use crate::learn::novelty::NoveltyParams;
#[cfg(test)]
use crate::learn::profile::LearnerProfile;
use crate::learn::shield::ShieldParams;
use crate::learn::states::StateRepresentation;
use crate::teacher::HumanParams;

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
pub const OVERRIDE_KEYS: [(&str, &str); 36] = [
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
        "novelty",
        "true or false (the default): random actions head for the place the robot's odometry has visited least",
    ),
    (
        "credit",
        "delay (the default) or arrival (the paper's Eq. 10): a teacher's reward is credited over the recent decisions by the teacher's delay, or to the decision running when it arrives",
    ),
    (
        "utterances_per_minute",
        "the human teacher's pace while there is something to say, in [1, 240]",
    ),
    (
        "feedback_delay_s",
        "the human teacher's median delay from the moment judged to the word's arrival, in [0.05, 2] s",
    ),
    (
        "miss_rate",
        "share of the moments worth a word that the human teacher misses, in [0, 1]",
    ),
    (
        "steer_heading_deg",
        "heading error from the way, degrees, beyond which the human teacher commands the turn",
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

/// The human-paced teacher's parameters, for a key only it has.
fn human_teacher<'a>(
    spec: &'a mut ExperimentSpec,
    key: &str,
    value: &str,
) -> Result<&'a mut HumanParams, OverrideError> {
    match &mut spec.teacher_kind {
        TeacherKind::Human(human) => Ok(human),
        TeacherKind::Oracle => Err(OverrideError::BadValue {
            key: key.to_string(),
            value: value.to_string(),
            reason: "only the human-paced teacher (--teacher human) has it",
        }),
    }
}

fn parse_bool(key: &str, value: &str) -> Result<bool, OverrideError> {
    parse_choice(
        key,
        value,
        &[("true", true), ("false", false)],
        "expected true or false",
    )
}

/// Applies `key=value` overrides to `spec`, on top of its profile, in the
/// order of [`OVERRIDE_KEYS`] whatever the order given, so that
/// `threshold=0.5 states=pearson` and `states=pearson threshold=0.5` mean
/// the same. Contradictions are refused (`shield=false` with
/// `shield_chosen=true`).
pub fn apply_overrides(
    spec: &mut ExperimentSpec,
    assignments: &[String],
) -> Result<(), OverrideError> {
    let rank = |assignment: &String| {
        let key = assignment.split_once('=').map_or("", |(key, _)| key.trim());
        OVERRIDE_KEYS
            .iter()
            .position(|(known, _)| *known == key)
            .unwrap_or(usize::MAX)
    };
    let mut ordered: Vec<&String> = assignments.iter().collect();
    ordered.sort_by_key(|assignment| rank(assignment));
    let value_of = |wanted: &str| {
        assignments.iter().rev().find_map(|assignment| {
            let (key, value) = assignment.split_once('=')?;
            (key.trim() == wanted).then(|| value.trim().to_string())
        })
    };
    if value_of("shield").as_deref() == Some("false")
        && value_of("shield_chosen").as_deref() == Some("true")
    {
        return Err(OverrideError::BadValue {
            key: "shield_chosen".to_string(),
            value: "true".to_string(),
            reason: "the shield cannot cover chosen actions when shield=false",
        });
    }
    for assignment in ordered {
        apply_override(spec, assignment)?;
    }
    Ok(())
}

/// Applies one override to `spec.learner` and the rest of `spec`.
pub fn apply_override(spec: &mut ExperimentSpec, assignment: &str) -> Result<(), OverrideError> {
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
        "credit" => {
            spec.learner.credit = parse_choice(
                key,
                value,
                &[
                    ("delay", CreditRule::default()),
                    ("arrival", CreditRule::OnArrival),
                ],
                "expected delay or arrival",
            )?;
        }
        "utterances_per_minute" => {
            human_teacher(spec, key, value)?.utterances_per_minute = parse_number(
                key,
                value,
                1.0,
                240.0,
                "expected utterances a minute in [1, 240]",
            )?;
        }
        "feedback_delay_s" => {
            human_teacher(spec, key, value)?.delay.median_s = parse_number(
                key,
                value,
                0.05,
                2.0,
                "expected a median delay in [0.05, 2] s",
            )?;
        }
        "steer_heading_deg" => {
            let degrees = parse_number(key, value, 0.0, 180.0, "expected degrees in [0, 180]")?;
            human_teacher(spec, key, value)?.steer_heading_rad = (degrees as f32).to_radians();
        }
        "miss_rate" => {
            let rate = unit("expected a number in [0, 1]")?;
            human_teacher(spec, key, value)?.miss_rate = rate;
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
    fn overrides_mean_the_same_in_any_order_on_top_of_the_profile() {
        let given = [
            "threshold=0.5".to_string(),
            "shield_chosen=false".to_string(),
            "states=gaussian".to_string(),
            "shield=true".to_string(),
        ];
        let mut reversed = given.clone();
        reversed.reverse();
        let mut one = spec();
        one.set_profile(LearnerProfile::Paper);
        apply_overrides(&mut one, &given).unwrap();
        let mut other = spec();
        other.set_profile(LearnerProfile::Paper);
        apply_overrides(&mut other, &reversed).unwrap();
        assert_eq!(one.learner, other.learner);
        assert!(matches!(
            one.learner.representation,
            StateRepresentation::Gaussian { threshold, .. } if threshold == 0.5
        ));
        assert!(one
            .learner
            .shield
            .is_some_and(|shield| !shield.chosen_actions));
        // What no override touches is the profile's.
        assert_eq!(one.learner.credit, LearnerProfile::Paper.learner().credit);
        assert_eq!(one.schedule.max_hold_steps, 1);
        // A contradiction is refused, not resolved by order.
        let mut refused = spec();
        let contradiction = ["shield_chosen=true".to_string(), "shield=false".to_string()];
        assert!(apply_overrides(&mut refused, &contradiction).is_err());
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
