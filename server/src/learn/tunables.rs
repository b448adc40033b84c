//! The learner's tunables as one table: each row names a key, says what it
//! means, which values it takes, and how to read and set it on a
//! [`LearnerSetup`]. Everything that lets a person or a program change the
//! learner comes from [`LEARNER_TUNABLES`]: `teachbot experiment --set`, a
//! session's `params` and their validation, the OpenAPI schema of `params`
//! and the table in `docs/tunables.md`. The experiment runner adds its
//! simulated teacher's and schedule's rows in the same form
//! (`experiment::overrides`), since the learner knows nothing of them.
//!
//! Adding a tunable is one row here plus the field it sets.

use super::blend::{BlendRule, OppositeRule};
use super::credit::CreditRule;
use super::learner::ScanTransform;
use super::novelty::NoveltyParams;
use super::profile::LearnerProfile;
use super::shield::ShieldParams;
use super::states::StateRepresentation;
use super::LearnerParams;
use crate::sim::SimParams;

/// Everything a session's robot and learner are built from, but the seed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LearnerSetup {
    /// The learner.
    pub learner: LearnerParams,
    /// The robot and its sensors.
    pub sim: SimParams,
    /// Control steps a decision may last while the state stays the same.
    pub max_hold_steps: u32,
}

impl LearnerSetup {
    /// The setup of `profile`, with a laser as accurate as a real LMS200
    /// (about a centimetre).
    pub fn for_profile(profile: LearnerProfile) -> LearnerSetup {
        let mut sim = SimParams::default();
        sim.laser.noise_std_m = 0.01;
        LearnerSetup {
            learner: profile.learner(),
            sim,
            max_hold_steps: profile.max_hold_steps(),
        }
    }
}

/// Which values a tunable takes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TunableKind {
    /// A real number in `[min, max]`, or `(min, max]` when `min_exclusive`.
    Number {
        /// The least value.
        min: f64,
        /// The greatest value.
        max: f64,
        /// Whether `min` itself is refused.
        min_exclusive: bool,
    },
    /// A whole number in `[min, max]`.
    Count {
        /// The least value.
        min: u64,
        /// The greatest value.
        max: u64,
    },
    /// `true` or `false`.
    Flag,
    /// One of the names.
    Choice(&'static [&'static str]),
}

impl TunableKind {
    /// What the kind accepts, in words, for error messages and the docs.
    pub fn describe(&self) -> String {
        match *self {
            TunableKind::Number {
                min,
                max,
                min_exclusive,
            } => format!(
                "a number in {}{min}, {max}]",
                if min_exclusive { "(" } else { "[" }
            ),
            TunableKind::Count { min, max } => format!("a whole number in [{min}, {max}]"),
            TunableKind::Flag => "true or false".to_string(),
            TunableKind::Choice(names) => format!("one of {}", names.join(", ")),
        }
    }
}

/// A tunable's value, checked against its kind.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TunableValue {
    /// Of a [`TunableKind::Number`].
    Number(f64),
    /// Of a [`TunableKind::Count`].
    Count(u64),
    /// Of a [`TunableKind::Flag`].
    Flag(bool),
    /// Of a [`TunableKind::Choice`]: one of its names.
    Choice(&'static str),
}

impl TunableValue {
    // The setters below read a value already checked against their row's
    // kind (`Tunable::accept`), so the fallbacks are never taken; the table's
    // round-trip test would catch a row whose setter reads the wrong kind.
    /// A number's or a count's value (0 for another kind).
    pub fn number(self) -> f64 {
        match self {
            TunableValue::Number(number) => number,
            TunableValue::Count(count) => count as f64,
            _ => 0.0,
        }
    }

    /// A count's value, saturated to `u32` (0 for another kind).
    pub fn count(self) -> u32 {
        match self {
            TunableValue::Count(count) => u32::try_from(count).unwrap_or(u32::MAX),
            _ => 0,
        }
    }

    fn flag(self) -> bool {
        matches!(self, TunableValue::Flag(true))
    }

    fn choice(self) -> &'static str {
        match self {
            TunableValue::Choice(name) => name,
            _ => "",
        }
    }

    /// The value as `--set` writes it.
    pub fn to_text(self) -> String {
        match self {
            TunableValue::Number(number) => number.to_string(),
            TunableValue::Count(count) => count.to_string(),
            TunableValue::Flag(flag) => flag.to_string(),
            TunableValue::Choice(name) => name.to_string(),
        }
    }
}

/// A value as a client gave it, before it is checked against a kind: JSON's
/// numbers, booleans and strings, or the text of `--set key=value`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GivenValue<'a> {
    /// A JSON number.
    Number(f64),
    /// A JSON boolean.
    Flag(bool),
    /// A JSON string, or `--set`'s text, which is read by the kind.
    Text(&'a str),
}

/// Why a tunable was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TunableError {
    /// The key names no tunable.
    #[error("unknown parameter {key:?}; known parameters: {known}")]
    UnknownKey {
        /// The key given.
        key: String,
        /// Every key accepted.
        known: String,
    },
    /// The value is of the wrong type or out of range.
    #[error("parameter {key}: expected {expected} (got {value})")]
    BadValue {
        /// The key.
        key: String,
        /// The value given, as given.
        value: String,
        /// What the key accepts.
        expected: String,
    },
    /// The key means nothing in this setup (`nearest_reading_tolerance` with
    /// Gaussian states).
    #[error("parameter {key} applies only {when}")]
    DoesNotApply {
        /// The key.
        key: String,
        /// When it applies.
        when: String,
    },
}

/// When a tunable means something, if not always.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AppliesWhen {
    /// When another row of the same table has this value: machine-readable,
    /// so the API document can say it (`openapi::session_params_schema`).
    Tunable {
        /// The other row's key.
        key: &'static str,
        /// The value it must have.
        value: TunableValue,
    },
    /// In a setup said in words (the experiment's human-paced teacher, which
    /// is a flag of the command line, not a tunable).
    Described(&'static str),
}

impl AppliesWhen {
    /// How the refusal says it: "with shield=true".
    pub fn describe(&self) -> String {
        match self {
            AppliesWhen::Tunable { key, value } => format!("with {key}={}", value.to_text()),
            AppliesWhen::Described(words) => words.to_string(),
        }
    }
}

/// One row of a table of tunables over a target `T`.
pub struct Tunable<T: 'static> {
    /// The name in `--set` and in a session's `params`.
    pub key: &'static str,
    /// What it sets, in a line.
    pub meaning: &'static str,
    /// Which values it takes.
    pub kind: TunableKind,
    /// When it means something, if not always: said when it is refused.
    pub applies_when: Option<AppliesWhen>,
    /// Its value in `target`; `None` when it means nothing there.
    pub get: fn(&T) -> Option<TunableValue>,
    /// Sets it in `target` to a value checked against `kind`.
    pub set: fn(&mut T, TunableValue),
}

impl<T> Tunable<T> {
    /// Checks `given` against the row's kind.
    pub fn accept(&self, given: GivenValue<'_>) -> Result<TunableValue, TunableError> {
        let refused = || TunableError::BadValue {
            key: self.key.to_string(),
            value: match given {
                GivenValue::Number(number) => number.to_string(),
                GivenValue::Flag(flag) => flag.to_string(),
                GivenValue::Text(text) => format!("{text:?}"),
            },
            expected: self.kind.describe(),
        };
        match (self.kind, given) {
            (
                TunableKind::Number {
                    min,
                    max,
                    min_exclusive,
                },
                GivenValue::Number(number),
            ) => {
                let above_min = if min_exclusive {
                    number > min
                } else {
                    number >= min
                };
                (number.is_finite() && above_min && number <= max)
                    .then_some(TunableValue::Number(number))
                    .ok_or_else(refused)
            }
            (TunableKind::Count { min, max }, GivenValue::Number(number)) => {
                let whole = number.is_finite() && number.fract() == 0.0;
                (whole && number >= min as f64 && number <= max as f64)
                    .then_some(TunableValue::Count(number as u64))
                    .ok_or_else(refused)
            }
            (TunableKind::Flag, GivenValue::Flag(flag)) => Ok(TunableValue::Flag(flag)),
            (TunableKind::Choice(names), GivenValue::Text(text)) => names
                .iter()
                .copied()
                .find(|name| *name == text)
                .map(TunableValue::Choice)
                .ok_or_else(refused),
            _ => Err(refused()),
        }
    }

    /// Reads `--set`'s text as the row's kind, then checks it.
    pub fn accept_text(&self, text: &str) -> Result<TunableValue, TunableError> {
        let given = match self.kind {
            TunableKind::Number { .. } | TunableKind::Count { .. } => match text.parse::<f64>() {
                Ok(number) => GivenValue::Number(number),
                Err(_) => GivenValue::Text(text),
            },
            TunableKind::Flag => match text {
                "true" => GivenValue::Flag(true),
                "false" => GivenValue::Flag(false),
                _ => GivenValue::Text(text),
            },
            TunableKind::Choice(_) => GivenValue::Text(text),
        };
        self.accept(given)
    }
}

/// The keys of `table`, joined for an error message.
pub fn known_keys<T>(table: &[Tunable<T>]) -> String {
    table
        .iter()
        .map(|row| row.key)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Sets the checked `values` on `target` in the table's order, whatever the
/// order given, so that `threshold=0.5 states=pearson` and
/// `states=pearson threshold=0.5` mean the same; the last value of a key
/// given twice wins. A key that means nothing once the earlier ones are set
/// (`shield_chosen` after `shield=false`) is refused. `target` changes only
/// when every value is accepted.
pub fn apply_tunables<T: Clone>(
    table: &[Tunable<T>],
    target: &mut T,
    values: &[(&'static str, TunableValue)],
) -> Result<(), TunableError> {
    let mut changed = target.clone();
    for row in table {
        let Some(&(_, value)) = values.iter().rev().find(|(key, _)| *key == row.key) else {
            continue;
        };
        if (row.get)(&changed).is_none() {
            return Err(TunableError::DoesNotApply {
                key: row.key.to_string(),
                when: row
                    .applies_when
                    .map_or_else(|| "in another setup".to_string(), |when| when.describe()),
            });
        }
        (row.set)(&mut changed, value);
    }
    *target = changed;
    Ok(())
}

/// The row of `key` in `table`.
pub fn find_tunable<'t, T>(table: &'t [Tunable<T>], key: &str) -> Option<&'t Tunable<T>> {
    table.iter().find(|row| row.key == key)
}

/// Every value `target` has for the rows of `table` that mean something in
/// it, in the table's order: applied to any starting point, they give
/// `target` back (tested below for both profiles).
pub fn resolved_tunables<T>(table: &[Tunable<T>], target: &T) -> Vec<(&'static str, TunableValue)> {
    table
        .iter()
        .filter_map(|row| (row.get)(target).map(|value| (row.key, value)))
        .collect()
}

const fn open_unit_interval() -> TunableKind {
    TunableKind::Number {
        min: 0.0,
        max: 1.0,
        min_exclusive: true,
    }
}

const fn number(min: f64, max: f64) -> TunableKind {
    TunableKind::Number {
        min,
        max,
        min_exclusive: false,
    }
}

const FLAG: TunableKind = TunableKind::Flag;
const UNIT: TunableKind = number(0.0, 1.0);

/// An `f32` field as the `f64` its shortest text reads as (`0.01`, not
/// `0.009999999776482582`), so that stored and shown values are the ones a
/// person wrote; narrowed back to `f32` it is the same field.
fn widen(value: f32) -> f64 {
    value.to_string().parse().unwrap_or(f64::from(value))
}

fn threshold_of(representation: &StateRepresentation) -> f64 {
    match *representation {
        StateRepresentation::Pearson { threshold, .. }
        | StateRepresentation::Gaussian { threshold, .. } => threshold,
    }
}

/// The learner's tunables, in the order they apply. Every one may be set by
/// a session's `params` and by `--set`.
pub const LEARNER_TUNABLES: [Tunable<LearnerSetup>; 27] = [
    Tunable {
        key: "states",
        meaning: "the state representation: Pearson's correlation (Eq. 4) or a Gaussian distance (Eq. 3)",
        kind: TunableKind::Choice(&["pearson", "gaussian"]),
        applies_when: None,
        get: |setup| {
            Some(TunableValue::Choice(match setup.learner.representation {
                StateRepresentation::Pearson { .. } => "pearson",
                StateRepresentation::Gaussian { .. } => "gaussian",
            }))
        },
        set: |setup, value| {
            let threshold = threshold_of(&setup.learner.representation);
            setup.learner.representation = if value.choice() == "gaussian" {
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
        },
    },
    Tunable {
        key: "threshold",
        meaning: "similarity at which a scan is an existing state",
        kind: open_unit_interval(),
        applies_when: None,
        get: |setup| {
            Some(TunableValue::Number(threshold_of(
                &setup.learner.representation,
            )))
        },
        set: |setup, value| match &mut setup.learner.representation {
            StateRepresentation::Pearson { threshold, .. }
            | StateRepresentation::Gaussian { threshold, .. } => *threshold = value.number(),
        },
    },
    Tunable {
        key: "nearest_reading_tolerance",
        meaning: "ratio gate on the nearest reading for Pearson states; 0 turns it off",
        kind: number(0.0, 100.0),
        applies_when: Some(AppliesWhen::Tunable {
            key: "states",
            value: TunableValue::Choice("pearson"),
        }),
        get: |setup| match setup.learner.representation {
            StateRepresentation::Pearson {
                nearest_reading_tolerance,
                ..
            } => Some(TunableValue::Number(
                nearest_reading_tolerance.map_or(0.0, widen),
            )),
            StateRepresentation::Gaussian { .. } => None,
        },
        set: |setup, value| {
            if let StateRepresentation::Pearson {
                nearest_reading_tolerance,
                ..
            } = &mut setup.learner.representation
            {
                let ratio = value.number();
                *nearest_reading_tolerance = (ratio > 0.0).then_some(ratio as f32);
            }
        },
    },
    Tunable {
        key: "alpha",
        meaning: "SARSA step size",
        kind: open_unit_interval(),
        applies_when: None,
        get: |setup| Some(TunableValue::Number(setup.learner.sarsa.alpha)),
        set: |setup, value| setup.learner.sarsa.alpha = value.number(),
    },
    Tunable {
        key: "gamma",
        meaning: "discount rate, per decision (per control step with discount_by_duration)",
        kind: UNIT,
        applies_when: None,
        get: |setup| Some(TunableValue::Number(setup.learner.sarsa.gamma)),
        set: |setup, value| setup.learner.sarsa.gamma = value.number(),
    },
    Tunable {
        key: "lambda",
        meaning: "trace decay",
        kind: UNIT,
        applies_when: None,
        get: |setup| Some(TunableValue::Number(setup.learner.sarsa.lambda)),
        set: |setup, value| setup.learner.sarsa.lambda = value.number(),
    },
    Tunable {
        key: "replacing_traces",
        meaning: "replacing traces (set to 1) rather than accumulating ones",
        kind: FLAG,
        applies_when: None,
        get: |setup| Some(TunableValue::Flag(setup.learner.sarsa.replacing_traces)),
        set: |setup, value| setup.learner.sarsa.replacing_traces = value.flag(),
    },
    Tunable {
        key: "cut_traces_after_random_actions",
        meaning: "Watkins' cut: clear the traces after a random action",
        kind: FLAG,
        applies_when: None,
        get: |setup| {
            Some(TunableValue::Flag(
                setup.learner.sarsa.cut_traces_after_random_actions,
            ))
        },
        set: |setup, value| setup.learner.sarsa.cut_traces_after_random_actions = value.flag(),
    },
    Tunable {
        key: "discount_by_duration",
        meaning: "discount a decision of k control steps by gamma^k",
        kind: FLAG,
        applies_when: None,
        get: |setup| Some(TunableValue::Flag(setup.learner.sarsa.discount_by_duration)),
        set: |setup, value| setup.learner.sarsa.discount_by_duration = value.flag(),
    },
    Tunable {
        key: "weighted_traces",
        meaning: "Eq. 8 raises a blend's traces by its weights, not by 1 each (the paper)",
        kind: FLAG,
        applies_when: None,
        get: |setup| Some(TunableValue::Flag(setup.learner.sarsa.weighted_traces)),
        set: |setup, value| setup.learner.sarsa.weighted_traces = value.flag(),
    },
    Tunable {
        key: "epsilon",
        meaning: "exploration rate: share of decisions drawn at random",
        kind: UNIT,
        applies_when: None,
        get: |setup| Some(TunableValue::Number(setup.learner.exploration_rate)),
        set: |setup, value| setup.learner.exploration_rate = value.number(),
    },
    Tunable {
        key: "blend",
        meaning: "the reading of Eq. 5",
        kind: TunableKind::Choice(&["proportional", "as-printed"]),
        applies_when: None,
        get: |setup| {
            Some(TunableValue::Choice(match setup.learner.blend.rule {
                BlendRule::Proportional => "proportional",
                BlendRule::AsPrinted => "as-printed",
            }))
        },
        set: |setup, value| {
            setup.learner.blend.rule = match value.choice() {
                "as-printed" => BlendRule::AsPrinted,
                _ => BlendRule::Proportional,
            }
        },
    },
    Tunable {
        key: "opposite_rule",
        meaning: "what a blend does when the two best actions are opposite (coin: the paper)",
        kind: TunableKind::Choice(&["next-compatible", "coin"]),
        applies_when: None,
        get: |setup| {
            Some(TunableValue::Choice(match setup.learner.blend.opposite {
                OppositeRule::NextCompatible => "next-compatible",
                OppositeRule::Coin => "coin",
            }))
        },
        set: |setup, value| {
            setup.learner.blend.opposite = match value.choice() {
                "coin" => OppositeRule::Coin,
                _ => OppositeRule::NextCompatible,
            }
        },
    },
    Tunable {
        key: "similar_q_tolerance",
        meaning: "Q spread under which an action is drawn at random",
        kind: number(0.0, 1e6),
        applies_when: None,
        get: |setup| Some(TunableValue::Number(setup.learner.blend.similar_q_tolerance)),
        set: |setup, value| setup.learner.blend.similar_q_tolerance = value.number(),
    },
    Tunable {
        key: "inherit_q_from_nearest",
        meaning: "a new state starts with the Q-values of the most similar one",
        kind: FLAG,
        applies_when: None,
        get: |setup| Some(TunableValue::Flag(setup.learner.inherit_q_from_nearest)),
        set: |setup, value| setup.learner.inherit_q_from_nearest = value.flag(),
    },
    Tunable {
        key: "initial_q",
        meaning: "Q-value every action of a new state starts with (0 in the paper)",
        kind: number(-1e6, 1e6),
        applies_when: None,
        get: |setup| Some(TunableValue::Number(setup.learner.initial_q)),
        set: |setup, value| setup.learner.initial_q = value.number(),
    },
    Tunable {
        key: "shield",
        meaning: "draw random actions only among those the sensors show to be safe (not in the paper)",
        kind: FLAG,
        applies_when: None,
        get: |setup| Some(TunableValue::Flag(setup.learner.shield.is_some())),
        set: |setup, value| {
            setup.learner.shield = match (value.flag(), setup.learner.shield) {
                (false, _) => None,
                (true, Some(shield)) => Some(shield),
                (true, None) => Some(ShieldParams::default()),
            }
        },
    },
    Tunable {
        key: "shield_chosen",
        meaning: "the shield also replaces a chosen action that is unsafe",
        kind: FLAG,
        applies_when: Some(AppliesWhen::Tunable {
            key: "shield",
            value: TunableValue::Flag(true),
        }),
        get: |setup| {
            setup
                .learner
                .shield
                .map(|shield| TunableValue::Flag(shield.chosen_actions))
        },
        set: |setup, value| {
            if let Some(shield) = &mut setup.learner.shield {
                shield.chosen_actions = value.flag();
            }
        },
    },
    Tunable {
        key: "shield_horizon_s",
        meaning: "seconds of motion an action must be able to go on without touching a wall to count as safe",
        kind: number(0.0, 10.0),
        applies_when: Some(AppliesWhen::Tunable {
            key: "shield",
            value: TunableValue::Flag(true),
        }),
        get: |setup| {
            setup
                .learner
                .shield
                .map(|shield| TunableValue::Number(widen(shield.horizon_s)))
        },
        set: |setup, value| {
            if let Some(shield) = &mut setup.learner.shield {
                shield.horizon_s = value.number() as f32;
            }
        },
    },
    Tunable {
        key: "novelty",
        meaning: "random actions head for the place the robot's odometry has visited least",
        kind: FLAG,
        applies_when: None,
        get: |setup| Some(TunableValue::Flag(setup.learner.novelty.is_some())),
        set: |setup, value| {
            setup.learner.novelty = match (value.flag(), setup.learner.novelty) {
                (false, _) => None,
                (true, Some(novelty)) => Some(novelty),
                (true, None) => Some(NoveltyParams::default()),
            }
        },
    },
    Tunable {
        key: "scan_transform",
        meaning: "how a scan is transformed before matching",
        kind: TunableKind::Choice(&["raw", "log", "inverse"]),
        applies_when: None,
        get: |setup| {
            Some(TunableValue::Choice(match setup.learner.scan_transform {
                ScanTransform::Raw => "raw",
                ScanTransform::Log => "log",
                ScanTransform::Inverse => "inverse",
            }))
        },
        set: |setup, value| {
            setup.learner.scan_transform = match value.choice() {
                "log" => ScanTransform::Log,
                "inverse" => ScanTransform::Inverse,
                _ => ScanTransform::Raw,
            }
        },
    },
    Tunable {
        key: "near_wall_m",
        meaning: "clearance in metres under which a step earns the near-wall reward; 0 turns it off",
        kind: number(0.0, 10.0),
        applies_when: None,
        get: |setup| {
            Some(TunableValue::Number(widen(
                setup.learner.rewards.near_wall_clearance_m,
            )))
        },
        set: |setup, value| setup.learner.rewards.near_wall_clearance_m = value.number() as f32,
    },
    Tunable {
        key: "commanded_reward",
        meaning: "R_U of a step whose action the teacher commanded",
        kind: number(-1e6, 1e6),
        applies_when: None,
        get: |setup| Some(TunableValue::Number(setup.learner.rewards.commanded_step)),
        set: |setup, value| setup.learner.rewards.commanded_step = value.number(),
    },
    Tunable {
        key: "new_state_bonus",
        meaning: "reward for a decision that reaches a never-seen state",
        kind: number(-1e6, 1e6),
        applies_when: None,
        get: |setup| Some(TunableValue::Number(setup.learner.rewards.new_state_bonus)),
        set: |setup, value| setup.learner.rewards.new_state_bonus = value.number(),
    },
    Tunable {
        key: "max_hold_steps",
        meaning: "control steps a decision may last while the state stays the same",
        kind: TunableKind::Count { min: 1, max: 1000 },
        applies_when: None,
        get: |setup| Some(TunableValue::Count(u64::from(setup.max_hold_steps))),
        set: |setup, value| setup.max_hold_steps = value.count(),
    },
    Tunable {
        key: "laser_noise_m",
        meaning: "standard deviation of the laser's noise, metres",
        kind: number(0.0, 10.0),
        applies_when: None,
        get: |setup| {
            Some(TunableValue::Number(widen(setup.sim.laser.noise_std_m)))
        },
        set: |setup, value| setup.sim.laser.noise_std_m = value.number() as f32,
    },
    Tunable {
        key: "credit",
        meaning: "delay: a teacher's reward is credited over the recent decisions by the teacher's delay (TAMER); arrival: to the decision running when it arrives (the paper's Eq. 10)",
        kind: TunableKind::Choice(&["delay", "arrival"]),
        applies_when: None,
        get: |setup| {
            Some(TunableValue::Choice(match setup.learner.credit {
                CreditRule::OnArrival => "arrival",
                CreditRule::DelayWindow(_) => "delay",
            }))
        },
        set: |setup, value| {
            setup.learner.credit = match (value.choice(), setup.learner.credit) {
                ("arrival", _) => CreditRule::OnArrival,
                (_, CreditRule::DelayWindow(window)) => CreditRule::DelayWindow(window),
                (_, CreditRule::OnArrival) => CreditRule::default(),
            }
        },
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    /// The values a row of a finite kind takes.
    fn every_value(kind: TunableKind) -> Vec<TunableValue> {
        match kind {
            TunableKind::Flag => vec![TunableValue::Flag(false), TunableValue::Flag(true)],
            TunableKind::Choice(names) => names
                .iter()
                .map(|&name| TunableValue::Choice(name))
                .collect(),
            _ => Vec::new(),
        }
    }

    #[test]
    fn a_rows_condition_is_exactly_when_it_applies() {
        // The API document says when a row applies from `applies_when`
        // alone; it must be the truth in every profile, and the row it
        // depends on must come first, since rows apply in table order.
        let mut conditional = 0;
        for (index, row) in LEARNER_TUNABLES.iter().enumerate() {
            let Some(AppliesWhen::Tunable { key, value }) = row.applies_when else {
                continue;
            };
            conditional += 1;
            let condition_index = LEARNER_TUNABLES
                .iter()
                .position(|other| other.key == key)
                .expect("the condition is a row");
            assert!(
                condition_index < index,
                "{key} must come before {}",
                row.key
            );
            let condition = &LEARNER_TUNABLES[condition_index];
            for profile in LearnerProfile::ALL {
                for given in every_value(condition.kind) {
                    let mut setup = LearnerSetup::for_profile(profile);
                    apply_tunables(&LEARNER_TUNABLES, &mut setup, &[(key, given)])
                        .expect("the condition applies");
                    assert_eq!(
                        (row.get)(&setup).is_some(),
                        given == value,
                        "{} under {key}={} in {}",
                        row.key,
                        given.to_text(),
                        profile.name()
                    );
                }
            }
        }
        assert!(conditional >= 3, "{conditional} conditional rows");
    }

    fn set(setup: &mut LearnerSetup, assignments: &[(&str, &str)]) -> Result<(), TunableError> {
        let mut values = Vec::new();
        for (key, text) in assignments {
            let row = find_tunable(&LEARNER_TUNABLES, key).ok_or(TunableError::UnknownKey {
                key: key.to_string(),
                known: known_keys(&LEARNER_TUNABLES),
            })?;
            values.push((row.key, row.accept_text(text)?));
        }
        apply_tunables(&LEARNER_TUNABLES, setup, &values)
    }

    #[test]
    fn a_profiles_resolved_values_rebuild_it_from_the_other_profile() {
        // What a stored session keeps: applied on top of any defaults they
        // give back the learner they were read from.
        for (from, onto) in [
            (LearnerProfile::Teachbot, LearnerProfile::Paper),
            (LearnerProfile::Paper, LearnerProfile::Teachbot),
        ] {
            let wanted = LearnerSetup::for_profile(from);
            let mut rebuilt = LearnerSetup::for_profile(onto);
            assert_ne!(rebuilt, wanted);
            let values = resolved_tunables(&LEARNER_TUNABLES, &wanted);
            apply_tunables(&LEARNER_TUNABLES, &mut rebuilt, &values).expect("resolved values");
            assert_eq!(rebuilt, wanted, "{from:?} rebuilt from {onto:?}");
        }
    }

    #[test]
    fn every_row_reads_back_what_it_sets() {
        for row in &LEARNER_TUNABLES {
            let samples: Vec<TunableValue> = match row.kind {
                TunableKind::Number { min, max, .. } => {
                    vec![
                        TunableValue::Number(max),
                        TunableValue::Number(min + (max - min) / 4.0),
                    ]
                }
                TunableKind::Count { min, max } => {
                    vec![TunableValue::Count(min), TunableValue::Count(max)]
                }
                TunableKind::Flag => vec![TunableValue::Flag(true), TunableValue::Flag(false)],
                TunableKind::Choice(names) => {
                    names.iter().copied().map(TunableValue::Choice).collect()
                }
            };
            for value in samples {
                let mut setup = LearnerSetup::for_profile(LearnerProfile::Teachbot);
                (row.set)(&mut setup, value);
                // Setter and getter agree, to f32 precision for f32 fields.
                match ((row.get)(&setup), value) {
                    (Some(TunableValue::Number(got)), TunableValue::Number(want)) => assert!(
                        (got - want).abs() <= want.abs() * 1e-6,
                        "{}: set {want}, read {got}",
                        row.key
                    ),
                    (got, want) => assert_eq!(got, Some(want), "{}", row.key),
                }
            }
        }
    }

    #[test]
    fn values_are_checked_against_their_kind() {
        let alpha = find_tunable(&LEARNER_TUNABLES, "alpha").expect("alpha");
        assert_eq!(alpha.accept_text("0.5"), Ok(TunableValue::Number(0.5)));
        for refused in ["0", "2", "NaN", "inf", "high"] {
            assert!(
                matches!(
                    alpha.accept_text(refused),
                    Err(TunableError::BadValue { .. })
                ),
                "{refused}"
            );
        }
        // JSON gives types: a string is not a number, a fraction not a count.
        assert!(alpha.accept(GivenValue::Text("0.5")).is_err());
        let hold = find_tunable(&LEARNER_TUNABLES, "max_hold_steps").expect("hold");
        assert_eq!(
            hold.accept(GivenValue::Number(3.0)),
            Ok(TunableValue::Count(3))
        );
        assert!(hold.accept(GivenValue::Number(2.5)).is_err());
        assert!(hold.accept(GivenValue::Number(0.0)).is_err());
        let shield = find_tunable(&LEARNER_TUNABLES, "shield").expect("shield");
        assert!(shield.accept_text("yes").is_err());
        assert!(shield.accept(GivenValue::Number(1.0)).is_err());
        let error = alpha.accept_text("2").expect_err("out of range");
        assert_eq!(
            error.to_string(),
            "parameter alpha: expected a number in (0, 1] (got 2)"
        );
    }

    #[test]
    fn values_apply_in_the_tables_order_and_contradictions_are_refused() {
        let mut one = LearnerSetup::for_profile(LearnerProfile::Paper);
        set(&mut one, &[("threshold", "0.5"), ("states", "gaussian")]).expect("valid");
        let mut other = LearnerSetup::for_profile(LearnerProfile::Paper);
        set(&mut other, &[("states", "gaussian"), ("threshold", "0.5")]).expect("valid");
        assert_eq!(one, other);
        assert!(matches!(
            one.learner.representation,
            StateRepresentation::Gaussian { threshold, .. } if threshold == 0.5
        ));
        // What nothing touches is the profile's.
        assert_eq!(one.learner.credit, CreditRule::OnArrival);
        assert_eq!(one.max_hold_steps, 1);
        // shield_chosen means nothing without the shield: refused, and
        // nothing changed.
        let mut refused = LearnerSetup::for_profile(LearnerProfile::Teachbot);
        let before = refused;
        let error = set(
            &mut refused,
            &[
                ("alpha", "0.9"),
                ("shield_chosen", "true"),
                ("shield", "false"),
            ],
        )
        .expect_err("a contradiction");
        assert!(error.to_string().contains("shield=true"), "{error}");
        assert_eq!(refused, before);
        // Gaussian states have no nearest-reading gate.
        assert!(matches!(
            set(
                &mut refused,
                &[("states", "gaussian"), ("nearest_reading_tolerance", "0.5")]
            ),
            Err(TunableError::DoesNotApply { .. })
        ));
        // The last of a key given twice wins.
        set(&mut refused, &[("alpha", "0.9"), ("alpha", "0.2")]).expect("valid");
        assert_eq!(refused.learner.sarsa.alpha, 0.2);
    }
}
