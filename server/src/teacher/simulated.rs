//! The speaking rules of the simulated teacher: commands during initial
//! traces, qualifiers and rescue commands during learning (Sections 4.1 and 5
//! of the paper), with the mistakes a recogniser or a tired human makes.

use rand::Rng;

use super::controller::{heading_error_rad, lookahead_point, trace_controller_action};
use super::memory::TeacherMemory;
use super::mistakes::{heard_command, heard_qualifier};
use super::params::TeacherParams;
use super::route::{Route, RouteProjection};
use crate::learn::{Qualifier, TeachingEvent};
use crate::sim::{Pose, StepReport};

/// How much the distance from the route must grow in one step to count as
/// leaving it, metres. Turning on the spot changes it by exactly 0, so any
/// real drift away counts, but float noise does not.
const LATERAL_GROWTH_M: f32 = 1e-3;

/// What the teacher sees of one learning step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TeacherObservation {
    /// The robot's pose before the step.
    pub pose_before: Pose,
    /// The robot's pose after the step.
    pub pose_after: Pose,
    /// What the simulator reported for the step.
    pub report: StepReport,
    /// Step number within the episode.
    pub step_idx: u32,
}

/// What the teacher says at step `step_idx` of an initial trace, called before
/// the robot moves; `None` means the robot keeps doing the last command.
///
/// The teacher says "stop" as soon as the robot is in the goal region. Else it
/// speaks only when the action it wants ([`trace_controller_action`]) differs
/// from the last command heard and at least `min_steps_between_commands` steps
/// have passed since that command; the first call of a trace always speaks.
/// With probability `wrong_command_rate` the robot hears a random other action
/// (a misrecognition); the teacher sees the robot do it and corrects it at the
/// next chance. "Stop" is never misheard here: it ends the trace, so a stop
/// heard as an action would only delay the next one by a step.
pub fn trace_utterance(
    params: &TeacherParams,
    route: &Route,
    memory: &mut TeacherMemory,
    pose: &Pose,
    step_idx: u32,
    rng: &mut impl Rng,
) -> Option<TeachingEvent> {
    memory.track(params, route, pose.position());
    if route.goal_contains(pose.position()) {
        // Said at once whatever the spacing: a late stop would leave the robot
        // driving out of the goal region.
        memory.last_command = None;
        memory.last_command_step = Some(step_idx);
        return Some(TeachingEvent::Stop);
    }
    let wanted = trace_controller_action(params, route, memory, pose);
    if let Some(last) = memory.last_command {
        let waited_enough = memory.last_command_step.is_none_or(|spoken_at| {
            step_idx.saturating_sub(spoken_at) >= params.min_steps_between_commands
        });
        if last == wanted || !waited_enough {
            return None;
        }
    }
    let heard = heard_command(wanted, params.wrong_command_rate, rng);
    memory.remember_command(heard, step_idx);
    Some(TeachingEvent::Command {
        action: heard,
        qualifier: None,
    })
}

/// What the teacher says after a learning step, or `None` for silence.
///
/// In order: a collision is always "terrible"; reaching the goal is always
/// "goal"; a robot that has made no new progress along the route for
/// `stuck_steps` steps gets the command a trace would give (and the count
/// starts again); otherwise, on a random `feedback_fraction` of steps, the
/// step is judged ([`judge_step`]), an excellent-grade step being called
/// "excellent" only on `excellent_share` of them. Every spoken command may be
/// misheard (`wrong_command_rate`) and every qualifier but "goal" flipped to
/// its opposite (`wrong_qualifier_rate`); the reward is the qualifier's own.
pub fn learning_feedback(
    params: &TeacherParams,
    route: &Route,
    memory: &mut TeacherMemory,
    observation: &TeacherObservation,
    rng: &mut impl Rng,
) -> Option<TeachingEvent> {
    // Locate the pose before the step first: if the caller skipped a call, the
    // tracked arc may lag, and progress must be measured over this step alone.
    let before = memory.locate(params, route, observation.pose_before.position());
    memory.tracked_arc_m = before.arc_m;
    let after = memory.track(params, route, observation.pose_after.position());

    if observation.report.collided {
        return Some(qualify(heard_qualifier(
            Qualifier::Terrible,
            params.wrong_qualifier_rate,
            rng,
        )));
    }
    if observation.report.reached_goal {
        return Some(qualify(Qualifier::Goal));
    }
    if memory.steps_since_progress >= params.stuck_steps {
        return Some(rescue_command(params, route, memory, observation, rng));
    }
    if rng.random::<f64>() >= params.feedback_fraction {
        return None;
    }
    let judged = judge_step(params, route, &before, &after, observation)?;
    let said = if judged == Qualifier::Excellent && rng.random::<f64>() >= params.excellent_share {
        Qualifier::Good
    } else {
        judged
    };
    Some(qualify(heard_qualifier(
        said,
        params.wrong_qualifier_rate,
        rng,
    )))
}

/// The teacher's judgement of one step that neither collided nor reached the
/// goal, from the robot's clearance and its progress along the route; `None`
/// when nothing worth a word happened. Excellent here means excellent-grade:
/// [`learning_feedback`] calls only a share of those "excellent".
///
/// In order: footprint clearance under `very_near_wall_m` is terrible, under
/// `near_wall_m` bad; moving further away while more than `off_route_m` off
/// the route is bad; losing more than `bad_regress_m` of progress is bad;
/// progress of at least `good_progress_m` is good, and excellent-grade when it
/// reaches `excellent_progress_m` with the heading within
/// `heading_release_rad` of the lookahead point. A step with little progress
/// either way (typically a turn on the spot) is good if it turned toward the
/// lookahead point by at least `noticeable_turn_rad`, bad if it turned away by
/// that much, and passes unremarked otherwise.
pub fn judge_step(
    params: &TeacherParams,
    route: &Route,
    before: &RouteProjection,
    after: &RouteProjection,
    observation: &TeacherObservation,
) -> Option<Qualifier> {
    let clearance_m = observation.report.clearance_m;
    if clearance_m < params.very_near_wall_m {
        return Some(Qualifier::Terrible);
    }
    if clearance_m < params.near_wall_m {
        return Some(Qualifier::Bad);
    }
    if after.lateral_m > params.off_route_m && after.lateral_m > before.lateral_m + LATERAL_GROWTH_M
    {
        return Some(Qualifier::Bad);
    }
    let progress_m = after.arc_m - before.arc_m;
    if progress_m <= -params.bad_regress_m {
        return Some(Qualifier::Bad);
    }
    let error_after_rad = heading_error_rad(
        &observation.pose_after,
        lookahead_point(params, route, observation.pose_after.position(), after),
    );
    if progress_m >= params.good_progress_m {
        let well_aligned = error_after_rad.abs() <= params.heading_release_rad;
        if progress_m >= params.excellent_progress_m && well_aligned {
            return Some(Qualifier::Excellent);
        }
        return Some(Qualifier::Good);
    }
    let error_before_rad = heading_error_rad(
        &observation.pose_before,
        lookahead_point(params, route, observation.pose_before.position(), before),
    );
    let turned_toward_rad = error_before_rad.abs() - error_after_rad.abs();
    if turned_toward_rad >= params.noticeable_turn_rad {
        Some(Qualifier::Good)
    } else if turned_toward_rad <= -params.noticeable_turn_rad {
        Some(Qualifier::Bad)
    } else {
        None
    }
}

/// The command a teacher gives a robot stuck for `stuck_steps`: the action
/// a trace would give, perhaps misheard, remembered as the last command;
/// the stuck count starts again.
pub(crate) fn rescue_command(
    params: &TeacherParams,
    route: &Route,
    memory: &mut TeacherMemory,
    observation: &TeacherObservation,
    rng: &mut impl Rng,
) -> TeachingEvent {
    memory.steps_since_progress = 0;
    // The last command, if any, was a single step of rescue long ago, not a
    // turn in progress, so the controller decides without its hysteresis.
    let without_turn_in_progress = TeacherMemory {
        last_command: None,
        ..memory.clone()
    };
    let wanted = trace_controller_action(
        params,
        route,
        &without_turn_in_progress,
        &observation.pose_after,
    );
    let heard = heard_command(wanted, params.wrong_command_rate, rng);
    memory.remember_command(heard, observation.step_idx);
    TeachingEvent::Command {
        action: heard,
        qualifier: None,
    }
}

/// A qualifier as an event, worth its reward R_U (Eq. 10 of the paper).
pub(crate) fn qualify(qualifier: Qualifier) -> TeachingEvent {
    TeachingEvent::Qualify {
        qualifier,
        reward: qualifier.reward(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::Action;
    use crate::teacher::fixtures::{run_trace, two_rooms, TraceEnd};
    use crate::teacher::planner::plan_route;
    use nalgebra::Point2;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A 10 m route due east from the origin, goal radius 0.5 m.
    fn straight_route() -> Route {
        Route::new(vec![Point2::new(0.0, 0.0), Point2::new(10.0, 0.0)], 0.5).expect("valid route")
    }

    /// A teacher that judges every step and never errs.
    fn attentive_teacher() -> TeacherParams {
        TeacherParams {
            feedback_fraction: 1.0,
            wrong_qualifier_rate: 0.0,
            wrong_command_rate: 0.0,
            excellent_share: 0.0,
            ..TeacherParams::default()
        }
    }

    fn report(collided: bool, reached_goal: bool, travelled_m: f32) -> StepReport {
        StepReport {
            collided,
            reached_goal,
            clearance_m: 0.8,
            travelled_m,
        }
    }

    /// One step from `before` to `after` on the straight route, with a memory
    /// that starts where the robot is.
    fn judge_once(
        params: &TeacherParams,
        before: Pose,
        after: Pose,
        report: StepReport,
        rng: &mut ChaCha8Rng,
    ) -> Option<TeachingEvent> {
        let route = straight_route();
        let mut memory = TeacherMemory::starting_at(&route, &before);
        let observation = TeacherObservation {
            pose_before: before,
            pose_after: after,
            report,
            step_idx: 5,
        };
        learning_feedback(params, &route, &mut memory, &observation, rng)
    }

    fn qualifier_of(event: Option<TeachingEvent>) -> Option<Qualifier> {
        match event {
            Some(TeachingEvent::Qualify { qualifier, reward }) => {
                assert_eq!(reward, qualifier.reward());
                Some(qualifier)
            }
            _ => None,
        }
    }

    #[test]
    fn trace_reaches_the_goal_of_two_rooms_without_mistakes() {
        let world = two_rooms();
        let params = TeacherParams {
            wrong_command_rate: 0.0,
            ..TeacherParams::default()
        };
        let route =
            plan_route(&world, &crate::sim::RobotParams::default(), &params).expect("route");
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let end = run_trace(&params, &world, &route, 400, &mut rng);
        assert!(matches!(end, TraceEnd::Stopped { .. }), "{end:?}");
    }

    #[test]
    fn trace_still_reaches_the_goal_with_one_command_in_ten_misheard() {
        let world = two_rooms();
        let params = TeacherParams {
            wrong_command_rate: 0.1,
            ..TeacherParams::default()
        };
        let route =
            plan_route(&world, &crate::sim::RobotParams::default(), &params).expect("route");
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let end = run_trace(&params, &world, &route, 400, &mut rng);
        assert!(matches!(end, TraceEnd::Stopped { .. }), "{end:?}");
    }

    #[test]
    fn routes_exist_and_perfect_traces_reach_the_goal_of_every_builtin_world() {
        let params = TeacherParams {
            wrong_command_rate: 0.0,
            ..TeacherParams::default()
        };
        let robot = crate::sim::RobotParams::default();
        for name in crate::worlds::BUILTIN_WORLD_NAMES {
            let world = crate::worlds::builtin_world(name).expect("built-in world");
            let route = plan_route(&world, &robot, &params).expect("route exists");
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let end = run_trace(&params, &world, &route, 1500, &mut rng);
            assert!(matches!(end, TraceEnd::Stopped { .. }), "{name}: {end:?}");
        }
    }

    #[test]
    fn first_trace_call_speaks_and_later_ones_wait_their_turn() {
        let params = attentive_teacher();
        let route = straight_route();
        let mut memory = TeacherMemory::new(&route);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        // Facing east on the route: the first call says forward.
        let aligned = Pose::new(0.0, 0.0, 0.0);
        assert_eq!(
            trace_utterance(&params, &route, &mut memory, &aligned, 0, &mut rng),
            Some(TeachingEvent::Command {
                action: Action::Forward,
                qualifier: None
            })
        );
        // Still right: silence.
        assert_eq!(
            trace_utterance(&params, &route, &mut memory, &aligned, 1, &mut rng),
            None
        );
        // Suddenly facing north at step 1: a turn is wanted, but only one step has
        // passed since "forward"; at step 2 the teacher may speak.
        let north = Pose::new(0.1, 0.0, std::f32::consts::FRAC_PI_2);
        assert_eq!(
            trace_utterance(&params, &route, &mut memory, &north, 1, &mut rng),
            None
        );
        assert_eq!(
            trace_utterance(&params, &route, &mut memory, &north, 2, &mut rng),
            Some(TeachingEvent::Command {
                action: Action::Right,
                qualifier: None
            })
        );
        // In the goal region: stop, at once.
        let at_goal = Pose::new(9.7, 0.1, 0.0);
        assert_eq!(
            trace_utterance(&params, &route, &mut memory, &at_goal, 3, &mut rng),
            Some(TeachingEvent::Stop)
        );
    }

    #[test]
    fn collision_is_terrible_and_the_goal_is_goal() {
        let params = attentive_teacher();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let pose = Pose::new(2.0, 0.0, 0.0);
        let collided = judge_once(&params, pose, pose, report(true, false, 0.0), &mut rng);
        assert_eq!(
            collided,
            Some(TeachingEvent::Qualify {
                qualifier: Qualifier::Terrible,
                reward: -50.0
            })
        );
        let reached = judge_once(&params, pose, pose, report(false, true, 0.0), &mut rng);
        assert_eq!(
            reached,
            Some(TeachingEvent::Qualify {
                qualifier: Qualifier::Goal,
                reward: 100.0
            })
        );
    }

    #[test]
    fn clear_progress_is_good_and_a_step_back_is_bad() {
        let params = attentive_teacher();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let before = Pose::new(2.0, 0.0, 0.0);
        // A full forward step: 0.125 m of progress.
        let forward = Pose::new(2.125, 0.0, 0.0);
        let event = judge_once(
            &params,
            before,
            forward,
            report(false, false, 0.125),
            &mut rng,
        );
        assert_eq!(qualifier_of(event), Some(Qualifier::Good));
        // A backward step: -0.0625 m, past the 0.02 m allowance.
        let backward = Pose::new(1.9375, 0.0, 0.0);
        let event = judge_once(
            &params,
            before,
            backward,
            report(false, false, 0.0625),
            &mut rng,
        );
        assert_eq!(qualifier_of(event), Some(Qualifier::Bad));
        // The same forward step, with every excellent-grade step praised as such.
        let praising = TeacherParams {
            excellent_share: 1.0,
            ..params
        };
        let event = judge_once(
            &praising,
            before,
            forward,
            report(false, false, 0.125),
            &mut rng,
        );
        assert_eq!(qualifier_of(event), Some(Qualifier::Excellent));
    }

    #[test]
    fn wall_nearness_and_leaving_the_route_are_bad() {
        let params = attentive_teacher();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let before = Pose::new(2.0, 0.0, 0.0);
        let forward = Pose::new(2.125, 0.0, 0.0);
        let near = StepReport {
            clearance_m: 0.1,
            ..report(false, false, 0.125)
        };
        assert_eq!(
            qualifier_of(judge_once(&params, before, forward, near, &mut rng)),
            Some(Qualifier::Bad)
        );
        let very_near = StepReport {
            clearance_m: 0.02,
            ..near
        };
        assert_eq!(
            qualifier_of(judge_once(&params, before, forward, very_near, &mut rng)),
            Some(Qualifier::Terrible)
        );
        // 1.2 m off the route and drifting further north while crawling east.
        let off_before = Pose::new(2.0, 1.2, 1.0);
        let off_after = Pose::new(2.06, 1.29, 1.0);
        assert_eq!(
            qualifier_of(judge_once(
                &params,
                off_before,
                off_after,
                report(false, false, 0.11),
                &mut rng
            )),
            Some(Qualifier::Bad)
        );
    }

    #[test]
    fn turning_on_the_spot_is_judged_by_the_heading_it_leaves() {
        let params = attentive_teacher();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        // Facing 30 degrees right of the route, a 15 degree left turn halves the error.
        let before = Pose::new(2.0, 0.0, (-30f32).to_radians());
        let toward = Pose::new(2.0, 0.0, (-15f32).to_radians());
        let away = Pose::new(2.0, 0.0, (-45f32).to_radians());
        let slight = Pose::new(2.0, 0.0, (-28f32).to_radians());
        let still = report(false, false, 0.0);
        assert_eq!(
            qualifier_of(judge_once(&params, before, toward, still, &mut rng)),
            Some(Qualifier::Good)
        );
        assert_eq!(
            qualifier_of(judge_once(&params, before, away, still, &mut rng)),
            Some(Qualifier::Bad)
        );
        // Two degrees is under the 5 degree the teacher notices: nothing is said.
        assert_eq!(judge_once(&params, before, slight, still, &mut rng), None);
    }

    #[test]
    fn a_stuck_robot_gets_a_command_after_stuck_steps() {
        let params = TeacherParams {
            feedback_fraction: 0.0,
            wrong_command_rate: 0.0,
            ..TeacherParams::default()
        };
        let route = straight_route();
        let pose = Pose::new(2.0, 0.0, std::f32::consts::FRAC_PI_2);
        let mut memory = TeacherMemory::starting_at(&route, &pose);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut spoken = Vec::new();
        for step_idx in 0..24 {
            let observation = TeacherObservation {
                pose_before: pose,
                pose_after: pose,
                report: report(false, false, 0.0),
                step_idx,
            };
            if let Some(event) =
                learning_feedback(&params, &route, &mut memory, &observation, &mut rng)
            {
                spoken.push((step_idx, event));
            }
        }
        // Twelve steps without progress (steps 0-11), then again 12-23; facing
        // north with the route to the east, the teacher says "right".
        let right = TeachingEvent::Command {
            action: Action::Right,
            qualifier: None,
        };
        assert_eq!(spoken, vec![(11, right), (23, right)]);
        assert_eq!(memory.last_command, Some(Action::Right));
    }

    #[test]
    fn feedback_and_flip_rates_match_their_parameters_over_ten_thousand_steps() {
        // The defaults: a quarter of the steps judged, one word in twenty flipped.
        let params = TeacherParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(2024);
        let before = Pose::new(2.0, 0.0, 0.0);
        let forward = Pose::new(2.125, 0.0, 0.0);
        let (mut n_given, mut n_flipped) = (0u32, 0u32);
        let n_calls = 10_000;
        for _ in 0..n_calls {
            match qualifier_of(judge_once(
                &params,
                before,
                forward,
                report(false, false, 0.125),
                &mut rng,
            )) {
                Some(Qualifier::Good | Qualifier::Excellent) => n_given += 1,
                Some(Qualifier::Bad | Qualifier::Terrible) => {
                    n_given += 1;
                    n_flipped += 1;
                }
                Some(Qualifier::Goal) => panic!("no goal was reached"),
                None => {}
            }
        }
        let given_fraction = f64::from(n_given) / f64::from(n_calls);
        let flip_rate = f64::from(n_flipped) / f64::from(n_given);
        assert!(
            (given_fraction - params.feedback_fraction).abs() < 0.02,
            "given {given_fraction}"
        );
        assert!(
            (flip_rate - params.wrong_qualifier_rate).abs() < 0.02,
            "flipped {flip_rate}"
        );
    }
}
