//! The frontal laser range finder (a SICK LMS200 as Player/Stage models it).

use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::robot::Pose;
use super::world::World;

/// Beam layout and range of the laser.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaserParams {
    /// Number of range readings per scan.
    pub n_beams: usize,
    /// Field of view, radians, centred on the heading.
    pub fov_rad: f32,
    /// Longest range reported; beams that hit nothing report this.
    pub max_range_m: f32,
    /// How far ahead of the robot's centre the laser sits, metres.
    pub mount_offset_m: f32,
    /// Standard deviation of Gaussian range noise, metres (0 for none).
    pub noise_std_m: f32,
}

impl Default for LaserParams {
    fn default() -> Self {
        // SICK LMS200 preset: 180 beams over 180 degrees, 8 m.
        LaserParams {
            n_beams: 180,
            fov_rad: std::f32::consts::PI,
            max_range_m: 8.0,
            mount_offset_m: 0.15,
            noise_std_m: 0.0,
        }
    }
}

impl LaserParams {
    /// Angle of beam `beam_idx` relative to the heading: beam 0 points to the
    /// robot's right, the last beam to its left, each at the centre of its slice.
    pub fn beam_angle_rad(&self, beam_idx: usize) -> f32 {
        let slice = self.fov_rad / self.n_beams as f32;
        -0.5 * self.fov_rad + (beam_idx as f32 + 0.5) * slice
    }
}

/// Fills `ranges_m` (length `n_beams`) with one scan from `pose`; with a
/// generator and a noise level, adds clipped Gaussian noise to each reading.
pub fn scan_laser<R: Rng>(
    params: &LaserParams,
    world: &World,
    pose: &Pose,
    ranges_m: &mut [f32],
    noise_rng: Option<&mut R>,
) {
    debug_assert_eq!(ranges_m.len(), params.n_beams);
    let (sin, cos) = pose.heading_rad.sin_cos();
    let origin = nalgebra::Point2::new(
        pose.x_m + params.mount_offset_m * cos,
        pose.y_m + params.mount_offset_m * sin,
    );
    for (beam_idx, range) in ranges_m.iter_mut().enumerate() {
        let angle = pose.heading_rad + params.beam_angle_rad(beam_idx);
        *range = world
            .cast_ray_m(origin, angle, params.max_range_m)
            .unwrap_or(params.max_range_m);
    }
    if let Some(rng) = noise_rng {
        if params.noise_std_m > 0.0 {
            if let Ok(noise) = Normal::new(0.0f32, params.noise_std_m) {
                for range in ranges_m.iter_mut() {
                    *range = (*range + noise.sample(rng)).clamp(0.0, params.max_range_m);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::world::{Goal, Segment};
    use nalgebra::Point2;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn beams_span_the_field_of_view_symmetrically() {
        let params = LaserParams::default();
        let first = params.beam_angle_rad(0).to_degrees();
        let last = params.beam_angle_rad(179).to_degrees();
        assert!((first + 89.5).abs() < 1e-4 && (last - 89.5).abs() < 1e-4);
    }

    #[test]
    fn wall_ahead_reads_its_distance_minus_mount_offset() {
        // A wall 3 m ahead of the robot's centre, across the whole view.
        let world = World::new(
            "wall",
            vec![Segment::new(3.0, -50.0, 3.0, 50.0)],
            Pose::new(0.0, 0.0, 0.0),
            Goal {
                center: Point2::new(-1.0, 0.0),
                radius_m: 0.5,
            },
        )
        .expect("valid world");
        let params = LaserParams::default();
        let mut ranges = vec![0.0; params.n_beams];
        scan_laser::<ChaCha8Rng>(
            &params,
            &world,
            &Pose::new(0.0, 0.0, 0.0),
            &mut ranges,
            None,
        );
        // The two central beams sit at +-0.5 degrees: 2.85 / cos(0.5 deg).
        let expected_centre = 2.85 / 0.5f32.to_radians().cos();
        assert!(
            (ranges[90] - expected_centre).abs() < 1e-3,
            "{}",
            ranges[90]
        );
        // Beam 30 is at -59.5 degrees: 2.85 / cos(59.5 deg) = 5.62 m, within range.
        let expected_side = 2.85 / 59.5f32.to_radians().cos();
        assert!((ranges[30] - expected_side).abs() < 1e-2, "{}", ranges[30]);
        // Near-sideways beams run past 8 m and report the maximum.
        assert_eq!(ranges[0], 8.0);
        assert_eq!(ranges[179], 8.0);
    }
}
