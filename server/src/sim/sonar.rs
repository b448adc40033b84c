//! The rear sonar ring: eight 15-degree cones watching behind the robot.

use super::robot::Pose;
use super::world::World;

/// Layout and range of the rear sonar ring.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SonarParams {
    /// Number of transducers, side by side across the rear.
    pub n_cones: usize,
    /// Opening angle of each cone, radians.
    pub cone_width_rad: f32,
    /// Longest range reported, metres.
    pub max_range_m: f32,
    /// Rays cast per cone; a cone reports the nearest of them.
    pub rays_per_cone: usize,
}

impl Default for SonarParams {
    fn default() -> Self {
        SonarParams {
            n_cones: 8,
            cone_width_rad: 15f32.to_radians(),
            max_range_m: 5.0,
            rays_per_cone: 3,
        }
    }
}

/// Fills `ranges_m` (length `n_cones`) with the rear sonar readings from `pose`.
/// Cone 0 is at the robot's rear left, the last at its rear right.
pub fn scan_sonar(params: &SonarParams, world: &World, pose: &Pose, ranges_m: &mut [f32]) {
    debug_assert_eq!(ranges_m.len(), params.n_cones);
    let origin = pose.position();
    let rear = pose.heading_rad + std::f32::consts::PI;
    let half_span = 0.5 * params.cone_width_rad * params.n_cones as f32;
    for (cone_idx, range) in ranges_m.iter_mut().enumerate() {
        let cone_centre = rear - half_span + (cone_idx as f32 + 0.5) * params.cone_width_rad;
        let mut nearest = params.max_range_m;
        for ray_idx in 0..params.rays_per_cone {
            // Spread the rays evenly across the cone, edges included when there are several.
            let fraction = if params.rays_per_cone > 1 {
                ray_idx as f32 / (params.rays_per_cone - 1) as f32 - 0.5
            } else {
                0.0
            };
            let angle = cone_centre + fraction * params.cone_width_rad;
            if let Some(hit) = world.cast_ray_m(origin, angle, params.max_range_m) {
                nearest = nearest.min(hit);
            }
        }
        *range = nearest;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::world::{Goal, Segment};
    use nalgebra::Point2;

    #[test]
    fn wall_behind_is_seen_by_the_middle_cones() {
        let world = World::new(
            "wall",
            vec![Segment::new(-1.0, -50.0, -1.0, 50.0)],
            Pose::new(0.0, 0.0, 0.0),
            Goal {
                center: Point2::new(3.0, 0.0),
                radius_m: 0.5,
            },
        )
        .expect("valid world");
        let params = SonarParams::default();
        let mut ranges = vec![0.0; params.n_cones];
        scan_sonar(&params, &world, &Pose::new(0.0, 0.0, 0.0), &mut ranges);
        // The middle cones include the ray straight back at exactly 1 m.
        assert!((ranges[3] - 1.0).abs() < 1e-4 && (ranges[4] - 1.0).abs() < 1e-4);
        // The outer cones look 45-60 degrees off the rear axis: nearest ray at 45 deg -> 1/cos(45).
        assert!((ranges[0] - 2f32.sqrt()).abs() < 1e-3, "{}", ranges[0]);
    }
}
