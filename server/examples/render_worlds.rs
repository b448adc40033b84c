//! Renders each built-in world to a PNG so a human can check it: walls black,
//! the start pose green (a disc with a heading line), the goal region red.
//!
//! Usage: `cargo run -p teachbot --example render_worlds -- <output-dir>`

use std::path::PathBuf;

use anyhow::Context;
use image::{Rgb, RgbImage};
use nalgebra::Point2;
use teachbot::worlds::{builtin_world, BUILTIN_WORLD_NAMES};

/// Image pixels per metre of floor.
const PIXELS_PER_M: f32 = 40.0;
/// Blank floor drawn around the walls' bounding box, metres.
const MARGIN_M: f32 = 0.5;

fn main() -> anyhow::Result<()> {
    let output_dir: PathBuf = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .context("usage: render_worlds <output-dir>")?;
    std::fs::create_dir_all(&output_dir).context("create output directory")?;
    for name in BUILTIN_WORLD_NAMES {
        let world = builtin_world(name).context("built-in world")?;
        let origin = world.bounds_min - nalgebra::Vector2::new(MARGIN_M, MARGIN_M);
        let extent = world.bounds_max - world.bounds_min;
        let width_px = ((extent.x + 2.0 * MARGIN_M) * PIXELS_PER_M).ceil() as u32;
        let height_px = ((extent.y + 2.0 * MARGIN_M) * PIXELS_PER_M).ceil() as u32;
        let mut canvas = Canvas {
            image: RgbImage::from_pixel(width_px, height_px, Rgb([255, 255, 255])),
            origin,
        };
        draw_grid(&mut canvas, world.bounds_min, world.bounds_max);
        for wall in &world.walls {
            canvas.line(wall.a, wall.b, Rgb([0, 0, 0]), 1);
        }
        let goal = world.goal;
        canvas.disc(goal.center, goal.radius_m, Rgb([240, 90, 90]));
        canvas.disc(goal.center, 0.06, Rgb([160, 0, 0]));
        let start = world.start.position();
        let (sin, cos) = world.start.heading_rad.sin_cos();
        canvas.disc(start, 0.22, Rgb([0, 170, 0]));
        canvas.line(
            start,
            start + nalgebra::Vector2::new(cos, sin) * 0.6,
            Rgb([0, 110, 0]),
            1,
        );
        let path = output_dir.join(format!("{name}.png"));
        canvas
            .image
            .save(&path)
            .with_context(|| format!("write {}", path.display()))?;
        println!("{}", path.display());
    }
    Ok(())
}

/// Light grey lines every metre, so distances can be read off the picture.
fn draw_grid(canvas: &mut Canvas, bounds_min: Point2<f32>, bounds_max: Point2<f32>) {
    let grey = Rgb([225, 225, 235]);
    let (x0, x1) = (bounds_min.x.floor() as i32, bounds_max.x.ceil() as i32);
    let (y0, y1) = (bounds_min.y.floor() as i32, bounds_max.y.ceil() as i32);
    for x in x0..=x1 {
        canvas.line(
            Point2::new(x as f32, y0 as f32),
            Point2::new(x as f32, y1 as f32),
            grey,
            0,
        );
    }
    for y in y0..=y1 {
        canvas.line(
            Point2::new(x0 as f32, y as f32),
            Point2::new(x1 as f32, y as f32),
            grey,
            0,
        );
    }
}

/// An image with a map from metres to pixels (y up in metres, down in pixels).
struct Canvas {
    image: RgbImage,
    origin: Point2<f32>,
}

impl Canvas {
    fn to_px(&self, point: Point2<f32>) -> (f32, f32) {
        let x_px = (point.x - self.origin.x) * PIXELS_PER_M;
        let y_px = self.image.height() as f32 - (point.y - self.origin.y) * PIXELS_PER_M;
        (x_px, y_px)
    }

    fn put(&mut self, x_px: i64, y_px: i64, colour: Rgb<u8>) {
        if x_px >= 0
            && y_px >= 0
            && (x_px as u32) < self.image.width()
            && (y_px as u32) < self.image.height()
        {
            self.image.put_pixel(x_px as u32, y_px as u32, colour);
        }
    }

    /// A line `2 * half_width_px + 1` pixels thick, drawn by sampling along it.
    fn line(&mut self, a: Point2<f32>, b: Point2<f32>, colour: Rgb<u8>, half_width_px: i64) {
        let (ax, ay) = self.to_px(a);
        let (bx, by) = self.to_px(b);
        let n_samples = ((bx - ax).abs().max((by - ay).abs()).ceil() as usize).max(1) * 2;
        for sample_idx in 0..=n_samples {
            let t = sample_idx as f32 / n_samples as f32;
            let x = (ax + t * (bx - ax)).round() as i64;
            let y = (ay + t * (by - ay)).round() as i64;
            for dx in -half_width_px..=half_width_px {
                for dy in -half_width_px..=half_width_px {
                    self.put(x + dx, y + dy, colour);
                }
            }
        }
    }

    fn disc(&mut self, centre: Point2<f32>, radius_m: f32, colour: Rgb<u8>) {
        let (cx, cy) = self.to_px(centre);
        let radius_px = radius_m * PIXELS_PER_M;
        let reach = radius_px.ceil() as i64;
        for dx in -reach..=reach {
            for dy in -reach..=reach {
                if ((dx * dx + dy * dy) as f32) <= radius_px * radius_px {
                    self.put(cx.round() as i64 + dx, cy.round() as i64 + dy, colour);
                }
            }
        }
    }
}
