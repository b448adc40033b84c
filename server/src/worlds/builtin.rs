//! The paper's four tasks (its Figure 1), embedded in the binary, and the lookup
//! that turns a command-line world argument into a [`World`].

use std::path::Path;

use super::world_file::{load_world_file, parse_world_toml_named, WorldFileError};
use crate::sim::World;

/// Names of the built-in worlds, in the paper's order.
pub const BUILTIN_WORLD_NAMES: [&str; 4] = ["t1", "t2", "t3", "t4"];

/// The world file text of a built-in world. They use wall segments only, no
/// bitmap, so their geometry is exact and needs no file beside the binary.
fn builtin_world_toml(name: &str) -> Option<&'static str> {
    match name {
        "t1" => Some(include_str!("../../worlds/t1.toml")),
        "t2" => Some(include_str!("../../worlds/t2.toml")),
        "t3" => Some(include_str!("../../worlds/t3.toml")),
        "t4" => Some(include_str!("../../worlds/t4.toml")),
        _ => None,
    }
}

/// A built-in world by name (`t1` to `t4`), or `None` for any other name.
pub fn builtin_world(name: &str) -> Option<World> {
    let text = builtin_world_toml(name)?;
    let world = parse_world_toml_named(text, None, &format!("built-in {name}"), name)
        // The texts are compiled in and every one is loaded by the tests below, so
        // a failure here is a bug in this crate, not something a user can cause.
        .expect("built-in world files are valid");
    Some(world)
}

/// A built-in world if `name_or_path` is one of [`BUILTIN_WORLD_NAMES`], else the
/// world file at that path (anything ending in `.toml`, or any existing file).
pub fn resolve_world(name_or_path: &str) -> Result<World, WorldFileError> {
    if let Some(world) = builtin_world(name_or_path) {
        return Ok(world);
    }
    let path = Path::new(name_or_path);
    let looks_like_world_file = path.extension().is_some_and(|ext| ext == "toml");
    if looks_like_world_file || path.is_file() {
        return load_world_file(path);
    }
    Err(WorldFileError::UnknownWorld {
        name: name_or_path.to_owned(),
        builtins: BUILTIN_WORLD_NAMES.join(", "),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::step::footprint_clearance_m;
    use crate::sim::RobotParams;
    use nalgebra::Point2;
    use std::cmp::Reverse;
    use std::collections::{BinaryHeap, HashMap, HashSet, VecDeque};

    fn all_builtins() -> Vec<World> {
        BUILTIN_WORLD_NAMES
            .iter()
            .map(|name| builtin_world(name).expect("built-in name"))
            .collect()
    }

    #[test]
    fn every_builtin_world_loads_under_its_own_name() {
        for (world, name) in all_builtins().iter().zip(BUILTIN_WORLD_NAMES) {
            assert_eq!(world.name, name);
            assert!(
                world.walls.len() >= 8,
                "{name}: {} walls",
                world.walls.len()
            );
        }
    }

    #[test]
    fn every_builtin_world_says_its_task_in_one_line() {
        for world in all_builtins() {
            let line = &world.description;
            assert!(
                line.len() > 20 && !line.contains('\n') && line.ends_with('.'),
                "{}: {line:?}",
                world.name
            );
        }
    }

    #[test]
    fn builtin_starts_and_goals_are_clear_of_walls() {
        let robot = RobotParams::default();
        for world in all_builtins() {
            let start_clearance_m = footprint_clearance_m(&robot, &world, &world.start);
            assert!(
                start_clearance_m >= 0.3,
                "{}: start footprint clearance {start_clearance_m} m",
                world.name
            );
            let goal_clearance_m = world.distance_to_walls_m(world.goal.center);
            assert!(
                goal_clearance_m >= 0.4,
                "{}: goal clearance {goal_clearance_m} m",
                world.name
            );
        }
    }

    #[test]
    fn builtin_start_headings_face_open_floor() {
        // Straight ahead of the start there is at least 1.5 m of free floor, so the
        // first forward command does not meet a wall.
        for world in all_builtins() {
            let ahead_m = world
                .cast_ray_m(world.start.position(), world.start.heading_rad, 8.0)
                .unwrap_or(8.0);
            assert!(ahead_m >= 1.5, "{}: wall {ahead_m} m ahead", world.name);
        }
    }

    /// Free floor reachable from the start on a grid of `cell_m` cells, where a cell
    /// is free if its centre is at least `clearance_m` from every wall.
    struct FloodFill {
        /// Cells reached, as (column, row) with the grid's lower-left corner at `origin`.
        reached: Vec<(usize, usize)>,
        origin: Point2<f32>,
        cell_m: f32,
    }

    impl FloodFill {
        fn centre(&self, (col, row): (usize, usize)) -> Point2<f32> {
            Point2::new(
                self.origin.x + (col as f32 + 0.5) * self.cell_m,
                self.origin.y + (row as f32 + 0.5) * self.cell_m,
            )
        }

        fn reaches(&self, point: Point2<f32>) -> bool {
            self.reached
                .iter()
                .any(|&cell| (self.centre(cell) - point).norm() <= 0.75 * self.cell_m)
        }
    }

    /// Breadth-first flood fill over the walls' bounding box plus a 1 m margin.
    /// If the walls had a gap, the fill would leak out into the margin.
    fn flood_fill_from_start(world: &World, cell_m: f32, clearance_m: f32) -> FloodFill {
        let margin_m = 1.0;
        let origin = world.bounds_min - nalgebra::Vector2::new(margin_m, margin_m);
        let extent = world.bounds_max - world.bounds_min;
        let n_cols = ((extent.x + 2.0 * margin_m) / cell_m).ceil() as usize;
        let n_rows = ((extent.y + 2.0 * margin_m) / cell_m).ceil() as usize;
        let mut fill = FloodFill {
            reached: Vec::new(),
            origin,
            cell_m,
        };
        let is_free = |cell: (usize, usize), fill: &FloodFill| {
            world.distance_to_walls_m(fill.centre(cell)) >= clearance_m
        };
        let start = world.start.position() - origin;
        let start_cell = (
            (start.x / cell_m).floor() as usize,
            (start.y / cell_m).floor() as usize,
        );
        let mut seen = vec![false; n_cols * n_rows];
        let mut queue = VecDeque::from([start_cell]);
        seen[start_cell.1 * n_cols + start_cell.0] = true;
        while let Some(cell) = queue.pop_front() {
            if !is_free(cell, &fill) {
                continue;
            }
            fill.reached.push(cell);
            let (col, row) = cell;
            let neighbours = [
                (col.wrapping_sub(1), row),
                (col + 1, row),
                (col, row.wrapping_sub(1)),
                (col, row + 1),
            ];
            for (n_col, n_row) in neighbours {
                if n_col < n_cols && n_row < n_rows && !seen[n_row * n_cols + n_col] {
                    seen[n_row * n_cols + n_col] = true;
                    queue.push_back((n_col, n_row));
                }
            }
        }
        fill
    }

    /// Length of the shortest 8-connected grid path from the start to the goal
    /// centre through cells at least `clearance_m` from the walls, metres.
    fn shortest_free_path_m(world: &World, cell_m: f32, clearance_m: f32) -> Option<f32> {
        let fill = flood_fill_from_start(world, cell_m, clearance_m);
        let free: HashSet<(usize, usize)> = fill.reached.iter().copied().collect();
        let start_cell = *fill.reached.first()?;
        // Dijkstra with step costs 1 and sqrt 2 (in cells); a diagonal step needs both
        // side cells free so the path does not cut a wall's corner. Costs enter the
        // heap as integer ten-thousandths of a cell because f32 is not `Ord`.
        let mut best: HashMap<(usize, usize), f32> = Default::default();
        let mut heap = BinaryHeap::new();
        best.insert(start_cell, 0.0);
        heap.push((Reverse(0u64), start_cell));
        while let Some((Reverse(cost_key), cell)) = heap.pop() {
            let cost = cost_key as f32 / 1e4;
            if cost > best[&cell] + 1e-3 {
                continue;
            }
            if (fill.centre(cell) - world.goal.center).norm() <= 0.75 * cell_m {
                return Some(cost * cell_m);
            }
            for (d_col, d_row) in [
                (-1i64, 0i64),
                (1, 0),
                (0, -1),
                (0, 1),
                (-1, -1),
                (-1, 1),
                (1, -1),
                (1, 1),
            ] {
                let next = (
                    (cell.0 as i64 + d_col) as usize,
                    (cell.1 as i64 + d_row) as usize,
                );
                let side_a = ((cell.0 as i64 + d_col) as usize, cell.1);
                let side_b = (cell.0, (cell.1 as i64 + d_row) as usize);
                if !free.contains(&next) || !free.contains(&side_a) || !free.contains(&side_b) {
                    continue;
                }
                let step = if d_col != 0 && d_row != 0 {
                    std::f32::consts::SQRT_2
                } else {
                    1.0
                };
                let next_cost = cost + step;
                if best.get(&next).is_none_or(|&old| next_cost < old) {
                    best.insert(next, next_cost);
                    heap.push((Reverse((next_cost * 1e4) as u64), next));
                }
            }
        }
        None
    }

    #[test]
    fn builtin_path_lengths_match_the_task_descriptions() {
        // Shortest paths keeping 0.3 m from every wall, within 15% of the intended
        // lengths: t1 about 7 m, t2 about 16 m, t3 about 18 m, t4 about 22 m.
        for (world, intended_m) in all_builtins().iter().zip([7.0f32, 16.0, 18.0, 22.0]) {
            let path_m = shortest_free_path_m(world, 0.1, 0.3).expect("goal reachable");
            assert!(
                (path_m / intended_m - 1.0).abs() <= 0.15,
                "{}: path {path_m} m, intended about {intended_m} m",
                world.name
            );
        }
    }

    #[test]
    fn builtin_goals_are_reachable_and_the_worlds_are_closed() {
        for world in all_builtins() {
            let fill = flood_fill_from_start(&world, 0.1, 0.3);
            assert!(
                !fill.reached.is_empty(),
                "{}: start cell is not free",
                world.name
            );
            assert!(
                fill.reaches(world.goal.center),
                "{}: goal not reachable with 0.3 m clearance",
                world.name
            );
            // Closed: every reached cell lies inside the walls' bounding box, so the
            // free floor the robot can reach is finite.
            for &cell in &fill.reached {
                let centre = fill.centre(cell);
                assert!(
                    centre.x > world.bounds_min.x
                        && centre.y > world.bounds_min.y
                        && centre.x < world.bounds_max.x
                        && centre.y < world.bounds_max.y,
                    "{}: flood fill leaked out at {centre:?}",
                    world.name
                );
            }
        }
    }

    #[test]
    fn flood_fill_detects_a_gap_in_the_walls() {
        // The check above must be able to fail: a room with a 1.2 m gap in its east
        // wall leaks into the margin.
        let text = r#"
            name = "leaky"
            walls = [[-2, -2, 2, -2], [2, -2, 2, -0.6], [2, 0.6, 2, 2], [2, 2, -2, 2], [-2, 2, -2, -2]]
            [start]
            pose = [0, 0, 0]
            [goal]
            center = [1, 1]
            radius = 0.5
        "#;
        let world = crate::worlds::parse_world_toml(text, None).expect("valid world");
        let fill = flood_fill_from_start(&world, 0.1, 0.3);
        assert!(fill.reached.iter().any(|&cell| fill.centre(cell).x > 2.0));
    }

    #[test]
    fn resolve_world_finds_builtins_and_files() {
        assert_eq!(resolve_world("t3").expect("built-in").name, "t3");
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("mine.toml");
        std::fs::write(&path, builtin_world_toml("t1").expect("t1 text")).expect("write");
        let world = resolve_world(path.to_str().expect("utf-8 temp path")).expect("file");
        assert_eq!(world.name, "t1");
    }

    #[test]
    fn unknown_world_name_lists_the_builtins() {
        let error = resolve_world("t9").expect_err("not a world");
        assert!(matches!(error, WorldFileError::UnknownWorld { .. }));
        let message = error.to_string();
        assert!(
            message.contains("\"t9\"") && message.contains("t1, t2, t3, t4"),
            "{message}"
        );
        // A missing .toml path is reported as an unreadable file, naming it.
        let missing = resolve_world("no/such/world.toml").expect_err("missing file");
        assert!(
            matches!(missing, WorldFileError::Unreadable { .. }),
            "{missing}"
        );
    }
}
