//! The training service: an axum server that runs one simulated robot and
//! learner per teaching session, takes the teacher's words over REST and a
//! WebSocket, streams what the robot does, and keeps everything in SQLite.
//!
//! Read in this order: [`wire`] (the JSON), [`routes`] and [`ws`] (the
//! handlers), [`registry`] (sessions and tokens), [`session`] (the task that
//! owns a session), [`convert`] (core <-> rows <-> wire).
//!
//! Invariant: handlers never touch a learner; they ask the session's task.
//! Only [`crate::store`] writes SQL.

pub mod audio_file;
pub mod auth;
pub mod clock;
pub mod convert;
pub mod error;
pub mod listen;
pub mod metrics;
pub mod openapi;
pub mod params;
pub mod registry;
pub mod routes;
pub mod session;
pub mod unread_body;
pub mod voice;
pub mod wire;
pub mod world_catalog;
pub mod world_routes;
pub mod ws;

use std::collections::HashMap;
use std::future::Future;
use std::sync::Arc;

use anyhow::Context;
use axum::extract::DefaultBodyLimit;
use axum::routing::{delete, get, post};
use axum::serve::ListenerExt;
use axum::Router;
use tokio::net::TcpListener;
use tower_http::trace::TraceLayer;

use crate::interpret::Vocabulary;
use crate::service::auth::AccessPolicy;
use crate::service::voice::VoiceConfig;
use crate::store::{spawn_writer, HeldLeases, Store, StoreError, WriterHandle, WriterParams};
use registry::{Instance, Registry, SessionLimits};
use routes::AppState;

/// How long a stopping server waits for its last writes to be stored.
const SHUTDOWN_FLUSH_WAIT: std::time::Duration = std::time::Duration::from_secs(10);

/// Everything `serve` needs besides its listener.
pub struct Service {
    /// Shared by every handler.
    pub state: AppState,
    /// The store's writer, to flush on shutdown.
    pub writer: WriterHandle,
}

/// Opens (creating and migrating) the database, loads the sessions it holds
/// and the speech engines `voice` allows; `access` guards session creation
/// and the sockets.
///
/// `instance_url` is this instance's advertised URL: its name as a lease
/// owner, where other instances send the requests of the sessions it runs.
pub async fn open_service(
    database_url: &str,
    instance_url: &str,
    more_worlds: Vec<crate::sim::World>,
    voice: &VoiceConfig,
    access: AccessPolicy,
    limits: SessionLimits,
) -> anyhow::Result<Service> {
    // The error names the database with its password hidden.
    let store = Store::open(database_url).await?;
    tracing::info!(backend = store.backend().name(), "database open");
    let held = Arc::new(HeldLeases::default());
    // Leases keep several instances on one PostgreSQL from running one
    // session twice. A SQLite file serves one instance: no leases, and a
    // read-only file still serves reads.
    let store = if store.backend().shares_sessions() {
        // An instance that had this URL before is gone: its leases are free.
        // A database that takes no writes now keeps them until they expire.
        if let Err(error) = store.release_leases_at_start(instance_url).await {
            tracing::warn!(%error, "the leases of this instance's last run expire by themselves");
        }
        store.fenced_by(held.clone())
    } else {
        store
    };
    let writer = spawn_writer(store.clone(), WriterParams::default());
    mark_interrupted_episodes(&writer)
        .await
        .context("mark interrupted episodes")?;
    let mut vocabularies = HashMap::new();
    for language in Vocabulary::BUILTIN_LANGUAGES {
        let vocabulary = Vocabulary::builtin(language)
            .with_context(|| format!("built-in vocabulary {language}"))?;
        vocabularies.insert(language.to_string(), Arc::new(vocabulary));
    }
    let engines = {
        let voice = voice.clone();
        let vocabularies = vocabularies.clone();
        // Loading a model reads hundreds of megabytes: off the runtime.
        tokio::task::spawn_blocking(move || voice::load_voice_engines(&voice, &vocabularies))
            .await
            .context("load the speech engines")?
    };
    let registry = Registry::load(
        store,
        Instance {
            url: instance_url.to_owned(),
            held,
        },
        writer.clone(),
        more_worlds,
        vocabularies,
        engines,
        access,
        limits,
    )
    .await
    .context("load sessions")?;
    Ok(Service {
        state: Arc::new(registry),
        writer,
    })
}

/// Marks the episodes the last process left running as interrupted, through
/// the writer: on a database that takes no writes (a full disk, a read-only
/// file) the server still starts, serves what is stored, refuses new work
/// with 503 `storage_unavailable`, and the writer marks them as soon as it
/// can, before any later write.
async fn mark_interrupted_episodes(writer: &WriterHandle) -> anyhow::Result<()> {
    let marking = {
        let writer = writer.clone();
        // Every session runs the default control step (no tunable sets it).
        let control_step_s = f64::from(crate::sim::SimParams::default().control_step_s);
        tokio::spawn(async move {
            writer
                .mark_running_episodes_interrupted(control_step_s)
                .await
        })
    };
    let mut storage = writer.storage_fault_changes();
    let fault = async {
        loop {
            if let Some(fault) = *storage.borrow_and_update() {
                return fault;
            }
            if storage.changed().await.is_err() {
                std::future::pending::<()>().await;
            }
        }
    };
    let mut marking = marking;
    let report = |marked: Result<Result<u64, StoreError>, tokio::task::JoinError>| match marked {
        Ok(Ok(0)) => Ok(()),
        Ok(Ok(interrupted)) => {
            tracing::warn!(
                interrupted,
                "episodes were running when the server last stopped"
            );
            Ok(())
        }
        Ok(Err(error)) => Err(anyhow::Error::new(error)),
        Err(error) => Err(anyhow::Error::new(error)),
    };
    let outcome = tokio::select! {
        biased;
        marked = &mut marking => Ok(marked),
        fault = fault => Err(fault),
    };
    match outcome {
        Ok(marked) => report(marked),
        Err(fault) => {
            tracing::error!(
                cause = fault.name(),
                "starting on a database that takes no writes ({}): what is stored can be read; \
                 new work is refused until it is writable again",
                fault.describe(),
            );
            tokio::spawn(async move {
                if let Err(error) = report(marking.await) {
                    tracing::error!(error = %error, "could not mark interrupted episodes");
                }
            });
            Ok(())
        }
    }
}

/// The router of every endpoint.
pub fn router(state: AppState) -> Router {
    let mut router = Router::new();
    for file in routes::PAGE_FILES {
        router = router.route(
            file.path,
            get(move || async move { routes::page_file_answer(file) }),
        );
    }
    router
        .route("/api/vocabularies/{language}", get(routes::get_vocabulary))
        .route("/api/server", get(routes::server_description))
        .route("/healthz", get(routes::healthz))
        .route("/metrics", get(routes::metrics))
        .route("/api/openapi.json", get(routes::openapi_document))
        .route(
            "/api/worlds",
            get(routes::list_worlds)
                .post(world_routes::upload_world)
                .layer(DefaultBodyLimit::max(world_routes::MAX_WORLD_BODY_BYTES)),
        )
        .route(
            "/api/worlds/preview",
            post(world_routes::preview_world)
                .layer(DefaultBodyLimit::max(world_routes::MAX_WORLD_BODY_BYTES)),
        )
        .route("/api/worlds/{name}", delete(world_routes::delete_world))
        .route("/api/sessions", post(routes::create_session))
        .route("/api/sessions/{id}", get(routes::get_session))
        .route(
            "/api/sessions/{id}/episodes",
            post(routes::start_episode).get(routes::list_episodes),
        )
        .route(
            "/api/sessions/{id}/episodes/current/stop",
            post(routes::stop_episode),
        )
        .route(
            "/api/sessions/{id}/episodes/{n}/steps",
            get(routes::episode_steps),
        )
        .route("/api/sessions/{id}/policy", get(routes::policy))
        .route("/api/sessions/{id}/states/{state}", get(routes::get_state))
        .route(
            "/api/sessions/{id}/utterances",
            post(routes::post_utterance),
        )
        .route("/api/sessions/{id}/ws", get(ws::session_socket))
        .route("/api/sessions/{id}/listen", get(listen::session_listen))
        .route(
            "/api/sessions/{id}/audio",
            post(audio_file::post_audio).layer(DefaultBodyLimit::max(audio_file::MAX_READ_BYTES)),
        )
        .fallback(routes::not_found)
        .method_not_allowed_fallback(routes::method_not_allowed)
        // The request's span names its path, never its query: the sockets
        // carry their token there (`/ws?token=...`), and a log is no place
        // for a credential.
        .layer(TraceLayer::new_for_http().make_span_with(request_span))
        // Outermost, so it sees every route's answer, the fallbacks' too.
        .layer(axum::middleware::from_fn(unread_body::drain_unread_body))
        .layer(axum::middleware::from_fn(error::redirect_to_owner))
        .with_state(state)
}

/// The span of one request: its method and path, without the query.
fn request_span(request: &axum::http::Request<axum::body::Body>) -> tracing::Span {
    tracing::debug_span!(
        "request",
        method = %request.method(),
        path = %request.uri().path(),
    )
}

/// Serves on a bound listener until `shutdown` resolves, then flushes the
/// store's writer.
pub async fn serve(
    listener: TcpListener,
    service: Service,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    let address = listener.local_addr().context("listener address")?;
    tracing::info!(%address, "teachbot listening");
    // Idle sessions leave memory in the background, checked a few times per
    // eviction period (at most every 30 s).
    let reaper = {
        let registry = service.state.clone();
        let period = (registry.limits().idle_eviction / 4).clamp(
            std::time::Duration::from_millis(100),
            std::time::Duration::from_secs(30),
        );
        tokio::spawn(async move {
            let mut ticks = tokio::time::interval(period);
            loop {
                ticks.tick().await;
                registry.evict_idle().await;
            }
        })
    };
    // Live steps are small messages sent a few at a time: without
    // TCP_NODELAY, Nagle's algorithm and the client's delayed ACK hold every
    // other one back by 40 ms.
    let listener = listener.tap_io(|stream| {
        if let Err(error) = stream.set_nodelay(true) {
            tracing::debug!(%error, "could not set TCP_NODELAY");
        }
    });
    // Every lease this instance holds is renewed well within its lifetime.
    let renewer = {
        let registry = service.state.clone();
        tokio::spawn(async move {
            let mut ticks = tokio::time::interval(registry::LEASE_RENEWAL);
            loop {
                ticks.tick().await;
                registry.renew_leases().await;
            }
        })
    };
    let registry = service.state.clone();
    let served = axum::serve(listener, router(service.state))
        .with_graceful_shutdown(shutdown)
        .await
        .context("serve");
    reaper.abort();
    renewer.abort();
    served?;
    // A database that takes no writes would hold the flush for as long as it
    // lasts; a stopping server waits a while, then says what it drops.
    match tokio::time::timeout(SHUTDOWN_FLUSH_WAIT, service.writer.flush()).await {
        Ok(flushed) => flushed.context("flush the store")?,
        Err(_) => tracing::error!(
            cause = service
                .writer
                .storage_fault()
                .map_or("unknown", |fault| fault.name()),
            "stopping with writes not stored: the database took none for {} s",
            SHUTDOWN_FLUSH_WAIT.as_secs()
        ),
    }
    // Everything is stored: another instance may take the sessions at once.
    registry.release_all_leases().await;
    Ok(())
}
