//! Route planning: A* over a clearance grid, then line-of-sight pruning.
//!
//! The teacher knows the building, the robot does not: this is the map in the
//! teacher's head, used to decide which way the robot should go.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use nalgebra::Point2;

use super::clearance_grid::ClearanceGrid;
use super::params::TeacherParams;
use super::route::{ArcSpan, Route, RouteError};
use crate::sim::{RobotParams, World};

/// Margin added to half the robot's width to get the clearance a route keeps
/// from every wall, metres. It leaves room for the robot to swing its 0.44 m
/// length while turning on the route, and for a little tracking error.
pub const ROUTE_MARGIN_M: f32 = 0.1;

/// Largest planning grid accepted; 4 million cells is a 200 x 200 m building at
/// 0.1 m, far beyond any task, and about 50 MB of planner state.
pub const MAX_PLANNING_CELLS: usize = 4_000_000;

/// Why no route could be planned.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlanError {
    /// The start has no free cell within half a robot width.
    #[error("the start ({x_m}, {y_m}) is too close to a wall to plan from")]
    StartBlocked {
        /// Start x, metres.
        x_m: f32,
        /// Start y, metres.
        y_m: f32,
    },
    /// The goal's centre has no free cell within half a robot width.
    #[error("the goal ({x_m}, {y_m}) is too close to a wall to plan to")]
    GoalBlocked {
        /// Goal x, metres.
        x_m: f32,
        /// Goal y, metres.
        y_m: f32,
    },
    /// The free cells around the start do not reach the goal.
    #[error("no route with enough clearance joins the start to the goal")]
    NoRoute,
    /// The planning cell must be a positive, finite size.
    #[error("planning cell {cell_m} m must be a positive, finite size")]
    BadCellSize {
        /// The rejected cell size.
        cell_m: f32,
    },
    /// The world is too large for the planning cell.
    #[error("planning grid of {n_cells} cells exceeds the limit of {max_cells}")]
    GridTooLarge {
        /// Cells the grid would need.
        n_cells: usize,
        /// [`MAX_PLANNING_CELLS`].
        max_cells: usize,
    },
    /// The planned polyline was not a valid route (a non-finite coordinate).
    #[error("planned route is invalid: {0}")]
    BadRoute(#[from] RouteError),
}

/// Plans the teacher's route from `world.start` to `world.goal.center`.
///
/// A* runs over an 8-connected grid of `params.planning_cell_m` cells; a cell is
/// free if its centre is at least `robot.width_m / 2 + ROUTE_MARGIN_M` from every
/// wall, and entering it costs its length times a penalty that grows as its
/// clearance falls below `params.preferred_clearance_m`, so the route keeps to
/// the middle of doorways and corridors. The cell path is then pruned to the
/// waypoints a line of sight needs, taking a shortcut only where it keeps at
/// least the clearance of the path it replaces (capped at the preferred one).
/// Finally the stretches of the route with less than the preferred clearance
/// are marked as narrow spans, where the teacher steers more closely.
///
/// A start or goal in a blocked cell is joined to the nearest free cell centre
/// within half a robot width (0.19 m for the Pioneer), so the first and last
/// legs of the route may have less clearance than the rest.
pub fn plan_route(
    world: &World,
    robot: &RobotParams,
    params: &TeacherParams,
) -> Result<Route, PlanError> {
    let cell_m = params.planning_cell_m;
    if !(cell_m.is_finite() && cell_m > 0.0) {
        return Err(PlanError::BadCellSize { cell_m });
    }
    let (n_x, n_y) = ClearanceGrid::cell_counts(world, cell_m);
    let n_cells = n_x.saturating_mul(n_y);
    if n_cells > MAX_PLANNING_CELLS {
        return Err(PlanError::GridTooLarge {
            n_cells,
            max_cells: MAX_PLANNING_CELLS,
        });
    }
    let free_clearance_m = 0.5 * robot.width_m + ROUTE_MARGIN_M;
    // Nothing below looks at clearances beyond the larger of these two; the two
    // cells more keep interpolation between cell centres exact up to it.
    let cap_m = params.preferred_clearance_m.max(free_clearance_m);
    let grid = ClearanceGrid::measure(world, cell_m, cap_m + 2.0 * cell_m);
    let free: Vec<bool> = (0..grid.n_cells())
        .map(|cell_idx| grid.clearance_m(cell_idx) >= free_clearance_m)
        .collect();

    let start = world.start.position();
    let goal = world.goal.center;
    let snap_radius_m = 0.5 * robot.width_m;
    let start_cell =
        nearest_free_cell(&grid, &free, start, snap_radius_m).ok_or(PlanError::StartBlocked {
            x_m: start.x,
            y_m: start.y,
        })?;
    let goal_cell =
        nearest_free_cell(&grid, &free, goal, snap_radius_m).ok_or(PlanError::GoalBlocked {
            x_m: goal.x,
            y_m: goal.y,
        })?;

    let cost_factor: Vec<f32> = (0..grid.n_cells())
        .map(|cell_idx| {
            clearance_cost_factor(
                grid.clearance_m(cell_idx),
                params.preferred_clearance_m,
                params.clearance_penalty_per_m,
            )
        })
        .collect();
    let cells =
        a_star(&grid, &free, &cost_factor, start_cell, goal_cell).ok_or(PlanError::NoRoute)?;

    let mut points = Vec::with_capacity(cells.len() + 2);
    points.push(start);
    points.extend(cells.iter().map(|&cell_idx| grid.cell_centre(cell_idx)));
    points.push(goal);
    let waypoints = prune_by_line_of_sight(
        &grid,
        &points,
        params.preferred_clearance_m,
        free_clearance_m,
    );
    let mut route = Route::new(waypoints, world.goal.radius_m)?;
    route.narrow_spans = narrow_spans(&grid, &route, params.preferred_clearance_m);
    Ok(route)
}

/// The stretches of `route` whose interpolated clearance, sampled every half
/// cell, is under `preferred_m`, merged where consecutive samples agree.
fn narrow_spans(grid: &ClearanceGrid, route: &Route, preferred_m: f32) -> Vec<ArcSpan> {
    let length_m = route.length_m();
    let step_m = 0.5 * grid.cell_m();
    let n_samples = (length_m / step_m).ceil() as usize;
    let mut spans: Vec<ArcSpan> = Vec::new();
    let mut open_span: Option<ArcSpan> = None;
    for sample_idx in 0..=n_samples {
        let arc_m = (sample_idx as f32 * step_m).min(length_m);
        let narrow = grid.interpolated_m(route.point_at(arc_m)) < preferred_m;
        open_span = match (open_span, narrow) {
            (Some(span), true) => Some(ArcSpan {
                end_arc_m: arc_m,
                ..span
            }),
            (None, true) => Some(ArcSpan {
                start_arc_m: arc_m,
                end_arc_m: arc_m,
            }),
            (Some(span), false) => {
                spans.push(span);
                None
            }
            (None, false) => None,
        };
    }
    spans.extend(open_span);
    spans
}

/// Planning cost per metre of a cell with clearance `clearance_m`: 1, plus up
/// to `penalty_per_m` as the clearance falls linearly from `preferred_m` to 0.
pub fn clearance_cost_factor(clearance_m: f32, preferred_m: f32, penalty_per_m: f32) -> f32 {
    if preferred_m.is_nan() || preferred_m <= 0.0 {
        return 1.0;
    }
    let shortfall = ((preferred_m - clearance_m) / preferred_m).clamp(0.0, 1.0);
    1.0 + penalty_per_m.max(0.0) * shortfall
}

/// The free cell nearest to `point` whose centre is within `radius_m` of it
/// (ties go to the lower index), or `None`.
fn nearest_free_cell(
    grid: &ClearanceGrid,
    free: &[bool],
    point: Point2<f32>,
    radius_m: f32,
) -> Option<usize> {
    let (ix, iy) = grid.coords_of(point);
    let reach = (radius_m / grid.cell_m()).ceil() as i64 + 1;
    let mut best: Option<(f32, usize)> = None;
    for dy in -reach..=reach {
        for dx in -reach..=reach {
            let Some(cell_idx) = grid.cell_idx(ix + dx, iy + dy) else {
                continue;
            };
            let distance_m = (grid.cell_centre(cell_idx) - point).norm();
            // The cell containing the point counts whatever the radius: a point
            // inside a free cell is never blocked.
            let in_reach = (dx == 0 && dy == 0) || distance_m <= radius_m;
            if !free[cell_idx] || !in_reach {
                continue;
            }
            let closer = match best {
                None => true,
                Some((best_m, best_idx)) => {
                    distance_m < best_m || (distance_m == best_m && cell_idx < best_idx)
                }
            };
            if closer {
                best = Some((distance_m, cell_idx));
            }
        }
    }
    best.map(|(_, cell_idx)| cell_idx)
}

/// An open-set entry of A*, ordered so that `BinaryHeap` pops the lowest
/// estimated total cost first (ties: the lower cell index, for determinism).
#[derive(Clone, Copy, Debug, PartialEq)]
struct OpenEntry {
    /// Cost so far plus the heuristic to the goal.
    estimate: f32,
    /// The cell.
    cell_idx: usize,
}

impl Eq for OpenEntry {}

impl Ord for OpenEntry {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .estimate
            .total_cmp(&self.estimate)
            .then_with(|| other.cell_idx.cmp(&self.cell_idx))
    }
}

impl PartialOrd for OpenEntry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Octile distance between two cells, metres: the length of the shortest
/// 8-connected path on an empty grid, and so an admissible heuristic when every
/// cost factor is at least 1.
fn octile_distance_m(grid: &ClearanceGrid, a: usize, b: usize) -> f32 {
    let (ax, ay) = grid.cell_coords(a);
    let (bx, by) = grid.cell_coords(b);
    let dx = ax.abs_diff(bx) as f32;
    let dy = ay.abs_diff(by) as f32;
    let (long, short) = if dx > dy { (dx, dy) } else { (dy, dx) };
    grid.cell_m() * (long + (std::f32::consts::SQRT_2 - 1.0) * short)
}

/// A* from `start` to `goal` over free cells, 8-connected; a diagonal move
/// needs both cells beside it free, so the path never cuts a wall's corner.
/// Entering a cell costs the move's length times that cell's cost factor.
fn a_star(
    grid: &ClearanceGrid,
    free: &[bool],
    cost_factor: &[f32],
    start: usize,
    goal: usize,
) -> Option<Vec<usize>> {
    const NO_PARENT: usize = usize::MAX;
    let n_cells = grid.n_cells();
    let mut cost_so_far = vec![f32::INFINITY; n_cells];
    let mut parent = vec![NO_PARENT; n_cells];
    let mut closed = vec![false; n_cells];
    let mut open = BinaryHeap::new();
    cost_so_far[start] = 0.0;
    open.push(OpenEntry {
        estimate: octile_distance_m(grid, start, goal),
        cell_idx: start,
    });
    let diagonal_m = grid.cell_m() * std::f32::consts::SQRT_2;
    while let Some(OpenEntry { cell_idx, .. }) = open.pop() {
        if closed[cell_idx] {
            continue;
        }
        if cell_idx == goal {
            let mut path = vec![goal];
            let mut current = goal;
            while parent[current] != NO_PARENT {
                current = parent[current];
                path.push(current);
            }
            path.reverse();
            return Some(path);
        }
        closed[cell_idx] = true;
        let (ix, iy) = grid.cell_coords(cell_idx);
        let (ix, iy) = (ix as i64, iy as i64);
        for (dx, dy) in [
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (1, -1),
            (-1, 1),
            (-1, -1),
        ] {
            let Some(next) = grid.cell_idx(ix + dx, iy + dy) else {
                continue;
            };
            if !free[next] || closed[next] {
                continue;
            }
            let diagonal = dx != 0 && dy != 0;
            if diagonal {
                let beside_free = |cx: i64, cy: i64| grid.cell_idx(cx, cy).is_some_and(|c| free[c]);
                if !(beside_free(ix + dx, iy) && beside_free(ix, iy + dy)) {
                    continue;
                }
            }
            let move_m = if diagonal { diagonal_m } else { grid.cell_m() };
            let cost = cost_so_far[cell_idx] + move_m * cost_factor[next];
            if cost < cost_so_far[next] {
                cost_so_far[next] = cost;
                parent[next] = cell_idx;
                open.push(OpenEntry {
                    estimate: cost + octile_distance_m(grid, next, goal),
                    cell_idx: next,
                });
            }
        }
    }
    None
}

/// Lowest interpolated clearance sampled every half cell along `a -> b`, metres.
fn min_clearance_along_m(grid: &ClearanceGrid, a: Point2<f32>, b: Point2<f32>) -> f32 {
    let length_m = (b - a).norm();
    let n_samples = ((length_m / (0.5 * grid.cell_m())).ceil() as usize).max(1);
    (0..=n_samples)
        .map(|sample_idx| {
            let fraction = sample_idx as f32 / n_samples as f32;
            grid.interpolated_m(a + (b - a) * fraction)
        })
        .fold(f32::INFINITY, f32::min)
}

/// Line-of-sight pruning of a dense path, in two passes. First, greedily,
/// from each kept point jump to the furthest later point reachable by a
/// shortcut that keeps its clearance ([`shortcut_keeps_clearance`]); the step
/// to the very next point is always allowed, so pruning cannot stall. Then drop
/// any kept point whose neighbours can see each other the same way: the greedy
/// pass stops short of a doorway and leaves a few tiny legs behind it, each of
/// which would be one more turn for the teacher to call.
fn prune_by_line_of_sight(
    grid: &ClearanceGrid,
    points: &[Point2<f32>],
    preferred_m: f32,
    free_m: f32,
) -> Vec<Point2<f32>> {
    if points.is_empty() {
        return Vec::new();
    }
    let clearance_at: Vec<f32> = points.iter().map(|&p| grid.interpolated_m(p)).collect();
    // Far from walls a shortcut only has to keep the preferred clearance.
    let cap_m = preferred_m.max(free_m);
    let sees = |from: usize, to: usize| {
        to == from + 1
            || shortcut_keeps_clearance(grid, points, &clearance_at, from, to, cap_m, free_m)
    };
    let mut kept = vec![0];
    let mut anchor = 0;
    while anchor + 1 < points.len() {
        let mut reach = anchor + 1;
        while reach + 1 < points.len() && sees(anchor, reach + 1) {
            reach += 1;
        }
        kept.push(reach);
        anchor = reach;
    }
    let mut removed_any = true;
    while removed_any {
        removed_any = false;
        let mut keep_idx = 1;
        while keep_idx + 1 < kept.len() {
            if sees(kept[keep_idx - 1], kept[keep_idx + 1]) {
                kept.remove(keep_idx);
                removed_any = true;
            } else {
                keep_idx += 1;
            }
        }
    }
    kept.into_iter()
        .map(|point_idx| points[point_idx])
        .collect()
}

/// Slack, as a fraction of a cell, allowed when comparing a shortcut's
/// clearance with that of the stretch it replaces. Interpolating along a
/// diagonal between cell centres reads the lower cells beside it, so without
/// slack a straight diagonal run of cells could not replace itself; a fifth of
/// a cell (2 cm at 0.1 m) moves a doorway crossing off the middle by no more.
const SHORTCUT_SLACK_CELLS: f32 = 0.2;

/// Whether the straight shortcut `points[from] -> points[to]` keeps at least
/// the lowest clearance of the dense stretch `points[from..=to]` it replaces
/// (less a little slack), capped at `cap_m`, and never less than `free_m`
/// unless that stretch had less: near a doorway the shortcut must pass as
/// centrally as the A* path did, in the open it must keep the cap.
fn shortcut_keeps_clearance(
    grid: &ClearanceGrid,
    points: &[Point2<f32>],
    clearance_at: &[f32],
    from: usize,
    to: usize,
    cap_m: f32,
    free_m: f32,
) -> bool {
    let stretch_min_m = clearance_at[from..=to]
        .iter()
        .copied()
        .fold(f32::INFINITY, f32::min);
    let slack_m = SHORTCUT_SLACK_CELLS * grid.cell_m();
    let required_m = (stretch_min_m.min(cap_m) - slack_m).max(free_m.min(stretch_min_m));
    min_clearance_along_m(grid, points[from], points[to]) >= required_m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Goal, Pose, Segment};
    use crate::teacher::fixtures::two_rooms;

    /// The y at which the route crosses the line x = `x_m`, if it does.
    fn crossing_y_m(route: &Route, x_m: f32) -> Option<f32> {
        route.waypoints.windows(2).find_map(|pair| {
            let (a, b) = (pair[0], pair[1]);
            let crosses = (a.x - x_m) * (b.x - x_m) <= 0.0 && a.x != b.x;
            crosses.then(|| a.y + (b.y - a.y) * (x_m - a.x) / (b.x - a.x))
        })
    }

    /// Lowest exact wall distance along the route, sampled every centimetre.
    fn min_route_clearance_m(world: &World, route: &Route) -> f32 {
        let n_samples = (route.length_m() / 0.01).ceil() as usize;
        (0..=n_samples)
            .map(|sample_idx| world.distance_to_walls_m(route.point_at(sample_idx as f32 * 0.01)))
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn route_between_two_rooms_crosses_the_middle_of_the_doorway() {
        let world = two_rooms();
        let route = plan_route(&world, &RobotParams::default(), &TeacherParams::default())
            .expect("route exists");
        assert_eq!(route.waypoints.first(), Some(&Point2::new(1.0, 1.0)));
        assert_eq!(route.waypoints.last(), Some(&Point2::new(7.0, 1.0)));
        let door_y_m = crossing_y_m(&route, 4.0).expect("route crosses the shared wall");
        assert!((door_y_m - 2.0).abs() <= 0.15, "crosses at y = {door_y_m}");
        // The only narrow stretch is the doorway, not the open rooms.
        assert!(!route.narrow_spans.is_empty());
        for span in &route.narrow_spans {
            let middle = route.point_at(0.5 * (span.start_arc_m + span.end_arc_m));
            assert!((middle.x - 4.0).abs() < 0.6, "{span:?} at {middle:?}");
        }
        // Pruning leaves a handful of waypoints, not a staircase of cells.
        assert!(route.waypoints.len() <= 8, "{:?}", route.waypoints);
        // Via the doorway's middle (4, 2) the straight legs make 2 * sqrt(3^2 + 1^2)
        // = 6.32 m; crossing 0.1 m lower would make 2 * sqrt(3^2 + 0.9^2) = 6.26 m.
        let length_m = route.length_m();
        assert!(
            (6.26..7.0).contains(&length_m),
            "length {length_m}, {:?}",
            route.waypoints
        );
    }

    #[test]
    fn route_never_has_less_than_the_minimum_clearance() {
        let world = two_rooms();
        let robot = RobotParams::default();
        let route = plan_route(&world, &robot, &TeacherParams::default()).expect("route exists");
        // Half of 0.38 m plus the 0.1 m margin: 0.29 m; in the doorway the middle
        // has 0.5 m, so the whole route should stay well above the minimum.
        let min_clearance_m = min_route_clearance_m(&world, &route);
        assert!(
            min_clearance_m >= 0.5 * robot.width_m + ROUTE_MARGIN_M,
            "min clearance {min_clearance_m}"
        );
        assert!(min_clearance_m >= 0.4, "min clearance {min_clearance_m}");
    }

    #[test]
    fn reports_a_blocked_start_a_blocked_goal_and_no_route() {
        let robot = RobotParams::default();
        let params = TeacherParams::default();
        let base = two_rooms();
        let with = |start: Pose, goal: Point2<f32>| {
            World::new(
                "variant",
                base.walls.clone(),
                start,
                Goal {
                    center: goal,
                    radius_m: 0.4,
                },
            )
            .expect("valid world")
        };
        // A start on the shared wall: every free cell is at least 0.29 m away,
        // beyond the 0.19 m snap radius.
        let on_wall = with(Pose::new(4.0, 0.8, 0.0), Point2::new(7.0, 1.0));
        assert_eq!(
            plan_route(&on_wall, &robot, &params),
            Err(PlanError::StartBlocked { x_m: 4.0, y_m: 0.8 })
        );
        let goal_on_wall = with(Pose::new(1.0, 1.0, 0.0), Point2::new(8.0, 2.0));
        assert_eq!(
            plan_route(&goal_on_wall, &robot, &params),
            Err(PlanError::GoalBlocked { x_m: 8.0, y_m: 2.0 })
        );
        let mut closed_walls = base.walls.clone();
        closed_walls.push(Segment::new(4.0, 1.5, 4.0, 2.5));
        let closed =
            World::new("closed", closed_walls, base.start, base.goal).expect("valid world");
        assert_eq!(
            plan_route(&closed, &robot, &params),
            Err(PlanError::NoRoute)
        );
    }

    #[test]
    fn a_start_near_a_wall_snaps_to_the_nearest_free_cell() {
        let base = two_rooms();
        // 0.2 m from the south wall: not free (under 0.29 m) but within 0.19 m of
        // free cells at clearance 0.35 m (centre y = 0.35).
        let world = World::new(
            "near wall",
            base.walls.clone(),
            Pose::new(1.0, 0.2, 0.0),
            base.goal,
        )
        .expect("valid world");
        let route = plan_route(&world, &RobotParams::default(), &TeacherParams::default())
            .expect("route exists");
        assert_eq!(route.waypoints.first(), Some(&Point2::new(1.0, 0.2)));
    }

    #[test]
    fn rejects_a_bad_cell_size_and_a_huge_grid() {
        let world = two_rooms();
        let robot = RobotParams::default();
        let zero = TeacherParams {
            planning_cell_m: 0.0,
            ..TeacherParams::default()
        };
        assert_eq!(
            plan_route(&world, &robot, &zero),
            Err(PlanError::BadCellSize { cell_m: 0.0 })
        );
        let tiny = TeacherParams {
            planning_cell_m: 0.001,
            ..TeacherParams::default()
        };
        // 8 x 4 m at 1 mm: 8000 x 4000 cells.
        assert_eq!(
            plan_route(&world, &robot, &tiny),
            Err(PlanError::GridTooLarge {
                n_cells: 32_000_000,
                max_cells: MAX_PLANNING_CELLS
            })
        );
    }

    #[test]
    fn cost_factor_grows_linearly_below_the_preferred_clearance() {
        assert_eq!(clearance_cost_factor(0.8, 0.6, 4.0), 1.0);
        assert!((clearance_cost_factor(0.3, 0.6, 4.0) - 3.0).abs() < 1e-6);
        assert!((clearance_cost_factor(0.0, 0.6, 4.0) - 5.0).abs() < 1e-6);
    }
}
