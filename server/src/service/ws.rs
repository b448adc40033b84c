//! The live WebSocket: the session's steps and events out, the teacher's
//! transcripts, commands and qualifiers in. Each socket is a reader and a
//! writer task joined by `select!`; a watcher that falls behind the session's
//! broadcast is told so and dropped, and never slows the robot.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{close_code, CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;
use futures_util::{SinkExt, StreamExt};
use serde::Deserialize;
use tokio::sync::{broadcast, mpsc};

use crate::learn::Action;
use crate::service::auth::bearer_token;
use crate::service::error::{not_a_websocket, ApiError, ApiPath, ApiQuery};
use crate::service::registry::{Access, Registry};
use crate::service::routes::{check_utterance, AppState};
use crate::service::session::{SessionCommand, SessionHandle, UtteranceSource};
use crate::service::wire::{ClientMessage, LiveStep, ServerMessage};

/// Longest client message accepted, bytes; a longer one is answered with
/// `message_too_large` and the socket goes on.
pub const MAX_CLIENT_MESSAGE_BYTES: usize = 8 * 1024;

/// Longest message the socket reads at all, bytes. Above
/// [`MAX_CLIENT_MESSAGE_BYTES`] and up to this, the message is read and
/// refused with an answer (as `/listen` does with its frames); a client that
/// sends a little too much learns why instead of losing its connection. Past
/// this the protocol cannot read on: the client gets an error message and a
/// close frame.
pub const MAX_SOCKET_MESSAGE_BYTES: usize = 64 * 1024;

/// Query of the WebSocket URL.
#[derive(Debug, Deserialize)]
pub struct WsQuery {
    /// The session token or its watch token (or use the Authorization header).
    pub token: Option<String>,
    /// Laser readings in step messages: every n-th (default 1: all 180; 0: none).
    pub laser_every: Option<u32>,
}

/// `GET /api/sessions/{id}/ws`: upgrades to the live WebSocket.
#[utoipa::path(get, path = "/api/sessions/{id}/ws",
    params(("id" = String, Path),
        ("laser_every" = Option<u32>, Query, description = "laser readings in step messages: every n-th (default 1: all; 0: none)")),
    security(("token_query" = []), ("bearer" = [])),
    responses((status = 101, description = "switching to the WebSocket protocol; the session token or its watch token opens it"),
        (status = 400, body = crate::service::error::ErrorBody, description = "not a WebSocket upgrade, or a bad query"),
        (status = 401, body = crate::service::error::ErrorBody),
        (status = 403, body = crate::service::error::ErrorBody, description = "a page of another origin")))]
pub async fn session_socket(
    State(registry): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(query): ApiQuery<WsQuery>,
    headers: HeaderMap,
    upgrade: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    check_socket_origin(&registry, &headers)?;
    let token = query.token.as_deref().or_else(|| bearer_token(&headers));
    let (session, access) = registry.authorize_with_access(&id, token).await?;
    let laser_every = query.laser_every.map_or(1, |every| every as usize);
    // Checked after the token and the session, so a plain GET learns as much
    // as an upgrade would.
    let upgrade = upgrade.map_err(not_a_websocket)?;
    Ok(upgrade
        .max_message_size(MAX_SOCKET_MESSAGE_BYTES)
        .max_frame_size(MAX_SOCKET_MESSAGE_BYTES)
        .on_upgrade(move |socket| {
            let open = registry.metrics().live_socket_opened();
            async move {
                run_socket(socket, session, access, laser_every).await;
                drop(open);
            }
        }))
}

/// Refuses a WebSocket upgrade from another site's page (403), before
/// anything else is looked at.
pub fn check_socket_origin(registry: &Registry, headers: &HeaderMap) -> Result<(), ApiError> {
    if registry.access_policy().admits_origin(headers) {
        Ok(())
    } else {
        Err(ApiError::Forbidden(
            "this socket may only be opened from the server's own page or an origin allowed with --allowed-origin".into(),
        ))
    }
}

/// The step message as this socket wants it: every n-th laser reading.
fn decimated(step: &LiveStep, laser_every: usize) -> ServerMessage {
    let mut step = step.clone();
    step.laser = if laser_every == 0 {
        Vec::new()
    } else {
        step.laser.iter().step_by(laser_every).copied().collect()
    };
    step.laser_every = laser_every;
    ServerMessage::Step(step)
}

fn error_message(code: &str, message: impl Into<String>) -> ServerMessage {
    ServerMessage::Error {
        code: code.to_string(),
        message: message.into(),
    }
}

async fn run_socket(socket: WebSocket, session: SessionHandle, access: Access, laser_every: usize) {
    // A teacher's socket keeps the trace's watchdog fed while it is open.
    let _teacher = (access == Access::Teacher).then(|| session.teacher_connected());
    let (mut sink, mut stream) = socket.split();
    let mut events = session.subscribe();
    let laser_every = Arc::new(AtomicUsize::new(laser_every));
    // Replies to this socket's own messages, kept apart from the broadcast.
    let (replies, mut reply_box) = mpsc::channel::<ServerMessage>(32);

    let hello = match session.request(SessionCommand::Status).await {
        Ok(status) => ServerMessage::Hello {
            session: status,
            can_send: access == Access::Teacher,
        },
        Err(error) => error_message(error.code(), error.to_string()),
    };
    let send_json = |message: &ServerMessage| {
        serde_json::to_string(message).map(|text| Message::Text(text.into()))
    };
    if let Ok(message) = send_json(&hello) {
        if sink.send(message).await.is_err() {
            return;
        }
    }

    let writer_laser_every = laser_every.clone();
    let mut writer = tokio::spawn(async move {
        loop {
            let message = tokio::select! {
                reply = reply_box.recv() => match reply {
                    Some(reply) => reply,
                    None => {
                        // The reader gave up on a message the protocol
                        // refused (its error is sent above): close properly
                        // rather than drop the connection.
                        let _ = sink
                            .send(Message::Close(Some(CloseFrame {
                                code: close_code::POLICY,
                                reason: "unreadable message".into(),
                            })))
                            .await;
                        break;
                    }
                },
                event = events.recv() => match event {
                    Ok(event) => match &*event {
                        ServerMessage::Step(step) => {
                            decimated(step, writer_laser_every.load(Ordering::Relaxed))
                        }
                        other => other.clone(),
                    },
                    Err(broadcast::error::RecvError::Lagged(missed)) => {
                        // Too slow for the robot: say so and hang up rather than
                        // make the session wait.
                        let farewell = error_message(
                            "lagged",
                            format!("this client fell {missed} messages behind and is dropped"),
                        );
                        if let Ok(message) = send_json(&farewell) {
                            let _ = sink.send(message).await;
                        }
                        let _ = sink.send(Message::Close(None)).await;
                        break;
                    }
                    Err(broadcast::error::RecvError::Closed) => break,
                },
            };
            match send_json(&message) {
                Ok(text) => {
                    if sink.send(text).await.is_err() {
                        break;
                    }
                }
                Err(error) => tracing::error!(%error, "could not encode a message"),
            }
        }
    });

    let mut reader = tokio::spawn(async move {
        while let Some(message) = stream.next().await {
            let message = match message {
                Ok(message) => message,
                Err(error) => {
                    // Over MAX_SOCKET_MESSAGE_BYTES, not UTF-8, or against the
                    // protocol: nothing more can be read. Say why, then let
                    // the writer send what is queued and the close frame
                    // (it does on seeing the replies end) and end the socket.
                    let _ = replies
                        .send(error_message(
                            "unreadable_message",
                            format!("{error}; this socket takes JSON text messages of at most {MAX_CLIENT_MESSAGE_BYTES} bytes, and closes"),
                        ))
                        .await;
                    drop(replies);
                    return std::future::pending::<()>().await;
                }
            };
            let text = match message {
                Message::Text(text) => text,
                Message::Close(_) => break,
                Message::Binary(_) => {
                    let _ = replies
                        .send(error_message(
                            "unsupported_message",
                            "this socket takes JSON text messages; audio goes to /listen",
                        ))
                        .await;
                    continue;
                }
                _ => continue,
            };
            if text.len() > MAX_CLIENT_MESSAGE_BYTES {
                let _ = replies
                    .send(error_message(
                        "message_too_large",
                        format!(
                            "a message of {} bytes is over the {MAX_CLIENT_MESSAGE_BYTES}-byte limit",
                            text.len()
                        ),
                    ))
                    .await;
                continue;
            }
            let reply = handle_client_text(&session, access, &laser_every, text.as_str()).await;
            if let Some(reply) = reply {
                if replies.send(reply).await.is_err() {
                    break;
                }
            }
        }
    });

    tokio::select! {
        _ = &mut writer => reader.abort(),
        _ = &mut reader => writer.abort(),
    }
}

/// What a teacher's socket message asks of the session, once validated.
enum Teaching {
    /// A transcript.
    Words(String),
    /// A qualifier word.
    Qualifier(String),
    /// An action, or `None` for stop.
    Command(Option<Action>),
}

/// Handles one text message; returns a direct reply if there is one (errors;
/// interpretations reach every watcher through the broadcast instead).
async fn handle_client_text(
    session: &SessionHandle,
    access: Access,
    laser_every: &AtomicUsize,
    text: &str,
) -> Option<ServerMessage> {
    let message: ClientMessage = match serde_json::from_str(text) {
        Ok(message) => message,
        Err(error) => {
            return Some(error_message(
                "invalid_message",
                format!(
                    "{error}; expected {{\"type\": \"transcript\"|\"command\"|\"qualifier\"|\"subscribe\", ...}}"
                ),
            ))
        }
    };
    if let ClientMessage::Subscribe { laser_every: every } = message {
        laser_every.store(every, Ordering::Relaxed);
        return None;
    }
    if access != Access::Teacher {
        return Some(error_message(
            "read_only",
            "this socket watches with the watch token; sending needs the session token",
        ));
    }
    // Validate first, then make the one request the message stands for.
    let teaching = match message {
        ClientMessage::Transcript { text } => check_utterance(&text).map(|()| Teaching::Words(text)),
        ClientMessage::Qualifier { word } => check_utterance(&word).map(|()| Teaching::Qualifier(word)),
        ClientMessage::Command { action } => match action.as_str() {
            "stop" => Ok(Teaching::Command(None)),
            name => Action::ALL
                .into_iter()
                .find(|a| a.name() == name)
                .map(|a| Teaching::Command(Some(a)))
                .ok_or_else(|| {
                    ApiError::bad_request(
                        "unknown_action",
                        format!(
                            "unknown action {action:?}; actions: forward, backward, left, right, stop"
                        ),
                    )
                }),
        },
        ClientMessage::Subscribe { .. } => return None,
    };
    let result = match teaching {
        Ok(teaching) => {
            let source = UtteranceSource::WebSocket;
            session
                .request(|reply| match teaching {
                    Teaching::Words(text) => SessionCommand::Utterance {
                        text,
                        source,
                        heard: None,
                        reply,
                    },
                    Teaching::Qualifier(word) => SessionCommand::Qualifier {
                        word,
                        source,
                        reply,
                    },
                    Teaching::Command(action) => SessionCommand::Command {
                        action,
                        source,
                        reply,
                    },
                })
                .await
        }
        Err(error) => Err(error),
    };
    match result {
        Ok(Ok(_)) => None,
        Ok(Err(error)) | Err(error) => Some(error_message(error.code(), error.to_string())),
    }
}
