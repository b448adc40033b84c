//! The one error type of the HTTP API: every failure becomes
//! `{"error": {"code", "message"}}` with a fitting status. Internal details are
//! logged, never sent to the client.

use axum::extract::rejection::{JsonRejection, PathRejection, QueryRejection};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;
use utoipa::ToSchema;

/// What went wrong with a request.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// Missing or wrong token. Says nothing about whether the session exists.
    #[error("a valid session token is required (Authorization: Bearer <token>)")]
    Unauthorized,
    /// Creating a session needs the server's admin key, and the request did
    /// not carry it.
    #[error("this server needs its admin key to create a session (header X-Admin-Key)")]
    AdminKeyRequired,
    /// The request is understood but not allowed (a WebSocket from another
    /// site's page).
    #[error("{0}")]
    Forbidden(String),
    /// Nothing of that name (for a valid token: another session's id, an
    /// unknown episode, an unknown path).
    #[error("{0}")]
    NotFound(String),
    /// The request is malformed or a value is out of range.
    #[error("{message}")]
    BadRequest {
        /// Machine-readable code, e.g. `invalid_json`, `unknown_world`.
        code: &'static str,
        /// What to fix.
        message: String,
    },
    /// The request does not fit the session's phase (e.g. a second episode
    /// while one runs).
    #[error("{0}")]
    Conflict(String),
    /// A conflict with a code of its own (a world in use, a read-only world).
    #[error("{message}")]
    CodedConflict {
        /// Machine-readable code, e.g. `world_in_use`.
        code: &'static str,
        /// What stands in the way.
        message: String,
    },
    /// The body is over the endpoint's size limit.
    #[error("{0}")]
    PayloadTooLarge(String),
    /// The server is at a limit that protects it (sessions, memory); try
    /// again later.
    #[error("{0}")]
    Unavailable(String),
    /// The database cannot take writes for now (a full disk, a read-only
    /// file); the message names the cause. Nothing was changed; try again
    /// once the operator has made room.
    #[error("{0}")]
    StorageUnavailable(String),
    /// Another instance runs the session (it holds the session's lease):
    /// answered 307 to that instance's advertised URL, with the request's
    /// path and query (`redirect_to_owner` adds them).
    #[error(
        "session {session_id} is run by the instance at {owner}; send its requests there \
         (or retry in {retry_after_s} s: it is taken over if that instance is gone)"
    )]
    RunElsewhere {
        /// The session.
        session_id: String,
        /// The owner's advertised URL.
        owner: String,
        /// Seconds until its lease expires unless renewed.
        retry_after_s: u64,
    },
    /// The method is not served on this path.
    #[error("method not allowed on this path")]
    MethodNotAllowed,
    /// A failure inside the server; logged, and reported without details.
    #[error("internal error")]
    Internal(String),
}

impl ApiError {
    /// A 400 with a code and a message.
    pub fn bad_request(code: &'static str, message: impl Into<String>) -> ApiError {
        ApiError::BadRequest {
            code,
            message: message.into(),
        }
    }

    /// A 409 with a code and a message.
    pub fn coded_conflict(code: &'static str, message: impl Into<String>) -> ApiError {
        ApiError::CodedConflict {
            code,
            message: message.into(),
        }
    }

    /// The HTTP status of this error.
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::Unauthorized | ApiError::AdminKeyRequired => StatusCode::UNAUTHORIZED,
            ApiError::Forbidden(_) => StatusCode::FORBIDDEN,
            ApiError::NotFound(_) => StatusCode::NOT_FOUND,
            ApiError::BadRequest { .. } => StatusCode::BAD_REQUEST,
            ApiError::Conflict(_) | ApiError::CodedConflict { .. } => StatusCode::CONFLICT,
            ApiError::PayloadTooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            ApiError::RunElsewhere { .. } => StatusCode::TEMPORARY_REDIRECT,
            ApiError::Unavailable(_) | ApiError::StorageUnavailable(_) => {
                StatusCode::SERVICE_UNAVAILABLE
            }
            ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// The machine-readable code of this error.
    pub fn code(&self) -> &'static str {
        match self {
            ApiError::Unauthorized => "unauthorized",
            ApiError::AdminKeyRequired => "admin_key_required",
            ApiError::Forbidden(_) => "forbidden",
            ApiError::NotFound(_) => "not_found",
            ApiError::BadRequest { code, .. } => code,
            ApiError::Conflict(_) => "conflict",
            ApiError::CodedConflict { code, .. } => code,
            ApiError::PayloadTooLarge(_) => "payload_too_large",
            ApiError::MethodNotAllowed => "method_not_allowed",
            ApiError::RunElsewhere { .. } => "session_elsewhere",
            ApiError::Unavailable(_) => "unavailable",
            ApiError::StorageUnavailable(_) => "storage_unavailable",
            ApiError::Internal(_) => "internal",
        }
    }

    /// The body sent to the client.
    pub fn body(&self) -> ErrorBody {
        ErrorBody {
            error: ErrorDetail {
                code: self.code().to_string(),
                message: self.to_string(),
            },
        }
    }
}

/// The advertised URL of the instance that runs a session, on a
/// [`ApiError::RunElsewhere`] response until `redirect_to_owner` turns it
/// into the `Location` header.
#[derive(Clone, Debug)]
pub struct SessionOwner(pub String);

/// Middleware: a response that names the session's owner gets `Location`,
/// the owner's URL with this request's path and query, so a client that
/// follows redirects reaches the instance that runs the session.
pub async fn redirect_to_owner(
    request: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    let path_and_query = request
        .uri()
        .path_and_query()
        .map(|path| path.as_str().to_owned())
        .unwrap_or_default();
    let mut response = next.run(request).await;
    if let Some(SessionOwner(owner)) = response.extensions_mut().remove::<SessionOwner>() {
        let location = format!("{}{path_and_query}", owner.trim_end_matches('/'));
        if let Ok(value) = axum::http::HeaderValue::from_str(&location) {
            response
                .headers_mut()
                .insert(axum::http::header::LOCATION, value);
        }
    }
    response
}

/// The JSON body of every error response.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct ErrorBody {
    /// The error.
    pub error: ErrorDetail,
}

/// Code and message of an error.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct ErrorDetail {
    /// Machine-readable code.
    pub code: String,
    /// Human-readable message.
    pub message: String,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if let ApiError::Internal(detail) = &self {
            tracing::error!(%detail, "internal error");
        }
        if let ApiError::StorageUnavailable(message) = &self {
            tracing::warn!(%message, "request refused: storage unavailable");
        }
        let mut response = (self.status(), Json(self.body())).into_response();
        if let ApiError::RunElsewhere {
            owner,
            retry_after_s,
            ..
        } = &self
        {
            if let Ok(value) = axum::http::HeaderValue::from_str(&retry_after_s.to_string()) {
                response
                    .headers_mut()
                    .insert(axum::http::header::RETRY_AFTER, value);
            }
            response
                .extensions_mut()
                .insert(SessionOwner(owner.clone()));
        }
        response
    }
}

impl From<JsonRejection> for ApiError {
    fn from(rejection: JsonRejection) -> ApiError {
        if rejection.status() == StatusCode::PAYLOAD_TOO_LARGE {
            return ApiError::PayloadTooLarge(rejection.body_text());
        }
        let code = match rejection {
            JsonRejection::MissingJsonContentType(_) => "missing_content_type",
            JsonRejection::JsonSyntaxError(_) => "invalid_json",
            JsonRejection::JsonDataError(_) => "invalid_request",
            _ => "invalid_request",
        };
        ApiError::bad_request(code, rejection.body_text())
    }
}

impl From<QueryRejection> for ApiError {
    fn from(rejection: QueryRejection) -> ApiError {
        ApiError::bad_request("invalid_query", rejection.body_text())
    }
}

/// A path segment that does not decode (`%FF` is no UTF-8) or does not
/// parse. Without this, axum answers such a request with a plain-text 400,
/// the one error of the API that would not be JSON.
impl From<PathRejection> for ApiError {
    fn from(rejection: PathRejection) -> ApiError {
        match rejection {
            PathRejection::FailedToDeserializePathParams(error) => {
                ApiError::bad_request("invalid_path", error.body_text())
            }
            // A handler asking for parameters its route does not have: our
            // bug, not the client's.
            other => ApiError::Internal(format!("path parameters: {}", other.body_text())),
        }
    }
}

impl From<crate::store::StoreError> for ApiError {
    fn from(error: crate::store::StoreError) -> ApiError {
        match error.storage_fault() {
            // The client can do nothing about it but wait, and must know
            // that it is the disk, not its request: named, not hidden.
            Some(fault) => {
                // The client's message names the fault only; the operator
                // needs what the driver said (a pool that timed out, a
                // refused connection) to tell a dead server from a slow one.
                tracing::warn!(cause = %crate::store::ErrorChain(&error), "store error: storage unavailable");
                ApiError::storage_unavailable(fault)
            }
            None => ApiError::Internal(format!("store: {}", crate::store::ErrorChain(&error))),
        }
    }
}

impl ApiError {
    /// The 503 of a request that needs to write while the database cannot
    /// take writes (see `WriterHandle::storage_fault`).
    pub fn storage_unavailable(fault: crate::store::StorageFault) -> ApiError {
        ApiError::StorageUnavailable(format!(
            "{}: nothing new can be stored until the server's operator makes room \
             or makes it writable again; what was already stored is safe",
            fault.describe()
        ))
    }
}

/// `axum::Json`, with its rejections turned into [`ApiError`] so malformed
/// JSON gets the same error shape as everything else.
#[derive(Debug, Clone, Copy, Default, axum::extract::FromRequest)]
#[from_request(via(axum::Json), rejection(ApiError))]
pub struct ApiJson<T>(pub T);

impl<T: Serialize> IntoResponse for ApiJson<T> {
    fn into_response(self) -> Response {
        Json(self.0).into_response()
    }
}

/// `axum::extract::Query`, with its rejections turned into [`ApiError`].
#[derive(Debug, Clone, Copy, Default, axum::extract::FromRequestParts)]
#[from_request(via(axum::extract::Query), rejection(ApiError))]
pub struct ApiQuery<T>(pub T);

/// `axum::extract::Path`, with its rejections turned into [`ApiError`]:
/// every handler takes its path segments through it, so no segment, however
/// odd, gets an answer of another shape.
#[derive(Debug, Clone, Copy, Default, axum::extract::FromRequestParts)]
#[from_request(via(axum::extract::Path), rejection(ApiError))]
pub struct ApiPath<T>(pub T);

/// The error for a request to a WebSocket endpoint that is not an upgrade.
pub fn not_a_websocket(
    rejection: axum::extract::ws::rejection::WebSocketUpgradeRejection,
) -> ApiError {
    ApiError::bad_request(
        "not_a_websocket",
        format!("this endpoint is a WebSocket: {}", rejection.body_text()),
    )
}
