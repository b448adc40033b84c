//! `teachbot serve --world-dir DIR`: every world file of a folder, loaded
//! once at start and served read-only beside the built-in worlds.

use std::path::{Path, PathBuf};

use super::builtin::BUILTIN_WORLD_NAMES;
use super::upload::is_simple_world_name;
use super::world_file::{load_world_file, WorldFileError};
use crate::sim::World;

/// Why a world folder could not be loaded; the server does not start.
#[derive(Debug, thiserror::Error)]
pub enum WorldDirError {
    /// The folder cannot be listed.
    #[error("cannot read the world folder {path}: {source}")]
    Unreadable {
        /// The folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A world file in it does not load.
    #[error(transparent)]
    BadFile(#[from] WorldFileError),
    /// A world's name is not one sessions and URLs can use.
    #[error("{file}: the world name {name:?} is not a simple identifier (a-z, 0-9, '-', '_')")]
    BadName {
        /// The file.
        file: PathBuf,
        /// Its world's name.
        name: String,
    },
    /// Two files name the same world, or one takes a built-in world's name.
    #[error("{file}: the world name {name:?} is already taken ({by})")]
    NameTaken {
        /// The file.
        file: PathBuf,
        /// The name.
        name: String,
        /// What took it first.
        by: String,
    },
}

/// Every `*.toml` world file directly in `dir`, in file-name order. Each is
/// named by its `name` key, or else by its file's stem; the names must be
/// simple identifiers, distinct, and none a built-in world's.
pub fn load_world_dir(dir: &Path) -> Result<Vec<World>, WorldDirError> {
    let unreadable = |source| WorldDirError::Unreadable {
        path: dir.to_path_buf(),
        source,
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(unreadable)?
        .map(|entry| entry.map(|entry| entry.path()))
        .collect::<Result<_, _>>()
        .map_err(unreadable)?;
    files.retain(|path| path.extension().is_some_and(|ext| ext == "toml") && path.is_file());
    files.sort();
    let mut worlds: Vec<(PathBuf, World)> = Vec::new();
    for file in files {
        let world = load_world_file(&file)?;
        if !is_simple_world_name(&world.name) {
            return Err(WorldDirError::BadName {
                file,
                name: world.name,
            });
        }
        if BUILTIN_WORLD_NAMES.contains(&world.name.as_str()) {
            return Err(WorldDirError::NameTaken {
                file,
                name: world.name,
                by: "a built-in world".into(),
            });
        }
        if let Some((first, _)) = worlds.iter().find(|(_, other)| other.name == world.name) {
            return Err(WorldDirError::NameTaken {
                by: first.display().to_string(),
                file,
                name: world.name,
            });
        }
        worlds.push((file, world));
    }
    Ok(worlds.into_iter().map(|(_, world)| world).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROOM: &str = r#"
        description = "A square room."
        walls = [[-3, -3, 3, -3], [3, -3, 3, 3], [3, 3, -3, 3], [-3, 3, -3, -3]]
        [start]
        pose = [-1.5, -1.5, 45.0]
        [goal]
        center = [1.5, 1.5]
        radius = 0.5
    "#;

    #[test]
    fn every_world_file_of_the_folder_loads_in_name_order() {
        let dir = tempfile::tempdir().expect("temp dir");
        std::fs::write(dir.path().join("lab.toml"), ROOM).expect("write");
        std::fs::write(
            dir.path().join("ward.toml"),
            format!("name = \"ward-b\"\n{ROOM}"),
        )
        .expect("write");
        std::fs::write(dir.path().join("notes.txt"), "not a world").expect("write");
        let worlds = load_world_dir(dir.path()).expect("loads");
        let names: Vec<&str> = worlds.iter().map(|w| w.name.as_str()).collect();
        assert_eq!(names, ["lab", "ward-b"]);
        assert_eq!(worlds[0].description, "A square room.");
    }

    #[test]
    fn a_bad_file_a_taken_name_or_a_missing_folder_is_refused_by_name() {
        let dir = tempfile::tempdir().expect("temp dir");
        std::fs::write(dir.path().join("t1.toml"), ROOM).expect("write");
        let error = load_world_dir(dir.path()).expect_err("t1 is built in");
        assert!(error.to_string().contains("built-in"), "{error}");

        let dir = tempfile::tempdir().expect("temp dir");
        std::fs::write(dir.path().join("a.toml"), format!("name = \"lab\"\n{ROOM}"))
            .expect("write");
        std::fs::write(dir.path().join("b.toml"), format!("name = \"lab\"\n{ROOM}"))
            .expect("write");
        let error = load_world_dir(dir.path()).expect_err("lab twice");
        assert!(
            error.to_string().contains("a.toml") && error.to_string().contains("b.toml"),
            "{error}"
        );

        let dir = tempfile::tempdir().expect("temp dir");
        std::fs::write(dir.path().join("Big Lab.toml"), ROOM).expect("write");
        let error = load_world_dir(dir.path()).expect_err("not a simple name");
        assert!(matches!(error, WorldDirError::BadName { .. }), "{error}");

        let dir = tempfile::tempdir().expect("temp dir");
        std::fs::write(dir.path().join("broken.toml"), "walls = ").expect("write");
        let error = load_world_dir(dir.path()).expect_err("bad TOML");
        assert!(error.to_string().contains("broken.toml"), "{error}");

        let error = load_world_dir(Path::new("/nonexistent/worlds")).expect_err("no folder");
        assert!(error.to_string().contains("/nonexistent/worlds"), "{error}");
    }
}
