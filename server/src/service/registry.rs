//! Which sessions exist and who may open them. Session tasks are started on
//! first use, from the store, so a restarted server picks up where it was.

use std::collections::HashMap;
use std::sync::Arc;

use serde_json::{Map, Value};
use tokio::sync::{Mutex, RwLock};

use crate::episode::EpisodeMode;
use crate::interpret::Vocabulary;
use crate::learn::Learner;
use crate::service::auth::{
    constant_time_eq, new_session_id, new_token, token_sha256, watch_token, AccessPolicy,
};
use crate::service::clock::now_rfc3339;
use crate::service::convert::learner_from_rows;
use crate::service::error::ApiError;
use crate::service::metrics::{Gauges, Metrics};
use crate::service::params::{
    resolved_params_json, session_params_from_json, session_params_from_stored, stored_params_json,
    SessionParams,
};
use crate::service::session::{
    spawn_session, CoreSetup, SessionCommand, SessionHandle, SessionSetup,
};
use crate::service::voice::VoiceEngines;
use crate::service::wire::{CreateSessionRequest, SessionCreated};
use crate::service::world_catalog::{CatalogWorld, WorldCatalog, WorldOrigin};
use crate::sim::{RobotParams, World};
use crate::store::{
    HeldLeases, LeaseAcquire, SessionRow, Store, WorldDelete, WorldInsert, WorldRow,
    WorldSourceRow, WriterHandle,
};
use crate::teacher::TeacherParams;
use crate::worlds::step_limits::{EpisodeStepLimits, LEARN_STEPS, TRACE_STEPS};
use crate::worlds::upload::{
    check_world_toml, check_world_upload, floorplan_content_sha256, world_toml_content_sha256,
    WorldUpload,
};

/// What a person uploads as a world.
#[derive(Clone, Debug)]
pub enum WorldSource {
    /// A floorplan PNG with its size, start and goal.
    Floorplan(WorldUpload),
    /// A world file's TOML text.
    Toml(String),
}

/// What a token allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// The session token: everything.
    Teacher,
    /// The watch token: the live view only.
    Watcher,
}

struct SessionEntry {
    row: SessionRow,
    /// SHA-256 (hex) of the session's watch token.
    watch_token_sha256: String,
    task: Option<SessionHandle>,
}

impl SessionEntry {
    fn new(row: SessionRow) -> SessionEntry {
        SessionEntry {
            watch_token_sha256: token_sha256(&watch_token(&row.token_sha256)),
            row,
            task: None,
        }
    }

    /// What a token whose hash is `presented_sha256` allows on this session,
    /// compared in constant time.
    fn access_of(&self, presented_sha256: &str) -> Option<Access> {
        let presented = presented_sha256.as_bytes();
        let teacher = constant_time_eq(presented, self.row.token_sha256.as_bytes());
        let watcher = constant_time_eq(presented, self.watch_token_sha256.as_bytes());
        match (teacher, watcher) {
            (true, _) => Some(Access::Teacher),
            (false, true) => Some(Access::Watcher),
            (false, false) => None,
        }
    }
}

/// Limits that protect the server's memory; documented in docs/operations.md
/// ("Limits").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SessionLimits {
    /// Sessions the database may hold; creating one more is 503.
    pub max_sessions: usize,
    /// Sessions whose task (robot, learner, episode) is in memory at once.
    /// Loading one more evicts the least recently used idle one, or is 503
    /// when every loaded session is busy.
    pub max_loaded_sessions: usize,
    /// A loaded session with no episode running, nobody connected and no
    /// request for this long leaves memory; its next use loads it again
    /// from the database.
    pub idle_eviction: std::time::Duration,
    /// How many times real time one `/listen` stream may send audio (0: no
    /// limit); frames beyond are dropped with `audio_too_fast`.
    pub audio_speed_limit: f64,
    /// Seconds of audio a stream may send at once before the pace applies.
    pub audio_burst_s: f64,
}

impl Default for SessionLimits {
    fn default() -> Self {
        SessionLimits {
            max_sessions: 100_000,
            max_loaded_sessions: 2_000,
            idle_eviction: std::time::Duration::from_secs(600),
            audio_speed_limit: 10.0,
            audio_burst_s: 10.0,
        }
    }
}

/// A session just handed to a request is never evicted to make room: the
/// request may still be on its way to the task.
const LRU_EVICTION_GRACE: std::time::Duration = std::time::Duration::from_secs(5);

/// How long a session's lease lasts unless renewed: at most this long after
/// the instance running a session dies, another takes it over.
pub const LEASE_TTL: std::time::Duration = std::time::Duration::from_secs(6);

/// How often an instance renews its leases: three tries within one lease's
/// life, so one slow round trip to the database loses none.
pub const LEASE_RENEWAL: std::time::Duration = std::time::Duration::from_secs(2);

/// This instance among those sharing the database.
pub struct Instance {
    /// Its advertised URL (`--advertise-url`), its name as a lease owner.
    pub url: String,
    /// The leases it holds; its store's writes are fenced by them.
    pub held: Arc<HeldLeases>,
}

/// Every session of the server.
pub struct Registry {
    store: Store,
    instance: Instance,
    writer: WriterHandle,
    /// Every world sessions may use. Creating a session holds it for
    /// reading until the session is stored, and deleting a world holds it
    /// for writing, so no session is ever stored in a world being deleted.
    worlds: RwLock<WorldCatalog>,
    vocabularies: HashMap<String, Arc<Vocabulary>>,
    voice: VoiceEngines,
    sessions: Mutex<HashMap<String, SessionEntry>>,
    /// Token hash to session id, only to tell a token of another session
    /// (404) from no token at all (401) once the constant-time check failed.
    tokens: Mutex<HashMap<String, String>>,
    access: AccessPolicy,
    metrics: Arc<Metrics>,
    limits: SessionLimits,
}

impl Registry {
    /// A registry over `store`, knowing the sessions it holds; sessions may
    /// use the built-in worlds and `more_worlds` (whose names
    /// [`crate::worlds::load_world_dir`] has checked are their own).
    pub async fn load(
        store: Store,
        instance: Instance,
        writer: WriterHandle,
        more_worlds: Vec<World>,
        vocabularies: HashMap<String, Arc<Vocabulary>>,
        voice: VoiceEngines,
        access: AccessPolicy,
        limits: SessionLimits,
    ) -> Result<Registry, crate::store::StoreError> {
        let stored_worlds = store.worlds().await?;
        // Rebuilding traces every stored floorplan and plans its route, once,
        // before the server listens.
        let worlds = WorldCatalog::new(more_worlds, &stored_worlds);
        let rows = store.sessions().await?;
        let tokens = rows.iter().flat_map(token_entries).collect();
        let sessions = rows
            .into_iter()
            .map(|row| (row.id.clone(), SessionEntry::new(row)))
            .collect();
        Ok(Registry {
            store,
            instance,
            writer,
            worlds: RwLock::new(worlds),
            vocabularies,
            voice,
            sessions: Mutex::new(sessions),
            tokens: Mutex::new(tokens),
            access,
            metrics: Arc::new(Metrics::default()),
            limits,
        })
    }

    /// The limits in force.
    pub fn limits(&self) -> SessionLimits {
        self.limits
    }

    /// Evicts from memory every loaded session that has been idle (no episode
    /// running, nobody connected, no request) for `limits.idle_eviction`;
    /// returns how many left. Their state is all in the database already:
    /// an episode's end commits its Q-table.
    pub async fn evict_idle(&self) -> usize {
        let now = tokio::time::Instant::now();
        let candidates: Vec<(String, SessionHandle)> = self
            .sessions
            .lock()
            .await
            .iter()
            .filter_map(|(id, entry)| entry.task.clone().map(|task| (id.clone(), task)))
            .filter(|(_, task)| {
                task.is_unwatched()
                    && now.duration_since(task.last_used()) >= self.limits.idle_eviction
            })
            .collect();
        let mut evicted = 0;
        for (id, task) in candidates {
            if !is_idle(&task).await {
                continue;
            }
            let mut sessions = self.sessions.lock().await;
            if let Some(entry) = sessions.get_mut(&id) {
                // Nobody took it up meanwhile.
                let unchanged = entry.task.as_ref().is_some_and(|current| {
                    current.is_same_task(&task)
                        && current.is_unwatched()
                        && now.duration_since(current.last_used()) >= self.limits.idle_eviction
                });
                if unchanged {
                    entry.task = None;
                    evicted += 1;
                    tracing::info!(session = %id, "idle session left memory");
                    self.release_lease(&id);
                }
            }
        }
        evicted
    }

    /// The server's counters.
    pub fn metrics(&self) -> &Arc<Metrics> {
        &self.metrics
    }

    /// Sessions stored, and those loaded in memory.
    pub async fn session_gauges(&self) -> Gauges {
        let sessions = self.sessions.lock().await;
        Gauges {
            sessions: sessions.len(),
            sessions_loaded: sessions.values().filter(|e| e.task.is_some()).count(),
            storage_unavailable: self.writer.storage_fault().is_some(),
            storage_errors: self.writer.storage_errors(),
            sessions_owned: self.instance.held.len(),
        }
    }

    /// The fault the store's writer is waiting out, if any.
    pub fn storage_fault(&self) -> Option<crate::store::StorageFault> {
        self.writer.storage_fault()
    }

    /// The admin key and the allowed origins.
    pub fn access_policy(&self) -> &AccessPolicy {
        &self.access
    }

    /// The store, for reads.
    pub fn store(&self) -> &Store {
        &self.store
    }

    /// Every world sessions may use: the built-in ones, then those of
    /// `--world-dir` by name, then the uploaded ones by name.
    pub async fn worlds(&self) -> Vec<CatalogWorld> {
        self.worlds.read().await.worlds().to_vec()
    }

    /// The world of that name.
    pub async fn world(&self, name: &str) -> Option<CatalogWorld> {
        self.worlds.read().await.get(name).cloned()
    }

    /// The step limit of an episode of `mode` in the session `id`'s world
    /// when the request gives none.
    pub async fn default_max_steps(&self, id: &str, mode: EpisodeMode) -> i64 {
        let world = self
            .sessions
            .lock()
            .await
            .get(id)
            .map(|entry| entry.row.world.clone());
        let limits = match world {
            Some(world) => self.world(&world).await.map(|entry| entry.step_limits),
            None => None,
        }
        .unwrap_or(EpisodeStepLimits {
            trace: TRACE_STEPS,
            learn: LEARN_STEPS,
        });
        match mode {
            EpisodeMode::Trace => limits.trace,
            EpisodeMode::Learn | EpisodeMode::Evaluate => limits.learn,
        }
    }

    /// Checks and stores an uploaded world: 201 when it is new, 200 when
    /// the same world was stored under that name already.
    pub async fn upload_world(
        &self,
        source: WorldSource,
    ) -> Result<(bool, CatalogWorld), ApiError> {
        let name_taken = |name: &str| {
            ApiError::bad_request(
                "world_name_taken",
                format!("a different world is called {name:?} already; choose another name"),
            )
        };
        let (content_sha256, description, source_row) = match &source {
            WorldSource::Floorplan(upload) => (
                floorplan_content_sha256(upload),
                upload.description.clone(),
                WorldSourceRow::Floorplan {
                    png: upload.floorplan_png.clone(),
                    size_m: upload.size_m.map(f64::from),
                    start: upload.start.map(f64::from),
                    goal: upload.goal.map(f64::from),
                },
            ),
            WorldSource::Toml(text) => (
                world_toml_content_sha256(text),
                String::new(),
                WorldSourceRow::Toml(text.clone()),
            ),
        };
        if let WorldSource::Floorplan(upload) = &source {
            if let Some(entry) = self.worlds.read().await.get(&upload.name) {
                if entry.origin != WorldOrigin::Uploaded {
                    return Err(name_taken(&upload.name));
                }
            }
        }
        // Tracing a large floorplan and planning in it takes a while: off
        // the runtime.
        let checked = tokio::task::spawn_blocking(move || {
            let robot = RobotParams::default();
            let teacher = TeacherParams::default();
            match &source {
                WorldSource::Floorplan(upload) => check_world_upload(upload, &robot, &teacher),
                WorldSource::Toml(text) => check_world_toml(text, &robot, &teacher),
            }
        })
        .await
        .map_err(|error| ApiError::Internal(format!("check world: {error}")))?
        .map_err(|error| ApiError::bad_request(error.code(), error.to_string()))?;
        let name = checked.world.name.clone();
        let mut worlds = self.worlds.write().await;
        if worlds
            .get(&name)
            .is_some_and(|entry| entry.origin != WorldOrigin::Uploaded)
        {
            return Err(name_taken(&name));
        }
        let row = WorldRow {
            name: name.clone(),
            content_sha256,
            description: if description.is_empty() {
                checked.world.description.clone()
            } else {
                description
            },
            source: source_row,
            created_at: now_rfc3339(),
        };
        match self.store.insert_world(&row).await? {
            WorldInsert::NameTaken => Err(name_taken(&name)),
            WorldInsert::AlreadyStored => {
                let entry = worlds.get(&name).cloned().ok_or_else(|| {
                    ApiError::Internal(format!("world {name:?} is stored but not offered"))
                })?;
                Ok((false, entry))
            }
            WorldInsert::Inserted => {
                let entry = CatalogWorld::uploaded(checked);
                worlds.add_uploaded(entry.clone());
                tracing::info!(world = %name, "world uploaded");
                Ok((true, entry))
            }
        }
    }

    /// Deletes an uploaded world no session uses.
    pub async fn delete_world(&self, name: &str) -> Result<(), ApiError> {
        let mut worlds = self.worlds.write().await;
        match worlds.get(name).map(|entry| entry.origin) {
            None => return Err(ApiError::NotFound(format!("no world {name:?}"))),
            Some(WorldOrigin::Uploaded) => {}
            Some(origin) => {
                return Err(ApiError::coded_conflict(
                    "world_read_only",
                    format!(
                        "world {name:?} is {}; only uploaded worlds can be deleted",
                        match origin {
                            WorldOrigin::Builtin => "built in",
                            _ => "read from --world-dir",
                        }
                    ),
                ))
            }
        }
        match self.store.delete_world(name).await? {
            WorldDelete::Deleted | WorldDelete::NotFound => {
                worlds.remove(name);
                tracing::info!(world = %name, "world deleted");
                Ok(())
            }
            WorldDelete::InUse(sessions) => Err(ApiError::coded_conflict(
                "world_in_use",
                format!("{sessions} session(s) are taught in world {name:?}; it cannot be deleted while they exist"),
            )),
        }
    }

    /// The speech engines, by language.
    pub fn voice(&self) -> &VoiceEngines {
        &self.voice
    }

    /// The vocabulary of a language, if sessions may use it.
    pub fn vocabulary(&self, language: &str) -> Option<Arc<Vocabulary>> {
        self.vocabularies.get(language).cloned()
    }

    /// The recognizer grammar of a language: its vocabulary's phrases.
    pub fn grammar_phrases(&self, language: &str) -> Vec<String> {
        self.vocabularies
            .get(language)
            .map(|vocabulary| vocabulary.grammar_phrases())
            .unwrap_or_default()
    }

    /// The languages sessions may use.
    pub fn languages(&self) -> Vec<String> {
        let mut languages: Vec<String> = self.vocabularies.keys().cloned().collect();
        languages.sort();
        languages
    }

    /// What this server offers, for its API document.
    pub async fn server_offer(&self) -> crate::service::openapi::ServerOffer {
        crate::service::openapi::ServerOffer {
            worlds: self.worlds.read().await.names(),
            languages: self.languages(),
        }
    }

    /// Creates and stores a session.
    pub async fn create(&self, request: CreateSessionRequest) -> Result<SessionCreated, ApiError> {
        // Held until the session is stored: see `worlds`.
        let worlds = self.worlds.read().await;
        let world = worlds
            .get(&request.world)
            .map(|entry| &entry.world)
            .ok_or_else(|| {
                ApiError::bad_request(
                    "unknown_world",
                    format!(
                        "unknown world {:?}; worlds: {}",
                        request.world,
                        worlds.names().join(", ")
                    ),
                )
            })?;
        let language = request.language.unwrap_or_else(|| "es".to_string());
        if !self.vocabularies.contains_key(&language) {
            return Err(ApiError::bad_request(
                "unknown_language",
                format!(
                    "unknown language {language:?}; languages: {}",
                    self.languages().join(", ")
                ),
            ));
        }
        let params = session_params_from_json(request.params.as_ref())
            .map_err(|error| ApiError::bad_request("invalid_params", error.to_string()))?;
        let token = new_token();
        let row = SessionRow {
            id: new_session_id(),
            token_sha256: token_sha256(&token),
            world: world.name.clone(),
            language: language.clone(),
            params_json: Value::Object(stored_params_json(&params)).to_string(),
            n_beams: params.sim.laser.n_beams as i64,
            created_at: now_rfc3339(),
        };
        if self.sessions.lock().await.len() >= self.limits.max_sessions {
            return Err(ApiError::Unavailable(format!(
                "this server holds its most sessions ({}); ask its operator to raise --max-sessions",
                self.limits.max_sessions
            )));
        }
        self.store.insert_session(&row).await?;
        drop(worlds);
        tracing::info!(session = %row.id, world = %row.world, language = %row.language, "session created");
        self.tokens.lock().await.extend(token_entries(&row));
        self.sessions
            .lock()
            .await
            .insert(row.id.clone(), SessionEntry::new(row.clone()));
        Ok(SessionCreated {
            id: row.id,
            token,
            watch_token: watch_token(&row.token_sha256),
            world: row.world,
            voice: self.voice.engine_name(&language).map(str::to_string),
            language,
            params: resolved_params_json(&params),
            created_at: row.created_at,
        })
    }

    /// The session `id` if `token` is its session token. A token that opens
    /// no session is 401 whatever the id; a valid token asking for any other
    /// id is 404, so nobody learns which other sessions exist.
    pub async fn authorize(
        &self,
        id: &str,
        token: Option<&str>,
    ) -> Result<SessionHandle, ApiError> {
        match self.authorize_with_access(id, token).await? {
            (session, Access::Teacher) => Ok(session),
            (_, Access::Watcher) => Err(ApiError::Unauthorized),
        }
    }

    /// The session `id` and what `token` (session or watch token) allows on it.
    pub async fn authorize_with_access(
        &self,
        id: &str,
        token: Option<&str>,
    ) -> Result<(SessionHandle, Access), ApiError> {
        let token = token.ok_or(ApiError::Unauthorized)?;
        let presented = token_sha256(token);
        self.know_session(id).await?;
        let access = self
            .sessions
            .lock()
            .await
            .get(id)
            .and_then(|entry| entry.access_of(&presented));
        match access {
            Some(access) => Ok((self.task(id).await?, access)),
            None if self.tokens.lock().await.contains_key(&presented) => {
                Err(ApiError::NotFound(format!("no session {id:?}")))
            }
            None => Err(ApiError::Unauthorized),
        }
    }

    /// Makes sure the registry knows session `id` if the database holds it:
    /// another instance on the same database may have created it since this
    /// one started.
    async fn know_session(&self, id: &str) -> Result<(), ApiError> {
        if self.sessions.lock().await.contains_key(id) {
            return Ok(());
        }
        let Some(row) = self.store.session(id).await? else {
            return Ok(());
        };
        let mut tokens = self.tokens.lock().await;
        for (sha256, session_id) in token_entries(&row) {
            tokens.insert(sha256, session_id);
        }
        drop(tokens);
        self.sessions
            .lock()
            .await
            .entry(id.to_owned())
            .or_insert_with(|| SessionEntry::new(row));
        Ok(())
    }

    /// Takes session `id`'s lease for this instance (a new epoch), or says
    /// which instance runs it. On SQLite, which serves one instance, there
    /// are no leases.
    async fn take_lease(&self, id: &str) -> Result<(), ApiError> {
        if !self.store.backend().shares_sessions() {
            return Ok(());
        }
        let control_step_s = f64::from(crate::sim::SimParams::default().control_step_s);
        let now_ms = crate::service::clock::unix_ms_now() as i64;
        let answer = self
            .store
            .acquire_lease(
                id,
                &self.instance.url,
                now_ms,
                LEASE_TTL.as_millis() as i64,
                control_step_s,
            )
            .await?;
        match answer {
            LeaseAcquire::Granted {
                epoch,
                took_over_from,
                interrupted,
            } => {
                self.instance.held.insert(id, epoch);
                if let Some(previous) = took_over_from {
                    self.metrics.count_lease_takeover();
                    tracing::warn!(
                        session = %id,
                        from = %previous,
                        epoch,
                        interrupted,
                        "session taken over from an instance whose lease expired",
                    );
                }
                Ok(())
            }
            LeaseAcquire::HeldBy {
                owner,
                expires_in_ms,
            } => {
                // Its requests arrive here: the holder hands it over once
                // idle, within a renewal period.
                if let Err(error) = self.store.want_lease(id, &self.instance.url).await {
                    tracing::warn!(session = %id, %error, "could not ask for the lease");
                }
                let retry_after_ms = (expires_in_ms as u64).min(LEASE_RENEWAL.as_millis() as u64);
                Err(ApiError::RunElsewhere {
                    session_id: id.to_owned(),
                    owner,
                    retry_after_s: retry_after_ms.div_ceil(1000).max(1),
                })
            }
        }
    }

    /// Gives up session `id`'s lease in the background, once everything it
    /// sent the writer is stored, so another instance may take it at once.
    /// The lease stays held (and its writes allowed) until then; a new grant
    /// meanwhile (the session loaded again) is left alone.
    fn release_lease(&self, id: &str) {
        let Some(epoch) = self.instance.held.epoch_of(id) else {
            return;
        };
        let (store, writer, held) = (
            self.store.clone(),
            self.writer.clone(),
            self.instance.held.clone(),
        );
        let (id, owner) = (id.to_owned(), self.instance.url.clone());
        tokio::spawn(async move {
            if let Err(error) = writer.flush().await {
                tracing::warn!(session = %id, %error, "lease kept until it expires: flush failed");
                return;
            }
            if !held.remove_if(&id, epoch) {
                return;
            }
            if let Err(error) = store.release_lease(&id, &owner, epoch).await {
                tracing::warn!(session = %id, %error, "lease kept until it expires");
            }
        });
    }

    /// Gives up every lease (at shutdown, once the writer is flushed).
    pub async fn release_all_leases(&self) {
        for (id, epoch) in self.instance.held.all() {
            self.instance.held.remove_if(&id, epoch);
            if let Err(error) = self
                .store
                .release_lease(&id, &self.instance.url, epoch)
                .await
            {
                tracing::warn!(session = %id, %error, "lease kept until it expires");
            }
        }
    }

    /// Renews every lease held; a lease another instance took over means
    /// this one no longer runs that session: its task leaves memory (its
    /// writes were refused since the takeover).
    pub async fn renew_leases(&self) {
        let held = self.instance.held.all();
        if held.is_empty() {
            return;
        }
        let expires_at_ms =
            crate::service::clock::unix_ms_now() as i64 + LEASE_TTL.as_millis() as i64;
        let renewed = match self
            .store
            .renew_leases(&self.instance.url, &held, expires_at_ms)
            .await
        {
            Ok(renewed) => renewed,
            Err(error) => {
                tracing::warn!(%error, "leases not renewed; tried again shortly");
                return;
            }
        };
        self.metrics.count_lease_renewals(renewed.len());
        let mut wanted = Vec::new();
        let renewed: std::collections::HashSet<String> = renewed
            .into_iter()
            .map(|(id, wanted_by)| {
                if wanted_by.is_some() {
                    wanted.push(id.clone());
                }
                id
            })
            .collect();
        for (id, epoch) in held {
            if renewed.contains(&id) || self.instance.held.epoch_of(&id) != Some(epoch) {
                continue;
            }
            self.instance.held.remove_if(&id, epoch);
            self.metrics.count_lease_loss();
            if let Some(entry) = self.sessions.lock().await.get_mut(&id) {
                entry.task = None;
            }
            tracing::warn!(session = %id, epoch, "lease lost to another instance: session left memory");
        }
        // Sessions whose requests now reach another instance (the proxy's
        // hash moved back after an instance returned) go there once idle.
        for id in wanted {
            let Some(task) = self
                .sessions
                .lock()
                .await
                .get(&id)
                .and_then(|entry| entry.task.clone())
            else {
                continue;
            };
            if !task.is_unwatched() || !is_idle(&task).await {
                continue;
            }
            let mut sessions = self.sessions.lock().await;
            if let Some(entry) = sessions.get_mut(&id) {
                if entry
                    .task
                    .as_ref()
                    .is_some_and(|current| current.is_same_task(&task) && current.is_unwatched())
                {
                    entry.task = None;
                    tracing::info!(session = %id, "session handed over to the instance its requests reach");
                    self.release_lease(&id);
                }
            }
        }
    }

    /// The running task of a session, started (and its learner loaded) on first use.
    async fn task(&self, id: &str) -> Result<SessionHandle, ApiError> {
        let mut sessions = self.sessions.lock().await;
        let entry = sessions
            .get_mut(id)
            .ok_or_else(|| ApiError::NotFound(format!("no session {id:?}")))?;
        if let Some(task) = &entry.task {
            // Marked used while the registry is locked, so the evictor (which
            // re-checks under the same lock) never takes a task that a
            // request is about to use.
            task.touch();
            return Ok(task.clone());
        }
        let row = entry.row.clone();
        let loaded = sessions.values().filter(|e| e.task.is_some()).count();
        if loaded >= self.limits.max_loaded_sessions {
            // Make room: the least recently used session that is idle.
            let mut idle: Vec<(tokio::time::Instant, String, SessionHandle)> = sessions
                .iter()
                .filter_map(|(other, e)| e.task.clone().map(|t| (t.last_used(), other.clone(), t)))
                .filter(|(last_used, _, task)| {
                    task.is_unwatched() && last_used.elapsed() >= LRU_EVICTION_GRACE
                })
                .collect();
            idle.sort_by_key(|(last_used, _, _)| *last_used);
            let mut freed = false;
            for (_, other, task) in idle {
                if is_idle(&task).await {
                    if let Some(e) = sessions.get_mut(&other) {
                        e.task = None;
                    }
                    tracing::info!(session = %other, "least recently used session left memory");
                    self.release_lease(&other);
                    freed = true;
                    break;
                }
            }
            if !freed {
                return Err(ApiError::Unavailable(format!(
                    "{} sessions are busy in memory, the most this server holds; try again later",
                    self.limits.max_loaded_sessions
                )));
            }
        }
        self.take_lease(id).await?;
        let setup = match self.setup(&row).await {
            Ok(setup) => setup,
            Err(error) => {
                self.release_lease(id);
                return Err(error);
            }
        };
        let entry = sessions
            .get_mut(id)
            .ok_or_else(|| ApiError::NotFound(format!("no session {id:?}")))?;
        let task = spawn_session(setup);
        task.touch();
        entry.task = Some(task.clone());
        Ok(task)
    }

    async fn setup(&self, row: &SessionRow) -> Result<SessionSetup, ApiError> {
        let broken = |what: String| ApiError::Internal(format!("session {}: {what}", row.id));
        // A world from a --world-dir this start was not given: the session
        // is kept, and comes back once the server offers its world again.
        let world = self
            .world(&row.world)
            .await
            .map(|entry| entry.world)
            .ok_or_else(|| {
                ApiError::Unavailable(format!(
                    "session {} is taught in world {:?}, which this server does not offer: \
                 start it with the --world-dir that holds that world's file",
                    row.id, row.world
                ))
            })?;
        let vocabulary = self
            .vocabularies
            .get(&row.language)
            .cloned()
            .ok_or_else(|| broken(format!("unknown language {:?}", row.language)))?;
        let params_map: Map<String, Value> = serde_json::from_str(&row.params_json)
            .map_err(|error| broken(format!("stored params: {error}")))?;
        let params: SessionParams = session_params_from_stored(&params_map)
            .map_err(|error| broken(format!("stored params: {error}")))?;
        let state_rows = self.store.states(&row.id).await?;
        let (learner, state_created_in) = if state_rows.is_empty() {
            (
                Learner::new(params.learner, params.sim.laser.n_beams),
                Vec::new(),
            )
        } else {
            learner_from_rows(&params, &state_rows).map_err(broken)?
        };
        let episodes_started = self.store.last_episode_number(&row.id).await?;
        Ok(SessionSetup {
            core: CoreSetup {
                row: row.clone(),
                world,
                params,
                vocabulary,
                learner,
                state_created_in,
                episodes_started,
                metrics: self.metrics.clone(),
                voice: self.voice.engine_name(&row.language).map(str::to_string),
            },
            writer: self.writer.clone(),
        })
    }
}

/// The token-hash entries of a session: its session token and its watch token.
fn token_entries(row: &SessionRow) -> [(String, String); 2] {
    [
        (row.token_sha256.clone(), row.id.clone()),
        (
            token_sha256(&watch_token(&row.token_sha256)),
            row.id.clone(),
        ),
    ]
}

/// Whether a session's task has no episode running (asked without marking
/// the session used).
async fn is_idle(task: &SessionHandle) -> bool {
    task.request_quietly(SessionCommand::Status)
        .await
        .is_ok_and(|status| status.phase == "idle")
}
