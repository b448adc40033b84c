//! The simulated world and robot: walls, a Pioneer 2-DX with a frontal laser and a
//! rear sonar ring, and one fixed control step of motion with collision.
//!
//! Invariant: nothing here does IO or knows about learning; every function is
//! deterministic given its inputs (noise comes from a caller's seeded generator).
//!
//! Read in this order: [`world`] (walls, start, goal), [`floorplan`] (tracing a
//! Player/Stage bitmap into walls), [`robot`] (pose, footprint, motion),
//! [`laser`] and [`sonar`] (sensors), [`step`] (one control step).

pub mod floorplan;
pub mod laser;
pub mod robot;
pub mod sonar;
pub mod step;
pub mod world;

pub use floorplan::{trace_floorplan, Floorplan};
pub use laser::{scan_laser, LaserParams};
pub use robot::{Pose, RobotParams, RobotState, Velocity};
pub use sonar::{scan_sonar, SonarParams};
pub use step::{sense, step_robot, SimParams, StepReport};
pub use world::{Goal, Segment, World, WorldError};
