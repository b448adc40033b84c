//! Worlds and drivers shared by the teacher's tests.

use nalgebra::Point2;
use rand::Rng;

use super::memory::TeacherMemory;
use super::params::TeacherParams;
use super::route::Route;
use super::simulated::trace_utterance;
use crate::learn::{Action, ActionVelocities, TeachingEvent};
use crate::sim::{step_robot, Goal, Pose, RobotState, Segment, SimParams, World};

/// Two 4 x 4 m rooms side by side, joined by a 1 m doorway in the shared wall
/// x = 4 (y in [1.5, 2.5]); the robot starts at (1, 1) facing north, the goal
/// is at (7, 1) in the east room, so the route has to bend up to the doorway.
pub fn two_rooms() -> World {
    World::new(
        "two rooms",
        vec![
            Segment::new(0.0, 0.0, 8.0, 0.0),
            Segment::new(8.0, 0.0, 8.0, 4.0),
            Segment::new(8.0, 4.0, 0.0, 4.0),
            Segment::new(0.0, 4.0, 0.0, 0.0),
            Segment::new(4.0, 0.0, 4.0, 1.5),
            Segment::new(4.0, 2.5, 4.0, 4.0),
        ],
        Pose::new(1.0, 1.0, std::f32::consts::FRAC_PI_2),
        Goal {
            center: Point2::new(7.0, 1.0),
            radius_m: 0.4,
        },
    )
    .expect("valid world")
}

/// How an initial trace driven by [`run_trace`] ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TraceEnd {
    /// The teacher said stop in the goal region after this many steps.
    Stopped {
        /// Control steps driven.
        n_steps: u32,
        /// Commands spoken.
        n_commands: u32,
        /// Lowest footprint clearance seen, metres.
        min_clearance_m: f32,
    },
    /// The robot hit a wall at this step.
    Collided {
        /// The step of the collision.
        step_idx: u32,
    },
    /// Neither happened within the step budget.
    OutOfSteps,
}

/// Drives an initial trace: before each step the teacher may speak, and the
/// robot keeps executing the last command heard.
pub fn run_trace(
    params: &TeacherParams,
    world: &World,
    route: &Route,
    max_steps: u32,
    rng: &mut impl Rng,
) -> TraceEnd {
    let sim = SimParams::default();
    let velocities = ActionVelocities::default();
    let mut robot = RobotState::at(world.start);
    let mut memory = TeacherMemory::new(route);
    let mut current: Option<Action> = None;
    let mut n_commands = 0;
    let mut min_clearance_m = f32::INFINITY;
    for step_idx in 0..max_steps {
        match trace_utterance(params, route, &mut memory, &robot.pose, step_idx, rng) {
            Some(TeachingEvent::Stop) => {
                return TraceEnd::Stopped {
                    n_steps: step_idx,
                    n_commands,
                    min_clearance_m,
                }
            }
            Some(TeachingEvent::Command { action, .. }) => {
                current = Some(action);
                n_commands += 1;
            }
            Some(TeachingEvent::Qualify { .. } | TeachingEvent::Forget) | None => {}
        }
        let velocity = current
            .map(|action| velocities.of(action))
            .unwrap_or_default();
        let report = step_robot(&sim, world, &mut robot, velocity);
        if report.collided {
            return TraceEnd::Collided { step_idx };
        }
        min_clearance_m = min_clearance_m.min(report.clearance_m);
    }
    TraceEnd::OutOfSteps
}
