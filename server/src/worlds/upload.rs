//! A world a person brings: a floorplan PNG with its size in metres, a start
//! pose and a goal, checked before anything stores it (issue 20). Pure: the
//! PNG comes as bytes, the answer is a [`World`] or the one reason it is not
//! one, each reason with its own code for the API's 400.
//!
//! Coordinates have their origin at the image's centre, x right and y up,
//! as Player/Stage places a bitmap (and as world files do).

use std::io::Cursor;

use image::ImageFormat;
use nalgebra::Point2;

use sha2::{Digest, Sha256};

use crate::sim::floorplan::{trace_floorplan, Floorplan};
use crate::sim::laser::{scan_laser, LaserParams};
use crate::sim::robot::{Pose, RobotParams};
use crate::sim::step::{footprint_clearance_m, footprint_collides};
use crate::sim::world::{Goal, Segment, World};
use crate::teacher::params::TeacherParams;
use crate::teacher::planner::plan_route;
use crate::teacher::route::Route;

use super::bitmap::decode_png_floorplan;
use super::world_file::parse_world_toml_reading;

/// Largest PNG accepted, bytes: a floorplan of a building compresses far
/// below this; beyond it an upload is more likely a photograph.
pub const MAX_FLOORPLAN_PNG_BYTES: usize = 4 << 20;
/// Largest side of the PNG, pixels (checked from its header, before decoding).
pub const MAX_FLOORPLAN_SIDE_PX: u32 = 4000;
/// Shortest and longest side of the world, metres: a room the robot can turn
/// in, up to a building wing the teacher's planner can still grid at its
/// 0.1 m cells.
pub const MIN_WORLD_SIDE_M: f32 = 1.0;
/// See [`MIN_WORLD_SIDE_M`].
pub const MAX_WORLD_SIDE_M: f32 = 150.0;
/// Longest world name.
pub const MAX_WORLD_NAME_CHARS: usize = 40;

/// What a person uploads, decoded from the request but not yet checked.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldUpload {
    /// The name sessions will use.
    pub name: String,
    /// The floorplan, PNG bytes: dark pixels are walls.
    pub floorplan_png: Vec<u8>,
    /// Width and height the image covers, metres.
    pub size_m: [f32; 2],
    /// Start: x, y (metres) and heading (degrees, counter-clockwise from +x).
    pub start: [f32; 3],
    /// Goal: centre x, y and radius, metres.
    pub goal: [f32; 3],
    /// One line on the task (may be empty).
    pub description: String,
}

/// Why an upload is not a world: one reason each, with its code.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum UploadError {
    /// The name is not a simple identifier.
    #[error("a world's name is 1 to {MAX_WORLD_NAME_CHARS} of a-z, 0-9, '-' and '_', starting with a letter or digit; got {0:?}")]
    BadName(String),
    /// The PNG is over [`MAX_FLOORPLAN_PNG_BYTES`].
    #[error("the floorplan is {bytes} bytes; at most {MAX_FLOORPLAN_PNG_BYTES} are accepted")]
    PngTooLarge {
        /// Its size.
        bytes: usize,
    },
    /// The PNG's sides are over [`MAX_FLOORPLAN_SIDE_PX`].
    #[error("the floorplan is {width_px} x {height_px} pixels; each side may be at most {MAX_FLOORPLAN_SIDE_PX}")]
    PngTooManyPixels {
        /// Width, pixels.
        width_px: u32,
        /// Height, pixels.
        height_px: u32,
    },
    /// The bytes are not a PNG that decodes.
    #[error("the floorplan is not a PNG that decodes: {0}")]
    PngUndecodable(String),
    /// A side in metres is out of range or not a number.
    #[error("the floorplan's size must be {MIN_WORLD_SIDE_M} to {MAX_WORLD_SIDE_M} m on each side; got {0:?}")]
    BadSize([f32; 2]),
    /// The floorplan has no dark pixel: no wall for the laser to see.
    #[error("the floorplan has no walls: no pixel is darker than 50%")]
    NoWalls,
    /// A coordinate is not a finite number, or the radius not positive.
    #[error("the {what} must be finite numbers{}", if *.what == "goal" { " and a positive radius" } else { "" })]
    NotFinite {
        /// `start` or `goal`.
        what: &'static str,
    },
    /// The start lies outside the image.
    #[error("the start ({x_m}, {y_m}) lies outside the floorplan, which spans x in [{:.2}, {:.2}] and y in [{:.2}, {:.2}] m", -.half_m[0], .half_m[0], -.half_m[1], .half_m[1])]
    StartOutside {
        /// Start x, metres.
        x_m: f32,
        /// Start y, metres.
        y_m: f32,
        /// Half the floorplan's width and height, metres.
        half_m: [f32; 2],
    },
    /// The robot's footprint at the start touches a wall, or the start is
    /// inside a solid region.
    #[error("the robot does not fit at the start ({x_m}, {y_m}): its footprint touches a wall or stands in one")]
    StartInWall {
        /// Start x, metres.
        x_m: f32,
        /// Start y, metres.
        y_m: f32,
    },
    /// The goal's centre lies outside the image.
    #[error("the goal ({x_m}, {y_m}) lies outside the floorplan")]
    GoalOutside {
        /// Goal x, metres.
        x_m: f32,
        /// Goal y, metres.
        y_m: f32,
    },
    /// The goal's centre is in a wall, or too close to one for the robot.
    #[error(
        "the goal ({x_m}, {y_m}) is in a wall or too close to one for the robot to stand there"
    )]
    GoalInWall {
        /// Goal x, metres.
        x_m: f32,
        /// Goal y, metres.
        y_m: f32,
    },
    /// The walls, start and goal make no valid world (a goal radius of
    /// kilometres, say).
    #[error("the upload makes no valid world: {0}")]
    InvalidWorld(String),
    /// A world file's text is over [`MAX_WORLD_TOML_BYTES`].
    #[error("the world file is {bytes} bytes; at most {MAX_WORLD_TOML_BYTES} are accepted")]
    WorldFileTooLarge {
        /// Its size.
        bytes: usize,
    },
    /// A world file's text does not parse into a world.
    #[error("{0}")]
    BadWorldFile(String),
    /// The teacher's planner finds no route for the footprint.
    #[error("the robot cannot reach the goal from the start: {0}")]
    Unreachable(String),
}

impl UploadError {
    /// The machine-readable code of the API's 400.
    pub fn code(&self) -> &'static str {
        match self {
            UploadError::BadName(_) => "invalid_world_name",
            UploadError::PngTooLarge { .. } => "floorplan_too_large",
            UploadError::PngTooManyPixels { .. } => "floorplan_too_many_pixels",
            UploadError::PngUndecodable(_) => "floorplan_not_png",
            UploadError::BadSize(_) => "invalid_world_size",
            UploadError::NoWalls => "floorplan_without_walls",
            UploadError::NotFinite { .. } => "invalid_coordinates",
            UploadError::StartOutside { .. } => "start_outside",
            UploadError::StartInWall { .. } => "start_in_wall",
            UploadError::GoalOutside { .. } => "goal_outside",
            UploadError::GoalInWall { .. } => "goal_in_wall",
            UploadError::InvalidWorld(_) => "invalid_world",
            UploadError::WorldFileTooLarge { .. } => "world_file_too_large",
            UploadError::BadWorldFile(_) => "invalid_world_file",
            UploadError::Unreachable(_) => "goal_unreachable",
        }
    }
}

/// Whether `name` is a simple identifier a URL and a command line take as is.
pub fn is_simple_world_name(name: &str) -> bool {
    let mut chars = name.chars();
    let first_ok = chars
        .next()
        .is_some_and(|c| c.is_ascii_lowercase() || c.is_ascii_digit());
    first_ok
        && name.chars().count() <= MAX_WORLD_NAME_CHARS
        && chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_')
}

/// Longest world-file text accepted, bytes: a floorplan's walls as segments
/// run to a few thousand lines; a longer text would make every start slow.
pub const MAX_WORLD_TOML_BYTES: usize = 1 << 20;

/// A world that passed every check, with the route the simulated teacher
/// plans in it (the episodes' step limits follow its length).
#[derive(Clone, Debug)]
pub struct CheckedWorld {
    /// The world.
    pub world: World,
    /// The teacher's route from the start to the goal.
    pub route: Route,
}

/// A floorplan decoded and traced into walls, not yet given a start.
#[derive(Clone, Debug)]
pub struct TracedFloorplan {
    floorplan: Floorplan,
    /// Width and height, metres.
    pub size_m: [f32; 2],
    /// The walls, metres, origin at the image's centre.
    pub walls: Vec<Segment>,
}

/// Checks an upload, cheapest test first, and builds its world: the name,
/// the PNG's bytes and its header's size, its decoding, the size in metres,
/// the start (inside, the footprint clear), the goal (inside, not in a
/// wall), and last the route the simulated teacher would plan.
pub fn check_world_upload(
    upload: &WorldUpload,
    robot: &RobotParams,
    teacher: &TeacherParams,
) -> Result<CheckedWorld, UploadError> {
    if !is_simple_world_name(&upload.name) {
        return Err(UploadError::BadName(upload.name.clone()));
    }
    let traced = trace_uploaded_floorplan(&upload.floorplan_png, upload.size_m)?;
    let mut checked = place_on_floorplan(
        &traced,
        &upload.name,
        upload.start,
        upload.goal,
        robot,
        teacher,
    )?;
    checked.world.description = upload.description.clone();
    Ok(checked)
}

/// Decodes and traces an uploaded floorplan: the PNG's bytes, its header's
/// size, its decoding, the size in metres, and that it has walls.
pub fn trace_uploaded_floorplan(
    png: &[u8],
    size_m: [f32; 2],
) -> Result<TracedFloorplan, UploadError> {
    if png.len() > MAX_FLOORPLAN_PNG_BYTES {
        return Err(UploadError::PngTooLarge { bytes: png.len() });
    }
    // The header says the size; a 4000 x 4000 limit must not need a
    // decoded 20000 x 20000 image to be checked.
    let (width_px, height_px) = image::ImageReader::with_format(Cursor::new(png), ImageFormat::Png)
        .into_dimensions()
        .map_err(|error| UploadError::PngUndecodable(error.to_string()))?;
    if width_px > MAX_FLOORPLAN_SIDE_PX || height_px > MAX_FLOORPLAN_SIDE_PX {
        return Err(UploadError::PngTooManyPixels {
            width_px,
            height_px,
        });
    }
    let floorplan = decode_png_floorplan(png)
        .map_err(|error| UploadError::PngUndecodable(error.to_string()))?;
    if !size_m
        .iter()
        .all(|side| side.is_finite() && (MIN_WORLD_SIDE_M..=MAX_WORLD_SIDE_M).contains(side))
    {
        return Err(UploadError::BadSize(size_m));
    }
    let walls = trace_floorplan(&floorplan, size_m);
    if walls.is_empty() {
        return Err(UploadError::NoWalls);
    }
    Ok(TracedFloorplan {
        floorplan,
        size_m,
        walls,
    })
}

/// Places a start and a goal on a traced floorplan: finite, inside, the
/// footprint clear at the start, room at the goal, and a route between.
fn place_on_floorplan(
    traced: &TracedFloorplan,
    name: &str,
    start: [f32; 3],
    goal: [f32; 3],
    robot: &RobotParams,
    teacher: &TeacherParams,
) -> Result<CheckedWorld, UploadError> {
    let start = traced.start_pose(start, robot)?;
    let [goal_x_m, goal_y_m, radius_m] = goal;
    if !(goal_x_m.is_finite() && goal_y_m.is_finite() && radius_m.is_finite() && radius_m > 0.0) {
        return Err(UploadError::NotFinite { what: "goal" });
    }
    if !traced.contains(goal_x_m, goal_y_m) {
        return Err(UploadError::GoalOutside {
            x_m: goal_x_m,
            y_m: goal_y_m,
        });
    }
    let goal = Goal {
        center: Point2::new(goal_x_m, goal_y_m),
        radius_m,
    };
    let world = World::new(name, traced.walls.clone(), start, goal)
        .map_err(|error| UploadError::InvalidWorld(error.to_string()))?;
    if traced.is_solid(goal_x_m, goal_y_m) {
        return Err(UploadError::GoalInWall {
            x_m: goal_x_m,
            y_m: goal_y_m,
        });
    }
    check_placement(world, robot, teacher)
}

impl TracedFloorplan {
    /// Whether (x, y) lies inside the image.
    fn contains(&self, x_m: f32, y_m: f32) -> bool {
        x_m.abs() < 0.5 * self.size_m[0] && y_m.abs() < 0.5 * self.size_m[1]
    }

    /// Whether the pixel under (x, y) is dark. A point of a solid region is
    /// as far from its outline as it likes, so the pixels say "in a wall",
    /// the distance to the walls only "too close to one".
    fn is_solid(&self, x_m: f32, y_m: f32) -> bool {
        pixel_is_dark(&self.floorplan, self.size_m, x_m, y_m)
    }

    /// The start as a pose, if it is finite, inside and the robot fits there.
    fn start_pose(&self, start: [f32; 3], robot: &RobotParams) -> Result<Pose, UploadError> {
        let [x_m, y_m, heading_deg] = start;
        if !(x_m.is_finite() && y_m.is_finite() && heading_deg.is_finite()) {
            return Err(UploadError::NotFinite { what: "start" });
        }
        if !self.contains(x_m, y_m) {
            let half_m = [0.5 * self.size_m[0], 0.5 * self.size_m[1]];
            return Err(UploadError::StartOutside { x_m, y_m, half_m });
        }
        let pose = Pose::new(x_m, y_m, heading_deg.to_radians());
        if self.is_solid(x_m, y_m) || footprint_collides(robot, &self.walls_around(pose)?, &pose) {
            return Err(UploadError::StartInWall { x_m, y_m });
        }
        Ok(pose)
    }

    /// These walls with the robot at `pose` and a goal there too: a world for
    /// the questions that look at walls only (the footprint, the laser).
    fn walls_around(&self, pose: Pose) -> Result<World, UploadError> {
        let goal = Goal {
            center: pose.position(),
            radius_m: 0.1,
        };
        World::new("preview", self.walls.clone(), pose, goal)
            .map_err(|error| UploadError::InvalidWorld(error.to_string()))
    }
}

/// The checks common to every kind of upload, on a built world: the robot
/// fits at the start, has room at the goal, and the teacher's planner finds
/// a route between them.
fn check_placement(
    world: World,
    robot: &RobotParams,
    teacher: &TeacherParams,
) -> Result<CheckedWorld, UploadError> {
    let start = world.start;
    if footprint_collides(robot, &world, &start) {
        return Err(UploadError::StartInWall {
            x_m: start.x_m,
            y_m: start.y_m,
        });
    }
    let goal = world.goal.center;
    let goal_pose = Pose::new(goal.x, goal.y, 0.0);
    let turned = Pose::new(goal.x, goal.y, std::f32::consts::FRAC_PI_2);
    let fits_at_goal = footprint_clearance_m(robot, &world, &goal_pose) > 0.0
        || footprint_clearance_m(robot, &world, &turned) > 0.0;
    if !fits_at_goal {
        return Err(UploadError::GoalInWall {
            x_m: goal.x,
            y_m: goal.y,
        });
    }
    // Every planning failure means the same to the person uploading: the
    // simulated teacher could not drive it there.
    match plan_route(&world, robot, teacher) {
        Ok(route) => Ok(CheckedWorld { world, route }),
        Err(error) => Err(UploadError::Unreachable(error.to_string())),
    }
}

/// Checks a world file's TOML text as an upload: it parses (with no bitmap
/// file: an upload cannot name a path on the server), names itself with a
/// simple identifier, and passes the placement checks of a floorplan.
pub fn check_world_toml(
    text: &str,
    robot: &RobotParams,
    teacher: &TeacherParams,
) -> Result<CheckedWorld, UploadError> {
    if text.len() > MAX_WORLD_TOML_BYTES {
        return Err(UploadError::WorldFileTooLarge { bytes: text.len() });
    }
    let world = parse_world_toml_reading(text, None, "world_toml", "", &mut |_| {
        Err(std::io::Error::other(
            "an uploaded world file cannot name a bitmap file: upload the PNG as floorplan_png_base64",
        ))
    })
    .map_err(|error| UploadError::BadWorldFile(error.to_string()))?;
    if !is_simple_world_name(&world.name) {
        return Err(UploadError::BadName(world.name));
    }
    check_placement(world, robot, teacher)
}

/// What the page shows while a person places the start and goal on a
/// floorplan: its walls, the first reason it would be refused (if any), the
/// laser scan at the start and the teacher's route.
#[derive(Clone, Debug)]
pub struct FloorplanPreview {
    /// The traced walls.
    pub walls: Vec<Segment>,
    /// The first refusal an upload of this placement would get.
    pub problem: Option<UploadError>,
    /// The laser's ranges at the start, when the start is inside.
    pub laser_ranges_m: Option<Vec<f32>>,
    /// The route, when start and goal make a world.
    pub route: Option<Route>,
}

/// The preview of a floorplan with an optional start and goal. Errors only
/// when the floorplan itself is refused (nothing to draw).
pub fn preview_floorplan(
    png: &[u8],
    size_m: [f32; 2],
    start: Option<[f32; 3]>,
    goal: Option<[f32; 3]>,
    robot: &RobotParams,
    laser: &LaserParams,
    teacher: &TeacherParams,
) -> Result<FloorplanPreview, UploadError> {
    let traced = trace_uploaded_floorplan(png, size_m)?;
    let mut preview = FloorplanPreview {
        walls: traced.walls.clone(),
        problem: None,
        laser_ranges_m: None,
        route: None,
    };
    let Some(start) = start else {
        return Ok(preview);
    };
    let [x_m, y_m, heading_deg] = start;
    if x_m.is_finite() && y_m.is_finite() && heading_deg.is_finite() && traced.contains(x_m, y_m) {
        let pose = Pose::new(x_m, y_m, heading_deg.to_radians());
        // What the laser would read, noise-free: the scan the person sees
        // is the one every episode starts from, up to the noise.
        let exact = LaserParams {
            noise_std_m: 0.0,
            ..laser.clone()
        };
        if let Ok(around) = traced.walls_around(pose) {
            let mut ranges_m = vec![0.0; exact.n_beams];
            scan_laser::<rand_chacha::ChaCha8Rng>(&exact, &around, &pose, &mut ranges_m, None);
            preview.laser_ranges_m = Some(ranges_m);
        }
    }
    let placed = match goal {
        None => traced.start_pose(start, robot).map(|_| None),
        Some(goal) => place_on_floorplan(&traced, "preview", start, goal, robot, teacher).map(Some),
    };
    match placed {
        Ok(checked) => preview.route = checked.map(|checked| checked.route),
        Err(problem) => preview.problem = Some(problem),
    }
    Ok(preview)
}

/// SHA-256 (hex) of everything that makes an uploaded floorplan world but
/// its name: two uploads with the same are the same world.
pub fn floorplan_content_sha256(upload: &WorldUpload) -> String {
    let mut hasher = Sha256::new();
    hasher.update(b"floorplan\n");
    hasher.update((upload.description.len() as u64).to_le_bytes());
    hasher.update(upload.description.as_bytes());
    for value in upload
        .size_m
        .iter()
        .chain(&upload.start)
        .chain(&upload.goal)
    {
        hasher.update(value.to_le_bytes());
    }
    hasher.update(&upload.floorplan_png);
    hex_digest(hasher)
}

/// SHA-256 (hex) of an uploaded world file's text.
pub fn world_toml_content_sha256(text: &str) -> String {
    let mut hasher = Sha256::new();
    hasher.update(b"toml\n");
    hasher.update(text.as_bytes());
    hex_digest(hasher)
}

fn hex_digest(hasher: Sha256) -> String {
    hasher
        .finalize()
        .iter()
        .map(|byte| format!("{byte:02x}"))
        .collect()
}

/// Whether the floorplan pixel under the point (x, y) metres is dark.
fn pixel_is_dark(floorplan: &Floorplan, size_m: [f32; 2], x_m: f32, y_m: f32) -> bool {
    let col = ((x_m + 0.5 * size_m[0]) / size_m[0] * floorplan.width_px as f32).floor();
    let row = ((0.5 * size_m[1] - y_m) / size_m[1] * floorplan.height_px as f32).floor();
    col >= 0.0 && row >= 0.0 && floorplan.is_dark(col as usize, row as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{GrayImage, Luma};

    /// A PNG of `width` x `height` pixels, white, with the `dark` rectangles
    /// `(col0, row0, col1, row1)` (ends excluded) black.
    fn png(width: u32, height: u32, dark: &[(u32, u32, u32, u32)]) -> Vec<u8> {
        let mut image = GrayImage::from_pixel(width, height, Luma([255]));
        for &(col0, row0, col1, row1) in dark {
            for row in row0..row1 {
                for col in col0..col1 {
                    image.put_pixel(col, row, Luma([0]));
                }
            }
        }
        let mut bytes = Vec::new();
        image
            .write_to(&mut Cursor::new(&mut bytes), ImageFormat::Png)
            .expect("encode");
        bytes
    }

    /// Two 5 x 5 m rooms side by side (10 x 5 m at 10 pixels a metre),
    /// 1-pixel outer walls, a 2-pixel wall between them with a 1.2 m doorway
    /// when `door` is true.
    fn two_rooms(door: bool) -> WorldUpload {
        let mut dark = vec![
            (0, 0, 100, 1),
            (0, 49, 100, 50),
            (0, 0, 1, 50),
            (99, 0, 100, 50),
        ];
        if door {
            dark.extend([(49, 0, 51, 19), (49, 31, 51, 50)]);
        } else {
            dark.push((49, 0, 51, 50));
        }
        WorldUpload {
            name: "two-rooms".into(),
            floorplan_png: png(100, 50, &dark),
            size_m: [10.0, 5.0],
            start: [-2.5, 0.0, 0.0],
            goal: [2.5, 0.0, 0.5],
            description: String::new(),
        }
    }

    fn check(upload: &WorldUpload) -> Result<World, UploadError> {
        check_world_upload(upload, &RobotParams::default(), &TeacherParams::default())
            .map(|checked| checked.world)
    }

    #[test]
    fn two_rooms_with_a_doorway_make_a_world_with_the_walls_of_the_image() {
        let world = check(&two_rooms(true)).expect("a valid world");
        assert_eq!(world.name, "two-rooms");
        assert!(
            (world.bounds_min.x + 5.0).abs() < 1e-4,
            "{:?}",
            world.bounds_min
        );
        assert!(
            (world.bounds_max.y - 2.5).abs() < 1e-4,
            "{:?}",
            world.bounds_max
        );
        assert!((world.start.heading_rad).abs() < 1e-6);
    }

    #[test]
    fn a_wall_without_a_doorway_leaves_the_goal_unreachable() {
        let error = check(&two_rooms(false)).expect_err("no way through");
        assert_eq!(error.code(), "goal_unreachable", "{error}");
    }

    #[test]
    fn each_bad_upload_gets_its_own_reason() {
        let good = two_rooms(true);
        let with = |change: &dyn Fn(&mut WorldUpload)| {
            let mut upload = good.clone();
            change(&mut upload);
            check(&upload).expect_err("refused").code()
        };
        assert_eq!(with(&|u| u.name = "Two Rooms".into()), "invalid_world_name");
        assert_eq!(with(&|u| u.name = String::new()), "invalid_world_name");
        assert_eq!(with(&|u| u.name = "a".repeat(41)), "invalid_world_name");
        assert_eq!(
            with(&|u| u.floorplan_png = vec![0; MAX_FLOORPLAN_PNG_BYTES + 1]),
            "floorplan_too_large"
        );
        assert_eq!(
            with(&|u| u.floorplan_png = b"GIF89a not a png".to_vec()),
            "floorplan_not_png"
        );
        assert_eq!(with(&|u| u.floorplan_png.truncate(60)), "floorplan_not_png");
        assert_eq!(
            with(&|u| u.floorplan_png = png(4001, 10, &[(0, 0, 1, 1)])),
            "floorplan_too_many_pixels"
        );
        assert_eq!(
            with(&|u| u.floorplan_png = png(20, 20, &[])),
            "floorplan_without_walls"
        );
        assert_eq!(with(&|u| u.size_m = [0.5, 5.0]), "invalid_world_size");
        assert_eq!(with(&|u| u.size_m = [10.0, 151.0]), "invalid_world_size");
        assert_eq!(with(&|u| u.size_m = [f32::NAN, 5.0]), "invalid_world_size");
        assert_eq!(
            with(&|u| u.start = [f32::INFINITY, 0.0, 0.0]),
            "invalid_coordinates"
        );
        assert_eq!(with(&|u| u.goal = [2.5, 0.0, 0.0]), "invalid_coordinates");
        assert_eq!(with(&|u| u.goal = [2.5, 0.0, 1e6]), "invalid_world");
        assert_eq!(with(&|u| u.start = [-6.0, 0.0, 0.0]), "start_outside");
        assert_eq!(with(&|u| u.goal = [2.5, 3.0, 0.5]), "goal_outside");
        // Beside the middle wall: the footprint touches it.
        assert_eq!(with(&|u| u.start = [-0.3, -1.5, 0.0]), "start_in_wall");
        // In the middle wall itself.
        assert_eq!(with(&|u| u.goal = [0.0, -2.0, 0.3]), "goal_in_wall");
    }

    #[test]
    fn a_point_inside_a_thick_solid_region_is_in_a_wall() {
        // A 2 x 2 m solid block in the middle of a 10 x 10 m room, its
        // centre a metre from its outline.
        let upload = WorldUpload {
            name: "block".into(),
            floorplan_png: png(
                100,
                100,
                &[
                    (0, 0, 100, 1),
                    (0, 99, 100, 100),
                    (0, 0, 1, 100),
                    (99, 0, 100, 100),
                    (40, 40, 60, 60),
                ],
            ),
            size_m: [10.0, 10.0],
            start: [-3.0, -3.0, 0.0],
            goal: [0.0, 0.0, 0.5],
            description: String::new(),
        };
        assert_eq!(
            check(&upload).expect_err("in the block").code(),
            "goal_in_wall"
        );
        let around = WorldUpload {
            goal: [3.0, 3.0, 0.5],
            ..upload
        };
        check(&around).expect("around the block is reachable");
    }

    #[test]
    fn names_are_simple_identifiers() {
        for name in ["lab", "lab-2", "ward_b", "3rd-floor"] {
            assert!(is_simple_world_name(name), "{name}");
        }
        for name in ["", "-lab", "Lab", "lab 2", "lab/2", "läb", "lab.toml"] {
            assert!(!is_simple_world_name(name), "{name}");
        }
    }
}
