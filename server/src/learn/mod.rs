//! The paper's learner (Section 4): states created incrementally from laser
//! scans, four discrete actions blended into a continuous one, and a modified
//! SARSA(lambda) whose reward adds the teacher's.
//!
//! Invariant: pure and deterministic for a given seed; no IO, no clocks.
//!
//! Read in this order: [`action`], [`similarity`] (Eqs. 3 and 4), [`states`],
//! [`blend`] (Eq. 5), [`sarsa`] (Eqs. 6-9), [`reward`] (Eq. 10), [`teaching`],
//! [`credit`] (which decisions a late word is about, after TAMER),
//! [`learner`] (choosing and updating, step by step), [`profile`] (teachbot's
//! learner and the paper's), [`tunables`] (the table of what may be set on
//! it), [`shield`] (random actions limited to safe ones, not in the paper).

pub mod action;
pub mod blend;
pub mod credit;
pub mod learner;
pub mod novelty;
pub mod profile;
pub mod reward;
pub mod sarsa;
pub mod shield;
pub mod similarity;
pub mod states;
pub mod teaching;
pub mod tunables;

pub use action::{Action, ActionVelocities, N_ACTIONS};
pub use credit::{CreditRule, DelayDistribution, FeedbackTiming};
pub use learner::{
    ActionChoice, ActionMode, ChoiceReason, EpisodeMemory, Forgotten, Learner, LearnerParams,
};
pub use reward::RewardParams;

pub use teaching::{Qualifier, TeachingEvent};
