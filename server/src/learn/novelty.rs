//! Novelty-directed random actions (not in the paper; an option): when the
//! robot acts at random, it prefers the action that heads where its odometry
//! says it has been least (counter-based exploration, Thrun 1992).
//!
//! Why: learning alone, a uniformly random action in a perceptual state
//! explores by a random walk. The states are views, not places: the start
//! room's corners look like the corridor's, so no count over states can
//! tell the robot it has already been somewhere. The robot's own odometry
//! can: it counts how often it has stood in each cell of a coarse grid,
//! over all its episodes, and a random draw goes to the least visited
//! direction. Episodes restart at the start, so the start room fills up
//! with visits first and the draws push outward, through the doorways.
//!
//! Only draws change: blends of the two best actions and commanded actions
//! are untouched, and nothing here enters the Q-values.
//!
//! Invariant: pure; the counts depend only on the poses given to
//! [`VisitMap::visit`].

use std::collections::HashMap;

use super::action::{Action, N_ACTIONS};
use crate::sim::robot::wrap_angle_rad;
use crate::sim::step::SensorReadings;
use crate::sim::{Pose, SimParams};

/// The grid and how far ahead an action is judged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoveltyParams {
    /// Side of a grid cell, metres.
    pub cell_m: f32,
    /// How far from the robot the place an action heads for is taken,
    /// metres, unless a wall is nearer in that direction.
    pub look_ahead_m: f32,
}

impl Default for NoveltyParams {
    fn default() -> Self {
        NoveltyParams {
            cell_m: 0.5,
            look_ahead_m: 1.5,
        }
    }
}

/// How often the robot has stood in each cell, over its whole life, and
/// the direction it is heading for while exploring.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VisitMap {
    counts: HashMap<(i32, i32), u32>,
    target: Option<ExplorationTarget>,
}

/// A direction of the world the robot committed to while exploring.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ExplorationTarget {
    world_rad: f32,
    chosen_at: (f32, f32),
    decisions: u32,
}

/// Directions of the world that are compared.
const N_DIRECTIONS: usize = 8;

/// Decisions after which a target that was not reached is given up.
const MAX_TARGET_DECISIONS: u32 = 24;

impl VisitMap {
    fn cell(params: &NoveltyParams, x_m: f32, y_m: f32) -> (i32, i32) {
        (
            (x_m / params.cell_m).floor() as i32,
            (y_m / params.cell_m).floor() as i32,
        )
    }

    /// Counts one control step spent at `pose`.
    pub fn visit(&mut self, params: &NoveltyParams, pose: &Pose) {
        let cell = Self::cell(params, pose.x_m, pose.y_m);
        let count = self.counts.entry(cell).or_insert(0);
        *count = count.saturating_add(1);
    }

    /// Control steps spent in the cell holding (x, y).
    pub fn count_at(&self, params: &NoveltyParams, x_m: f32, y_m: f32) -> u32 {
        self.counts
            .get(&Self::cell(params, x_m, y_m))
            .copied()
            .unwrap_or(0)
    }

    /// Cells visited at least once.
    pub fn visited_cells(&self) -> usize {
        self.counts.len()
    }

    /// Forgets the direction being explored (a new episode starts elsewhere).
    pub fn forget_target(&mut self) {
        self.target = None;
    }

    /// The action that takes the robot toward the least visited place in
    /// view, or `None` when no place in view is open. The places compared lie
    /// in the fixed directions of the world (east, north-east, ...) that the
    /// laser sees, `look_ahead_m` away or just short of the wall there; a
    /// place less than half that away is up against a wall and not compared.
    /// Once chosen, a direction is kept until the robot has gone the
    /// look-ahead from where it chose it, the direction closes, or
    /// `MAX_TARGET_DECISIONS` pass: choosing afresh at every decision would
    /// make it turn back and forth, as turning changes which places are in view.
    pub fn exploring_action(
        &mut self,
        params: &NoveltyParams,
        sim: &SimParams,
        pose: &Pose,
        readings: &SensorReadings,
    ) -> Option<Action> {
        let half_length = 0.5 * sim.robot.length_m;
        let n_beams = readings.laser_m.len();
        if n_beams < 2 {
            return None;
        }
        let first = sim.laser.beam_angle_rad(0);
        let last = sim.laser.beam_angle_rad(n_beams - 1);
        // Open distance toward a direction relative to the heading, if the
        // laser sees it.
        let open_m = |relative_rad: f32| -> Option<f32> {
            // The edge beams stand for the half a degree beyond them.
            let slack = 0.5 * (last - first) / (n_beams - 1) as f32 + 1e-3;
            if relative_rad < first - slack || relative_rad > last + slack {
                return None;
            }
            let fraction = (relative_rad - first) / (last - first);
            let beam = (fraction * (n_beams - 1) as f32)
                .round()
                .clamp(0.0, (n_beams - 1) as f32) as usize;
            let distance = params
                .look_ahead_m
                .min(sim.laser.mount_offset_m + readings.laser_m[beam] - half_length);
            (distance >= 0.5 * params.look_ahead_m).then_some(distance)
        };
        if let Some(target) = self.target {
            let moved = (pose.x_m - target.chosen_at.0).hypot(pose.y_m - target.chosen_at.1);
            let relative_rad = wrap_angle_rad(target.world_rad - pose.heading_rad);
            let in_view = relative_rad.abs() <= std::f32::consts::FRAC_PI_2;
            let closed = in_view && open_m(relative_rad).is_none();
            if moved >= params.look_ahead_m || closed || target.decisions >= MAX_TARGET_DECISIONS {
                self.target = None;
            }
        }
        if self.target.is_none() {
            let mut best: Option<(u32, f32, f32)> = None;
            for direction in 0..N_DIRECTIONS {
                let world_rad = direction as f32 * std::f32::consts::TAU / N_DIRECTIONS as f32;
                let relative_rad = wrap_angle_rad(world_rad - pose.heading_rad);
                let Some(distance) = open_m(relative_rad) else {
                    continue;
                };
                let (sin, cos) = world_rad.sin_cos();
                let count =
                    self.count_at(params, pose.x_m + distance * cos, pose.y_m + distance * sin);
                let better = best.is_none_or(|(least, _, least_relative)| {
                    count < least || (count == least && relative_rad.abs() < least_relative.abs())
                });
                if better {
                    best = Some((count, world_rad, relative_rad));
                }
            }
            let (_, world_rad, _) = best?;
            self.target = Some(ExplorationTarget {
                world_rad,
                chosen_at: (pose.x_m, pose.y_m),
                decisions: 0,
            });
        }
        let target = self.target.as_mut()?;
        target.decisions += 1;
        let relative_rad = wrap_angle_rad(target.world_rad - pose.heading_rad);
        // Within half a sector of the heading, driving on gets there.
        let half_sector = 0.5 * std::f32::consts::TAU / N_DIRECTIONS as f32;
        Some(if relative_rad.abs() < half_sector {
            Action::Forward
        } else if relative_rad > 0.0 {
            Action::Left
        } else {
            Action::Right
        })
    }
}

/// `allowed` narrowed to the exploring action, if there is one and it is allowed.
pub fn prefer_exploring_action(
    exploring: Option<Action>,
    allowed: [bool; N_ACTIONS],
) -> [bool; N_ACTIONS] {
    match exploring {
        Some(action) if allowed[action.index()] => {
            let mut preferred = [false; N_ACTIONS];
            preferred[action.index()] = true;
            preferred
        }
        _ => allowed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The centre of the cell at the origin.
    const C: f32 = 0.25;

    fn open_readings(sim: &SimParams) -> SensorReadings {
        SensorReadings::for_params(sim)
    }

    fn at(x_m: f32, y_m: f32, heading_deg: f32) -> Pose {
        Pose {
            x_m,
            y_m,
            heading_rad: heading_deg.to_radians(),
        }
    }

    /// Visits the cell holding (x, y) `times` times.
    fn visit_times(map: &mut VisitMap, params: &NoveltyParams, x_m: f32, y_m: f32, times: u32) {
        for _ in 0..times {
            map.visit(params, &at(x_m, y_m, 0.0));
        }
    }

    #[test]
    fn visits_are_counted_per_cell() {
        let params = NoveltyParams::default();
        let mut map = VisitMap::default();
        map.visit(&params, &at(0.1, 0.1, 0.0));
        map.visit(&params, &at(0.4, 0.2, 90.0));
        map.visit(&params, &at(-0.1, 0.1, 0.0));
        // Cells of 0.5 m: (0.1, 0.1) and (0.4, 0.2) share one, (-0.1, 0.1) is west of it.
        assert_eq!(map.count_at(&params, 0.25, 0.25), 2);
        assert_eq!(map.count_at(&params, -0.25, 0.25), 1);
        assert_eq!(map.count_at(&params, 3.0, 3.0), 0);
        assert_eq!(map.visited_cells(), 2);
    }

    #[test]
    fn the_robot_heads_for_the_least_visited_place_in_view_and_keeps_to_it() {
        let sim = SimParams::default();
        let params = NoveltyParams::default();
        let readings = open_readings(&sim);
        let mut map = VisitMap::default();
        // Facing east at the centre of a cell (so that no place compared
        // lies on a cell's border), the laser sees east, north-east,
        // south-east, north and south. The places 1.5 m east, north-east,
        // south-east and south are well visited; north is not.
        let d = params.look_ahead_m;
        let diagonal = d * std::f32::consts::FRAC_1_SQRT_2;
        visit_times(&mut map, &params, C + d, C, 9);
        visit_times(&mut map, &params, C + diagonal, C + diagonal, 9);
        visit_times(&mut map, &params, C + diagonal, C - diagonal, 9);
        visit_times(&mut map, &params, C, C - d, 9);
        let pose = at(C, C, 0.0);
        assert_eq!(
            map.exploring_action(&params, &sim, &pose, &readings),
            Some(Action::Left)
        );
        // It keeps to north once chosen: even when north has since filled
        // with visits and north-west (unvisited, in view once turned) would
        // win afresh, facing north it drives on instead of turning again.
        visit_times(&mut map, &params, C, C + d, 20);
        assert_eq!(
            map.exploring_action(&params, &sim, &at(C, C, 85.0), &readings),
            Some(Action::Forward)
        );
        // Forgetting the target, it chooses afresh: north-west, a left turn.
        map.forget_target();
        assert_eq!(
            map.exploring_action(&params, &sim, &at(C, C, 85.0), &readings),
            Some(Action::Left)
        );
    }

    #[test]
    fn a_place_up_against_a_wall_is_not_a_place_to_head_for() {
        let sim = SimParams::default();
        let params = NoveltyParams::default();
        let mut readings = open_readings(&sim);
        let mut map = VisitMap::default();
        // Ahead (east) is well visited; to the left a wall 0.6 m away closes
        // north and north-east (beams from 30 degrees up read 0.45 m).
        visit_times(&mut map, &params, C + params.look_ahead_m, C, 9);
        for beam in 0..sim.laser.n_beams {
            if sim.laser.beam_angle_rad(beam) > 30f32.to_radians() {
                readings.laser_m[beam] = 0.45;
            }
        }
        let pose = at(C, C, 0.0);
        // South-east and south are unvisited and open: the smaller turn wins.
        assert_eq!(
            map.exploring_action(&params, &sim, &pose, &readings),
            Some(Action::Right)
        );
    }

    #[test]
    fn nothing_open_in_view_gives_no_preference() {
        let sim = SimParams::default();
        let params = NoveltyParams::default();
        let mut readings = open_readings(&sim);
        readings.laser_m.iter_mut().for_each(|range| *range = 0.3);
        let mut map = VisitMap::default();
        assert_eq!(
            map.exploring_action(&params, &sim, &at(0.0, 0.0, 0.0), &readings),
            None
        );
    }

    #[test]
    fn the_exploring_action_narrows_the_allowed_ones_only_if_allowed() {
        let all = [true; N_ACTIONS];
        assert_eq!(
            prefer_exploring_action(Some(Action::Left), all),
            [false, false, true, false]
        );
        let no_left = [true, true, false, true];
        assert_eq!(
            prefer_exploring_action(Some(Action::Left), no_left),
            no_left
        );
        assert_eq!(prefer_exploring_action(None, no_left), no_left);
    }
}
