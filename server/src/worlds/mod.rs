//! World files at the edge: TOML descriptions with an optional Player/Stage
//! bitmap, read into [`crate::sim::World`], and the built-in tasks t1 to t4.
//!
//! Read in this order: [`world_file`] (the TOML format and its errors),
//! [`bitmap`] (PNG to wall pixels), [`builtin`] (the paper's four tasks and
//! name-or-path lookup), [`upload`] (a floorplan a person uploads, checked
//! down to whether the goal can be reached).
//!
//! Invariant: this is the only module that reads world files or decodes images;
//! `sim` receives plain segments and never sees serde or a path.

pub mod bitmap;
pub mod builtin;
pub mod step_limits;
pub mod upload;
pub mod world_dir;
pub mod world_file;

pub use builtin::{builtin_world, resolve_world, BUILTIN_WORLD_NAMES};
pub use world_dir::{load_world_dir, WorldDirError};
pub use world_file::{load_world_file, parse_world_toml, WorldFileError};
