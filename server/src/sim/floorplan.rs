//! Placeholder: tracing a Player/Stage floorplan bitmap into wall segments.

use super::world::Segment;

/// A floorplan bitmap reduced to dark (wall) and light (free) pixels.
pub struct Floorplan {
    /// Width in pixels.
    pub width_px: usize,
    /// Height in pixels.
    pub height_px: usize,
    /// Row-major, row 0 at the top of the image; true where the pixel is a wall.
    pub dark: Vec<bool>,
}

/// Traces the boundary of the dark pixels into wall segments.
pub fn trace_floorplan(_floorplan: &Floorplan, _size_m: [f32; 2]) -> Vec<Segment> {
    Vec::new()
}
