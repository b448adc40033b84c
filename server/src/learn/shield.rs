//! A shield for random actions (not in the paper; an option): when the robot
//! acts at random (a new state, exploration, Q-values too alike to rank, or
//! two opposite best actions), it draws only among the actions its own
//! sensors show cannot touch a wall within a short horizon. Chosen and
//! commanded actions are never changed.
//!
//! Why: learning alone, most episodes end in a collision long before the
//! robot has seen the way out of its start room, many of them from random
//! actions: driving into a wall a metre ahead, or reversing into one the
//! laser cannot see. Shielded exploration (Alshiekh et al. 2018) removes the
//! moves any robot could tell are unsafe without changing what is learned
//! from the moves it does make.
//!
//! Invariant: pure; a function of the sensor readings and the robot's body.

use super::action::{Action, ActionVelocities, N_ACTIONS};
use crate::sim::step::SensorReadings;
use crate::sim::SimParams;

/// How far ahead the shield looks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShieldParams {
    /// Seconds of motion an action must be able to go on without touching a wall.
    pub horizon_s: f32,
    /// Clearance kept on top of the footprint, metres.
    pub margin_m: f32,
    /// Also replace a chosen (blended or greedy) action whose main component
    /// is unsafe by a safe random one.
    pub chosen_actions: bool,
}

impl Default for ShieldParams {
    fn default() -> Self {
        ShieldParams {
            horizon_s: 1.0,
            margin_m: 0.05,
            chosen_actions: false,
        }
    }
}

/// Which of the four actions the readings show to be safe for the horizon:
/// forward if no laser point lies in the strip the footprint sweeps driving
/// ahead; backward if every rear sonar cone is clear beyond the footprint's
/// back and the distance reversed; a turn in place if nothing seen lies
/// within the circle its corners sweep. Indexed by `Action::index`.
pub fn safe_actions(
    params: &ShieldParams,
    sim: &SimParams,
    velocities: &ActionVelocities,
    readings: &SensorReadings,
) -> [bool; N_ACTIONS] {
    let half_length = 0.5 * sim.robot.length_m;
    let half_width = 0.5 * sim.robot.width_m;
    let corner_radius = half_length.hypot(half_width) + params.margin_m;
    let ahead_m = half_length + velocities.forward_m_s * params.horizon_s + params.margin_m;
    let behind_m = half_length + velocities.backward_m_s * params.horizon_s + params.margin_m;
    let mut forward_clear = true;
    let mut turn_clear = true;
    // Beam directions by rotating the first one beam by beam: no trigonometry
    // per beam, as this runs at every decision.
    let (mut sin, mut cos) = sim.laser.beam_angle_rad(0).sin_cos();
    let slice = if readings.laser_m.len() > 1 {
        sim.laser.beam_angle_rad(1) - sim.laser.beam_angle_rad(0)
    } else {
        0.0
    };
    let (slice_sin, slice_cos) = slice.sin_cos();
    for &range in &readings.laser_m {
        // The reading as a point in the robot's frame (x ahead, y left).
        let x = sim.laser.mount_offset_m + range * cos;
        let y = range * sin;
        if x > 0.0 && x <= ahead_m && y.abs() <= half_width + params.margin_m {
            forward_clear = false;
        }
        if x * x + y * y <= corner_radius * corner_radius {
            turn_clear = false;
        }
        if !forward_clear && !turn_clear {
            break;
        }
        (sin, cos) = (
            sin * slice_cos + cos * slice_sin,
            cos * slice_cos - sin * slice_sin,
        );
    }
    let nearest_behind = readings
        .sonar_m
        .iter()
        .copied()
        .fold(f32::INFINITY, f32::min);
    let backward_clear = nearest_behind > behind_m;
    turn_clear &= nearest_behind > corner_radius;
    let mut safe = [false; N_ACTIONS];
    safe[Action::Forward.index()] = forward_clear;
    safe[Action::Backward.index()] = backward_clear;
    safe[Action::Left.index()] = turn_clear;
    safe[Action::Right.index()] = turn_clear;
    safe
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open_readings(sim: &SimParams) -> SensorReadings {
        SensorReadings::for_params(sim)
    }

    /// `safe_actions` with the default shield and velocities.
    fn safe_by_default(sim: &SimParams, readings: &SensorReadings) -> [bool; N_ACTIONS] {
        safe_actions(
            &ShieldParams::default(),
            sim,
            &ActionVelocities::default(),
            readings,
        )
    }

    #[test]
    fn in_the_open_every_action_is_safe() {
        let sim = SimParams::default();
        let readings = open_readings(&sim);
        let safe = safe_by_default(&sim, &readings);
        assert_eq!(safe, [true; N_ACTIONS]);
    }

    #[test]
    fn a_wall_half_a_metre_ahead_forbids_driving_on_but_not_turning() {
        // Footprint front at 0.22 m; one second at 0.5 m/s plus 5 cm of margin
        // needs 0.77 m clear ahead of the centre. The centre beams read
        // 0.5 - 0.15 (the laser sits 15 cm ahead): a wall 0.5 m from the centre.
        let sim = SimParams::default();
        let mut readings = open_readings(&sim);
        let centre = sim.laser.n_beams / 2;
        for beam in centre - 2..centre + 2 {
            readings.laser_m[beam] = 0.35;
        }
        let safe = safe_by_default(&sim, &readings);
        assert!(!safe[Action::Forward.index()]);
        assert!(safe[Action::Backward.index()]);
        // 0.5 m is beyond the corners' 0.29 + 0.05 m circle.
        assert!(safe[Action::Left.index()] && safe[Action::Right.index()]);
    }

    #[test]
    fn a_wall_close_behind_forbids_reversing_and_turning() {
        // Rear sonar 0.3 m: reversing needs 0.22 + 0.25 + 0.05 = 0.52 m, a
        // turn needs the 0.34 m circle of the corners.
        let sim = SimParams::default();
        let mut readings = open_readings(&sim);
        readings.sonar_m[3] = 0.3;
        let safe = safe_by_default(&sim, &readings);
        assert_eq!(safe, [true, false, false, false]);
    }

    #[test]
    fn beam_directions_by_rotation_match_the_laser_geometry() {
        // A single close reading on the last beam (pointing left): with the
        // rotated directions it must land beside the robot, not ahead of it,
        // and a reading on the centre beam ahead of it.
        let sim = SimParams::default();
        let last = sim.laser.n_beams - 1;
        let angle = sim.laser.beam_angle_rad(last);
        assert!((angle - 89.5f32.to_radians()).abs() < 1e-5);
        let mut readings = open_readings(&sim);
        readings.laser_m[last] = 0.3;
        let safe = safe_by_default(&sim, &readings);
        // 0.3 m to the left: inside the corners' circle, outside the strip.
        assert_eq!(safe, [true, true, false, false]);
    }

    #[test]
    fn a_wall_beside_the_robot_does_not_block_driving_ahead() {
        // A reading 0.4 m to the left (beam pointing left) is outside the
        // 0.19 + 0.05 m half-width strip.
        let sim = SimParams::default();
        let mut readings = open_readings(&sim);
        let last = sim.laser.n_beams - 1;
        readings.laser_m[last] = 0.4;
        let safe = safe_by_default(&sim, &readings);
        assert!(safe[Action::Forward.index()]);
    }
}
