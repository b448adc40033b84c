//! A grid of distances to the nearest wall, computed once per plan.

use nalgebra::{Point2, Vector2};

use crate::sim::World;

/// Distance from each cell centre to the nearest wall, up to a cap, over the
/// walls' bounding box. Cells are indexed row by row: `cell_idx = iy * n_x + ix`.
#[derive(Clone, Debug, PartialEq)]
pub struct ClearanceGrid {
    /// Lower-left corner of cell (0, 0), metres.
    origin: Point2<f32>,
    /// Side of a cell, metres.
    cell_m: f32,
    /// Cells along x.
    n_x: usize,
    /// Cells along y.
    n_y: usize,
    /// Distance from each cell centre to the nearest wall, at most `max_m`, metres.
    clearance_m: Vec<f32>,
}

impl ClearanceGrid {
    /// Measures, for every cell of side `cell_m` covering
    /// `world.bounds_min..world.bounds_max`, the distance from its centre to
    /// the nearest wall, up to `max_m`: a cell further than `max_m` from every
    /// wall holds `max_m`. The caller checks that `cell_m` is positive and the
    /// cell count reasonable (see [`ClearanceGrid::cell_counts`]).
    ///
    /// The cap is what makes this fast: planning never needs to know more than
    /// that a cell is comfortably clear, so each wall only visits the cells
    /// within `max_m` of it. A 30 x 20 m building takes about a millisecond
    /// even unoptimised, where asking the world's BVH about each of its 60,000
    /// cells took half a second in a debug build.
    pub fn measure(world: &World, cell_m: f32, max_m: f32) -> ClearanceGrid {
        let (n_x, n_y) = ClearanceGrid::cell_counts(world, cell_m);
        let origin = world.bounds_min;
        let mut clearance_m = vec![max_m; n_x * n_y];
        // The cells whose centres lie in [lo_m, hi_m] along one axis, if any.
        let cell_range = |lo_m: f32, hi_m: f32, n: usize| {
            let first = ((lo_m / cell_m) - 0.5).ceil().max(0.0);
            let last = ((hi_m / cell_m) - 0.5).floor().min((n - 1) as f32);
            (first <= last).then_some(first as usize..=last as usize)
        };
        for wall in &world.walls {
            let reach = Vector2::repeat(max_m);
            let lo = wall.a.inf(&wall.b) - reach - origin.coords;
            let hi = wall.a.sup(&wall.b) + reach - origin.coords;
            let (Some(columns), Some(rows)) =
                (cell_range(lo.x, hi.x, n_x), cell_range(lo.y, hi.y, n_y))
            else {
                continue;
            };
            for iy in rows {
                for ix in columns.clone() {
                    let centre = Point2::new(
                        origin.x + (ix as f32 + 0.5) * cell_m,
                        origin.y + (iy as f32 + 0.5) * cell_m,
                    );
                    let cell = &mut clearance_m[iy * n_x + ix];
                    *cell = cell.min(distance_to_segment_m(centre, wall.a, wall.b));
                }
            }
        }
        ClearanceGrid {
            origin,
            cell_m,
            n_x,
            n_y,
            clearance_m,
        }
    }

    /// Cells along x and y needed to cover the world's bounds with cells of
    /// side `cell_m` (at least one each way, so a world of one straight wall
    /// still has a grid).
    pub fn cell_counts(world: &World, cell_m: f32) -> (usize, usize) {
        let extent = world.bounds_max - world.bounds_min;
        let count = |extent_m: f32| ((extent_m / cell_m).ceil() as usize).max(1);
        (count(extent.x), count(extent.y))
    }

    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.clearance_m.len()
    }

    /// Cells along x.
    pub fn n_x(&self) -> usize {
        self.n_x
    }

    /// Cells along y.
    pub fn n_y(&self) -> usize {
        self.n_y
    }

    /// Side of a cell, metres.
    pub fn cell_m(&self) -> f32 {
        self.cell_m
    }

    /// Clearance at the centre of cell `cell_idx`, metres (0 outside the grid).
    pub fn clearance_m(&self, cell_idx: usize) -> f32 {
        self.clearance_m.get(cell_idx).copied().unwrap_or(0.0)
    }

    /// Column and row of cell `cell_idx`.
    pub fn cell_coords(&self, cell_idx: usize) -> (usize, usize) {
        (cell_idx % self.n_x, cell_idx / self.n_x)
    }

    /// Index of the cell at column `ix`, row `iy`, if inside the grid.
    pub fn cell_idx(&self, ix: i64, iy: i64) -> Option<usize> {
        let inside = ix >= 0 && iy >= 0 && (ix as usize) < self.n_x && (iy as usize) < self.n_y;
        inside.then(|| iy as usize * self.n_x + ix as usize)
    }

    /// Centre of cell `cell_idx`, metres.
    pub fn cell_centre(&self, cell_idx: usize) -> Point2<f32> {
        let (ix, iy) = self.cell_coords(cell_idx);
        Point2::new(
            self.origin.x + (ix as f32 + 0.5) * self.cell_m,
            self.origin.y + (iy as f32 + 0.5) * self.cell_m,
        )
    }

    /// Column and row (possibly outside the grid) of the cell containing `point`.
    pub fn coords_of(&self, point: Point2<f32>) -> (i64, i64) {
        (
            ((point.x - self.origin.x) / self.cell_m).floor() as i64,
            ((point.y - self.origin.y) / self.cell_m).floor() as i64,
        )
    }

    /// Clearance at any point, bilinearly interpolated between cell centres
    /// (clamped at the grid's edges), metres.
    ///
    /// Interpolation is exact where the nearest wall is one straight segment
    /// (clearance is then affine), errs low on the ridges between two walls
    /// (clearance is concave there) and high only by millimetres near a wall's
    /// end at the clearances a robot keeps, so it is a sound stand-in for the
    /// exact query when checking a shortcut.
    pub fn interpolated_m(&self, point: Point2<f32>) -> f32 {
        let u = (point.x - self.origin.x) / self.cell_m - 0.5;
        let v = (point.y - self.origin.y) / self.cell_m - 0.5;
        let (ix0, fx) = interpolation_cell(u, self.n_x);
        let (iy0, fy) = interpolation_cell(v, self.n_y);
        let ix1 = (ix0 + 1).min(self.n_x - 1);
        let iy1 = (iy0 + 1).min(self.n_y - 1);
        let at = |ix: usize, iy: usize| self.clearance_m[iy * self.n_x + ix];
        let bottom = at(ix0, iy0) * (1.0 - fx) + at(ix1, iy0) * fx;
        let top = at(ix0, iy1) * (1.0 - fx) + at(ix1, iy1) * fx;
        bottom * (1.0 - fy) + top * fy
    }
}

/// Distance from `point` to the segment `a -> b`, metres.
pub fn distance_to_segment_m(point: Point2<f32>, a: Point2<f32>, b: Point2<f32>) -> f32 {
    let along = b - a;
    let length_sq = along.norm_squared();
    if length_sq <= 0.0 {
        return (point - a).norm();
    }
    let fraction = ((point - a).dot(&along) / length_sq).clamp(0.0, 1.0);
    (point - (a + along * fraction)).norm()
}

/// The lower cell index and the fraction towards the next one for a
/// coordinate `u` measured in cells from the first cell centre, clamped to a
/// row of `n` cells.
fn interpolation_cell(u: f32, n: usize) -> (usize, f32) {
    if u.is_nan() || u <= 0.0 {
        return (0, 0.0);
    }
    let last = (n - 1) as f32;
    if u >= last {
        return (n - 1, 0.0);
    }
    let lower = u.floor();
    (lower as usize, u - lower)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Goal, Pose, Segment};

    fn two_walls() -> World {
        // Walls along y = 0 and y = 2, 4 m long: clearance is the distance to the
        // nearer one, 1 m on the midline.
        World::new(
            "two walls",
            vec![
                Segment::new(0.0, 0.0, 4.0, 0.0),
                Segment::new(0.0, 2.0, 4.0, 2.0),
            ],
            Pose::new(1.0, 1.0, 0.0),
            Goal {
                center: Point2::new(3.0, 1.0),
                radius_m: 0.5,
            },
        )
        .expect("valid world")
    }

    #[test]
    fn grid_covers_the_bounds_with_centred_cells() {
        let grid = ClearanceGrid::measure(&two_walls(), 0.5, 5.0);
        assert_eq!((grid.n_x(), grid.n_y()), (8, 4));
        // Cell (1, 1): centre (0.75, 0.75), 0.75 m from the lower wall.
        let cell_idx = grid.cell_idx(1, 1).expect("inside");
        assert_eq!(cell_idx, 9);
        assert_eq!(grid.cell_centre(cell_idx), Point2::new(0.75, 0.75));
        assert!((grid.clearance_m(cell_idx) - 0.75).abs() < 1e-6);
        assert_eq!(grid.cell_idx(8, 0), None);
        assert_eq!(grid.coords_of(Point2::new(0.75, 1.9)), (1, 3));
    }

    #[test]
    fn grid_matches_the_world_query_below_the_cap_and_caps_the_rest() {
        let world = two_walls();
        let grid = ClearanceGrid::measure(&world, 0.1, 0.6);
        let mut n_capped = 0;
        for cell_idx in 0..grid.n_cells() {
            let exact_m = world.distance_to_walls_m(grid.cell_centre(cell_idx));
            let stored_m = grid.clearance_m(cell_idx);
            if stored_m < 0.6 {
                assert!((stored_m - exact_m).abs() < 1e-5, "cell {cell_idx}");
            } else {
                assert!(exact_m >= 0.6 - 1e-5 && stored_m == 0.6, "cell {cell_idx}");
                n_capped += 1;
            }
        }
        // Rows 6-13 of 20 (centres y = 0.65 to 1.35) are over 0.6 m from both walls.
        assert_eq!(n_capped, 8 * 40);
    }

    #[test]
    fn segment_distance_is_to_the_nearest_point_of_the_segment() {
        let (a, b) = (Point2::new(0.0, 0.0), Point2::new(4.0, 0.0));
        assert_eq!(distance_to_segment_m(Point2::new(1.0, 2.0), a, b), 2.0);
        assert_eq!(distance_to_segment_m(Point2::new(7.0, 4.0), a, b), 5.0);
        assert_eq!(distance_to_segment_m(Point2::new(-3.0, 0.0), a, a), 3.0);
    }

    #[test]
    fn interpolation_is_exact_near_one_wall_and_low_on_the_ridge() {
        let grid = ClearanceGrid::measure(&two_walls(), 0.5, 5.0);
        // Between the rows at y = 0.25 and 0.75, clearance is y itself.
        assert!((grid.interpolated_m(Point2::new(1.3, 0.6)) - 0.6).abs() < 1e-6);
        // On the ridge y = 1 the true clearance is 1 m; the rows at 0.75 and 1.25
        // both hold 0.75 m, so interpolation errs low.
        assert!((grid.interpolated_m(Point2::new(1.3, 1.0)) - 0.75).abs() < 1e-6);
        // Beyond the grid it clamps to the edge cells.
        assert!((grid.interpolated_m(Point2::new(-3.0, 0.1)) - 0.25).abs() < 1e-6);
    }
}
