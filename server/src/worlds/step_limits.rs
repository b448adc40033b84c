//! The step limit of an episode that asks for none, following the length
//! of the task: the paper's ten simulated minutes (and a trace's 1,000 s) fit
//! routes up to the longest built-in one; a world whose route is longer gets
//! more steps in proportion, so a 40 m wing is not cut short where t4 is not.

/// Longest route of the built-in worlds the teacher plans, metres, rounded
/// up (t1 6.7 m, t2 16.8, t3 18.7, t4 21.8; a unit test checks each is
/// within it). Up to it an episode
/// gets the limits the paper's figures were measured with.
pub const REFERENCE_ROUTE_M: f32 = 22.0;

/// Step limit of a trace on a route up to [`REFERENCE_ROUTE_M`]: a person
/// teaches at their own pace, a word every few seconds (1,000 s).
pub const TRACE_STEPS: i64 = 4000;

/// Step limit of learning and evaluation on a route up to
/// [`REFERENCE_ROUTE_M`]: the paper's ten simulated minutes
/// (`TrainingSchedule::max_steps_per_episode`).
pub const LEARN_STEPS: i64 = 2400;

/// No episode gets more steps by default than this (a request may ask up
/// to the API's own maximum).
pub const MOST_DEFAULT_STEPS: i64 = 100_000;

/// The default step limits of one world's episodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EpisodeStepLimits {
    /// Of a trace.
    pub trace: i64,
    /// Of a learning or evaluation episode.
    pub learn: i64,
}

/// The limits for a world whose teacher's route is `route_length_m` long:
/// the reference limits, times the route's length over the reference one
/// when it is longer. Exploration in the paper's learner grows with the
/// number of states on the way, which grows with the route's length.
pub fn episode_step_limits(route_length_m: f32) -> EpisodeStepLimits {
    EpisodeStepLimits {
        trace: scaled_step_limit(TRACE_STEPS, route_length_m),
        learn: scaled_step_limit(LEARN_STEPS, route_length_m),
    }
}

/// `steps`, the limit of a route up to [`REFERENCE_ROUTE_M`], for a route
/// of `route_length_m` (unknown: NaN, which keeps `steps`), at most
/// [`MOST_DEFAULT_STEPS`] unless `steps` itself is more.
pub fn scaled_step_limit(steps: i64, route_length_m: f32) -> i64 {
    let scale = if route_length_m.is_finite() {
        f64::from((route_length_m / REFERENCE_ROUTE_M).max(1.0))
    } else {
        1.0
    };
    if scale == 1.0 {
        return steps;
    }
    ((steps as f64 * scale).ceil() as i64).min(MOST_DEFAULT_STEPS.max(steps))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::RobotParams;
    use crate::teacher::{plan_route, TeacherParams};
    use crate::worlds::{builtin_world, BUILTIN_WORLD_NAMES};

    #[test]
    fn every_built_in_world_keeps_the_limits_its_figures_were_measured_with() {
        for name in BUILTIN_WORLD_NAMES {
            let world = builtin_world(name).expect("built in");
            let route = plan_route(&world, &RobotParams::default(), &TeacherParams::default())
                .expect("a route");
            assert!(
                route.length_m() <= REFERENCE_ROUTE_M,
                "{name}: {} m",
                route.length_m()
            );
            assert_eq!(
                episode_step_limits(route.length_m()),
                EpisodeStepLimits {
                    trace: TRACE_STEPS,
                    learn: LEARN_STEPS
                }
            );
        }
    }

    #[test]
    fn the_experiment_runner_learns_with_the_same_limit() {
        let schedule = crate::experiment::spec::TrainingSchedule::default();
        assert_eq!(i64::from(schedule.max_steps_per_episode), LEARN_STEPS);
    }

    #[test]
    fn a_longer_route_gets_more_steps_in_proportion_up_to_a_ceiling() {
        let twice = episode_step_limits(2.0 * REFERENCE_ROUTE_M);
        assert_eq!(twice.learn, 2 * LEARN_STEPS);
        assert_eq!(twice.trace, 2 * TRACE_STEPS);
        assert_eq!(episode_step_limits(1e9).learn, MOST_DEFAULT_STEPS);
        assert_eq!(episode_step_limits(f32::NAN).learn, LEARN_STEPS);
    }
}
