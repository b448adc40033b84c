//! World files: a TOML description of walls (segments and/or a Player/Stage
//! bitmap), start pose and goal, read into a [`World`].
//!
//! ```toml
//! name = "t1"
//! [floorplan]
//! bitmap = "t1.png"      # relative to this file; pixels darker than 50% are walls
//! size = [16.0, 12.0]    # metres covered by the bitmap; origin at its centre, x right, y up
//! walls = [[-8.0, -6.0, 8.0, -6.0]]   # segments [x1, y1, x2, y2], with or without a bitmap
//! [start]
//! pose = [-6.0, 0.0, 0.0]     # x m, y m, heading degrees
//! [goal]
//! center = [5.0, 3.0]
//! radius = 0.6
//! ```
//!
//! `walls` may also sit at the top level. The file structs below are private and
//! converted by hand, so the core types in [`crate::sim`] never depend on serde.

use std::path::{Path, PathBuf};

use nalgebra::Point2;
use serde::Deserialize;

use super::bitmap::{decode_png_floorplan, BitmapError};
use crate::sim::{trace_floorplan, Goal, Pose, Segment, World, WorldError};

/// Why a world file could not be turned into a [`World`]. Every message names
/// the file (or, for text given directly, says so).
#[derive(Debug, thiserror::Error)]
pub enum WorldFileError {
    /// The world file itself could not be read.
    #[error("cannot read world file {path}: {source}")]
    Unreadable {
        /// The path given.
        path: PathBuf,
        /// The IO error.
        source: std::io::Error,
    },
    /// The text is not TOML, or not the shape of a world file.
    #[error("world file {file} is not a valid world description: {source}")]
    BadToml {
        /// Which file.
        file: String,
        /// The parser's message, with line and column.
        source: toml::de::Error,
    },
    /// The floorplan bitmap named by the file could not be read.
    #[error("world file {file}: cannot read floorplan bitmap {bitmap}: {source}")]
    MissingBitmap {
        /// Which file.
        file: String,
        /// The bitmap path, after resolving it against the file's folder.
        bitmap: PathBuf,
        /// The IO error.
        source: std::io::Error,
    },
    /// The floorplan bitmap is not a decodable PNG.
    #[error("world file {file}: floorplan bitmap {bitmap} is {source}")]
    UndecodableBitmap {
        /// Which file.
        file: String,
        /// The bitmap path, after resolving it against the file's folder.
        bitmap: PathBuf,
        /// What went wrong decoding it.
        source: BitmapError,
    },
    /// A bitmap was given without the size in metres it covers.
    #[error("world file {file}: [floorplan] has a bitmap but no size = [width_m, height_m]")]
    MissingBitmapSize {
        /// Which file.
        file: String,
    },
    /// The bitmap's size is not two positive, finite numbers.
    #[error(
        "world file {file}: [floorplan] size {size_m:?} must be two positive numbers of metres"
    )]
    BadBitmapSize {
        /// Which file.
        file: String,
        /// The rejected size.
        size_m: [f32; 2],
    },
    /// Neither wall segments nor dark bitmap pixels were found.
    #[error("world file {file} has no walls: give a [floorplan] bitmap with dark pixels or a walls list")]
    NoWalls {
        /// Which file.
        file: String,
    },
    /// The start pose lies outside the box around the walls: the robot would
    /// begin in the open, beyond the map, where its laser sees nothing.
    #[error(
        "world file {file}: the start ({x_m}, {y_m}) lies outside the walls, which span x {min_x_m} to {max_x_m} and y {min_y_m} to {max_y_m}"
    )]
    StartOutsideWalls {
        /// Which file.
        file: String,
        /// The start's x, metres.
        x_m: f32,
        /// The start's y, metres.
        y_m: f32,
        /// The walls' least x, metres.
        min_x_m: f32,
        /// The walls' greatest x, metres.
        max_x_m: f32,
        /// The walls' least y, metres.
        min_y_m: f32,
        /// The walls' greatest y, metres.
        max_y_m: f32,
    },
    /// The walls, start and goal do not make a valid world.
    #[error("world file {file} describes an invalid world: {source}")]
    InvalidWorld {
        /// Which file.
        file: String,
        /// Why [`World::new`] refused it.
        source: WorldError,
    },
    /// A name that is neither a built-in world nor a world file.
    #[error(
        "unknown world {name:?}: not a built-in world ({builtins}) and not a .toml world file"
    )]
    UnknownWorld {
        /// The name given.
        name: String,
        /// The built-in names, comma separated.
        builtins: String,
    },
}

/// The whole file, as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WorldFileToml {
    name: Option<String>,
    /// One line on the task, shown where a person picks a world.
    description: Option<String>,
    #[serde(default)]
    walls: Vec<[f32; 4]>,
    floorplan: Option<FloorplanToml>,
    start: StartToml,
    goal: GoalToml,
}

/// `[floorplan]`: a bitmap with its size, and/or wall segments.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FloorplanToml {
    bitmap: Option<PathBuf>,
    size: Option<[f32; 2]>,
    #[serde(default)]
    walls: Vec<[f32; 4]>,
}

/// `[start]`: x and y in metres, heading in degrees (easier to write by hand).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StartToml {
    pose: [f32; 3],
}

/// `[goal]`: centre in metres and radius in metres.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GoalToml {
    center: [f32; 2],
    radius: f32,
}

/// Reads a world file; a bitmap it names is resolved against the file's folder,
/// and a file without `name` is named after its stem.
pub fn load_world_file(path: &Path) -> Result<World, WorldFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| WorldFileError::Unreadable {
        path: path.to_path_buf(),
        source,
    })?;
    let default_name = path
        .file_stem()
        .map(|stem| stem.to_string_lossy().into_owned())
        .unwrap_or_else(|| "world".to_owned());
    parse_world_toml_named(
        &text,
        path.parent(),
        &path.display().to_string(),
        &default_name,
    )
}

/// Parses world-file text; a relative bitmap path is resolved against `base_dir`
/// (or the working directory when `None`). A text without `name` is called `world`.
pub fn parse_world_toml(text: &str, base_dir: Option<&Path>) -> Result<World, WorldFileError> {
    parse_world_toml_named(text, base_dir, "<text>", "world")
}

/// [`parse_world_toml`] with the label used in error messages (`file`) and the
/// name given to a world that does not name itself.
pub(super) fn parse_world_toml_named(
    text: &str,
    base_dir: Option<&Path>,
    file: &str,
    default_name: &str,
) -> Result<World, WorldFileError> {
    parse_world_toml_reading(text, base_dir, file, default_name, &mut |path| {
        std::fs::read(path)
    })
}

/// [`parse_world_toml_named`] with the bitmap's bytes from `read_bitmap`
/// (given the resolved path) instead of the file system, so that the fuzz
/// target can parse world files with no IO: a fuzzed `bitmap = "/dev/zero"`
/// must not be read.
pub(crate) fn parse_world_toml_reading(
    text: &str,
    base_dir: Option<&Path>,
    file: &str,
    default_name: &str,
    read_bitmap: &mut dyn FnMut(&Path) -> std::io::Result<Vec<u8>>,
) -> Result<World, WorldFileError> {
    let parsed: WorldFileToml = toml::from_str(text).map_err(|source| WorldFileError::BadToml {
        file: file.to_owned(),
        source,
    })?;

    let mut walls: Vec<Segment> = parsed.walls.iter().map(segment_from_toml).collect();
    if let Some(floorplan) = &parsed.floorplan {
        walls.extend(floorplan.walls.iter().map(segment_from_toml));
        if let Some(bitmap) = &floorplan.bitmap {
            walls.extend(trace_bitmap(
                file,
                base_dir,
                bitmap,
                floorplan.size,
                read_bitmap,
            )?);
        }
    }
    if walls.is_empty() {
        return Err(WorldFileError::NoWalls {
            file: file.to_owned(),
        });
    }

    let [x_m, y_m, heading_deg] = parsed.start.pose;
    let start = Pose::new(x_m, y_m, heading_deg.to_radians());
    let goal = Goal {
        center: Point2::new(parsed.goal.center[0], parsed.goal.center[1]),
        radius_m: parsed.goal.radius,
    };
    let name = parsed.name.unwrap_or_else(|| default_name.to_owned());
    let mut world =
        World::new(name, walls, start, goal).map_err(|source| WorldFileError::InvalidWorld {
            file: file.to_owned(),
            source,
        })?;
    world.description = parsed.description.unwrap_or_default();
    // Found by the world_file fuzz target (fuzz/regressions/world_file/):
    // a file whose start lay beyond every wall loaded, and an experiment
    // then ran a robot that could never see a wall or learn a state. The
    // check is here, not in `World::new`, because a world built in code
    // (a test's single wall ahead of the robot) may start outside its
    // walls' box; a world file describes a place, and the robot starts in it.
    let (min, max) = (world.bounds_min, world.bounds_max);
    let start_inside =
        (min.x..=max.x).contains(&world.start.x_m) && (min.y..=max.y).contains(&world.start.y_m);
    if !start_inside {
        return Err(WorldFileError::StartOutsideWalls {
            file: file.to_owned(),
            x_m: world.start.x_m,
            y_m: world.start.y_m,
            min_x_m: min.x,
            max_x_m: max.x,
            min_y_m: min.y,
            max_y_m: max.y,
        });
    }
    Ok(world)
}

fn segment_from_toml(wall: &[f32; 4]) -> Segment {
    Segment::new(wall[0], wall[1], wall[2], wall[3])
}

/// Reads (through `read_bitmap`), decodes and traces the floorplan bitmap
/// into wall segments.
fn trace_bitmap(
    file: &str,
    base_dir: Option<&Path>,
    bitmap: &Path,
    size_m: Option<[f32; 2]>,
    read_bitmap: &mut dyn FnMut(&Path) -> std::io::Result<Vec<u8>>,
) -> Result<Vec<Segment>, WorldFileError> {
    // Check the size first: it is cheaper than decoding and a mistake in the file itself.
    let size_m = size_m.ok_or_else(|| WorldFileError::MissingBitmapSize {
        file: file.to_owned(),
    })?;
    if !size_m
        .iter()
        .all(|side_m| side_m.is_finite() && *side_m > 0.0)
    {
        return Err(WorldFileError::BadBitmapSize {
            file: file.to_owned(),
            size_m,
        });
    }
    let bitmap_path = match base_dir {
        Some(base_dir) => base_dir.join(bitmap),
        None => bitmap.to_path_buf(),
    };
    let png_bytes = read_bitmap(&bitmap_path).map_err(|source| WorldFileError::MissingBitmap {
        file: file.to_owned(),
        bitmap: bitmap_path.clone(),
        source,
    })?;
    let floorplan =
        decode_png_floorplan(&png_bytes).map_err(|source| WorldFileError::UndecodableBitmap {
            file: file.to_owned(),
            bitmap: bitmap_path,
            source,
        })?;
    Ok(trace_floorplan(&floorplan, size_m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{ImageFormat, Rgba, RgbaImage};

    const SQUARE_ROOM: &str = r#"
        name = "square"
        walls = [[-2, -2, 2, -2], [2, -2, 2, 2], [2, 2, -2, 2], [-2, 2, -2, -2]]
        [start]
        pose = [0.0, -1.0, 90.0]
        [goal]
        center = [1.0, 1.0]
        radius = 0.5
    "#;

    #[test]
    fn parses_top_level_walls_with_integer_coordinates_and_degrees() {
        let world = parse_world_toml(SQUARE_ROOM, None).expect("valid world");
        assert_eq!(world.name, "square");
        assert_eq!(world.walls.len(), 4);
        assert_eq!(world.walls[1], Segment::new(2.0, -2.0, 2.0, 2.0));
        // 90 degrees is pi / 2 radians.
        assert!((world.start.heading_rad - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(world.start.position(), Point2::new(0.0, -1.0));
        assert_eq!(world.goal.center, Point2::new(1.0, 1.0));
        assert_eq!(world.goal.radius_m, 0.5);
    }

    #[test]
    fn combines_top_level_and_floorplan_walls() {
        let text = r#"
            walls = [[0, 0, 1, 0]]
            [floorplan]
            walls = [[0, 1, 1, 1], [5, 5, 6, 6]]
            [start]
            pose = [0.5, 0.5, 0]
            [goal]
            center = [0.5, 0.6]
            radius = 0.1
        "#;
        let world = parse_world_toml(text, None).expect("valid world");
        assert_eq!(world.walls.len(), 3);
        assert_eq!(world.name, "world");
    }

    /// A world whose walls are the floor plan `bitmap` of `size` metres (a
    /// TOML pair), with the start at the origin and a goal of 0.5 m radius at
    /// `goal_center`: the bitmap tests differ only in these.
    fn bitmap_world_toml(bitmap: &str, size: &str, goal_center: &str) -> String {
        format!(
            "[floorplan]\nbitmap = \"{bitmap}\"\nsize = {size}\n[start]\npose = [0.0, 0.0, 0.0]\n[goal]\ncenter = {goal_center}\nradius = 0.5\n"
        )
    }

    /// Writes a 40 x 30 pixel room over 8 x 6 m (0.2 m pixels) with two-pixel walls
    /// and a six-pixel doorway in the east wall, and a world file that uses it.
    fn write_bitmap_world(dir: &Path) -> PathBuf {
        let white = Rgba([255, 255, 255, 255]);
        // Grey 90 is darker than 50%, so it is wall like black would be.
        let wall = Rgba([90, 90, 90, 255]);
        let mut image = RgbaImage::from_pixel(40, 30, white);
        for (col, row, pixel) in image.enumerate_pixels_mut() {
            let in_frame = !(2..38).contains(&col) || !(2..28).contains(&row);
            // Rows 12..18 of the east wall are the doorway: transparent black, so free.
            let in_doorway = col >= 38 && (12..18).contains(&row);
            if in_doorway {
                *pixel = Rgba([0, 0, 0, 0]);
            } else if in_frame {
                *pixel = wall;
            }
        }
        std::fs::create_dir_all(dir.join("maps")).expect("create maps folder");
        image
            .save_with_format(dir.join("maps/room.png"), ImageFormat::Png)
            .expect("write png");
        let world_path = dir.join("room.toml");
        std::fs::write(
            &world_path,
            bitmap_world_toml("maps/room.png", "[8.0, 6.0]", "[-2.0, 1.0]"),
        )
        .expect("write world file");
        world_path
    }

    #[test]
    fn bitmap_world_puts_walls_at_the_right_metres() {
        let dir = tempfile::tempdir().expect("temp dir");
        let world = load_world_file(&write_bitmap_world(dir.path())).expect("valid world");
        assert_eq!(world.name, "room", "named after the file stem");
        // The image spans x in [-4, 4], y in [-3, 3]; pixel line k is at x = -4 + 0.2 k
        // and y = 3 - 0.2 k. The inner faces of the walls are at column lines 2 and 38
        // (x = -3.6 and 3.6) and row lines 2 and 28 (y = 2.6 and -2.6).
        let pixel_m = 0.2;
        let origin = Point2::origin();
        let ray = |angle_deg: f32| world.cast_ray_m(origin, angle_deg.to_radians(), 20.0);
        let west = ray(180.0).expect("west wall");
        assert!((west - 3.6).abs() < pixel_m, "west {west}");
        let north = ray(90.0).expect("north wall");
        assert!((north - 2.6).abs() < pixel_m, "north {north}");
        let south = ray(-90.0).expect("south wall");
        assert!((south - 2.6).abs() < pixel_m, "south {south}");
        // Due east runs through the doorway (rows 12..18, y in [-0.6, 0.6]) and out.
        assert_eq!(ray(0.0), None, "doorway is open");
        // At 20 degrees the ray meets x = 3.6 at y = 3.6 tan 20 = 1.31, above the
        // doorway, after 3.6 / cos 20 = 3.831 m.
        let north_east = ray(20.0).expect("east wall above the doorway");
        assert!((north_east - 3.831).abs() < pixel_m, "east {north_east}");
        // The outer faces sit at the image border: 4 m east of the centre, 3 m north.
        assert!((world.bounds_max.x - 4.0).abs() < 1e-5);
        assert!((world.bounds_max.y - 3.0).abs() < 1e-5);
        // The frame traces to few segments: 4 outer and 4 inner sides, with the
        // east wall split by the doorway into 2 + 2 pieces plus 2 jamb faces.
        assert_eq!(world.walls.len(), 12, "{:?}", world.walls);
    }

    #[test]
    fn missing_bitmap_names_file_and_bitmap() {
        let dir = tempfile::tempdir().expect("temp dir");
        let world_path = dir.path().join("lost.toml");
        std::fs::write(
            &world_path,
            bitmap_world_toml("nowhere.png", "[4.0, 4.0]", "[1.0, 1.0]"),
        )
        .expect("write world file");
        let error = load_world_file(&world_path).expect_err("bitmap is missing");
        assert!(
            matches!(&error, WorldFileError::MissingBitmap { bitmap, .. } if bitmap.ends_with("nowhere.png")),
            "{error}"
        );
        let message = error.to_string();
        assert!(
            message.contains("lost.toml") && message.contains("nowhere.png"),
            "{message}"
        );
    }

    #[test]
    fn undecodable_bitmap_is_reported() {
        let dir = tempfile::tempdir().expect("temp dir");
        std::fs::write(dir.path().join("bad.png"), b"GIF89a").expect("write fake png");
        let text = bitmap_world_toml("bad.png", "[4.0, 4.0]", "[1.0, 1.0]");
        let error = parse_world_toml(&text, Some(dir.path())).expect_err("not a png");
        assert!(
            matches!(error, WorldFileError::UndecodableBitmap { .. }),
            "{error}"
        );
    }

    #[test]
    fn bad_toml_names_the_file_and_keeps_the_parser_message() {
        let dir = tempfile::tempdir().expect("temp dir");
        let world_path = dir.path().join("broken.toml");
        std::fs::write(&world_path, "name = \"x\"\n[start\npose = [0, 0, 0]\n").expect("write");
        let error = load_world_file(&world_path).expect_err("bad toml");
        assert!(matches!(error, WorldFileError::BadToml { .. }), "{error}");
        assert!(error.to_string().contains("broken.toml"), "{error}");
    }

    #[test]
    fn misspelt_key_is_bad_toml() {
        let text = SQUARE_ROOM.replace("radius", "radious");
        let error = parse_world_toml(&text, None).expect_err("unknown key");
        assert!(error.to_string().contains("radious"), "{error}");
    }

    #[test]
    fn unreadable_file_is_reported_with_its_path() {
        let error = load_world_file(Path::new("/nonexistent/dir/t9.toml")).expect_err("no file");
        assert!(matches!(error, WorldFileError::Unreadable { .. }));
        assert!(
            error.to_string().contains("/nonexistent/dir/t9.toml"),
            "{error}"
        );
    }

    #[test]
    fn world_without_walls_or_bitmap_size_is_rejected() {
        let no_walls = r#"
            name = "bare"
            [start]
            pose = [0.0, 0.0, 0.0]
            [goal]
            center = [1.0, 1.0]
            radius = 0.5
        "#;
        assert!(matches!(
            parse_world_toml(no_walls, None),
            Err(WorldFileError::NoWalls { .. })
        ));
        let no_size = no_walls.replace("[start]", "[floorplan]\nbitmap = \"x.png\"\n[start]");
        assert!(matches!(
            parse_world_toml(&no_size, None),
            Err(WorldFileError::MissingBitmapSize { .. })
        ));
        let bad_size = no_walls.replace(
            "[start]",
            "[floorplan]\nbitmap = \"x.png\"\nsize = [4.0, 0.0]\n[start]",
        );
        assert!(matches!(
            parse_world_toml(&bad_size, None),
            Err(WorldFileError::BadBitmapSize { .. })
        ));
    }

    #[test]
    fn a_start_outside_the_walls_is_refused_with_both_named() {
        let text = SQUARE_ROOM.replace("pose = [0.0, -1.0, 90.0]", "pose = [-9.5, -1.0, 0.0]");
        let error = parse_world_toml(&text, None).expect_err("start outside");
        assert!(
            matches!(error, WorldFileError::StartOutsideWalls { x_m, .. } if x_m == -9.5),
            "{error}"
        );
        assert!(error.to_string().contains("x -2 to 2"), "{error}");
    }

    #[test]
    fn zero_goal_radius_is_an_invalid_world() {
        let text = SQUARE_ROOM.replace("radius = 0.5", "radius = 0.0");
        assert!(matches!(
            parse_world_toml(&text, None),
            Err(WorldFileError::InvalidWorld {
                source: WorldError::BadGoalRadius { .. },
                ..
            })
        ));
    }
}
