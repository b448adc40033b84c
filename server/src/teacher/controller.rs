//! The action a perfect teacher wants now: head for a point a little ahead
//! along the route, turning on the spot when the heading is too far off.

use nalgebra::Point2;

use super::clearance_grid::distance_to_segment_m;
use super::memory::TeacherMemory;
use super::params::TeacherParams;
use super::route::{Route, RouteProjection};
use crate::learn::Action;
use crate::sim::robot::wrap_angle_rad;
use crate::sim::Pose;

/// The point the robot at `position` (located at `projection`) should head
/// for, in three steps:
/// 1. a pure-pursuit carrot `lookahead_m` ahead along the route, or only
///    `narrow_lookahead_m` when a narrow span of the route lies within
///    `lookahead_m` ahead, since a shorter carrot holds the robot closer to the
///    route through a doorway;
/// 2. brought nearer by the distance the robot is off the route, so a robot far
///    off is first led back to the nearest route point rather than sent for a
///    point it may not reach in a straight line;
/// 3. replaced by the first waypoint that the straight line to the carrot would
///    pass more than `max_corner_cut_m` away from, since a carrot past a sharp
///    bend pulls the robot across the bend's inside, where a doorway's jamb may
///    be: the robot drives nearly to each sharp bend before turning.
pub fn lookahead_point(
    params: &TeacherParams,
    route: &Route,
    position: Point2<f32>,
    projection: &RouteProjection,
) -> Point2<f32> {
    let lookahead_m =
        if route.is_narrow_within(projection.arc_m, projection.arc_m + params.lookahead_m) {
            params.narrow_lookahead_m.min(params.lookahead_m)
        } else {
            params.lookahead_m
        };
    let ahead_m = (lookahead_m - projection.lateral_m).max(0.0);
    let carrot_arc_m = projection.arc_m + ahead_m;
    let carrot = route.point_at(carrot_arc_m);
    route
        .waypoints_with_arc()
        .filter(|&(arc_m, _)| arc_m > projection.arc_m && arc_m < carrot_arc_m)
        .find(|&(_, waypoint)| {
            distance_to_segment_m(waypoint, position, carrot) > params.max_corner_cut_m
        })
        .map_or(carrot, |(_, corner)| corner)
}

/// Signed angle from the robot's heading to `target`, radians in (-pi, pi];
/// positive means the target is to the left. A target under a millimetre away
/// has no direction and gives 0.
pub fn heading_error_rad(pose: &Pose, target: Point2<f32>) -> f32 {
    let offset = target - pose.position();
    if offset.norm() < 1e-3 {
        return 0.0;
    }
    wrap_angle_rad(offset.y.atan2(offset.x) - pose.heading_rad)
}

/// Turn-or-drive with hysteresis. A turn starts when the heading error exceeds
/// `heading_tolerance_rad` and, once started (`last_command` is that turn), goes
/// on until the error is under `heading_release_rad`. A turn that overshoots
/// stops rather than reversing unless the overshoot is itself beyond the
/// tolerance, so the teacher never alternates "left", "right".
pub fn steering_action(
    params: &TeacherParams,
    last_command: Option<Action>,
    heading_error_rad: f32,
) -> Action {
    match last_command {
        Some(Action::Left) if heading_error_rad > params.heading_release_rad => Action::Left,
        Some(Action::Right) if heading_error_rad < -params.heading_release_rad => Action::Right,
        _ if heading_error_rad > params.heading_tolerance_rad => Action::Left,
        _ if heading_error_rad < -params.heading_tolerance_rad => Action::Right,
        _ => Action::Forward,
    }
}

/// The action a perfect teacher wants the robot at `pose` to do now: turn
/// toward the lookahead point ([`lookahead_point`]) when needed, else drive
/// forward ([`steering_action`]). Used for the commands of initial traces and
/// for the commands that rescue a stuck robot.
pub fn trace_controller_action(
    params: &TeacherParams,
    route: &Route,
    memory: &TeacherMemory,
    pose: &Pose,
) -> Action {
    let projection = memory.locate(params, route, pose.position());
    let target = lookahead_point(params, route, pose.position(), &projection);
    steering_action(params, memory.last_command, heading_error_rad(pose, target))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::teacher::route::ArcSpan;
    use std::f32::consts::FRAC_PI_2;

    fn straight_route() -> Route {
        Route::new(vec![Point2::new(0.0, 0.0), Point2::new(10.0, 0.0)], 0.5).expect("valid route")
    }

    #[test]
    fn lookahead_point_shrinks_as_the_robot_leaves_the_route() {
        let params = TeacherParams::default();
        let route = straight_route();
        let on_route = RouteProjection {
            arc_m: 2.0,
            lateral_m: 0.0,
        };
        assert_eq!(
            lookahead_point(&params, &route, Point2::new(2.0, 0.0), &on_route),
            Point2::new(2.8, 0.0)
        );
        let off = RouteProjection {
            arc_m: 2.0,
            lateral_m: 0.5,
        };
        assert!(
            (lookahead_point(&params, &route, Point2::new(2.0, 0.5), &off).x - 2.3).abs() < 1e-6
        );
        let far_off = RouteProjection {
            arc_m: 2.0,
            lateral_m: 3.0,
        };
        assert_eq!(
            lookahead_point(&params, &route, Point2::new(2.0, 3.0), &far_off),
            Point2::new(2.0, 0.0)
        );
    }

    #[test]
    fn lookahead_point_is_shorter_before_a_narrow_span() {
        let params = TeacherParams::default();
        let mut route = straight_route();
        route.narrow_spans = vec![ArcSpan {
            start_arc_m: 5.0,
            end_arc_m: 5.6,
        }];
        let at = |x_m: f32| {
            let position = Point2::new(x_m, 0.0);
            let projection = route.project(position, None, 0.0);
            lookahead_point(&params, &route, position, &projection)
        };
        let assert_near = |x_m: f32, carrot_x_m: f32| {
            let carrot = at(x_m);
            assert!(
                (carrot - Point2::new(carrot_x_m, 0.0)).norm() < 1e-5,
                "from {x_m}: {carrot:?}, wanted {carrot_x_m}"
            );
        };
        // 0.8 m ahead of arc 4.1 is 4.9, short of the span: the full carrot.
        assert_near(4.1, 4.9);
        // From arc 4.3 the span starts within 0.8 m: the carrot is 0.4 m ahead,
        // through the span and until its end passes behind the robot.
        assert_near(4.3, 4.7);
        assert_near(5.5, 5.9);
        assert_near(5.7, 6.5);
    }

    #[test]
    fn lookahead_point_stops_at_a_bend_it_would_cut() {
        let params = TeacherParams::default();
        // East 4 m, then north 3 m.
        let route = Route::new(
            vec![
                Point2::new(0.0, 0.0),
                Point2::new(4.0, 0.0),
                Point2::new(4.0, 3.0),
            ],
            0.5,
        )
        .expect("valid route");
        let at = |x_m: f32| {
            let position = Point2::new(x_m, 0.0);
            let projection = route.project(position, None, 0.0);
            lookahead_point(&params, &route, position, &projection)
        };
        // 0.4 m before the corner the carrot (4, 0.4) would pass the corner
        // 0.4 * 0.4 / sqrt(0.32) = 0.28 m away: aim at the corner itself.
        assert_eq!(at(3.6), Point2::new(4.0, 0.0));
        // 0.05 m before it the line to (4, 0.75) passes 0.049 m from the corner,
        // under the 0.1 m allowed: the carrot stands.
        let near = at(3.95);
        assert!((near - Point2::new(4.0, 0.75)).norm() < 1e-5, "{near:?}");
        // 0.75 m before it the carrot is (4, 0.05), cutting the corner by 0.05 m.
        let far = at(3.25);
        assert!((far - Point2::new(4.0, 0.05)).norm() < 1e-5, "{far:?}");
    }

    #[test]
    fn heading_error_is_signed_to_the_left() {
        let pose = Pose::new(0.0, 0.0, 0.0);
        assert!(
            (heading_error_rad(&pose, Point2::new(1.0, 1.0)) - 45f32.to_radians()).abs() < 1e-6
        );
        assert!(
            (heading_error_rad(&pose, Point2::new(1.0, -1.0)) + 45f32.to_radians()).abs() < 1e-6
        );
        assert_eq!(heading_error_rad(&pose, Point2::new(0.0, 0.0)), 0.0);
    }

    #[test]
    fn steering_turns_past_the_tolerance_and_stops_under_the_release() {
        let params = TeacherParams::default();
        let deg = |d: f32| d.to_radians();
        // Driving: 15 degrees is within the 20 degree tolerance, 25 is not.
        let forward = Some(Action::Forward);
        assert_eq!(
            steering_action(&params, forward, deg(15.0)),
            Action::Forward
        );
        assert_eq!(steering_action(&params, forward, deg(25.0)), Action::Left);
        assert_eq!(steering_action(&params, None, deg(-25.0)), Action::Right);
        // Turning left: keep on at 10 degrees (over the 7 degree release), stop at 5.
        let left = Some(Action::Left);
        assert_eq!(steering_action(&params, left, deg(10.0)), Action::Left);
        assert_eq!(steering_action(&params, left, deg(5.0)), Action::Forward);
        // An overshoot to -10 degrees stops the turn instead of reversing it;
        // only one beyond the tolerance reverses it.
        assert_eq!(steering_action(&params, left, deg(-10.0)), Action::Forward);
        assert_eq!(steering_action(&params, left, deg(-30.0)), Action::Right);
    }

    #[test]
    fn controller_turns_a_robot_facing_away_from_the_route() {
        let params = TeacherParams::default();
        let route = straight_route();
        let memory = TeacherMemory::new(&route);
        // Facing north at the start, the lookahead point (0.8, 0) is 90 degrees right.
        let pose = Pose::new(0.0, 0.0, FRAC_PI_2);
        assert_eq!(
            trace_controller_action(&params, &route, &memory, &pose),
            Action::Right
        );
        let aligned = Pose::new(0.0, 0.0, 0.0);
        assert_eq!(
            trace_controller_action(&params, &route, &memory, &aligned),
            Action::Forward
        );
    }
}
