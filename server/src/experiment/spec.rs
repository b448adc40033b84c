//! What an experiment runs: worlds, teaching modes, action modes and seeds,
//! with every tunable of the robot, learner and teacher.

use crate::learn::profile::LearnerProfile;
use crate::learn::tunables::LearnerSetup;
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
            max_hold_steps: 12,
            start_jitter_m: 0.1,
            start_jitter_deg: 5.0,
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
    /// The learner's profile, which `learner` started from.
    pub profile: LearnerProfile,
    /// The learner of every mode (its action mode is set per run): the
    /// profile's, with any overrides.
    pub learner: LearnerParams,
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
        let setup = LearnerSetup::for_profile(LearnerProfile::Teachbot);
        ExperimentSpec {
            worlds,
            modes,
            action_modes,
            n_seeds,
            sim: setup.sim,
            profile: LearnerProfile::Teachbot,
            learner: setup.learner,
            teacher: TeacherParams::default(),
            teacher_kind: TeacherKind::default(),
            schedule: TrainingSchedule {
                max_hold_steps: setup.max_hold_steps,
                ..TrainingSchedule::default()
            },
            jobs: 0,
        }
    }

    /// Starts the learner afresh from `profile` (overrides apply on top).
    pub fn set_profile(&mut self, profile: LearnerProfile) {
        self.profile = profile;
        self.learner = profile.learner();
        self.schedule.max_hold_steps = profile.max_hold_steps();
    }

    /// What the learner's tunables set: the learner, the robot and the hold.
    pub fn learner_setup(&self) -> LearnerSetup {
        LearnerSetup {
            learner: self.learner,
            sim: self.sim,
            max_hold_steps: self.schedule.max_hold_steps,
        }
    }

    /// Takes the learner, the robot and the hold from `setup`.
    pub fn set_learner_setup(&mut self, setup: LearnerSetup) {
        self.learner = setup.learner;
        self.sim = setup.sim;
        self.schedule.max_hold_steps = setup.max_hold_steps;
    }

    /// The name of the learner's profile, for the summary's rows.
    pub fn learner_name(&self) -> &'static str {
        self.profile.name()
    }
}
