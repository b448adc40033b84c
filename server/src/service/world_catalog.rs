//! Every world sessions may use, in the order they are listed: the built-in
//! ones, those of `--world-dir` by name, then those people uploaded by name.
//! Each with where it came from and its episodes' default step limits.
//!
//! Invariant: names are unique across the three kinds; only uploaded worlds
//! are added or removed while the server runs (built-in and folder worlds
//! are read-only).

use std::sync::Arc;

use crate::sim::{RobotParams, World};
use crate::store::{WorldRow, WorldSourceRow};
use crate::teacher::{plan_route, TeacherParams};
use crate::worlds::step_limits::{episode_step_limits, EpisodeStepLimits};
use crate::worlds::upload::{
    check_world_toml, check_world_upload, CheckedWorld, UploadError, WorldUpload,
};
use crate::worlds::{builtin_world, BUILTIN_WORLD_NAMES};

/// Where a world came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WorldOrigin {
    /// t1 to t4, built into the binary.
    Builtin,
    /// A file of `--world-dir`, read at start.
    Folder,
    /// Uploaded with `POST /api/worlds`, kept in the database.
    Uploaded,
}

impl WorldOrigin {
    /// Its name on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            WorldOrigin::Builtin => "builtin",
            WorldOrigin::Folder => "folder",
            WorldOrigin::Uploaded => "uploaded",
        }
    }
}

/// One world of the catalog.
#[derive(Clone, Debug)]
pub struct CatalogWorld {
    /// The world.
    pub world: Arc<World>,
    /// Where it came from.
    pub origin: WorldOrigin,
    /// Its episodes' step limits when a request gives none.
    pub step_limits: EpisodeStepLimits,
}

impl CatalogWorld {
    /// A world with the step limits its teacher's route gives; a world the
    /// teacher cannot plan in (a folder's file may be one) gets the
    /// reference limits.
    pub fn planned(world: World, origin: WorldOrigin) -> CatalogWorld {
        let route_length_m = plan_route(&world, &RobotParams::default(), &TeacherParams::default())
            .map_or(f32::NAN, |route| route.length_m());
        CatalogWorld {
            world: Arc::new(world),
            origin,
            step_limits: episode_step_limits(route_length_m, metres_per_step()),
        }
    }

    /// An uploaded world, checked, with the limits of its checked route.
    pub fn uploaded(checked: CheckedWorld) -> CatalogWorld {
        CatalogWorld {
            step_limits: episode_step_limits(checked.route.length_m(), metres_per_step()),
            world: Arc::new(checked.world),
            origin: WorldOrigin::Uploaded,
        }
    }
}

/// How far the robot of every session drives a step at full speed: the
/// default forward speed over the default control step (no session tunes
/// either).
fn metres_per_step() -> f32 {
    crate::learn::ActionVelocities::default().forward_m_s
        * crate::sim::SimParams::default().control_step_s
}

/// The worlds, in listing order.
#[derive(Clone, Debug, Default)]
pub struct WorldCatalog {
    worlds: Vec<CatalogWorld>,
}

impl WorldCatalog {
    /// The built-in worlds, then `folder_worlds` by name (their names are
    /// checked to be their own by [`crate::worlds::load_world_dir`]), then
    /// every stored upload that still passes this server's checks and whose
    /// name no other world took; those that do not are logged and left out
    /// (their sessions answer 503 until the world is offered again).
    pub fn new(folder_worlds: Vec<World>, stored: &[WorldRow]) -> WorldCatalog {
        let mut catalog = WorldCatalog::default();
        for name in BUILTIN_WORLD_NAMES {
            if let Some(world) = builtin_world(name) {
                catalog.push(CatalogWorld::planned(world, WorldOrigin::Builtin));
            }
        }
        let mut folder_worlds = folder_worlds;
        folder_worlds.sort_by(|a, b| a.name.cmp(&b.name));
        for world in folder_worlds {
            if catalog.get(&world.name).is_none() {
                catalog.push(CatalogWorld::planned(world, WorldOrigin::Folder));
            }
        }
        for row in stored {
            if catalog.get(&row.name).is_some() {
                tracing::warn!(world = %row.name, "an uploaded world is hidden by a world file of the same name");
                continue;
            }
            match checked_world_from_row(row) {
                Ok(checked) => catalog.push(CatalogWorld::uploaded(checked)),
                Err(error) => tracing::warn!(
                    world = %row.name, %error,
                    "an uploaded world no longer passes this server's checks; it is not offered"
                ),
            }
        }
        catalog
    }

    fn push(&mut self, world: CatalogWorld) {
        self.worlds.push(world);
    }

    /// The world of that name.
    pub fn get(&self, name: &str) -> Option<&CatalogWorld> {
        self.worlds.iter().find(|entry| entry.world.name == name)
    }

    /// Every world, in listing order.
    pub fn worlds(&self) -> &[CatalogWorld] {
        &self.worlds
    }

    /// Every name, in listing order.
    pub fn names(&self) -> Vec<String> {
        self.worlds
            .iter()
            .map(|entry| entry.world.name.clone())
            .collect()
    }

    /// Adds an uploaded world among the uploaded ones by name. The caller
    /// has checked the name is free.
    pub fn add_uploaded(&mut self, world: CatalogWorld) {
        let at = self
            .worlds
            .iter()
            .position(|entry| {
                entry.origin == WorldOrigin::Uploaded && entry.world.name > world.world.name
            })
            .unwrap_or(self.worlds.len());
        self.worlds.insert(at, world);
    }

    /// Removes the world of that name.
    pub fn remove(&mut self, name: &str) {
        self.worlds.retain(|entry| entry.world.name != name);
    }
}

/// Rebuilds a stored upload with today's checks.
pub fn checked_world_from_row(row: &WorldRow) -> Result<CheckedWorld, UploadError> {
    let robot = RobotParams::default();
    let teacher = TeacherParams::default();
    match &row.source {
        WorldSourceRow::Floorplan {
            png,
            size_m,
            start,
            goal,
        } => check_world_upload(
            &WorldUpload {
                name: row.name.clone(),
                floorplan_png: png.clone(),
                size_m: size_m.map(|v| v as f32),
                start: start.map(|v| v as f32),
                goal: goal.map(|v| v as f32),
                description: row.description.clone(),
            },
            &robot,
            &teacher,
        ),
        WorldSourceRow::Toml(text) => check_world_toml(text, &robot, &teacher),
    }
}
