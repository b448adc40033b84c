//! What checking an uploaded floorplan costs, the wait of a person saving a
//! world or moving its start on the page (`POST /api/worlds` and its
//! preview trace the PNG and plan the teacher's route each time): the 40 x
//! 20 m wing of `docs/floorplans/wing.png` (400 x 200 pixels), and a
//! 150 x 75 m floor at 20 pixels a metre (3000 x 1500 pixels, the largest
//! side the checks allow a world) of 10 m rooms on a grid with a doorway in
//! every wall, start and goal in opposite corners.

use std::io::Cursor;
use std::time::Duration;

use criterion::{criterion_main, Criterion};
use image::{GrayImage, ImageFormat, Luma};

use teachbot::sim::{RobotParams, SimParams};
use teachbot::teacher::TeacherParams;
use teachbot::worlds::upload::{check_world_upload, preview_floorplan, WorldUpload};

fn encode(image: &GrayImage) -> Vec<u8> {
    let mut png = Vec::new();
    image
        .write_to(&mut Cursor::new(&mut png), ImageFormat::Png)
        .expect("encode");
    png
}

/// `docs/floorplans/wing.png`, as the upload of the README.
fn wing() -> WorldUpload {
    let png = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/floorplans/wing.png"
    ))
    .expect("docs/floorplans/wing.png");
    WorldUpload {
        name: "wing".into(),
        floorplan_png: png,
        size_m: [40.0, 20.0],
        start: [-15.0, 0.0, 0.0],
        goal: [18.0, 0.0, 0.6],
        description: String::new(),
    }
}

/// A 150 x 75 m floor of 10 m rooms, 1-pixel walls, a 1.5 m doorway in
/// the middle of each wall of each room.
fn large_floor() -> WorldUpload {
    const PX_PER_M: u32 = 20;
    let (width, height) = (150 * PX_PER_M, 75 * PX_PER_M);
    let mut image = GrayImage::from_pixel(width, height, Luma([255]));
    let room = 10 * PX_PER_M;
    let door_half = 15; // 0.75 m
    for col in 0..width {
        for row in 0..height {
            let on_vertical = col % room == 0 || col == width - 1;
            let on_horizontal = row % room == 0 || row == height - 1;
            let outer = col == 0 || row == 0 || col == width - 1 || row == height - 1;
            let in_door_v = (row % room).abs_diff(room / 2) < door_half;
            let in_door_h = (col % room).abs_diff(room / 2) < door_half;
            if outer || (on_vertical && !in_door_v) || (on_horizontal && !in_door_h) {
                image.put_pixel(col, row, Luma([0]));
            }
        }
    }
    WorldUpload {
        name: "floor".into(),
        floorplan_png: encode(&image),
        size_m: [150.0, 75.0],
        start: [-70.0, -35.0, 0.0],
        goal: [70.0, 35.0, 0.6],
        description: String::new(),
    }
}

fn bench_world_upload(c: &mut Criterion) {
    let robot = RobotParams::default();
    let teacher = TeacherParams::default();
    let laser = SimParams::default().laser;
    let mut group = c.benchmark_group("world_upload");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    for upload in [wing(), large_floor()] {
        let checked = check_world_upload(&upload, &robot, &teacher).expect("a valid world");
        eprintln!(
            "{}: {} bytes of PNG, {} walls, route {:.1} m",
            upload.name,
            upload.floorplan_png.len(),
            checked.world.walls.len(),
            checked.route.length_m()
        );
        group.bench_function(format!("check/{}", upload.name), |b| {
            b.iter(|| check_world_upload(&upload, &robot, &teacher).expect("valid"))
        });
        group.bench_function(format!("preview_start_only/{}", upload.name), |b| {
            b.iter(|| {
                preview_floorplan(
                    &upload.floorplan_png,
                    upload.size_m,
                    Some(upload.start),
                    None,
                    &robot,
                    &laser,
                    &teacher,
                )
                .expect("a preview")
            })
        });
    }
    group.finish();
}

fn benches() {
    let mut criterion = Criterion::default().configure_from_args();
    bench_world_upload(&mut criterion);
}

criterion_main!(benches);
