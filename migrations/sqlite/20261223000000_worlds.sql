-- Worlds people upload (POST /api/worlds): kept as they were uploaded, a
-- floorplan PNG with its size, start and goal, or a world file's TOML text,
-- and rebuilt into walls at every start, so a stored world is always what
-- the checks of this version of the server accept. Built-in worlds and those
-- of --world-dir are never stored.
--
-- content_sha256 is the SHA-256 of everything that makes the world (not its
-- name or upload time): uploading the same world again under its name is
-- recognised by it and changes nothing.
CREATE TABLE worlds (
    name TEXT PRIMARY KEY NOT NULL,
    content_sha256 TEXT NOT NULL,
    description TEXT NOT NULL,
    floorplan_png BLOB,
    size_w_m REAL,
    size_h_m REAL,
    start_x_m REAL,
    start_y_m REAL,
    start_heading_deg REAL,
    goal_x_m REAL,
    goal_y_m REAL,
    goal_radius_m REAL,
    world_toml TEXT,
    created_at TEXT NOT NULL,
    -- Exactly one source: a floorplan with all its numbers, or a world file.
    CHECK (
        (floorplan_png IS NOT NULL AND world_toml IS NULL
            AND size_w_m IS NOT NULL AND size_h_m IS NOT NULL
            AND start_x_m IS NOT NULL AND start_y_m IS NOT NULL
            AND start_heading_deg IS NOT NULL AND goal_x_m IS NOT NULL
            AND goal_y_m IS NOT NULL AND goal_radius_m IS NOT NULL)
        OR (floorplan_png IS NULL AND world_toml IS NOT NULL)
    )
);
