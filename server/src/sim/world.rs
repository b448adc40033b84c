//! A world: wall segments, the robot's start pose and the goal region.

use nalgebra::{Point2, Vector2};
use parry2d::query::{PointQuery, Ray, RayCast};
use parry2d::shape::Polyline;

use super::robot::Pose;

/// One straight piece of wall, in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// First end point.
    pub a: Point2<f32>,
    /// Second end point.
    pub b: Point2<f32>,
}

impl Segment {
    /// A segment from `(x1, y1)` to `(x2, y2)`.
    pub fn new(x1: f32, y1: f32, x2: f32, y2: f32) -> Segment {
        Segment {
            a: Point2::new(x1, y1),
            b: Point2::new(x2, y2),
        }
    }

    /// Length in metres.
    pub fn length_m(&self) -> f32 {
        (self.b - self.a).norm()
    }
}

/// The circular region the robot must reach.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    /// Centre of the region, metres.
    pub center: Point2<f32>,
    /// Radius of the region, metres.
    pub radius_m: f32,
}

impl Goal {
    /// Whether a point lies inside the goal region.
    pub fn contains(&self, point: Point2<f32>) -> bool {
        (point - self.center).norm() <= self.radius_m
    }
}

/// Why a world could not be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WorldError {
    /// A world needs at least one wall for the laser to see.
    #[error("world {0:?} has no walls")]
    NoWalls(String),
    /// Coordinates must be finite numbers.
    #[error("world {0:?} has a coordinate that is not a finite number")]
    NotFinite(String),
    /// A coordinate or the goal radius is beyond [`MAX_WORLD_COORDINATE_M`].
    #[error("world {name:?} has a coordinate of {value_m} m; coordinates must lie within {} m of the origin", MAX_WORLD_COORDINATE_M)]
    TooFar {
        /// World name.
        name: String,
        /// The first coordinate found beyond the limit.
        value_m: f32,
    },
    /// The goal radius must be positive.
    #[error("world {name:?} has a goal radius of {radius_m} m; it must be greater than 0")]
    BadGoalRadius {
        /// World name.
        name: String,
        /// The rejected radius.
        radius_m: f32,
    },
}

/// The largest coordinate (and goal radius) a world may have, metres: 10 km,
/// larger than any building, where `f32` still resolves a millimetre. The
/// world_file fuzz target found walls at 3.5e29 m that loaded: the square
/// of their length overflows `f32`, so their length, and the geometry the
/// laser and the footprint compute from it, was infinite.
pub const MAX_WORLD_COORDINATE_M: f32 = 10_000.0;

/// Walls, start and goal, with the walls indexed in a BVH for ray casts and
/// distance queries.
#[derive(Clone)]
pub struct World {
    /// Short name, such as `t1`.
    pub name: String,
    /// One line on the task, for a person choosing a world (empty if the
    /// world file gives none).
    pub description: String,
    /// Every wall segment.
    pub walls: Vec<Segment>,
    /// Where each episode starts.
    pub start: Pose,
    /// Where the robot must go.
    pub goal: Goal,
    /// Lower-left corner of the walls' bounding box.
    pub bounds_min: Point2<f32>,
    /// Upper-right corner of the walls' bounding box.
    pub bounds_max: Point2<f32>,
    /// The walls as one parry polyline of disjoint segments; it carries its own BVH.
    walls_shape: Polyline,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("name", &self.name)
            .field("n_walls", &self.walls.len())
            .field("start", &self.start)
            .field("goal", &self.goal)
            .finish()
    }
}

impl World {
    /// Builds a world and its wall BVH; degenerate (zero-length) segments are dropped.
    pub fn new(
        name: impl Into<String>,
        walls: Vec<Segment>,
        start: Pose,
        goal: Goal,
    ) -> Result<World, WorldError> {
        let name = name.into();
        let finite = |p: &Point2<f32>| p.x.is_finite() && p.y.is_finite();
        let all_finite = walls.iter().all(|s| finite(&s.a) && finite(&s.b))
            && start.x_m.is_finite()
            && start.y_m.is_finite()
            && start.heading_rad.is_finite()
            && finite(&goal.center)
            && goal.radius_m.is_finite();
        if !all_finite {
            return Err(WorldError::NotFinite(name));
        }
        let too_far = walls
            .iter()
            .flat_map(|s| [s.a.x, s.a.y, s.b.x, s.b.y])
            .chain([
                start.x_m,
                start.y_m,
                goal.center.x,
                goal.center.y,
                goal.radius_m,
            ])
            .find(|value_m| value_m.abs() > MAX_WORLD_COORDINATE_M);
        if let Some(value_m) = too_far {
            return Err(WorldError::TooFar { name, value_m });
        }
        if goal.radius_m <= 0.0 {
            return Err(WorldError::BadGoalRadius {
                name,
                radius_m: goal.radius_m,
            });
        }
        let walls: Vec<Segment> = walls.into_iter().filter(|s| s.length_m() > 1e-6).collect();
        if walls.is_empty() {
            return Err(WorldError::NoWalls(name));
        }
        let mut vertices = Vec::with_capacity(walls.len() * 2);
        let mut indices = Vec::with_capacity(walls.len());
        let mut bounds_min = Point2::new(f32::INFINITY, f32::INFINITY);
        let mut bounds_max = Point2::new(f32::NEG_INFINITY, f32::NEG_INFINITY);
        for (segment_idx, segment) in walls.iter().enumerate() {
            vertices.push(segment.a);
            vertices.push(segment.b);
            let first = (segment_idx * 2) as u32;
            indices.push([first, first + 1]);
            for p in [segment.a, segment.b] {
                bounds_min = bounds_min.inf(&p);
                bounds_max = bounds_max.sup(&p);
            }
        }
        let walls_shape = Polyline::new(vertices, Some(indices));
        Ok(World {
            name,
            description: String::new(),
            walls,
            start,
            goal,
            bounds_min,
            bounds_max,
            walls_shape,
        })
    }

    /// The walls as a parry shape (a polyline with a BVH), in world coordinates.
    pub fn walls_shape(&self) -> &Polyline {
        &self.walls_shape
    }

    /// Distance along a ray from `origin` in direction `angle_rad` to the first wall,
    /// or `None` if no wall is hit within `max_range_m`.
    pub fn cast_ray_m(&self, origin: Point2<f32>, angle_rad: f32, max_range_m: f32) -> Option<f32> {
        let (sin, cos) = angle_rad.sin_cos();
        let ray = Ray::new(origin, Vector2::new(cos, sin));
        self.walls_shape.cast_local_ray(&ray, max_range_m, true)
    }

    /// Distance from a point to the nearest wall, metres.
    pub fn distance_to_walls_m(&self, point: Point2<f32>) -> f32 {
        self.walls_shape.distance_to_local_point(&point, true)
    }
}

/// A corridor 2 m wide along x from -5 to 5 m, closed at x = 5 and, where
/// `closed_at_both_ends`, at x = -5 too; the robot starts at the origin
/// facing +x and the goal, 0.5 m in radius, is on the axis at `goal_x_m`.
/// The step's and the episode's tests share it, so the world is written once.
#[cfg(test)]
pub(crate) fn test_corridor(goal_x_m: f32, closed_at_both_ends: bool) -> World {
    let mut walls = vec![
        Segment::new(-5.0, -1.0, 5.0, -1.0),
        Segment::new(-5.0, 1.0, 5.0, 1.0),
        Segment::new(5.0, -1.0, 5.0, 1.0),
    ];
    if closed_at_both_ends {
        walls.push(Segment::new(-5.0, -1.0, -5.0, 1.0));
    }
    World::new(
        "corridor",
        walls,
        Pose::new(0.0, 0.0, 0.0),
        Goal {
            center: Point2::new(goal_x_m, 0.0),
            radius_m: 0.5,
        },
    )
    .expect("valid world")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_room() -> World {
        // A 4 m square room centred on the origin.
        let walls = vec![
            Segment::new(-2.0, -2.0, 2.0, -2.0),
            Segment::new(2.0, -2.0, 2.0, 2.0),
            Segment::new(2.0, 2.0, -2.0, 2.0),
            Segment::new(-2.0, 2.0, -2.0, -2.0),
        ];
        World::new(
            "square",
            walls,
            Pose::new(0.0, 0.0, 0.0),
            Goal {
                center: Point2::new(1.0, 1.0),
                radius_m: 0.5,
            },
        )
        .expect("valid world")
    }

    #[test]
    fn ray_from_centre_hits_each_wall_at_two_metres() {
        let world = square_room();
        for angle_deg in [0.0f32, 90.0, 180.0, 270.0] {
            let hit = world
                .cast_ray_m(Point2::origin(), angle_deg.to_radians(), 8.0)
                .expect("wall in range");
            assert!((hit - 2.0).abs() < 1e-4, "angle {angle_deg}: {hit}");
        }
    }

    #[test]
    fn diagonal_ray_hits_corner_at_two_root_two() {
        let world = square_room();
        let hit = world
            .cast_ray_m(Point2::origin(), 45f32.to_radians(), 8.0)
            .expect("corner in range");
        assert!((hit - 2.0 * 2f32.sqrt()).abs() < 1e-3, "{hit}");
    }

    #[test]
    fn ray_from_off_centre_point_hits_near_wall_first() {
        let world = square_room();
        let origin = Point2::new(1.5, 0.0);
        let hit = world.cast_ray_m(origin, 0.0, 8.0).expect("wall in range");
        assert!((hit - 0.5).abs() < 1e-4);
        let hit_back = world
            .cast_ray_m(origin, std::f32::consts::PI, 8.0)
            .expect("wall in range");
        assert!((hit_back - 3.5).abs() < 1e-4);
    }

    #[test]
    fn ray_beyond_max_range_reports_no_hit() {
        let world = square_room();
        assert_eq!(world.cast_ray_m(Point2::origin(), 0.0, 1.5), None);
    }

    #[test]
    fn distance_to_walls_is_to_the_nearest_wall() {
        let world = square_room();
        let d = world.distance_to_walls_m(Point2::new(1.25, -0.5));
        assert!((d - 0.75).abs() < 1e-5);
    }

    #[test]
    fn rejects_coordinates_beyond_ten_kilometres() {
        let goal = Goal {
            center: Point2::origin(),
            radius_m: 0.5,
        };
        let far_wall = vec![Segment::new(-0.5, 3.5e29, -0.5, -3.5e29)];
        assert_eq!(
            World::new("far", far_wall, Pose::new(0.0, 0.0, 0.0), goal).unwrap_err(),
            WorldError::TooFar {
                name: "far".into(),
                value_m: 3.5e29
            }
        );
        let edge_wall = vec![Segment::new(-10_000.0, 0.0, 10_000.0, 0.0)];
        assert!(World::new("edge", edge_wall, Pose::new(0.0, 0.0, 0.0), goal).is_ok());
    }

    #[test]
    fn rejects_world_without_walls_and_bad_goal() {
        let goal = Goal {
            center: Point2::origin(),
            radius_m: 0.5,
        };
        assert_eq!(
            World::new("empty", vec![], Pose::new(0.0, 0.0, 0.0), goal).unwrap_err(),
            WorldError::NoWalls("empty".into())
        );
        let bad_goal = Goal {
            center: Point2::origin(),
            radius_m: 0.0,
        };
        assert!(matches!(
            World::new(
                "g",
                vec![Segment::new(0.0, 0.0, 1.0, 0.0)],
                Pose::new(0.0, 0.0, 0.0),
                bad_goal
            ),
            Err(WorldError::BadGoalRadius { .. })
        ));
    }
}
