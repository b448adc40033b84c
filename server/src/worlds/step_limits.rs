//! The step limit of an episode that asks for none, for a world of any
//! size. The paper's ten simulated minutes (and a trace's 1,000 s) stay the
//! limit as long as they leave room to drive the teacher's route several
//! times over; only a route so long that they would not gets more steps.
//!
//! Why not in proportion to the route's length: measured on the 40 x 20 m
//! wing (a 33 m route, half as long again as t4's), 20 seeds,
//! `teachbot experiment --world wing --db ... --mode rl-f,rl-t-f --seeds 20`,
//! learning episodes of 3,600 steps learned fewer seeds in more episodes
//! (RL+F 31.1 episodes, 80% of seeds; RL+T+F 45.2, 60%) than the paper's
//! 2,400 (RL+F 30.4, 95%; RL+T+F 36.5, 65%): docs/learning.md, "A world of
//! one's own".

/// Step limit of a trace: a person teaches at their own pace, a word every
/// few seconds (1,000 s).
pub const TRACE_STEPS: i64 = 4000;

/// Step limit of learning and evaluation: the paper's ten simulated minutes
/// (`TrainingSchedule::max_steps_per_episode`).
pub const LEARN_STEPS: i64 = 2400;

/// An episode gets at least this many times the steps the robot needs to
/// drive the teacher's route at full speed: room to explore, to go back
/// from a dead end, and for the teacher's pace.
pub const ROUTE_DRIVES_PER_EPISODE: f64 = 4.0;

/// No episode gets more steps by default than this (a request may ask up
/// to the API's own maximum, which is the same).
pub const MOST_DEFAULT_STEPS: i64 = 100_000;

/// The default step limits of one world's episodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EpisodeStepLimits {
    /// Of a trace.
    pub trace: i64,
    /// Of a learning or evaluation episode.
    pub learn: i64,
}

/// The limits for a world whose teacher's route is `route_length_m` long,
/// for a robot that drives `metres_per_step` a step at full speed.
pub fn episode_step_limits(route_length_m: f32, metres_per_step: f32) -> EpisodeStepLimits {
    EpisodeStepLimits {
        trace: step_limit_for_route(TRACE_STEPS, route_length_m, metres_per_step),
        learn: step_limit_for_route(LEARN_STEPS, route_length_m, metres_per_step),
    }
}

/// `steps`, or [`ROUTE_DRIVES_PER_EPISODE`] drives of the route if that is
/// more (up to [`MOST_DEFAULT_STEPS`], or `steps` if it is more). An unknown
/// route (NaN) or speed keeps `steps`.
pub fn step_limit_for_route(steps: i64, route_length_m: f32, metres_per_step: f32) -> i64 {
    let drive_steps = f64::from(route_length_m) / f64::from(metres_per_step);
    if !(drive_steps.is_finite() && drive_steps > 0.0) {
        return steps;
    }
    let needed = (ROUTE_DRIVES_PER_EPISODE * drive_steps).ceil();
    if needed <= steps as f64 {
        return steps;
    }
    (needed.min(MOST_DEFAULT_STEPS as f64) as i64).max(steps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::ActionVelocities;
    use crate::sim::{RobotParams, SimParams};
    use crate::teacher::{plan_route, TeacherParams};
    use crate::worlds::{builtin_world, BUILTIN_WORLD_NAMES};

    fn metres_per_step() -> f32 {
        ActionVelocities::default().forward_m_s * SimParams::default().control_step_s
    }

    #[test]
    fn every_built_in_world_keeps_the_limits_its_figures_were_measured_with() {
        for name in BUILTIN_WORLD_NAMES {
            let world = builtin_world(name).expect("built in");
            let route = plan_route(&world, &RobotParams::default(), &TeacherParams::default())
                .expect("a route");
            assert_eq!(
                episode_step_limits(route.length_m(), metres_per_step()),
                EpisodeStepLimits {
                    trace: TRACE_STEPS,
                    learn: LEARN_STEPS
                },
                "{name}"
            );
        }
    }

    #[test]
    fn only_a_route_too_long_for_the_limits_gets_more_steps() {
        // 0.125 m a step: 2,400 steps are four drives of 75 m.
        assert_eq!(metres_per_step(), 0.125);
        let wing = episode_step_limits(33.0, metres_per_step());
        assert_eq!((wing.trace, wing.learn), (TRACE_STEPS, LEARN_STEPS));
        let floor = episode_step_limits(170.5, metres_per_step());
        assert_eq!(floor.learn, 5456);
        assert_eq!(floor.trace, 5456);
        assert_eq!(
            episode_step_limits(1e9, metres_per_step()).learn,
            MOST_DEFAULT_STEPS
        );
        assert_eq!(
            episode_step_limits(f32::NAN, metres_per_step()).learn,
            LEARN_STEPS
        );
        assert_eq!(episode_step_limits(100.0, 0.0).learn, LEARN_STEPS);
    }

    #[test]
    fn the_experiment_runner_learns_with_the_same_limit() {
        let schedule = crate::experiment::spec::TrainingSchedule::default();
        assert_eq!(i64::from(schedule.max_steps_per_episode), LEARN_STEPS);
    }
}
