//! A simulated teacher: the human of the paper's experiments (Section 5), who
//! teaches a Pioneer a navigation task by voice.
//!
//! The teacher knows the building. It plans a route from the start to the goal
//! once per run, then watches the robot along it:
//! - during an initial trace (Section 4.1) it says which action to do whenever
//!   that should change, no faster than a person can speak;
//! - during learning it qualifies a fraction of the steps ("good", "bad",
//!   "excellent", "terrible", "goal") from the progress it sees along its
//!   route and the robot's clearance, and commands an action when the robot is
//!   stuck;
//! - [`human`] paces it as a person: a word every few seconds about what a
//!   person can see, arriving 0.5 to 1.6 s late;
//! - it makes mistakes at configurable rates: a command heard as another
//!   action, a qualifier heard or said as its opposite.
//!
//! Read in this order: [`params`] (every tunable), [`route`] (the polyline and
//! progress along it), [`clearance_grid`] and [`planner`] (A* and pruning),
//! [`memory`] (what it remembers in an episode), [`controller`] (the action a
//! perfect teacher wants), [`mistakes`], [`simulated`] (when it speaks and what).
//!
//! Invariant: pure and deterministic; no IO, no clocks; randomness only from
//! the caller's generator.

pub mod clearance_grid;
pub mod controller;
pub mod human;
pub mod memory;
pub mod mistakes;
pub mod params;
pub mod planner;
pub mod route;
pub mod simulated;

#[cfg(test)]
mod fixtures;

pub use controller::{
    heading_error_rad, lookahead_point, steering_action, trace_controller_action,
};
pub use human::{HumanParams, HumanTeacher, WordInFlight};
pub use memory::TeacherMemory;
pub use params::TeacherParams;
pub use planner::{plan_route, PlanError};
pub use route::{ArcSpan, Route, RouteError, RouteProjection};
pub use simulated::{judge_step, learning_feedback, trace_utterance, TeacherObservation};
