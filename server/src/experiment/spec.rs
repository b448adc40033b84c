//! What an experiment runs: worlds, teaching modes, action modes and seeds,
//! with every tunable of the robot, learner and teacher.

use crate::learn::novelty::NoveltyParams;
use crate::learn::sarsa::SarsaParams;
use crate::learn::shield::ShieldParams;
use crate::learn::states::StateRepresentation;
use crate::learn::{ActionMode, LearnerParams};
use crate::sim::{SimParams, World};
use crate::teacher::{HumanParams, TeacherParams};

/// How the teacher takes part: the paper's three columns of Table 2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TeachingMode {
    /// RL: learning alone.
    Rl,
    /// RL + F: learning with the teacher's feedback.
    RlF,
    /// RL + T + F: initial traces by the teacher, then learning with feedback.
    RlTF,
}

impl TeachingMode {
    /// Every mode, in Table 2's column order.
    pub const ALL: [TeachingMode; 3] = [TeachingMode::Rl, TeachingMode::RlF, TeachingMode::RlTF];

    /// The command-line name: `rl`, `rl-f`, `rl-t-f`.
    pub fn name(self) -> &'static str {
        match self {
            TeachingMode::Rl => "rl",
            TeachingMode::RlF => "rl-f",
            TeachingMode::RlTF => "rl-t-f",
        }
    }

    /// Table 2's column heading.
    pub fn heading(self) -> &'static str {
        match self {
            TeachingMode::Rl => "RL",
            TeachingMode::RlF => "RL+F",
            TeachingMode::RlTF => "RL+T+F",
        }
    }

    /// Parses a command-line name.
    pub fn from_name(name: &str) -> Option<TeachingMode> {
        TeachingMode::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Whether the teacher gives feedback during learning.
    pub fn has_feedback(self) -> bool {
        !matches!(self, TeachingMode::Rl)
    }

    /// Whether the teacher gives initial traces.
    pub fn has_traces(self) -> bool {
        matches!(self, TeachingMode::RlTF)
    }
}

/// Who teaches in the experiment's runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TeacherKind {
    /// A person's pace: a word every few seconds about what a person can
    /// see, arriving late (`teacher/human.rs`). The default.
    Human(HumanParams),
    /// The ideal teacher: it judges half of all steps against centimetres of
    /// progress and its words land on the step they are about.
    Oracle,
}

impl Default for TeacherKind {
    fn default() -> Self {
        TeacherKind::Human(HumanParams::default())
    }
}

impl TeacherKind {
    /// The command-line name: `human` or `oracle`.
    pub fn name(&self) -> &'static str {
        match self {
            TeacherKind::Human(_) => "human",
            TeacherKind::Oracle => "oracle",
        }
    }

    /// Parses a command-line name, with the default parameters.
    pub fn from_name(name: &str) -> Option<TeacherKind> {
        match name {
            "human" => Some(TeacherKind::default()),
            "oracle" => Some(TeacherKind::Oracle),
            _ => None,
        }
    }
}

/// Command-line name of an action mode.
pub fn action_mode_name(mode: ActionMode) -> &'static str {
    match mode {
        ActionMode::Continuous => "continuous",
        ActionMode::Discrete => "discrete",
    }
}

/// Parses an action mode's command-line name.
pub fn action_mode_from_name(name: &str) -> Option<ActionMode> {
    match name {
        "continuous" => Some(ActionMode::Continuous),
        "discrete" => Some(ActionMode::Discrete),
        _ => None,
    }
}

/// How a run is judged and bounded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainingSchedule {
    /// Initial traces given in RL + T + F.
    pub n_traces: u32,
    /// A run that has not learned after this many training episodes (traces
    /// included) has failed.
    pub max_episodes: u32,
    /// Step limit of a training episode (2400 steps of 0.25 s: 10 minutes).
    pub max_steps_per_episode: u32,
    /// "Learned": the greedy policy reaches the goal without a collision in this
    /// many consecutive evaluation episodes, each from a jittered start with
    /// sensor noise, run after a training episode.
    pub evaluations_to_pass: u32,
    /// Step limit of an evaluation episode.
    pub max_steps_per_evaluation: u32,
    /// Control steps a decision may last while the state stays the same.
    pub max_hold_steps: u32,
    /// Largest start offset, metres, in each of x and y.
    pub start_jitter_m: f32,
    /// Largest start heading offset, degrees.
    pub start_jitter_deg: f32,
}

impl Default for TrainingSchedule {
    fn default() -> Self {
        TrainingSchedule {
            n_traces: 2,
            max_episodes: 60,
            max_steps_per_episode: 2400,
            evaluations_to_pass: 3,
            max_steps_per_evaluation: 800,
            max_hold_steps: 8,
            start_jitter_m: 0.1,
            start_jitter_deg: 5.0,
        }
    }
}

/// The learner a robot learning alone (`rl`) uses instead of the one the
/// teaching modes use. With a teacher, fine states pay: the teacher's words
/// tell apart places that look alike, and the default learner learns every
/// world in every teaching mode. Alone, the same fine states (150-600 per
/// world) are its undoing: its own exploration rarely reaches the goal, and
/// when it does, the greedy policy chatters between fine states at one spot
/// whose best actions disagree. So learning alone uses coarse states and
/// explores by design (README, "Learning alone"):
/// - coarse states: Pearson 0.3 without the nearest-reading gate (about 15
///   states per world), decisions held up to 12 control steps while the
///   state lasts, discounted by their duration (gamma 0.98 per step);
/// - directed exploration: epsilon 0.3, random draws heading for the least
///   visited place by odometry (`learn/novelty.rs`), traces not cut after
///   them (with frequent draws, cutting keeps the goal's reward from ever
///   reaching the start);
/// - the full shield: an unsafe chosen blend is replaced as well;
/// - the paper's Eq. 8 (+1 for both actions of a blend): crediting a blend by
///   its weights, which halves RL+F's episodes, leaves RL alone learning t3
///   and t4 for 1 seed of 5 instead of 3.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AloneProfile {
    /// The learner.
    pub learner: LearnerParams,
    /// Control steps a decision may last while the state stays the same.
    pub max_hold_steps: u32,
}

impl Default for AloneProfile {
    fn default() -> Self {
        let teaching = LearnerParams::default();
        AloneProfile {
            learner: LearnerParams {
                representation: StateRepresentation::Pearson {
                    threshold: 0.3,
                    nearest_reading_tolerance: None,
                },
                sarsa: SarsaParams {
                    gamma: 0.98,
                    discount_by_duration: true,
                    cut_traces_after_random_actions: false,
                    weighted_traces: false,
                    ..teaching.sarsa
                },
                exploration_rate: 0.3,
                novelty: Some(NoveltyParams::default()),
                shield: Some(ShieldParams {
                    chosen_actions: true,
                    ..ShieldParams::default()
                }),
                ..teaching
            },
            max_hold_steps: 12,
        }
    }
}

/// One experiment: the cross product of worlds, teaching modes, action modes and seeds.
#[derive(Clone, Debug)]
pub struct ExperimentSpec {
    /// The worlds, each already loaded.
    pub worlds: Vec<World>,
    /// The teaching modes.
    pub modes: Vec<TeachingMode>,
    /// The action modes.
    pub action_modes: Vec<ActionMode>,
    /// Seeds 0..n_seeds are run for every combination.
    pub n_seeds: u32,
    /// The robot and its sensors.
    pub sim: SimParams,
    /// The learner of the teaching modes (its action mode is set per run).
    pub learner: LearnerParams,
    /// The learner of learning alone; `None`: the teaching modes' learner.
    pub alone: Option<AloneProfile>,
    /// The simulated teacher.
    pub teacher: TeacherParams,
    /// Its pace: a person's or the oracle's.
    pub teacher_kind: TeacherKind,
    /// Episode limits and the definition of "learned".
    pub schedule: TrainingSchedule,
    /// Worker threads; 0 means one per core.
    pub jobs: usize,
}

impl ExperimentSpec {
    /// Defaults for the given worlds and modes.
    pub fn new(
        worlds: Vec<World>,
        modes: Vec<TeachingMode>,
        action_modes: Vec<ActionMode>,
        n_seeds: u32,
    ) -> ExperimentSpec {
        let mut sim = SimParams::default();
        // A real LMS200 is accurate to about a centimetre.
        sim.laser.noise_std_m = 0.01;
        ExperimentSpec {
            worlds,
            modes,
            action_modes,
            n_seeds,
            sim,
            learner: LearnerParams::default(),
            alone: Some(AloneProfile::default()),
            teacher: TeacherParams::default(),
            teacher_kind: TeacherKind::default(),
            schedule: TrainingSchedule::default(),
            jobs: 0,
        }
    }

    /// The name of the learner's profile, for the summary's rows.
    pub fn learner_name(&self) -> &'static str {
        "teachbot"
    }

    /// The learner a run of `mode` uses.
    pub fn learner_for(&self, mode: TeachingMode) -> &LearnerParams {
        match (mode, &self.alone) {
            (TeachingMode::Rl, Some(alone)) => &alone.learner,
            _ => &self.learner,
        }
    }

    /// The schedule a run of `mode` follows.
    pub fn schedule_for(&self, mode: TeachingMode) -> TrainingSchedule {
        match (mode, &self.alone) {
            (TeachingMode::Rl, Some(alone)) => TrainingSchedule {
                max_hold_steps: alone.max_hold_steps,
                ..self.schedule
            },
            _ => self.schedule,
        }
    }
}
