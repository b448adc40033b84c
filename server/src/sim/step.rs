//! One fixed control step: move the robot, detect collision, read the sensors.

use nalgebra::{Isometry2, Vector2};
use parry2d::query;
use parry2d::shape::Cuboid;
use rand::Rng;

use super::laser::{scan_laser, LaserParams};
use super::robot::{integrate_motion, Pose, RobotParams, RobotState, Velocity};
use super::sonar::{scan_sonar, SonarParams};
use super::world::World;

/// Everything about the simulation that a caller may tune.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimParams {
    /// The robot's body.
    pub robot: RobotParams,
    /// The frontal laser.
    pub laser: LaserParams,
    /// The rear sonar ring.
    pub sonar: SonarParams,
    /// Simulated seconds per control step.
    pub control_step_s: f32,
    /// Collision checks per control step; enough that a step cannot jump a wall.
    pub motion_substeps: usize,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            robot: RobotParams::default(),
            laser: LaserParams::default(),
            sonar: SonarParams::default(),
            control_step_s: 0.25,
            motion_substeps: 4,
        }
    }
}

/// What happened during one control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// The footprint touched a wall during this step; the robot stopped there.
    pub collided: bool,
    /// The robot's centre is inside the goal region after the step.
    pub reached_goal: bool,
    /// Distance from the footprint to the nearest wall after the step, metres.
    pub clearance_m: f32,
    /// Distance driven during the step, metres.
    pub travelled_m: f32,
}

/// The robot's footprint as a parry shape.
fn footprint(robot: &RobotParams) -> Cuboid {
    Cuboid::new(Vector2::new(0.5 * robot.length_m, 0.5 * robot.width_m))
}

/// Whether the footprint at `pose` touches a wall. A cheap point-distance test
/// rules out most poses before the exact box-versus-walls test.
pub fn footprint_collides(robot: &RobotParams, world: &World, pose: &Pose) -> bool {
    if world.distance_to_walls_m(pose.position()) > robot.circumradius_m() {
        return false;
    }
    query::intersection_test(
        &pose.isometry(),
        &footprint(robot),
        &Isometry2::identity(),
        world.walls_shape(),
    )
    .unwrap_or(true)
}

/// Distance from the footprint at `pose` to the nearest wall, metres (0 when touching).
pub fn footprint_clearance_m(robot: &RobotParams, world: &World, pose: &Pose) -> f32 {
    query::distance(
        &pose.isometry(),
        &footprint(robot),
        &Isometry2::identity(),
        world.walls_shape(),
    )
    .unwrap_or(0.0)
}

/// Drives `command` (clamped to the robot's limits) for one control step.
/// A collision stops the robot at its last free sub-step and marks it collided;
/// a collided robot does not move again.
pub fn step_robot(
    params: &SimParams,
    world: &World,
    robot: &mut RobotState,
    command: Velocity,
) -> StepReport {
    let mut travelled_m = 0.0;
    if !robot.collided {
        let command = params.robot.clamp(command);
        let substeps = params.motion_substeps.max(1);
        let dt_s = params.control_step_s / substeps as f32;
        for _ in 0..substeps {
            let next = integrate_motion(robot.pose, command, dt_s);
            if footprint_collides(&params.robot, world, &next) {
                robot.collided = true;
                break;
            }
            travelled_m += (next.position() - robot.pose.position()).norm();
            robot.pose = next;
        }
    }
    robot.odometer_m += travelled_m;
    StepReport {
        collided: robot.collided,
        reached_goal: world.goal.contains(robot.pose.position()),
        clearance_m: if robot.collided {
            0.0
        } else {
            footprint_clearance_m(&params.robot, world, &robot.pose)
        },
        travelled_m,
    }
}

/// One reading of every sensor.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorReadings {
    /// Laser ranges, metres, beam 0 on the right.
    pub laser_m: Vec<f32>,
    /// Rear sonar ranges, metres.
    pub sonar_m: Vec<f32>,
}

impl SensorReadings {
    /// Buffers sized for `params`.
    pub fn for_params(params: &SimParams) -> SensorReadings {
        SensorReadings {
            laser_m: vec![params.laser.max_range_m; params.laser.n_beams],
            sonar_m: vec![params.sonar.max_range_m; params.sonar.n_cones],
        }
    }
}

/// Reads the laser and sonar at `pose` into `readings`.
pub fn sense<R: Rng>(
    params: &SimParams,
    world: &World,
    pose: &Pose,
    readings: &mut SensorReadings,
    noise_rng: Option<&mut R>,
) {
    scan_laser(&params.laser, world, pose, &mut readings.laser_m, noise_rng);
    scan_sonar(&params.sonar, world, pose, &mut readings.sonar_m);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corridor() -> World {
        // A corridor 2 m wide along x, closed at x = 5.
        crate::sim::world::test_corridor(-3.0, false)
    }

    #[test]
    fn driving_into_the_end_wall_collides_and_stops() {
        let world = corridor();
        let params = SimParams::default();
        let mut robot = RobotState::at(Pose::new(4.5, 0.0, 0.0));
        let forward = Velocity {
            linear_m_s: 0.5,
            angular_rad_s: 0.0,
        };
        let mut collided_at = None;
        for step_idx in 0..10 {
            let report = step_robot(&params, &world, &mut robot, forward);
            if report.collided {
                collided_at = Some(step_idx);
                break;
            }
        }
        // The front of the footprint (0.22 m ahead of the centre) meets x = 5 after
        // 0.28 m of travel: the third step of 0.125 m.
        assert_eq!(collided_at, Some(2));
        assert!(robot.pose.x_m + 0.22 <= 5.0 + 1e-4);
        let before = robot.pose;
        step_robot(&params, &world, &mut robot, forward);
        assert_eq!(robot.pose, before, "a collided robot does not move");
    }

    #[test]
    fn clearance_in_the_middle_of_the_corridor_is_to_the_side_walls() {
        let world = corridor();
        let params = SimParams::default();
        let mut robot = RobotState::at(Pose::new(0.0, 0.0, 0.0));
        let report = step_robot(&params, &world, &mut robot, Velocity::default());
        // Half width 0.19 m of a 2 m corridor: 1 - 0.19 = 0.81 m.
        assert!(
            (report.clearance_m - 0.81).abs() < 1e-4,
            "{}",
            report.clearance_m
        );
        assert!(!report.collided && !report.reached_goal);
    }

    #[test]
    fn reaching_the_goal_is_reported() {
        let world = corridor();
        let params = SimParams::default();
        let mut robot = RobotState::at(Pose::new(-2.6, 0.0, std::f32::consts::PI));
        let report = step_robot(
            &params,
            &world,
            &mut robot,
            Velocity {
                linear_m_s: 0.5,
                angular_rad_s: 0.0,
            },
        );
        assert!(report.reached_goal);
        assert!((report.travelled_m - 0.125).abs() < 1e-4);
    }
}
