//! The handlers of worlds people bring: upload one, preview a floorplan
//! while placing its start and goal, delete one no session uses. Each
//! needs the admin key when the server has one, checked before the body.

use axum::http::{HeaderMap, StatusCode};
use base64::Engine;

use crate::service::convert::world_wire;
use crate::service::error::{ApiError, ApiJson, ApiPath, ErrorBody, ErrorDetail};
use crate::service::registry::WorldSource;
use crate::service::routes::AppState;
use crate::service::wire::{
    LaserPreviewWire, PreviewWorldRequest, UploadWorldRequest, WorldPreviewWire, WorldWire,
};
use crate::sim::{RobotParams, SimParams};
use crate::teacher::TeacherParams;
use crate::worlds::upload::{preview_floorplan, WorldUpload, MAX_FLOORPLAN_PNG_BYTES};
use axum::extract::State;

/// Largest body of `POST /api/worlds` and its preview: a 4 MB PNG in base64
/// (a third larger) with its JSON around it, or a world file's text.
pub const MAX_WORLD_BODY_BYTES: usize = MAX_FLOORPLAN_PNG_BYTES / 3 * 4 + 64 * 1024;

/// Uploads a world: checked (down to whether the robot can reach the goal),
/// stored, and offered to sessions at once.
#[utoipa::path(post, path = "/api/worlds", request_body = UploadWorldRequest,
    params(("X-Admin-Key" = Option<String>, Header, description = "the server's admin key, when it has one")),
    responses((status = 201, body = WorldWire, description = "stored"),
        (status = 200, body = WorldWire, description = "the same world was stored under that name already"),
        (status = 400, body = ErrorBody), (status = 401, body = ErrorBody), (status = 413, body = ErrorBody),
        (status = 503, body = ErrorBody, description = "the database takes no writes")))]
pub async fn upload_world(
    State(registry): State<AppState>,
    headers: HeaderMap,
    request: Result<ApiJson<UploadWorldRequest>, ApiError>,
) -> Result<(StatusCode, ApiJson<WorldWire>), ApiError> {
    if !registry.access_policy().admits_session_creation(&headers) {
        return Err(ApiError::AdminKeyRequired);
    }
    let ApiJson(request) = request?;
    let source = world_source(request)?;
    let (created, entry) = registry.upload_world(source).await?;
    let status = if created {
        StatusCode::CREATED
    } else {
        StatusCode::OK
    };
    Ok((status, ApiJson(world_wire(&entry))))
}

/// What the page draws while a person places a start and a goal: the traced
/// walls, the laser scan at the start, the teacher's route, and the first
/// reason an upload would be refused. Stores nothing.
#[utoipa::path(post, path = "/api/worlds/preview", request_body = PreviewWorldRequest,
    params(("X-Admin-Key" = Option<String>, Header, description = "the server's admin key, when it has one")),
    responses((status = 200, body = WorldPreviewWire),
        (status = 400, body = ErrorBody, description = "the floorplan itself is refused: nothing to draw"),
        (status = 401, body = ErrorBody), (status = 413, body = ErrorBody)))]
pub async fn preview_world(
    State(registry): State<AppState>,
    headers: HeaderMap,
    request: Result<ApiJson<PreviewWorldRequest>, ApiError>,
) -> Result<ApiJson<WorldPreviewWire>, ApiError> {
    if !registry.access_policy().admits_session_creation(&headers) {
        return Err(ApiError::AdminKeyRequired);
    }
    let ApiJson(request) = request?;
    let png = decode_png_base64(&request.floorplan_png_base64)?;
    let start = request.start.map(|s| [s.x, s.y, s.heading_deg]);
    let goal = request.goal.map(|g| [g.x, g.y, g.radius_m]);
    let size_m = request.size_m;
    let sim = SimParams::default();
    let laser = sim.laser.clone();
    let preview = tokio::task::spawn_blocking(move || {
        preview_floorplan(
            &png,
            size_m,
            start,
            goal,
            &RobotParams::default(),
            &laser,
            &TeacherParams::default(),
        )
    })
    .await
    .map_err(|error| ApiError::Internal(format!("preview world: {error}")))?
    .map_err(|error| ApiError::bad_request(error.code(), error.to_string()))?;
    let (bounds_min, bounds_max) = preview.walls.iter().fold(
        ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]),
        |(min, max), wall| {
            (
                [
                    min[0].min(wall.a.x.min(wall.b.x)),
                    min[1].min(wall.a.y.min(wall.b.y)),
                ],
                [
                    max[0].max(wall.a.x.max(wall.b.x)),
                    max[1].max(wall.a.y.max(wall.b.y)),
                ],
            )
        },
    );
    Ok(ApiJson(WorldPreviewWire {
        walls: preview
            .walls
            .iter()
            .map(|wall| [wall.a.x, wall.a.y, wall.b.x, wall.b.y])
            .collect(),
        bounds_min,
        bounds_max,
        problem: preview.problem.map(|problem| ErrorDetail {
            code: problem.code().to_string(),
            message: problem.to_string(),
        }),
        laser: preview.laser_ranges_m.map(|ranges_m| LaserPreviewWire {
            ranges_m,
            field_of_view_deg: sim.laser.fov_rad.to_degrees(),
            max_range_m: sim.laser.max_range_m,
            mount_offset_m: sim.laser.mount_offset_m,
        }),
        route_length_m: preview.route.as_ref().map(|route| route.length_m()),
        route: preview
            .route
            .map(|route| route.waypoints.iter().map(|p| [p.x, p.y]).collect()),
    }))
}

/// Deletes an uploaded world, unless a session is taught in it.
#[utoipa::path(delete, path = "/api/worlds/{name}", params(("name" = String, Path),
        ("X-Admin-Key" = Option<String>, Header, description = "the server's admin key, when it has one")),
    responses((status = 204, description = "deleted"), (status = 401, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 409, body = ErrorBody, description = "`world_in_use`: sessions use it; `world_read_only`: built in or from --world-dir"),
        (status = 503, body = ErrorBody, description = "the database takes no writes")))]
pub async fn delete_world(
    State(registry): State<AppState>,
    ApiPath(name): ApiPath<String>,
    headers: HeaderMap,
) -> Result<StatusCode, ApiError> {
    if !registry.access_policy().admits_session_creation(&headers) {
        return Err(ApiError::AdminKeyRequired);
    }
    registry.delete_world(&name).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// The upload a request describes: a world file's text alone, or a
/// floorplan with every one of its fields.
fn world_source(request: UploadWorldRequest) -> Result<WorldSource, ApiError> {
    if let Some(text) = request.world_toml {
        let floorplan_fields = [
            ("name", request.name.is_some()),
            ("description", request.description.is_some()),
            (
                "floorplan_png_base64",
                request.floorplan_png_base64.is_some(),
            ),
            ("size_m", request.size_m.is_some()),
            ("start", request.start.is_some()),
            ("goal", request.goal.is_some()),
        ];
        let given: Vec<&str> = floorplan_fields
            .iter()
            .filter(|(_, given)| *given)
            .map(|(field, _)| *field)
            .collect();
        if !given.is_empty() {
            return Err(ApiError::bad_request(
                "mixed_world_sources",
                format!(
                    "world_toml comes alone (the file names its world and holds its start and goal); also given: {}",
                    given.join(", ")
                ),
            ));
        }
        return Ok(WorldSource::Toml(text));
    }
    let missing = |field: &str| {
        ApiError::bad_request(
            "missing_field",
            format!("a floorplan upload needs {field} (or give world_toml instead)"),
        )
    };
    let name = request.name.ok_or_else(|| missing("name"))?;
    let png_base64 = request
        .floorplan_png_base64
        .ok_or_else(|| missing("floorplan_png_base64"))?;
    let size_m = request.size_m.ok_or_else(|| missing("size_m"))?;
    let start = request.start.ok_or_else(|| missing("start"))?;
    let goal = request.goal.ok_or_else(|| missing("goal"))?;
    Ok(WorldSource::Floorplan(WorldUpload {
        name,
        floorplan_png: decode_png_base64(&png_base64)?,
        size_m,
        start: [start.x, start.y, start.heading_deg],
        goal: [goal.x, goal.y, goal.radius_m],
        description: request.description.unwrap_or_default(),
    }))
}

/// The PNG's bytes from standard base64 (a `data:image/png;base64,` prefix,
/// as a browser's FileReader gives, is taken too).
fn decode_png_base64(text: &str) -> Result<Vec<u8>, ApiError> {
    let text = text
        .strip_prefix("data:image/png;base64,")
        .unwrap_or(text)
        .trim();
    base64::engine::general_purpose::STANDARD
        .decode(text)
        .map_err(|error| {
            ApiError::bad_request(
                "invalid_base64",
                format!("floorplan_png_base64 is not standard base64: {error}"),
            )
        })
}
