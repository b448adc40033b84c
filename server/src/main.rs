//! The `teachbot` command: `teachbot serve` runs the training service;
//! `teachbot experiment ...` runs the headless experiment that reproduces the
//! paper's Table 2 and Figures 2 and 3.

use std::collections::HashMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{bail, Context};
use clap::{Parser, Subcommand};

use teachbot::experiment::overrides::{apply_overrides, tunables_markdown};
use teachbot::experiment::spec::{action_mode_from_name, TeacherKind};
use teachbot::experiment::speech_report::{markdown, measure_language};
use teachbot::experiment::teacher_sweep::{run_teacher_sweep, sweep_table};
use teachbot::experiment::voice_channel::TeacherVoice;
use teachbot::experiment::{run_experiment, ExperimentSpec, TeachingMode};
use teachbot::interpret::Vocabulary;
use teachbot::learn::profile::LearnerProfile;
use teachbot::service::auth::AccessPolicy;
use teachbot::service::registry::SessionLimits;
use teachbot::service::voice::{
    load_voice_engines, no_engine_built_in, RecognizerChoice, VoiceConfig, BUILT_IN_ENGINES,
};
use teachbot::worlds::{resolve_world, WorldFileError};

#[derive(Parser)]
#[command(
    name = "teachbot",
    version,
    about = "Teach a simulated robot a navigation task by voice"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the training service: REST API, live WebSocket, SQLite persistence.
    Serve {
        /// Address to listen on (port 0 picks a free port).
        #[arg(long, env = "TEACHBOT_ADDR", default_value = "127.0.0.1:8080")]
        addr: String,
        /// The database, migrated at start: a SQLite file (`sqlite://PATH` or
        /// a path; created if missing) or PostgreSQL
        /// (`postgres://USER:PASSWORD@HOST:PORT/DATABASE`, which several
        /// instances can share).
        #[arg(long, env = "TEACHBOT_DB", default_value = "sqlite://data/teachbot.db")]
        db: String,
        /// The URL other instances and clients reach this one at, e.g.
        /// `http://teachbot-2:8080`: its name as the owner of the sessions it
        /// runs, and where the others redirect those sessions' requests
        /// (307). Unique per instance. Default: `http://` and the address it
        /// listens on.
        #[arg(long, env = "TEACHBOT_ADVERTISE_URL", value_name = "URL")]
        advertise_url: Option<String>,
        /// A folder of world files (`*.toml`, each with its floorplan), loaded
        /// at start and offered beside the built-in worlds, read-only.
        #[arg(long, env = "TEACHBOT_WORLD_DIR", value_name = "DIR")]
        world_dir: Option<std::path::PathBuf>,
        /// Speech engine: auto (Vosk where a model is given or cached,
        /// PocketSphinx for English), vosk, pocketsphinx, or none.
        #[arg(long, env = "TEACHBOT_RECOGNIZER", default_value = "auto")]
        recognizer: String,
        /// A Vosk model folder for a language, `LANG=DIR` (repeatable), e.g.
        /// `--vosk-model es=/models/vosk-model-small-es-0.42`.
        #[arg(long = "vosk-model", value_name = "LANG=DIR")]
        vosk_models: Vec<String>,
        /// Require this key (header `X-Admin-Key`) to create sessions: set it
        /// when the server is reachable beyond localhost.
        #[arg(long, env = "TEACHBOT_ADMIN_KEY", hide_env_values = true)]
        admin_key: Option<String>,
        /// Sessions the database may hold; creating one more is refused (503).
        #[arg(long, env = "TEACHBOT_MAX_SESSIONS", default_value_t = SessionLimits::default().max_sessions)]
        max_sessions: usize,
        /// Sessions kept in memory at once; the least recently used idle one
        /// leaves to make room, and when all are busy a new one is refused (503).
        #[arg(long, env = "TEACHBOT_MAX_LOADED_SESSIONS", default_value_t = SessionLimits::default().max_loaded_sessions)]
        max_loaded_sessions: usize,
        /// Seconds after which an idle session (no episode, nobody connected)
        /// leaves memory; its next use loads it from the database.
        #[arg(long, env = "TEACHBOT_IDLE_EVICT_SECS", default_value_t = SessionLimits::default().idle_eviction.as_secs_f64())]
        idle_evict_secs: f64,
        /// How many times real time one audio stream may send (0: no limit);
        /// faster frames are dropped with an error, after a 10 s burst.
        #[arg(long, env = "TEACHBOT_MAX_AUDIO_SPEED", default_value_t = SessionLimits::default().audio_speed_limit)]
        max_audio_speed: f64,
        /// An origin besides the server's own whose pages may open the
        /// WebSockets, `scheme://host[:port]` (repeatable), e.g. behind a
        /// proxy with another name.
        #[arg(
            long = "allowed-origin",
            value_name = "ORIGIN",
            env = "TEACHBOT_ALLOWED_ORIGINS",
            value_delimiter = ','
        )]
        allowed_origins: Vec<String>,
    },
    /// Train on worlds in teaching modes over several seeds and print Table 2.
    Experiment {
        /// Worlds: built-in names (t1..t4), world-file paths, or the names of
        /// worlds uploaded to the server's database (with --db),
        /// comma-separated.
        #[arg(long, default_value = "t1,t2,t3,t4", value_delimiter = ',')]
        world: Vec<String>,
        /// The server's database, where uploaded worlds are found by name.
        #[arg(long, env = "TEACHBOT_DB", value_name = "DB")]
        db: Option<String>,
        /// Teaching modes: rl, rl-f, rl-t-f, comma-separated.
        #[arg(long, default_value = "rl,rl-f,rl-t-f", value_delimiter = ',')]
        mode: Vec<String>,
        /// Action modes: continuous, discrete, comma-separated.
        #[arg(long, default_value = "continuous", value_delimiter = ',')]
        actions: Vec<String>,
        /// Seeds per combination.
        #[arg(long, default_value_t = 5)]
        seeds: u32,
        /// Output folder for summary.json, curves.png and trajectories.png.
        #[arg(long, default_value = "out/experiment")]
        out: PathBuf,
        /// Training-episode budget per run.
        #[arg(long)]
        max_episodes: Option<u32>,
        /// Initial traces in rl-t-f.
        #[arg(long)]
        traces: Option<u32>,
        /// The learner: teachbot (the default, the same in every mode) or
        /// paper (the paper's algorithm as printed); --set applies on top.
        #[arg(long, default_value = "teachbot")]
        profile: String,
        /// The simulated teacher: human (a person's pace: a word every few
        /// seconds, arriving about 0.9 s late) or oracle (judges half of all
        /// steps, heard at once).
        #[arg(long, default_value = "human")]
        teacher: String,
        /// Worker threads (0: one per core).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Override a tunable, `key=value` (repeatable), for example `--set alpha=0.3`;
        /// `--set help` prints the table of tunables (docs/tunables.md).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Speak every word of the teacher in this language (en, es, ko) with
        /// espeak-ng and teach with what the recognizer heard. The teacher's
        /// own mistake rates are then 0 unless set with --set.
        #[arg(long, value_name = "LANG")]
        teacher_voice: Option<String>,
        /// Speech engine for --teacher-voice: auto, vosk or pocketsphinx.
        #[arg(long, default_value = "auto")]
        recognizer: String,
        /// A Vosk model folder for a language, `LANG=DIR` (repeatable).
        #[arg(long = "vosk-model", value_name = "LANG=DIR")]
        vosk_models: Vec<String>,
    },
    /// Run the experiment again for every pace and delay of the human-paced
    /// teacher on a grid, and draw episodes to learn against them
    /// (sweep.png, sweep.json and a Markdown table; docs/learning.md).
    TeacherSweep {
        /// Worlds: built-in names (t1..t4) or world-file paths, comma-separated.
        #[arg(long, default_value = "t1,t2,t3,t4", value_delimiter = ',')]
        world: Vec<String>,
        /// Teaching modes with a teacher: rl-f, rl-t-f, comma-separated.
        #[arg(long, default_value = "rl-f,rl-t-f", value_delimiter = ',')]
        mode: Vec<String>,
        /// Seeds per combination.
        #[arg(long, default_value_t = 5)]
        seeds: u32,
        /// The teacher's paces, utterances a minute while there is something to say.
        #[arg(long, default_value = "5,10,20,40", value_delimiter = ',')]
        rates: Vec<f64>,
        /// The teacher's median delays from the moment judged to the word's arrival, seconds.
        #[arg(long, default_value = "0.3,0.9,1.5", value_delimiter = ',')]
        delays: Vec<f64>,
        /// The learner: teachbot or paper; --set applies on top.
        #[arg(long, default_value = "teachbot")]
        profile: String,
        /// Output folder: sweep.json, sweep.png and one experiment folder per point.
        #[arg(long, default_value = "out/teacher-sweep")]
        out: PathBuf,
        /// Worker threads (0: one per core).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Override a tunable, `key=value` (repeatable), as for `experiment`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
    },
    /// Measure how each language's speech engine hears a teacher: phrases
    /// said alone, commands inside sentences, and everyday speech that must
    /// teach nothing, spoken by espeak-ng in several voices (docs/speech.md).
    SpeechReport {
        /// Languages, comma-separated; those without an engine are skipped.
        #[arg(long, default_value = "en,ko,es", value_delimiter = ',')]
        language: Vec<String>,
        /// Only the first N phrases and corpus lines of each kind, for a quick look.
        #[arg(long)]
        limit: Option<usize>,
        /// Speech engine: auto, vosk or pocketsphinx.
        #[arg(long, default_value = "auto")]
        recognizer: String,
        /// A Vosk model folder for a language, `LANG=DIR` (repeatable).
        #[arg(long = "vosk-model", value_name = "LANG=DIR")]
        vosk_models: Vec<String>,
    },
}

/// `teachbot speech-report`: each language's figures, printed as Markdown.
fn speech_report(
    languages: &[String],
    limit: Option<usize>,
    voice: &VoiceConfig,
) -> anyhow::Result<()> {
    if let Some(why) = no_engine_built_in() {
        bail!("speech-report needs a speech engine: {why}");
    }
    let mut reports = Vec::new();
    for language in languages {
        let vocabulary = Arc::new(
            Vocabulary::builtin(language)
                .with_context(|| format!("no built-in vocabulary for {language:?}"))?,
        );
        let vocabularies = HashMap::from([(language.clone(), Arc::clone(&vocabulary))]);
        let Some(engine) = load_voice_engines(voice, &vocabularies).engine(language) else {
            println!(
                "{language}: no speech engine for it on this machine (built in: {}); skipped",
                BUILT_IN_ENGINES.join(", ")
            );
            continue;
        };
        eprintln!("{language}: measuring {} ...", engine.name());
        reports.push(measure_language(engine.as_ref(), &vocabulary, limit)?);
    }
    print!("{}", markdown(&reports));
    Ok(())
}

/// The speech set-up named by `--recognizer` and `--vosk-model LANG=DIR`.
fn voice_config(recognizer: &str, vosk_models: &[String]) -> anyhow::Result<VoiceConfig> {
    let recognizer = RecognizerChoice::from_name(recognizer).with_context(|| {
        format!("unknown --recognizer {recognizer:?}; use auto, vosk, pocketsphinx or none")
    })?;
    let vosk_models = vosk_models
        .iter()
        .map(|pair| {
            pair.split_once('=')
                .filter(|(language, dir)| !language.is_empty() && !dir.is_empty())
                .map(|(language, dir)| (language.to_string(), PathBuf::from(dir)))
                .with_context(|| format!("--vosk-model {pair:?} is not LANG=DIR"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let config = VoiceConfig {
        recognizer,
        vosk_models,
        ..VoiceConfig::default()
    };
    config.check_built_in().map_err(anyhow::Error::msg)?;
    Ok(config)
}

/// The simulated teacher's real voice in `language`, through the engine
/// `voice` picks for it.
fn load_teacher_voice(language: &str, voice: &VoiceConfig) -> anyhow::Result<TeacherVoice> {
    if let Some(why) = no_engine_built_in() {
        bail!("--teacher-voice needs a speech engine: {why}");
    }
    let vocabulary = Arc::new(Vocabulary::builtin(language).with_context(|| {
        format!("no built-in vocabulary for --teacher-voice {language:?}; use en, es or ko")
    })?);
    let vocabularies = HashMap::from([(language.to_string(), Arc::clone(&vocabulary))]);
    let engine = load_voice_engines(voice, &vocabularies)
        .engine(language)
        .with_context(|| {
            format!(
                "no speech engine for --teacher-voice {language}: English and Spanish need PocketSphinx's \
                 model (scripts/setup.sh installs it), other languages a Vosk model (--vosk-model {language}=DIR); \
                 built in: {}",
                BUILT_IN_ENGINES.join(", ")
            )
        })?;
    TeacherVoice::new(engine, vocabulary)
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::SpeechReport {
            language,
            limit,
            recognizer,
            vosk_models,
        } => speech_report(&language, limit, &voice_config(&recognizer, &vosk_models)?),
        Command::Serve {
            addr,
            db,
            advertise_url,
            world_dir,
            recognizer,
            vosk_models,
            admin_key,
            max_sessions,
            max_loaded_sessions,
            idle_evict_secs,
            max_audio_speed,
            allowed_origins,
        } => {
            let voice = voice_config(&recognizer, &vosk_models)?;
            let access = AccessPolicy::new(admin_key.as_deref(), &allowed_origins);
            if !(idle_evict_secs.is_finite() && idle_evict_secs > 0.0) {
                anyhow::bail!("--idle-evict-secs must be a positive number of seconds");
            }
            if max_loaded_sessions == 0 || max_sessions == 0 {
                anyhow::bail!("--max-sessions and --max-loaded-sessions must be at least 1");
            }
            if !(max_audio_speed.is_finite() && max_audio_speed >= 0.0) {
                anyhow::bail!(
                    "--max-audio-speed must be 0 (no limit) or a positive multiple of real time"
                );
            }
            let limits = SessionLimits {
                max_sessions,
                max_loaded_sessions,
                idle_eviction: std::time::Duration::from_secs_f64(idle_evict_secs),
                audio_speed_limit: max_audio_speed,
                ..SessionLimits::default()
            };
            // Before anything listens: a world folder that does not load
            // is a mistake to fix, not a server to run without its worlds.
            let more_worlds = match &world_dir {
                Some(dir) => teachbot::worlds::load_world_dir(dir)?,
                None => Vec::new(),
            };
            serve(
                &addr,
                &db,
                advertise_url.as_deref(),
                more_worlds,
                &voice,
                access,
                limits,
            )
        }
        Command::TeacherSweep {
            world,
            mode,
            seeds,
            rates,
            delays,
            profile,
            out,
            jobs,
            overrides,
        } => {
            let mut spec = experiment_spec(&SpecChoice {
                world: &world,
                db: None,
                mode: &mode,
                actions: &["continuous".to_string()],
                seeds,
                profile: &profile,
                teacher: "human",
            })?;
            spec.jobs = jobs;
            apply_overrides(&mut spec, &overrides)?;
            let show_progress = std::io::IsTerminal::is_terminal(&std::io::stderr());
            let output = run_teacher_sweep(&spec, &rates, &delays, &out, show_progress)?;
            print!("{}", sweep_table(&output.cells));
            println!("wrote {}", out.display());
            for warning in &output.warnings {
                eprintln!("warning: {warning}");
            }
            Ok(())
        }
        Command::Experiment {
            world,
            db,
            mode,
            actions,
            seeds,
            out,
            max_episodes,
            traces,
            profile,
            teacher,
            jobs,
            overrides,
            teacher_voice,
            recognizer,
            vosk_models,
        } => {
            if overrides.iter().any(|o| o.starts_with("help")) {
                print!("{}", tunables_markdown());
                return Ok(());
            }
            let mut spec = experiment_spec(&SpecChoice {
                world: &world,
                db: db.as_deref(),
                mode: &mode,
                actions: &actions,
                seeds,
                profile: &profile,
                teacher: &teacher,
            })?;
            spec.jobs = jobs;
            if let Some(max_episodes) = max_episodes {
                spec.schedule.max_episodes = max_episodes.max(1);
            }
            if let Some(traces) = traces {
                spec.schedule.n_traces = traces;
            }
            let teacher_voice = match &teacher_voice {
                Some(language) => {
                    // A real recognizer makes the mistakes now.
                    spec.teacher.wrong_command_rate = 0.0;
                    spec.teacher.wrong_qualifier_rate = 0.0;
                    Some(load_teacher_voice(
                        language,
                        &voice_config(&recognizer, &vosk_models)?,
                    )?)
                }
                None => None,
            };
            apply_overrides(&mut spec, &overrides)?;
            let show_progress = std::io::IsTerminal::is_terminal(&std::io::stderr());
            let output = run_experiment(&spec, &out, show_progress, teacher_voice.as_ref())?;
            print!("{}", output.table);
            for row in &output.summary.summary {
                if let Some(path) = row.path_length_m_mean {
                    println!(
                        "{} {} {}: learned path {:.2} m, {:.0} states",
                        row.world, row.mode, row.actions, path, row.states_mean
                    );
                }
                if row.learned_fraction < 1.0 {
                    // Why a mode did not learn: a goal its exploration never
                    // found, or one it found but could not keep to.
                    println!(
                        "{} {} {}: learned for {:.0}% of seeds; {:.1}% of its learning episodes reached the goal, {:.1}% ended in a collision",
                        row.world,
                        row.mode,
                        row.actions,
                        100.0 * row.learned_fraction,
                        100.0 * row.learning_goal_fraction,
                        100.0 * row.learning_collision_fraction
                    );
                }
            }
            for comparison in &output.path_comparisons {
                println!(
                    "{} {}: median learned path with continuous actions {:.2} m, with discrete {:.2} m ({} seeds where both learned)",
                    comparison.world,
                    comparison.mode.name(),
                    comparison.continuous_median_m,
                    comparison.discrete_median_m,
                    comparison.n_pairs
                );
            }
            if let Some(voice) = &output.summary.teacher_voice {
                println!("{}", voice.line());
            }
            println!(
                "{:.0} simulated steps per second; wrote {}",
                output.summary.sim_steps_per_second,
                out.display()
            );
            for warning in &output.warnings {
                eprintln!("warning: {warning}");
            }
            Ok(())
        }
    }
}

/// Every world uploaded to the database `db`, which must exist (an
/// experiment never makes one).
fn stored_worlds(db: &str) -> anyhow::Result<Vec<teachbot::store::WorldRow>> {
    let path = db.strip_prefix("sqlite://").unwrap_or(db);
    let path = path.split('?').next().unwrap_or(path);
    if !db.contains("://") || db.starts_with("sqlite://") {
        anyhow::ensure!(
            std::path::Path::new(path).is_file(),
            "no database at {path:?} (--db): give the file the server stores in"
        );
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("start a runtime to read the database")?;
    runtime.block_on(async {
        let store = teachbot::store::Store::open(db)
            .await
            .with_context(|| format!("open database {db}"))?;
        let rows = store.worlds().await.context("read the uploaded worlds")?;
        store.close().await;
        Ok(rows)
    })
}

/// The uploaded world `name` among `rows`, rebuilt with the server's checks.
fn stored_world(
    rows: &[teachbot::store::WorldRow],
    name: &str,
    db: &str,
) -> anyhow::Result<teachbot::sim::World> {
    let row = rows.iter().find(|row| row.name == name).with_context(|| {
        let names: Vec<&str> = rows.iter().map(|row| row.name.as_str()).collect();
        format!(
            "unknown world {name:?}: not built in ({}), not a world file, and not uploaded to {db} (uploaded there: {})",
            teachbot::worlds::BUILTIN_WORLD_NAMES.join(", "),
            if names.is_empty() { "none".to_string() } else { names.join(", ") }
        )
    })?;
    let checked = teachbot::service::world_catalog::checked_world_from_row(row)
        .with_context(|| format!("uploaded world {name:?} no longer passes the checks"))?;
    Ok(checked.world)
}

/// What an experiment's command line chose, before overrides.
struct SpecChoice<'a> {
    world: &'a [String],
    /// The database uploaded worlds are read from, if any.
    db: Option<&'a str>,
    mode: &'a [String],
    actions: &'a [String],
    seeds: u32,
    profile: &'a str,
    teacher: &'a str,
}

/// The experiment the command line describes: worlds loaded, names checked,
/// the profile and the teacher set.
fn experiment_spec(choice: &SpecChoice) -> anyhow::Result<ExperimentSpec> {
    let mut stored: Option<Vec<teachbot::store::WorldRow>> = None;
    let worlds = choice
        .world
        .iter()
        .map(|name| match resolve_world(name) {
            Ok(world) => Ok(world),
            Err(WorldFileError::UnknownWorld { .. }) if choice.db.is_some() => {
                let db = choice.db.unwrap_or_default();
                if stored.is_none() {
                    stored = Some(stored_worlds(db)?);
                }
                stored_world(stored.as_deref().unwrap_or_default(), name, db)
            }
            Err(error) => Err(error).with_context(|| format!("load world {name:?}")),
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let modes = choice
        .mode
        .iter()
        .map(|name| {
            TeachingMode::from_name(name)
                .with_context(|| format!("unknown mode {name:?}; use rl, rl-f or rl-t-f"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let action_modes = choice
        .actions
        .iter()
        .map(|name| {
            action_mode_from_name(name)
                .with_context(|| format!("unknown actions {name:?}; use continuous or discrete"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    if choice.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let mut spec = ExperimentSpec::new(worlds, modes, action_modes, choice.seeds);
    let profile = choice.profile;
    spec.set_profile(
        LearnerProfile::from_name(profile)
            .with_context(|| format!("unknown profile {profile:?}; use teachbot or paper"))?,
    );
    let teacher = choice.teacher;
    spec.teacher_kind = TeacherKind::from_name(teacher)
        .with_context(|| format!("unknown teacher {teacher:?}; use human or oracle"))?;
    Ok(spec)
}

/// Starts the service and runs it until Ctrl-C or SIGTERM.
fn serve(
    addr: &str,
    db: &str,
    advertise_url: Option<&str>,
    more_worlds: Vec<teachbot::sim::World>,
    voice: &VoiceConfig,
    access: AccessPolicy,
    limits: SessionLimits,
) -> anyhow::Result<()> {
    // Colours only on a terminal: a log file or a pipe gets plain text.
    tracing_subscriber::fmt()
        .with_ansi(std::io::stdout().is_terminal())
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "teachbot=info,tower_http=warn".into()),
        )
        .init();
    let runtime = tokio::runtime::Runtime::new().context("start the async runtime")?;
    runtime.block_on(async {
        if access.requires_admin_key() {
            tracing::info!("creating a session needs the admin key");
        }
        for world in &more_worlds {
            tracing::info!(world = %world.name, "world from --world-dir");
        }
        // Bound first: the address names this instance when no URL is given.
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .with_context(|| format!("listen on {addr}"))?;
        let address = listener.local_addr().context("listener address")?;
        let instance_url = advertise_url
            .map(str::to_owned)
            .unwrap_or_else(|| format!("http://{address}"));
        let service =
            teachbot::service::open_service(db, &instance_url, more_worlds, voice, access, limits)
                .await?;
        // Tests and scripts read this line to learn the port.
        println!("teachbot listening on http://{address}/");
        teachbot::service::serve(listener, service, shutdown_signal()).await
    })
}

/// Resolves on Ctrl-C or SIGTERM.
async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut signal) => {
                signal.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = terminate => {},
    }
}
