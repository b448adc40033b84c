//! The Pioneer 2-DX: its pose, footprint, speed limits and differential-drive motion.

use nalgebra::{Isometry2, Point2, Vector2};

/// Position and heading on the floor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// x, metres (right).
    pub x_m: f32,
    /// y, metres (up).
    pub y_m: f32,
    /// Heading, radians counter-clockwise from +x.
    pub heading_rad: f32,
}

impl Pose {
    /// A pose from metres and radians.
    pub fn new(x_m: f32, y_m: f32, heading_rad: f32) -> Pose {
        Pose {
            x_m,
            y_m,
            heading_rad,
        }
    }

    /// The position as a point.
    pub fn position(&self) -> Point2<f32> {
        Point2::new(self.x_m, self.y_m)
    }

    /// The pose as an isometry, for parry queries.
    pub fn isometry(&self) -> Isometry2<f32> {
        Isometry2::new(Vector2::new(self.x_m, self.y_m), self.heading_rad)
    }
}

/// A velocity command for a differential-drive base.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Velocity {
    /// Forward speed, m/s (negative is backward).
    pub linear_m_s: f32,
    /// Turn rate, rad/s (positive is to the left).
    pub angular_rad_s: f32,
}

/// The robot's body: footprint and speed limits (Pioneer 2-DX defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotParams {
    /// Footprint length along the heading, metres.
    pub length_m: f32,
    /// Footprint width across the heading, metres.
    pub width_m: f32,
    /// Largest forward or backward speed, m/s.
    pub max_linear_m_s: f32,
    /// Largest turn rate, rad/s.
    pub max_angular_rad_s: f32,
}

impl Default for RobotParams {
    fn default() -> Self {
        // Pioneer 2-DX as in Player/Stage's pioneer.inc: 44 x 38 cm, 0.5 m/s, 90 deg/s.
        RobotParams {
            length_m: 0.44,
            width_m: 0.38,
            max_linear_m_s: 0.5,
            max_angular_rad_s: 90f32.to_radians(),
        }
    }
}

impl RobotParams {
    /// Clamps a command to the robot's speed limits.
    pub fn clamp(&self, command: Velocity) -> Velocity {
        Velocity {
            linear_m_s: command
                .linear_m_s
                .clamp(-self.max_linear_m_s, self.max_linear_m_s),
            angular_rad_s: command
                .angular_rad_s
                .clamp(-self.max_angular_rad_s, self.max_angular_rad_s),
        }
    }

    /// Radius of the circle that encloses the footprint.
    pub fn circumradius_m(&self) -> f32 {
        0.5 * (self.length_m * self.length_m + self.width_m * self.width_m).sqrt()
    }
}

/// What changes about the robot as it moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotState {
    /// Current pose.
    pub pose: Pose,
    /// Set once the footprint touches a wall; the robot no longer moves.
    pub collided: bool,
    /// Distance driven so far, metres.
    pub odometer_m: f32,
}

impl RobotState {
    /// A robot standing at `pose`.
    pub fn at(pose: Pose) -> RobotState {
        RobotState {
            pose,
            collided: false,
            odometer_m: 0.0,
        }
    }
}

/// Exact unicycle motion: the pose after driving `velocity` for `dt_s` seconds
/// (a straight line, or an arc of radius v/w when turning).
pub fn integrate_motion(pose: Pose, velocity: Velocity, dt_s: f32) -> Pose {
    let v = velocity.linear_m_s;
    let w = velocity.angular_rad_s;
    let theta = pose.heading_rad;
    let (x, y) = if w.abs() < 1e-6 {
        (
            pose.x_m + v * dt_s * theta.cos(),
            pose.y_m + v * dt_s * theta.sin(),
        )
    } else {
        let radius = v / w;
        let theta_next = theta + w * dt_s;
        (
            pose.x_m + radius * (theta_next.sin() - theta.sin()),
            pose.y_m - radius * (theta_next.cos() - theta.cos()),
        )
    };
    Pose {
        x_m: x,
        y_m: y,
        heading_rad: wrap_angle_rad(theta + w * dt_s),
    }
}

/// Wraps an angle into (-pi, pi].
pub fn wrap_angle_rad(angle_rad: f32) -> f32 {
    let two_pi = std::f32::consts::TAU;
    let mut a = angle_rad % two_pi;
    if a <= -std::f32::consts::PI {
        a += two_pi;
    } else if a > std::f32::consts::PI {
        a -= two_pi;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::{FRAC_PI_2, PI};

    #[test]
    fn straight_motion_moves_along_heading() {
        let pose = integrate_motion(
            Pose::new(1.0, 2.0, FRAC_PI_2),
            Velocity {
                linear_m_s: 0.5,
                angular_rad_s: 0.0,
            },
            2.0,
        );
        assert!((pose.x_m - 1.0).abs() < 1e-6 && (pose.y_m - 3.0).abs() < 1e-6);
    }

    #[test]
    fn quarter_arc_ends_at_radius_offset() {
        // v = 0.5 m/s, w = 90 deg/s for 1 s: a quarter circle of radius 1/pi.
        let pose = integrate_motion(
            Pose::new(0.0, 0.0, 0.0),
            Velocity {
                linear_m_s: 0.5,
                angular_rad_s: FRAC_PI_2,
            },
            1.0,
        );
        let radius = 0.5 / FRAC_PI_2;
        assert!((pose.x_m - radius).abs() < 1e-5);
        assert!((pose.y_m - radius).abs() < 1e-5);
        assert!((pose.heading_rad - FRAC_PI_2).abs() < 1e-6);
    }

    #[test]
    fn wrap_angle_stays_in_half_open_range() {
        assert!((wrap_angle_rad(3.0 * PI) - PI).abs() < 1e-5);
        assert!((wrap_angle_rad(-FRAC_PI_2 - 2.0 * PI) + FRAC_PI_2).abs() < 1e-5);
    }

    #[test]
    fn clamp_respects_pioneer_limits() {
        let params = RobotParams::default();
        let v = params.clamp(Velocity {
            linear_m_s: 3.0,
            angular_rad_s: -10.0,
        });
        assert_eq!(v.linear_m_s, 0.5);
        assert!((v.angular_rad_s + FRAC_PI_2).abs() < 1e-6);
    }
}
