//! What the simulated teacher remembers during one episode.

use nalgebra::Point2;

use super::params::TeacherParams;
use super::route::{Route, RouteProjection};
use crate::learn::Action;
use crate::sim::Pose;

/// Progress smaller than this does not count as a new best, metres. It keeps
/// sub-centimetre wobble of the projection (a robot turning on the spot beside
/// a bend) from resetting the stuck counter, while a robot creeping forward a
/// few millimetres a step still makes a new best every few steps.
pub const NEW_BEST_MARGIN_M: f32 = 0.01;

/// The teacher's memory of one episode: what it last said and how far along
/// the route the robot has got. Start each episode with a fresh one.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TeacherMemory {
    /// The last command heard by the robot (after any misrecognition), or
    /// `None` before the first one and after a stop.
    pub last_command: Option<Action>,
    /// Step at which the last command (or stop) was spoken.
    pub last_command_step: Option<u32>,
    /// Where the robot was last seen along the route, metres of arc.
    pub tracked_arc_m: f32,
    /// The furthest the robot has been along the route this episode, metres of arc.
    pub best_arc_m: f32,
    /// Steps since the last new best; the teacher steps in when this reaches
    /// `TeacherParams::stuck_steps`.
    pub steps_since_progress: u32,
}

impl TeacherMemory {
    /// A fresh memory for a robot at the start of `route` (its first waypoint,
    /// arc 0), as at the start of every episode; equal to `Default`.
    pub fn new(route: &Route) -> TeacherMemory {
        TeacherMemory::starting_from(route, route.point_at(0.0))
    }

    /// A fresh memory for a robot standing at `pose`, wherever that is along
    /// `route` (searched over the whole route).
    pub fn starting_at(route: &Route, pose: &Pose) -> TeacherMemory {
        TeacherMemory::starting_from(route, pose.position())
    }

    /// A fresh memory for a robot at `point`, projected over the whole route.
    fn starting_from(route: &Route, point: Point2<f32>) -> TeacherMemory {
        let projection = route.project(point, None, 0.0);
        TeacherMemory {
            tracked_arc_m: projection.arc_m,
            best_arc_m: projection.arc_m,
            ..TeacherMemory::default()
        }
    }

    /// Where `point` lies along `route`, searched near the tracked arc, without
    /// changing the memory.
    pub fn locate(
        &self,
        params: &TeacherParams,
        route: &Route,
        point: Point2<f32>,
    ) -> RouteProjection {
        route.project(point, Some(self.tracked_arc_m), params.tracking_window_m)
    }

    /// Follows the robot to `point`: updates the tracked arc, the best arc and
    /// the steps since progress, and returns where the point lies.
    pub fn track(
        &mut self,
        params: &TeacherParams,
        route: &Route,
        point: Point2<f32>,
    ) -> RouteProjection {
        let projection = self.locate(params, route, point);
        self.tracked_arc_m = projection.arc_m;
        if projection.arc_m > self.best_arc_m + NEW_BEST_MARGIN_M {
            self.best_arc_m = projection.arc_m;
            self.steps_since_progress = 0;
        } else {
            self.steps_since_progress = self.steps_since_progress.saturating_add(1);
        }
        projection
    }

    /// Records that `action` was heard at `step_idx`.
    pub fn remember_command(&mut self, action: Action, step_idx: u32) {
        self.last_command = Some(action);
        self.last_command_step = Some(step_idx);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight_route() -> Route {
        Route::new(vec![Point2::new(0.0, 0.0), Point2::new(10.0, 0.0)], 0.5).expect("valid route")
    }

    #[test]
    fn tracking_counts_steps_without_a_new_best() {
        let params = TeacherParams::default();
        let route = straight_route();
        let mut memory = TeacherMemory::new(&route);
        // 0.1 m forward is a new best; then 0.005 m more is below the 0.01 m
        // margin; then going back is not progress either.
        memory.track(&params, &route, Point2::new(0.1, 0.0));
        assert_eq!((memory.best_arc_m, memory.steps_since_progress), (0.1, 0));
        memory.track(&params, &route, Point2::new(0.105, 0.0));
        assert_eq!((memory.best_arc_m, memory.steps_since_progress), (0.1, 1));
        memory.track(&params, &route, Point2::new(0.05, 0.3));
        assert_eq!(memory.steps_since_progress, 2);
        assert!((memory.tracked_arc_m - 0.05).abs() < 1e-6);
        // Creeping on: 0.115 m clears the margin over the best 0.1 m.
        memory.track(&params, &route, Point2::new(0.115, 0.0));
        assert_eq!(memory.steps_since_progress, 0);
    }

    #[test]
    fn starting_at_projects_over_the_whole_route() {
        let route = straight_route();
        let memory = TeacherMemory::starting_at(&route, &Pose::new(6.0, 1.0, 0.0));
        assert_eq!((memory.tracked_arc_m, memory.best_arc_m), (6.0, 6.0));
        assert_eq!(memory.last_command, None);
    }
}
