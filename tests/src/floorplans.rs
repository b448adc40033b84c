//! Floorplans of one's own building, drawn as PNGs the way a person would
//! export them from a drawing program: white floor, black walls, some only
//! one pixel thick.

use std::io::Cursor;

use image::{GrayImage, ImageFormat, Luma};

/// A white PNG of `width` x `height` pixels with the `dark` rectangles
/// `(col0, row0, col1, row1)` (ends excluded) black.
pub fn floorplan_png(width: u32, height: u32, dark: &[(u32, u32, u32, u32)]) -> Vec<u8> {
    let mut image = GrayImage::from_pixel(width, height, Luma([255]));
    for &(col0, row0, col1, row1) in dark {
        for row in row0..row1.min(height) {
            for col in col0..col1.min(width) {
                image.put_pixel(col, row, Luma([0]));
            }
        }
    }
    encode_png(&image)
}

/// A 40 x 20 m wing at 10 pixels a metre (400 x 200): a hall on the west,
/// a 1.8 m doorway at x = -10 m, and a 2 m corridor of 1-pixel walls
/// running 30 m east to the far wall. Start (-15, 0) facing east; a goal
/// at (18, 0) is at the corridor's end.
pub fn wing_png() -> Vec<u8> {
    floorplan_png(
        400,
        200,
        &[
            // Outer walls, one pixel.
            (0, 0, 400, 1),
            (0, 199, 400, 200),
            (0, 0, 1, 200),
            (399, 0, 400, 200),
            // The hall's east wall, open for rows 91..110.
            (100, 0, 101, 91),
            (100, 110, 101, 200),
            // The corridor's walls at y = +1 m and y = -1 m.
            (100, 90, 400, 91),
            (100, 110, 400, 111),
        ],
    )
}

/// Two 6 x 6 m rooms side by side (12 x 6 m at 20 pixels a metre), a
/// 2-pixel wall between them with a 1.4 m doorway, 1-pixel outer walls.
/// With `door` false the wall is closed. Start (-3, 0), goal (3, 0).
pub fn two_rooms_png(door: bool) -> Vec<u8> {
    let mut dark = vec![
        (0, 0, 240, 1),
        (0, 119, 240, 120),
        (0, 0, 1, 120),
        (239, 0, 240, 120),
    ];
    if door {
        dark.extend([(119, 0, 121, 46), (119, 74, 121, 120)]);
    } else {
        dark.push((119, 0, 121, 120));
    }
    floorplan_png(240, 120, &dark)
}

/// A 150 x 75 m floor at 20 pixels a metre (3000 x 1500) of 10 m rooms on a
/// grid, 1-pixel walls, a 1.5 m doorway in the middle of every wall. From
/// (-70, -35) to (70, 35) the teacher's route runs about 170 m.
pub fn rooms_floor_png() -> Vec<u8> {
    const PX_PER_M: u32 = 20;
    let (width, height) = (150 * PX_PER_M, 75 * PX_PER_M);
    let room = 10 * PX_PER_M;
    let door_half = 15;
    let mut image = GrayImage::from_pixel(width, height, Luma([255]));
    for col in 0..width {
        for row in 0..height {
            let outer = col == 0 || row == 0 || col == width - 1 || row == height - 1;
            let in_vertical_door = (row % room).abs_diff(room / 2) < door_half;
            let in_horizontal_door = (col % room).abs_diff(room / 2) < door_half;
            let wall =
                (col % room == 0 && !in_vertical_door) || (row % room == 0 && !in_horizontal_door);
            if outer || wall {
                image.put_pixel(col, row, Luma([0]));
            }
        }
    }
    encode_png(&image)
}

/// The PNG bytes of a grey image.
fn encode_png(image: &GrayImage) -> Vec<u8> {
    let mut png = Vec::new();
    image
        .write_to(&mut Cursor::new(&mut png), ImageFormat::Png)
        .expect("encode the floorplan");
    png
}
