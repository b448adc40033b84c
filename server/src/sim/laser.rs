//! The frontal laser range finder (a SICK LMS200 as Player/Stage models it).

use nalgebra::{Point2, Vector2};
use parry2d::bounding_volume::Aabb;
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

/// Where the laser sits: its origin on the floor for a robot at `pose`.
fn laser_origin(params: &LaserParams, pose: &Pose) -> Point2<f32> {
    let (sin, cos) = pose.heading_rad.sin_cos();
    Point2::new(
        pose.x_m + params.mount_offset_m * cos,
        pose.y_m + params.mount_offset_m * sin,
    )
}

/// Adds clipped Gaussian noise to each reading.
fn add_noise<R: Rng>(params: &LaserParams, ranges_m: &mut [f32], rng: &mut R) {
    if params.noise_std_m > 0.0 {
        if let Ok(noise) = Normal::new(0.0f32, params.noise_std_m) {
            for range in ranges_m.iter_mut() {
                *range = (*range + noise.sample(rng)).clamp(0.0, params.max_range_m);
            }
        }
    }
}

/// Distance along the ray `origin + t * direction` (unit direction) to the
/// segment `a`-`b`, if the ray meets it.
fn ray_segment_distance_m(
    origin: Point2<f32>,
    direction: Vector2<f32>,
    a: Point2<f32>,
    b: Point2<f32>,
) -> Option<f32> {
    let edge = b - a;
    let denom = direction.perp(&edge);
    if denom.abs() < 1e-12 {
        // Parallel: a ray grazing a wall along its length does not stop on it.
        return None;
    }
    let to_a = a - origin;
    let t = to_a.perp(&edge) / denom;
    let s = to_a.perp(&direction) / denom;
    (t >= 0.0 && (-1e-6..=1.0 + 1e-6).contains(&s)).then_some(t)
}

/// Fills `ranges_m` (length `n_beams`) with one scan from `pose`; with a
/// generator and a noise level, adds clipped Gaussian noise to each reading.
///
/// The walls' BVH gives the segments within range of the laser; each segment
/// is then tested only against the beams whose angles it spans, so a beam
/// meets two or three candidate walls instead of walking the tree 180 times.
/// [`scan_laser_by_ray_casts`] is the plain one-parry-ray-cast-per-beam form
/// it is tested against.
pub fn scan_laser<R: Rng>(
    params: &LaserParams,
    world: &World,
    pose: &Pose,
    ranges_m: &mut [f32],
    noise_rng: Option<&mut R>,
) {
    debug_assert_eq!(ranges_m.len(), params.n_beams);
    let n_beams = params.n_beams;
    let origin = laser_origin(params, pose);
    ranges_m.iter_mut().for_each(|r| *r = params.max_range_m);
    let reach = Vector2::new(params.max_range_m, params.max_range_m);
    let in_range = Aabb::new(origin - reach, origin + reach);
    let walls = world.walls_shape();
    let slice_rad = params.fov_rad / n_beams as f32;
    let half_fov = 0.5 * params.fov_rad;
    let heading = pose.heading_rad;
    let (sin_h, cos_h) = heading.sin_cos();
    // Into the laser's frame: x along the heading.
    let to_local = |p: Point2<f32>| {
        let d = p - origin;
        Vector2::new(cos_h * d.x + sin_h * d.y, -sin_h * d.x + cos_h * d.y)
    };
    for segment_idx in walls.bvh().intersect_aabb(&in_range) {
        let segment = walls.segment(segment_idx);
        let a_local = to_local(segment.a);
        let b_local = to_local(segment.b);
        let angle_a = a_local.y.atan2(a_local.x);
        let span = super::robot::wrap_angle_rad(b_local.y.atan2(b_local.x) - angle_a);
        let (low, high) = if span >= 0.0 {
            (angle_a, angle_a + span)
        } else {
            (angle_a + span, angle_a)
        };
        // The span may run past +-pi; its shifted copies catch the part that wraps.
        let touches_origin = a_local.perp(&b_local).abs() < 1e-9 && a_local.dot(&b_local) <= 0.0;
        let spans: [(f32, f32); 3] = if touches_origin {
            [(-half_fov, half_fov), (1.0, 0.0), (1.0, 0.0)]
        } else {
            let tau = std::f32::consts::TAU;
            [
                (low, high),
                (low - tau, high - tau),
                (low + tau, high + tau),
            ]
        };
        for (lo, hi) in spans {
            let lo = lo.max(-half_fov);
            let hi = hi.min(half_fov);
            if lo > hi {
                continue;
            }
            // Beam i points at -half_fov + (i + 0.5) * slice. One beam of margin on
            // each side: a beam through a segment's very end point must not be
            // lost to rounding, and the exact test below rejects any extra.
            let first = (((lo + half_fov) / slice_rad - 0.5).ceil() - 1.0).max(0.0) as usize;
            let last = (((hi + half_fov) / slice_rad - 0.5).floor() as isize + 1)
                .min(n_beams as isize - 1);
            if last < first as isize {
                continue;
            }
            for (beam_idx, range) in ranges_m
                .iter_mut()
                .enumerate()
                .take(last as usize + 1)
                .skip(first)
            {
                let angle = heading + params.beam_angle_rad(beam_idx);
                let direction = Vector2::new(angle.cos(), angle.sin());
                if let Some(t) = ray_segment_distance_m(origin, direction, segment.a, segment.b) {
                    *range = range.min(t);
                }
            }
        }
    }
    if let Some(rng) = noise_rng {
        add_noise(params, ranges_m, rng);
    }
}

/// The same scan as [`scan_laser`], one parry ray cast against the walls' BVH
/// per beam: simpler, slower, and the reference the fast form is checked against.
pub fn scan_laser_by_ray_casts<R: Rng>(
    params: &LaserParams,
    world: &World,
    pose: &Pose,
    ranges_m: &mut [f32],
    noise_rng: Option<&mut R>,
) {
    debug_assert_eq!(ranges_m.len(), params.n_beams);
    let origin = laser_origin(params, pose);
    for (beam_idx, range) in ranges_m.iter_mut().enumerate() {
        let angle = pose.heading_rad + params.beam_angle_rad(beam_idx);
        *range = world
            .cast_ray_m(origin, angle, params.max_range_m)
            .unwrap_or(params.max_range_m);
    }
    if let Some(rng) = noise_rng {
        add_noise(params, ranges_m, rng);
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

    #[test]
    fn fast_scan_matches_one_ray_cast_per_beam_on_every_builtin_world() {
        use rand::{Rng, SeedableRng};
        let params = LaserParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut fast = vec![0.0; params.n_beams];
        let mut reference = vec![0.0; params.n_beams];
        for name in crate::worlds::BUILTIN_WORLD_NAMES {
            let world = crate::worlds::builtin_world(name).expect("built-in world");
            let (lo, hi) = (world.bounds_min, world.bounds_max);
            for _ in 0..300 {
                let pose = Pose::new(
                    rng.random_range(lo.x..hi.x),
                    rng.random_range(lo.y..hi.y),
                    rng.random_range(-3.2f32..3.2),
                );
                // Only poses a robot can stand in: its footprint clear of the walls.
                // Both forms compute in f32 by different formulas: they agree to
                // millimetres, well under the laser's centimetre of noise.
                // Also skip lasers within 10 cm of a wall, where a beam can graze a
                // corner and the two f32 formulas may pick different sides of it.
                let robot = crate::sim::RobotParams::default();
                if crate::sim::step::footprint_collides(&robot, &world, &pose)
                    || world.distance_to_walls_m(laser_origin(&params, &pose)) < 0.1
                {
                    continue;
                }
                scan_laser::<ChaCha8Rng>(&params, &world, &pose, &mut fast, None);
                scan_laser_by_ray_casts::<ChaCha8Rng>(&params, &world, &pose, &mut reference, None);
                for beam_idx in 0..params.n_beams {
                    assert!(
                        (fast[beam_idx] - reference[beam_idx]).abs() < 1e-2,
                        "{name} {pose:?} beam {beam_idx}: {} vs {}",
                        fast[beam_idx],
                        reference[beam_idx]
                    );
                }
            }
        }
    }
}
