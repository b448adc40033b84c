//! A route: the polyline the simulated teacher has in mind from the start to
//! the goal, and where a point lies along it.

use nalgebra::Point2;

/// Why a route could not be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RouteError {
    /// A route needs at least one waypoint (the goal).
    #[error("a route needs at least one waypoint")]
    NoWaypoints,
    /// Waypoints must be finite numbers.
    #[error("waypoint {waypoint_idx} is not a finite point")]
    NotFinite {
        /// Index of the offending waypoint.
        waypoint_idx: usize,
    },
    /// The goal radius must be a positive, finite number of metres.
    #[error("goal radius {radius_m} m must be a positive, finite number")]
    BadGoalRadius {
        /// The rejected radius.
        radius_m: f32,
    },
}

/// A polyline from the start to the goal, in metres, ending at the goal's centre.
///
/// Arc lengths are measured from the first waypoint. The lengths are computed
/// on demand rather than cached, so editing `waypoints` in place cannot leave a
/// stale cache behind; a route has a few dozen waypoints, so this is cheap.
#[derive(Clone, Debug, PartialEq)]
pub struct Route {
    /// Corner points, first the start, last the goal's centre. Build with
    /// [`Route::new`], which rejects an empty list; an emptied route behaves as
    /// a route of length 0 at the origin.
    pub waypoints: Vec<Point2<f32>>,
    /// Radius of the goal region around the last waypoint, metres.
    pub goal_radius_m: f32,
    /// Stretches of the route that pass close to walls (doorways, tight
    /// corners), in increasing order; the teacher steers more closely there.
    /// Empty unless the planner fills it in.
    pub narrow_spans: Vec<ArcSpan>,
}

/// A stretch of a route, by arc length from its start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArcSpan {
    /// Where the stretch begins, metres of arc.
    pub start_arc_m: f32,
    /// Where it ends, metres of arc.
    pub end_arc_m: f32,
}

/// Where a point lies relative to a route.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RouteProjection {
    /// Arc length from the route's start to the nearest point on the route, metres.
    pub arc_m: f32,
    /// Distance from the point to that nearest point, metres (never negative).
    pub lateral_m: f32,
}

impl Route {
    /// A route through `waypoints` to a goal region of radius `goal_radius_m`
    /// around the last waypoint.
    pub fn new(waypoints: Vec<Point2<f32>>, goal_radius_m: f32) -> Result<Route, RouteError> {
        if waypoints.is_empty() {
            return Err(RouteError::NoWaypoints);
        }
        if let Some(waypoint_idx) = waypoints
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(RouteError::NotFinite { waypoint_idx });
        }
        if !(goal_radius_m.is_finite() && goal_radius_m > 0.0) {
            return Err(RouteError::BadGoalRadius {
                radius_m: goal_radius_m,
            });
        }
        Ok(Route {
            waypoints,
            goal_radius_m,
            narrow_spans: Vec::new(),
        })
    }

    /// Total length of the polyline, metres.
    pub fn length_m(&self) -> f32 {
        self.waypoints
            .windows(2)
            .map(|pair| (pair[1] - pair[0]).norm())
            .sum()
    }

    /// Whether any narrow span overlaps the arcs `from_arc_m..=to_arc_m`.
    pub fn is_narrow_within(&self, from_arc_m: f32, to_arc_m: f32) -> bool {
        self.narrow_spans
            .iter()
            .any(|span| span.start_arc_m <= to_arc_m && span.end_arc_m >= from_arc_m)
    }

    /// Each waypoint with its arc length from the start, metres, in order.
    pub fn waypoints_with_arc(&self) -> impl Iterator<Item = (f32, Point2<f32>)> + '_ {
        let mut arc_m = 0.0;
        let mut previous: Option<Point2<f32>> = None;
        self.waypoints.iter().map(move |&waypoint| {
            if let Some(previous) = previous {
                arc_m += (waypoint - previous).norm();
            }
            previous = Some(waypoint);
            (arc_m, waypoint)
        })
    }

    /// The last waypoint, the centre of the goal region.
    pub fn goal_center(&self) -> Point2<f32> {
        self.waypoints
            .last()
            .copied()
            .unwrap_or_else(Point2::origin)
    }

    /// Whether `point` lies inside the goal region (same rule as `sim::Goal::contains`).
    pub fn goal_contains(&self, point: Point2<f32>) -> bool {
        (point - self.goal_center()).norm() <= self.goal_radius_m
    }

    /// The point at arc length `arc_m` from the start, clamped to the route's ends.
    pub fn point_at(&self, arc_m: f32) -> Point2<f32> {
        let Some(first) = self.waypoints.first().copied() else {
            return Point2::origin();
        };
        if arc_m.is_nan() || arc_m <= 0.0 {
            // Also catches NaN, which would otherwise fall through every comparison.
            return first;
        }
        let mut segment_start_arc_m = 0.0;
        for pair in self.waypoints.windows(2) {
            let segment_length_m = (pair[1] - pair[0]).norm();
            if arc_m <= segment_start_arc_m + segment_length_m {
                if segment_length_m <= 0.0 {
                    return pair[0];
                }
                let fraction = (arc_m - segment_start_arc_m) / segment_length_m;
                return pair[0] + (pair[1] - pair[0]) * fraction;
            }
            segment_start_arc_m += segment_length_m;
        }
        self.goal_center()
    }

    /// The nearest point of the route to `point`.
    ///
    /// With `near_arc_m = Some(arc)`, only the part of the route with arc length
    /// in `[arc - window_m, arc + window_m]` is searched. Tracking a robot this
    /// way, one step at a time, keeps its progress from jumping to another leg of
    /// a route that doubles back close to itself. Ties go to the candidate whose
    /// arc is closest to `near_arc_m` (or, without it, to the earliest one).
    pub fn project(
        &self,
        point: Point2<f32>,
        near_arc_m: Option<f32>,
        window_m: f32,
    ) -> RouteProjection {
        let Some(first) = self.waypoints.first().copied() else {
            return RouteProjection {
                arc_m: 0.0,
                lateral_m: (point - Point2::origin()).norm(),
            };
        };
        // A non-finite centre or window cannot restrict anything sensibly, so it
        // falls back to searching the whole route.
        let window = near_arc_m
            .filter(|arc| arc.is_finite())
            .map(|arc| {
                (
                    arc,
                    if window_m.is_finite() {
                        window_m.max(0.0)
                    } else {
                        0.0
                    },
                )
            })
            .map(|(arc, half)| (arc - half, arc + half, arc));
        let mut best = RouteProjection {
            arc_m: 0.0,
            lateral_m: f32::INFINITY,
        };
        let mut best_tie_distance_m = f32::INFINITY;
        let mut consider = |candidate: RouteProjection| {
            let tie_distance_m = window.map_or(candidate.arc_m, |(_, _, centre)| {
                (candidate.arc_m - centre).abs()
            });
            let better = candidate.lateral_m < best.lateral_m
                || (candidate.lateral_m == best.lateral_m && tie_distance_m < best_tie_distance_m);
            if better {
                best = candidate;
                best_tie_distance_m = tie_distance_m;
            }
        };
        let mut segment_start_arc_m = 0.0;
        let mut any_segment_searched = false;
        for pair in self.waypoints.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            let segment_length_m = (b - a).norm();
            let segment_end_arc_m = segment_start_arc_m + segment_length_m;
            // The part of this segment, in arc length along it, that may be searched.
            let (lo_m, hi_m) = match window {
                Some((window_lo_m, window_hi_m, _)) => (
                    (window_lo_m - segment_start_arc_m).max(0.0),
                    (window_hi_m - segment_start_arc_m).min(segment_length_m),
                ),
                None => (0.0, segment_length_m),
            };
            if lo_m <= hi_m {
                any_segment_searched = true;
                let along_m = if segment_length_m > 0.0 {
                    ((point - a).dot(&(b - a)) / segment_length_m).clamp(lo_m, hi_m)
                } else {
                    0.0
                };
                let nearest = if segment_length_m > 0.0 {
                    a + (b - a) * (along_m / segment_length_m)
                } else {
                    a
                };
                consider(RouteProjection {
                    arc_m: segment_start_arc_m + along_m,
                    lateral_m: (point - nearest).norm(),
                });
            }
            segment_start_arc_m = segment_end_arc_m;
        }
        if !any_segment_searched {
            // A single-waypoint route, or a window that lies wholly beyond one end
            // of the route: the nearest allowed point is the clamped end.
            let arc_m = window.map_or(0.0, |(_, _, centre)| centre.clamp(0.0, segment_start_arc_m));
            let nearest = if self.waypoints.len() == 1 {
                first
            } else {
                self.point_at(arc_m)
            };
            return RouteProjection {
                arc_m,
                lateral_m: (point - nearest).norm(),
            };
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn l_shaped_route() -> Route {
        // 4 m east, then 3 m north: length 7 m, corner at arc 4.
        Route::new(
            vec![
                Point2::new(0.0, 0.0),
                Point2::new(4.0, 0.0),
                Point2::new(4.0, 3.0),
            ],
            0.5,
        )
        .expect("valid route")
    }

    fn u_shaped_route() -> Route {
        // 4 m east, 1 m north, 4 m back west: the legs run 1 m apart; length 9 m.
        Route::new(
            vec![
                Point2::new(0.0, 0.0),
                Point2::new(4.0, 0.0),
                Point2::new(4.0, 1.0),
                Point2::new(0.0, 1.0),
            ],
            0.5,
        )
        .expect("valid route")
    }

    fn assert_projection(projection: RouteProjection, arc_m: f32, lateral_m: f32) {
        assert!(
            (projection.arc_m - arc_m).abs() < 1e-5
                && (projection.lateral_m - lateral_m).abs() < 1e-5,
            "got {projection:?}, wanted arc {arc_m} lateral {lateral_m}"
        );
    }

    #[test]
    fn l_shaped_route_has_length_seven_and_points_along_it() {
        let route = l_shaped_route();
        assert!((route.length_m() - 7.0).abs() < 1e-6);
        assert_eq!(route.point_at(2.5), Point2::new(2.5, 0.0));
        assert_eq!(route.point_at(5.0), Point2::new(4.0, 1.0));
        assert_eq!(route.point_at(-1.0), Point2::new(0.0, 0.0));
        assert_eq!(route.point_at(100.0), Point2::new(4.0, 3.0));
        assert_eq!(route.point_at(f32::NAN), Point2::new(0.0, 0.0));
    }

    #[test]
    fn narrow_spans_overlap_inclusively() {
        let mut route = l_shaped_route();
        assert!(!route.is_narrow_within(0.0, 7.0));
        route.narrow_spans = vec![ArcSpan {
            start_arc_m: 3.0,
            end_arc_m: 4.5,
        }];
        assert!(route.is_narrow_within(2.0, 3.0));
        assert!(route.is_narrow_within(4.0, 4.1));
        assert!(route.is_narrow_within(0.0, 7.0));
        assert!(!route.is_narrow_within(4.6, 7.0));
        assert!(!route.is_narrow_within(0.0, 2.9));
    }

    #[test]
    fn waypoints_carry_their_arc_lengths() {
        let arcs: Vec<f32> = l_shaped_route()
            .waypoints_with_arc()
            .map(|(arc_m, _)| arc_m)
            .collect();
        assert_eq!(arcs, vec![0.0, 4.0, 7.0]);
    }

    #[test]
    fn l_shaped_route_projects_points_to_hand_computed_arc_and_lateral() {
        let route = l_shaped_route();
        // Above the first leg: foot (2, 0), arc 2, 1 m off.
        assert_projection(route.project(Point2::new(2.0, 1.0), None, 0.0), 2.0, 1.0);
        // Right of the second leg: foot (4, 2), arc 4 + 2 = 6, 1 m off.
        assert_projection(route.project(Point2::new(5.0, 2.0), None, 0.0), 6.0, 1.0);
        // Outside the corner: nearest is the corner itself, arc 4, sqrt(2) off.
        assert_projection(
            route.project(Point2::new(5.0, -1.0), None, 0.0),
            4.0,
            2f32.sqrt(),
        );
        // Inside the corner, 0.2 m from leg 1 and 0.5 m from leg 2: leg 1 wins.
        assert_projection(route.project(Point2::new(3.5, 0.2), None, 0.0), 3.5, 0.2);
        // Beyond the end: clamped to the goal, arc 7, 1 m off.
        assert_projection(route.project(Point2::new(4.0, 4.0), None, 0.0), 7.0, 1.0);
    }

    #[test]
    fn windowed_projection_clamps_to_the_window() {
        let route = l_shaped_route();
        // (5, 2) is nearest to arc 6, but a window of 0.5 m around arc 3 allows
        // only arcs 2.5..3.5 of leg 1: the foot is (3.5, 0), 1.5 m and 2 m away.
        let projection = route.project(Point2::new(5.0, 2.0), Some(3.0), 0.5);
        assert_projection(projection, 3.5, (1.5f32 * 1.5 + 2.0 * 2.0).sqrt());
    }

    #[test]
    fn global_projection_on_a_u_shaped_route_jumps_to_the_nearer_leg() {
        let route = u_shaped_route();
        // (1, 0.6) is 0.6 m above leg 1 (arc 1) and 0.4 m below leg 3 (arc 4 + 1 + 3 = 8).
        assert_projection(route.project(Point2::new(1.0, 0.6), None, 0.0), 8.0, 0.4);
    }

    #[test]
    fn windowed_projection_on_a_u_shaped_route_does_not_jump() {
        let route = u_shaped_route();
        // A robot drives east along leg 1 while drifting north to 0.6 m, closer to
        // leg 3 than to leg 1. Tracked step by step with a 1 m window, its arc
        // follows x (as on leg 1) and never leaps to leg 3's arcs near 8.
        let mut tracked_arc_m = 0.0;
        for step_idx in 0..=30 {
            let x_m = 0.1 * step_idx as f32;
            let y_m = (0.02 * step_idx as f32).min(0.6);
            let projection = route.project(Point2::new(x_m, y_m), Some(tracked_arc_m), 1.0);
            assert!(
                (projection.arc_m - x_m).abs() < 1e-5,
                "step {step_idx}: arc {} for x {x_m}",
                projection.arc_m
            );
            assert!((projection.lateral_m - y_m).abs() < 1e-5);
            tracked_arc_m = projection.arc_m;
        }
    }

    #[test]
    fn window_beyond_the_end_clamps_to_the_goal() {
        let route = l_shaped_route();
        let projection = route.project(Point2::new(4.0, 3.0), Some(20.0), 1.0);
        assert_projection(projection, 7.0, 0.0);
    }

    #[test]
    fn single_waypoint_route_has_zero_length_and_projects_to_it() {
        let route = Route::new(vec![Point2::new(1.0, 1.0)], 0.5).expect("valid route");
        assert_eq!(route.length_m(), 0.0);
        assert_projection(route.project(Point2::new(4.0, 5.0), None, 0.0), 0.0, 5.0);
        assert_projection(
            route.project(Point2::new(4.0, 5.0), Some(3.0), 1.0),
            0.0,
            5.0,
        );
        assert!(route.goal_contains(Point2::new(1.3, 1.3)));
        assert!(!route.goal_contains(Point2::new(1.4, 1.4)));
    }

    #[test]
    fn rejects_empty_non_finite_and_bad_radius_routes() {
        assert_eq!(Route::new(vec![], 0.5), Err(RouteError::NoWaypoints));
        assert_eq!(
            Route::new(vec![Point2::origin(), Point2::new(f32::NAN, 0.0)], 0.5),
            Err(RouteError::NotFinite { waypoint_idx: 1 })
        );
        assert_eq!(
            Route::new(vec![Point2::origin()], 0.0),
            Err(RouteError::BadGoalRadius { radius_m: 0.0 })
        );
    }
}
