//! Tracing a Player/Stage floorplan bitmap into wall segments.
//!
//! Stage builds a world from a bitmap: every dark pixel is solid, and the bitmap is
//! stretched over a given size in metres, centred on the origin, x right and y up.
//! A laser or a footprint only ever meets the outline of the solid region, so we
//! keep just that outline: the pixel edges between a dark pixel and a light one (or
//! the image border), merged into maximal straight runs so that a long wall costs
//! a few segments rather than one per pixel.

use super::world::Segment;

/// Luma values strictly below this are walls: Player/Stage's "pixels darker than 50%".
pub const WALL_LUMA_BELOW: u8 = 128;

/// A floorplan bitmap reduced to dark (wall) and light (free) pixels.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Floorplan {
    /// Width in pixels.
    pub width_px: usize,
    /// Height in pixels.
    pub height_px: usize,
    /// Row-major, row 0 at the top of the image; true where the pixel is a wall.
    pub dark: Vec<bool>,
}

/// Why a floorplan could not be built from pixel values.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum FloorplanError {
    /// The luma buffer does not hold one value per pixel.
    #[error("a {width_px} x {height_px} floorplan needs {expected} luma values, got {got}")]
    LumaLength {
        /// Width in pixels.
        width_px: usize,
        /// Height in pixels.
        height_px: usize,
        /// `width_px * height_px`.
        expected: usize,
        /// Length of the buffer given.
        got: usize,
    },
    /// The alpha buffer does not hold one value per pixel.
    #[error("a {width_px} x {height_px} floorplan needs {expected} alpha values, got {got}")]
    AlphaLength {
        /// Width in pixels.
        width_px: usize,
        /// Height in pixels.
        height_px: usize,
        /// `width_px * height_px`.
        expected: usize,
        /// Length of the buffer given.
        got: usize,
    },
}

/// Player/Stage's rule for one pixel: a wall if darker than 50%, unless fully
/// transparent (a transparent pixel carries no colour, so it is free floor).
pub fn is_wall_pixel(luma: u8, alpha: u8) -> bool {
    alpha > 0 && luma < WALL_LUMA_BELOW
}

impl Floorplan {
    /// Reduces grey levels (row-major, row 0 at the top) to walls and free floor with
    /// [`is_wall_pixel`]; without an alpha channel every pixel counts as opaque.
    pub fn from_luma(
        width_px: usize,
        height_px: usize,
        luma: &[u8],
        alpha: Option<&[u8]>,
    ) -> Result<Floorplan, FloorplanError> {
        let expected = width_px * height_px;
        if luma.len() != expected {
            return Err(FloorplanError::LumaLength {
                width_px,
                height_px,
                expected,
                got: luma.len(),
            });
        }
        let dark = match alpha {
            Some(alpha) => {
                if alpha.len() != expected {
                    return Err(FloorplanError::AlphaLength {
                        width_px,
                        height_px,
                        expected,
                        got: alpha.len(),
                    });
                }
                luma.iter()
                    .zip(alpha)
                    .map(|(&l, &a)| is_wall_pixel(l, a))
                    .collect()
            }
            None => luma.iter().map(|&l| is_wall_pixel(l, u8::MAX)).collect(),
        };
        Ok(Floorplan {
            width_px,
            height_px,
            dark,
        })
    }

    /// Whether the pixel at column `col`, row `row` (row 0 at the top) is a wall.
    /// Pixels outside the bitmap are free, so a dark pixel on the border gets an edge there.
    pub fn is_dark(&self, col: usize, row: usize) -> bool {
        col < self.width_px
            && row < self.height_px
            && self
                .dark
                .get(row * self.width_px + col)
                .copied()
                .unwrap_or(false)
    }
}

/// Traces the boundary of the dark pixels into wall segments, in metres.
///
/// The bitmap covers `size_m` (width, height) with its centre at the origin, x
/// right and y up. Horizontal segments run left to right and vertical ones top to
/// bottom. Adjacent collinear pixel edges are merged whichever side is dark,
/// because a wall segment is two-sided: only its position matters.
pub fn trace_floorplan(floorplan: &Floorplan, size_m: [f32; 2]) -> Vec<Segment> {
    let width_px = floorplan.width_px;
    let height_px = floorplan.height_px;
    if width_px == 0 || height_px == 0 {
        return Vec::new();
    }
    let pixel_width_m = size_m[0] / width_px as f32;
    let pixel_height_m = size_m[1] / height_px as f32;
    // Pixel-edge lines to metres: column lines count from the left edge, row lines
    // from the top edge, which is where image rows start.
    let x_of_col_line_m = |col_line: usize| -0.5 * size_m[0] + col_line as f32 * pixel_width_m;
    let y_of_row_line_m = |row_line: usize| 0.5 * size_m[1] - row_line as f32 * pixel_height_m;

    let mut segments = Vec::new();

    // Horizontal edges lie on row line `row_line`, between row `row_line - 1` above
    // and row `row_line` below.
    for row_line in 0..=height_px {
        let y_m = y_of_row_line_m(row_line);
        let mut run_start_col: Option<usize> = None;
        for col in 0..=width_px {
            let is_edge = col < width_px && {
                let above = row_line > 0 && floorplan.is_dark(col, row_line - 1);
                let below = floorplan.is_dark(col, row_line);
                above != below
            };
            match (is_edge, run_start_col) {
                (true, None) => run_start_col = Some(col),
                (false, Some(start_col)) => {
                    segments.push(Segment::new(
                        x_of_col_line_m(start_col),
                        y_m,
                        x_of_col_line_m(col),
                        y_m,
                    ));
                    run_start_col = None;
                }
                _ => {}
            }
        }
    }

    // Vertical edges lie on column line `col_line`, between column `col_line - 1` on
    // the left and column `col_line` on the right.
    for col_line in 0..=width_px {
        let x_m = x_of_col_line_m(col_line);
        let mut run_start_row: Option<usize> = None;
        for row in 0..=height_px {
            let is_edge = row < height_px && {
                let left = col_line > 0 && floorplan.is_dark(col_line - 1, row);
                let right = floorplan.is_dark(col_line, row);
                left != right
            };
            match (is_edge, run_start_row) {
                (true, None) => run_start_row = Some(row),
                (false, Some(start_row)) => {
                    segments.push(Segment::new(
                        x_m,
                        y_of_row_line_m(start_row),
                        x_m,
                        y_of_row_line_m(row),
                    ));
                    run_start_row = None;
                }
                _ => {}
            }
        }
    }

    segments
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bitmap with the given rectangles (columns `c0..c1`, rows `r0..r1`) dark.
    fn bitmap_with_blocks(
        width_px: usize,
        height_px: usize,
        blocks: &[(usize, usize, usize, usize)],
    ) -> Floorplan {
        let mut dark = vec![false; width_px * height_px];
        for &(c0, c1, r0, r1) in blocks {
            for row in r0..r1 {
                for col in c0..c1 {
                    dark[row * width_px + col] = true;
                }
            }
        }
        Floorplan {
            width_px,
            height_px,
            dark,
        }
    }

    fn has_segment(segments: &[Segment], x1: f32, y1: f32, x2: f32, y2: f32) -> bool {
        let close = |p: nalgebra::Point2<f32>, x: f32, y: f32| {
            (p.x - x).abs() < 1e-5 && (p.y - y).abs() < 1e-5
        };
        segments.iter().any(|s| {
            (close(s.a, x1, y1) && close(s.b, x2, y2)) || (close(s.a, x2, y2) && close(s.b, x1, y1))
        })
    }

    #[test]
    fn dark_block_traces_to_its_four_sides_in_metres() {
        // 10 x 10 pixels over 10 x 10 m: one pixel is 1 m and the image spans
        // x in [-5, 5], y in [-5, 5]. Columns 2..4 give x in [-5+2, -5+4] = [-3, -1];
        // rows 1..4 give y in [5-4, 5-1] = [1, 4].
        let floorplan = bitmap_with_blocks(10, 10, &[(2, 4, 1, 4)]);
        let segments = trace_floorplan(&floorplan, [10.0, 10.0]);
        assert_eq!(segments.len(), 4, "{segments:?}");
        assert!(has_segment(&segments, -3.0, 4.0, -1.0, 4.0), "top");
        assert!(has_segment(&segments, -3.0, 1.0, -1.0, 1.0), "bottom");
        assert!(has_segment(&segments, -3.0, 4.0, -3.0, 1.0), "left");
        assert!(has_segment(&segments, -1.0, 4.0, -1.0, 1.0), "right");
    }

    #[test]
    fn border_frame_traces_to_outer_and_inner_rectangles() {
        // A one-pixel frame around a 10 x 10 m bitmap: the outer outline is the image
        // border at +-5 m, the inner one is one pixel in, at +-4 m.
        let floorplan = bitmap_with_blocks(
            10,
            10,
            &[(0, 10, 0, 1), (0, 10, 9, 10), (0, 1, 0, 10), (9, 10, 0, 10)],
        );
        let segments = trace_floorplan(&floorplan, [10.0, 10.0]);
        assert_eq!(segments.len(), 8, "{segments:?}");
        for (x1, y1, x2, y2) in [
            (-5.0, 5.0, 5.0, 5.0),
            (-5.0, -5.0, 5.0, -5.0),
            (-5.0, 5.0, -5.0, -5.0),
            (5.0, 5.0, 5.0, -5.0),
            (-4.0, 4.0, 4.0, 4.0),
            (-4.0, -4.0, 4.0, -4.0),
            (-4.0, 4.0, -4.0, -4.0),
            (4.0, 4.0, 4.0, -4.0),
        ] {
            assert!(
                has_segment(&segments, x1, y1, x2, y2),
                "({x1},{y1})-({x2},{y2})"
            );
        }
        // Outer perimeter 4 * 10 m plus inner perimeter 4 * 8 m.
        let total_length_m: f32 = segments.iter().map(Segment::length_m).sum();
        assert!((total_length_m - 72.0).abs() < 1e-4, "{total_length_m}");
    }

    #[test]
    fn long_wall_merges_into_one_segment_per_side() {
        // A 100 x 3 pixel wall in a 120 x 20 bitmap over 12 x 2 m (0.1 m pixels):
        // 4 segments, two of 100 * 0.1 = 10 m and two of 3 * 0.1 = 0.3 m.
        let floorplan = bitmap_with_blocks(120, 20, &[(10, 110, 5, 8)]);
        let segments = trace_floorplan(&floorplan, [12.0, 2.0]);
        assert_eq!(segments.len(), 4, "{segments:?}");
        let mut lengths_m: Vec<f32> = segments.iter().map(Segment::length_m).collect();
        lengths_m.sort_by(f32::total_cmp);
        for (got, want) in lengths_m.iter().zip([0.3, 0.3, 10.0, 10.0]) {
            assert!((got - want).abs() < 1e-4, "{lengths_m:?}");
        }
        // Columns 10..110 over x = -6 + 0.1 * col: x in [-5, 5]; rows 5..8 over
        // y = 1 - 0.1 * row: y in [0.2, 0.5].
        assert!(has_segment(&segments, -5.0, 0.5, 5.0, 0.5));
        assert!(has_segment(&segments, -5.0, 0.2, 5.0, 0.2));
    }

    #[test]
    fn diagonal_pixels_share_merged_edges() {
        // Dark pixels at (col 0, row 0) and (col 1, row 1) of a 2 x 2 bitmap over 2 x 2 m.
        // Each row line and each column line carries one maximal run: 3 + 3 segments.
        // The middle lines run straight through the shared corner at the origin.
        let floorplan = bitmap_with_blocks(2, 2, &[(0, 1, 0, 1), (1, 2, 1, 2)]);
        let segments = trace_floorplan(&floorplan, [2.0, 2.0]);
        assert_eq!(segments.len(), 6, "{segments:?}");
        assert!(has_segment(&segments, -1.0, 0.0, 1.0, 0.0));
        assert!(has_segment(&segments, 0.0, 1.0, 0.0, -1.0));
    }

    #[test]
    fn pixels_stretch_to_a_non_square_size() {
        // A fully dark 2 x 2 bitmap over 4 x 2 m is one rectangle x in [-2, 2], y in [-1, 1].
        let floorplan = bitmap_with_blocks(2, 2, &[(0, 2, 0, 2)]);
        let segments = trace_floorplan(&floorplan, [4.0, 2.0]);
        assert_eq!(segments.len(), 4, "{segments:?}");
        assert!(has_segment(&segments, -2.0, 1.0, 2.0, 1.0));
        assert!(has_segment(&segments, 2.0, 1.0, 2.0, -1.0));
    }

    #[test]
    fn light_or_empty_bitmap_has_no_walls() {
        let floorplan = bitmap_with_blocks(3, 3, &[]);
        assert!(trace_floorplan(&floorplan, [3.0, 3.0]).is_empty());
        let empty = bitmap_with_blocks(0, 0, &[]);
        assert!(trace_floorplan(&empty, [3.0, 3.0]).is_empty());
    }

    #[test]
    fn from_luma_marks_pixels_darker_than_half_as_walls() {
        // 127 is darker than 50% of 255, 128 is not; a transparent black pixel is free.
        let luma = [0, 127, 128, 255, 0, 0];
        let alpha = [255, 255, 255, 255, 0, 1];
        let floorplan = Floorplan::from_luma(3, 2, &luma, Some(&alpha)).expect("lengths match");
        assert_eq!(floorplan.dark, vec![true, true, false, false, false, true]);
        assert!(floorplan.is_dark(1, 0));
        assert!(!floorplan.is_dark(1, 1));
        assert!(floorplan.is_dark(2, 1));
        assert!(!floorplan.is_dark(3, 0), "outside the bitmap is free");
        let opaque = Floorplan::from_luma(3, 2, &luma, None).expect("lengths match");
        assert_eq!(opaque.dark, vec![true, true, false, false, true, true]);
    }

    #[test]
    fn from_luma_rejects_buffers_of_the_wrong_length() {
        assert_eq!(
            Floorplan::from_luma(2, 2, &[0; 3], None),
            Err(FloorplanError::LumaLength {
                width_px: 2,
                height_px: 2,
                expected: 4,
                got: 3
            })
        );
        assert!(matches!(
            Floorplan::from_luma(2, 2, &[0; 4], Some(&[255; 5])),
            Err(FloorplanError::AlphaLength { got: 5, .. })
        ));
    }
}
