//! The session's core driven by hand: commands in, effects out, with a clock
//! the test sets and fixed seeds. No tokio, no database.

use std::sync::Arc;
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::stepping::{FAST_BURST_STEPS, FAST_LIVE_INTERVAL};
use super::teaching::heard_at_on_episode_clock;
use super::{CoreSetup, SessionCore};
use crate::episode::EpisodeMode;
use crate::interpret::{HeardWord, Vocabulary};
use crate::learn::{Action, Learner, TeachingEvent};
use crate::service::convert::state_rows;
use crate::service::error::ApiError;
use crate::service::metrics::Metrics;
use crate::service::params::session_params_from_json;
use crate::service::session::effect::{Broadcast, Effect, EndCommit, Outcome, Outside, Write};
use crate::service::session::{HeardUtterance, UtteranceSource, TEACHER_LOST_GRACE};
use crate::service::wire::{InterpretationWire, LiveStep, ServerMessage};
use crate::sim::Pose;
use crate::store::{SessionRow, StateRow, StepRow, StorageFault};
use crate::teacher::{plan_route, trace_utterance, TeacherMemory, TeacherParams};
use crate::worlds::builtin_world;

/// Wall-clock milliseconds at the bench's start (2027-01-15).
const START_UNIX_MS: f64 = 1_800_000_000_000.0;

/// A core and the world around it, as the shell would see it.
struct Bench {
    core: SessionCore,
    start: Instant,
    elapsed: Duration,
    storage_fault: Option<StorageFault>,
    teacher_connected: bool,
    watched: bool,
    control_step_s: f64,
}

impl Bench {
    /// A fresh session on t1 in `language`, with the default parameters.
    fn new(language: &str) -> Bench {
        let params = session_params_from_json(None).expect("default parameters");
        let world = builtin_world("t1").expect("t1");
        let core = SessionCore::new(CoreSetup {
            row: SessionRow {
                id: "bench".into(),
                token_sha256: String::new(),
                world: "t1".into(),
                language: language.into(),
                params_json: "{}".into(),
                n_beams: params.sim.laser.n_beams as i64,
                created_at: "2027-01-15T08:00:00.000Z".into(),
            },
            world: Arc::new(world),
            params,
            vocabulary: Arc::new(Vocabulary::builtin(language).expect("vocabulary")),
            learner: Learner::new(params.learner, params.sim.laser.n_beams),
            state_created_in: Vec::new(),
            episodes_started: 0,
            metrics: Arc::new(Metrics::default()),
            voice: None,
        });
        Bench {
            core,
            start: Instant::now(),
            elapsed: Duration::ZERO,
            storage_fault: None,
            teacher_connected: false,
            watched: true,
            control_step_s: f64::from(params.sim.control_step_s),
        }
    }

    fn now(&self) -> Instant {
        self.start + self.elapsed
    }

    fn outside(&self) -> Outside {
        Outside {
            now: self.now(),
            unix_ms: START_UNIX_MS + self.elapsed.as_secs_f64() * 1000.0,
            storage_fault: self.storage_fault,
            teacher_connected: self.teacher_connected,
            watched: self.watched,
        }
    }

    fn start(&mut self, mode: EpisodeMode, speed: f64, max_steps: u32) {
        let outcome = self
            .core
            .start_episode(mode, speed, max_steps, &self.outside());
        assert!(outcome.reply.is_ok(), "{:?}", outcome.reply);
    }

    fn say(&mut self, text: &str) -> Outcome<InterpretationWire> {
        self.core
            .utterance(text.into(), UtteranceSource::Rest, None, &self.outside())
    }

    fn step(&mut self) -> Outcome<()> {
        self.core.step(&self.outside())
    }

    fn user_reward(&self) -> f64 {
        self.core
            .status()
            .current_episode
            .expect("an episode runs")
            .user_reward
    }
}

fn step_rows(effects: &[Effect]) -> Vec<&StepRow> {
    effects
        .iter()
        .filter_map(|effect| match effect {
            Effect::Write(Write::Step(row)) => Some(row),
            _ => None,
        })
        .collect()
}

fn live_steps(effects: &[Effect]) -> Vec<&LiveStep> {
    effects
        .iter()
        .filter_map(|effect| match effect {
            Effect::Broadcast(Broadcast::Step(step)) => Some(step),
            _ => None,
        })
        .collect()
}

fn broadcasts(effects: &[Effect]) -> usize {
    effects
        .iter()
        .filter(|effect| matches!(effect, Effect::Broadcast(_)))
        .count()
}

fn storage_messages(effects: &[Effect]) -> Vec<&str> {
    effects
        .iter()
        .filter_map(|effect| match effect {
            Effect::Broadcast(Broadcast::StorageUnavailable(message)) => Some(message.as_str()),
            _ => None,
        })
        .collect()
}

/// The stored end reason of an end commit.
fn end_reason(end: &EndCommit) -> &str {
    &end.end_row().end_reason
}

/// The Spanish word for what the simulated teacher says in a trace.
fn spanish(event: &TeachingEvent) -> &'static str {
    match event {
        TeachingEvent::Command { action, .. } => match action {
            Action::Forward => "avanzar",
            Action::Backward => "regresar",
            Action::Left => "izquierda",
            Action::Right => "derecha",
        },
        TeachingEvent::Stop => "fin",
        other => panic!("a trace teacher said {other:?}"),
    }
}

#[test]
fn a_second_episode_while_one_runs_is_refused_as_a_conflict() {
    let mut bench = Bench::new("en");
    bench.start(EpisodeMode::Learn, 1.0, 100);
    let again = bench
        .core
        .start_episode(EpisodeMode::Trace, 1.0, 100, &bench.outside());
    match again.reply {
        Err(ApiError::Conflict(message)) => {
            assert!(message.contains("episode 1 is still running"), "{message}")
        }
        other => panic!("expected a conflict, got {other:?}"),
    }
    assert!(again.effects.is_empty() && again.end.is_none());
    let status = bench.core.status();
    assert_eq!((status.phase.as_str(), status.episodes), ("learn", 1));
}

#[test]
fn stopping_while_idle_is_a_conflict_and_commits_nothing() {
    let mut bench = Bench::new("en");
    let stop = bench.core.stop_episode(&bench.outside());
    assert!(
        matches!(&stop.reply, Err(ApiError::Conflict(message)) if message == "no episode is running"),
        "{:?}",
        stop.reply
    );
    assert!(stop.effects.is_empty() && stop.end.is_none());
}

#[test]
fn a_word_that_is_not_a_qualifier_is_refused_as_a_bad_request() {
    let mut bench = Bench::new("en");
    bench.start(EpisodeMode::Learn, 1.0, 100);
    let outcome = bench
        .core
        .qualifier("forward".into(), UtteranceSource::Rest, &bench.outside());
    assert!(
        matches!(
            &outcome.reply,
            Err(ApiError::BadRequest {
                code: "not_a_qualifier",
                ..
            })
        ),
        "{:?}",
        outcome.reply
    );
    assert!(outcome.effects.is_empty(), "nothing is stored of a refusal");
}

#[test]
fn a_command_while_idle_is_stored_and_told_but_applies_nothing() {
    let mut bench = Bench::new("en");
    let outcome = bench.core.command(
        Some(Action::Forward),
        UtteranceSource::WebSocket,
        &bench.outside(),
    );
    let wire = outcome.reply.expect("answered");
    assert!(!wire.applied);
    assert_eq!((wire.kind.as_str(), wire.episode), ("command", None));
    match &outcome.effects[..] {
        [Effect::Write(Write::Utterance(row)), Effect::Broadcast(Broadcast::Interpretation(told))] =>
        {
            assert_eq!((row.source.as_str(), row.episode_number), ("ws", None));
            assert_eq!(row.created_at, "2027-01-15T08:00:00.000Z");
            assert!(!told.applied);
        }
        other => panic!("expected the utterance stored, then told: {other:?}"),
    }
}

#[test]
fn a_qualifier_during_evaluation_is_interpreted_but_not_applied() {
    let mut bench = Bench::new("es");
    bench.start(EpisodeMode::Evaluate, 1.0, 100);
    let _ = bench.step();
    let wire = bench.say("bien").reply.expect("answered");
    assert_eq!(wire.kind, "qualifier");
    assert!(!wire.applied, "evaluation takes no rewards");
    assert_eq!(bench.user_reward(), 0.0);
}

#[test]
fn a_trace_taught_in_words_reaches_the_goal_with_every_step_written_before_its_end() {
    let mut bench = Bench::new("es");
    bench.teacher_connected = true;
    let world = builtin_world("t1").expect("t1");
    let params = session_params_from_json(None).expect("default parameters");
    let teacher = TeacherParams {
        wrong_command_rate: 0.0,
        ..TeacherParams::default()
    };
    let route = plan_route(&world, &params.sim.robot, &teacher).expect("a route");
    let mut memory = TeacherMemory::starting_at(&route, &world.start);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let period = Duration::from_secs_f64(bench.control_step_s);

    let started = bench
        .core
        .start_episode(EpisodeMode::Trace, 1.0, 2000, &bench.outside());
    assert!(matches!(
        &started.effects[..],
        [
            Effect::Write(Write::StartEpisode(_)),
            Effect::Broadcast(Broadcast::EpisodeStarted(_))
        ]
    ));
    assert_eq!(
        bench.core.next_step_at(),
        None,
        "a trace waits for a command"
    );

    let mut pose: Pose = world.start;
    let mut step_idx = 0;
    let mut written: Vec<i64> = Vec::new();
    let mut said = Vec::new();
    let end = loop {
        if let Some(event) =
            trace_utterance(&teacher, &route, &mut memory, &pose, step_idx, &mut rng)
        {
            said.push(spanish(&event));
            let heard = bench.say(spanish(&event));
            written.extend(step_rows(&heard.effects).iter().map(|row| row.step_idx));
            let wire = heard.reply.expect("answered");
            assert!(wire.applied, "{wire:?}");
            if let Some(end) = heard.end {
                break end;
            }
            assert!(
                bench.core.step_is_due(bench.now()),
                "a command acts at once"
            );
        }
        let stepped = bench.step();
        written.extend(step_rows(&stepped.effects).iter().map(|row| row.step_idx));
        let live = live_steps(&stepped.effects);
        assert_eq!(live.len(), 1, "in real time every step is live");
        pose = Pose::new(
            live[0].step.x_m as f32,
            live[0].step.y_m as f32,
            live[0].step.heading_rad as f32,
        );
        step_idx = live[0].step.step_idx as u32 + 1;
        if let Some(end) = stepped.end {
            break end;
        }
        assert!(stepped.reply.is_ok());
        bench.elapsed += period;
    };

    assert_eq!(said.first(), Some(&"avanzar"), "{said:?}");
    assert!(said.len() > 3, "the teacher steered: {said:?}");
    assert_eq!(end_reason(&end), "reached_goal");
    assert!(end.end_row().reached_goal && !end.end_row().collided);
    let steps = end.end_row().steps;
    assert!(steps > 20, "a trace of {steps} steps");
    assert_eq!(
        written,
        (0..steps).collect::<Vec<_>>(),
        "every step is written once, in order, before its episode's end"
    );
    // The first end: every state is new, so every one is sent.
    let states = end.states();
    assert_eq!(states.n_states as usize, bench.core.status().states);
    assert_eq!(states.changed.len(), bench.core.status().states);
    assert_eq!(bench.core.status().phase, "idle");
}

/// Runs a learning episode of `steps` steps at speed 0 and returns its end.
fn learn_until_the_step_limit(bench: &mut Bench, steps: u32) -> EndCommit {
    bench.start(EpisodeMode::Learn, 0.0, steps);
    loop {
        if let Some(end) = bench.step().end {
            return end;
        }
    }
}

#[test]
fn each_end_sends_only_the_states_it_changed_and_together_they_make_the_table() {
    let mut bench = Bench::new("en");
    // The store's table as the ends' changes leave it.
    let mut stored: Vec<StateRow> = Vec::new();
    let mut partial_ends = 0;
    for _ in 0..8 {
        let end = learn_until_the_step_limit(&mut bench, 60);
        let change = end.states().clone();
        if change.changed.len() < change.n_states as usize {
            partial_ends += 1;
        }
        for row in change.changed {
            let id = row.state_id as usize;
            if id < stored.len() {
                stored[id] = row;
            } else {
                assert_eq!(
                    id,
                    stored.len(),
                    "a new state is sent with the ids before it"
                );
                stored.push(row);
            }
        }
        stored.truncate(change.n_states as usize);
        let whole = state_rows(
            bench.core.id(),
            &bench.core.learner,
            &bench.core.state_created_in,
        );
        assert_eq!(stored, whole, "the changes make the learner's whole table");
    }
    assert!(
        partial_ends > 0,
        "some end left states untouched and did not send them"
    );

    // An end that did not commit: the next one sends the whole table.
    bench.core.end_not_committed();
    let end = learn_until_the_step_limit(&mut bench, 5);
    assert_eq!(
        end.states().changed.len(),
        end.states().n_states as usize,
        "after a failed end every state is sent"
    );
}

/// A short trace on `bench`, ended by the teacher's "fin" after two steps.
fn trace_ended_by_fin(bench: &mut Bench) -> Outcome<InterpretationWire> {
    bench.teacher_connected = true;
    bench.start(EpisodeMode::Trace, 1.0, 1000);
    assert!(bench.say("avanzar").reply.expect("answered").applied);
    let _ = bench.step();
    let _ = bench.step();
    bench.say("fin")
}

#[test]
fn fin_ends_a_trace_whose_end_is_announced_only_once_committed() {
    let mut bench = Bench::new("es");
    let fin = trace_ended_by_fin(&mut bench);
    assert!(fin.reply.as_ref().expect("answered").applied);
    match &fin.effects[..] {
        [Effect::Write(Write::Utterance(said)), Effect::Broadcast(Broadcast::Interpretation(_)), Effect::Write(Write::Step(last))] =>
        {
            assert_eq!((said.text.as_str(), said.step_idx), ("fin", Some(2)));
            assert_eq!(last.step_idx, 1, "the last step goes before the end");
        }
        other => panic!("expected the word, then the last step: {other:?}"),
    }
    let end = fin.end.expect("an end to commit");
    assert_eq!((end_reason(&end), end.end_row().steps), ("stopped", 2));
    assert_eq!(bench.core.status().phase, "idle");

    // The writer's failure releases no announcement...
    let (_, _, held) = end.into_parts();
    assert_eq!(held.release(Err("disk full")).err(), Some("disk full"));
    // ...its "committed" does.
    let (_, _, held) = trace_ended_by_fin(&mut bench)
        .end
        .expect("an end to commit")
        .into_parts();
    match held.release(Ok::<(), ()>(())) {
        Ok(ServerMessage::EpisodeEnded(summary)) => {
            assert_eq!(summary.number, 2);
            assert_eq!(summary.status, "ended");
            assert_eq!(summary.end_reason.as_deref(), Some("stopped"));
        }
        other => panic!("expected the episode's end, got {other:?}"),
    }
}

#[test]
fn a_learning_episode_ends_at_its_step_limit_with_every_step_written() {
    let mut bench = Bench::new("en");
    bench.start(EpisodeMode::Learn, 0.0, 5);
    let mut written = Vec::new();
    let mut turns = 0;
    let end = loop {
        turns += 1;
        assert!(turns <= 5, "the step limit ends it");
        assert!(bench.core.step_is_due(bench.now()));
        let stepped = bench.step();
        written.extend(step_rows(&stepped.effects).iter().map(|row| row.step_idx));
        if let Some(end) = stepped.end {
            break end;
        }
    };
    assert_eq!(end_reason(&end), "step_limit");
    assert_eq!(end.end_row().steps, 5);
    assert_eq!(written, vec![0, 1, 2, 3, 4]);
    assert_eq!(bench.core.next_step_at(), None);
}

#[test]
fn a_storage_fault_ends_the_running_episode_and_refuses_new_ones_until_recovery() {
    let mut bench = Bench::new("es");
    bench.start(EpisodeMode::Learn, 1.0, 1000);
    let _ = bench.step();

    bench.storage_fault = Some(StorageFault::Full);
    let failed = bench.core.storage_changed(&bench.outside());
    let messages = storage_messages(&failed.effects);
    assert_eq!(messages.len(), 1, "{:?}", failed.effects);
    assert!(
        messages[0].starts_with("the database's disk is full: episode 1 was ended"),
        "{}",
        messages[0]
    );
    let end = failed.end.expect("the running episode ends");
    assert_eq!(end_reason(&end), "storage_unavailable");
    assert_eq!(
        step_rows(&failed.effects).len(),
        1,
        "the last step goes with the end"
    );
    assert_eq!(bench.core.status().phase, "idle");

    let refused = bench
        .core
        .start_episode(EpisodeMode::Learn, 1.0, 100, &bench.outside());
    assert!(
        matches!(&refused.reply, Err(ApiError::StorageUnavailable(m)) if m.contains("disk is full"))
    );
    assert!(refused.effects.is_empty());
    let said = bench.say("bien");
    assert!(matches!(said.reply, Err(ApiError::StorageUnavailable(_))));
    assert!(
        said.effects.is_empty(),
        "nothing is applied that cannot be stored"
    );
    assert_eq!(bench.core.status().episodes, 1);

    let again = bench.core.storage_changed(&bench.outside());
    assert!(
        again.effects.is_empty() && again.end.is_none(),
        "each fault is told once"
    );

    bench.storage_fault = None;
    let recovered = bench.core.storage_changed(&bench.outside());
    assert!(recovered.effects.is_empty());
    bench.start(EpisodeMode::Learn, 1.0, 100);
    assert_eq!(
        bench.core.status().current_episode.map(|e| e.number),
        Some(2)
    );

    // A new fault is told again.
    bench.storage_fault = Some(StorageFault::ReadOnly);
    let failed = bench.core.storage_changed(&bench.outside());
    assert_eq!(storage_messages(&failed.effects).len(), 1);
    assert!(failed.end.is_some());
}

#[test]
fn a_step_due_while_the_storage_fails_is_not_taken_and_ends_the_episode() {
    let mut bench = Bench::new("en");
    bench.start(EpisodeMode::Learn, 0.0, 1000);
    for _ in 0..3 {
        let _ = bench.step();
    }
    bench.storage_fault = Some(StorageFault::Io);
    let stepped = bench.step();
    let end = stepped.end.expect("the episode ends");
    assert_eq!(end_reason(&end), "storage_unavailable");
    assert_eq!(end.end_row().steps, 3, "no fourth step was taken");
    assert_eq!(
        step_rows(&stepped.effects)
            .iter()
            .map(|r| r.step_idx)
            .collect::<Vec<_>>(),
        vec![2]
    );
}

#[test]
fn a_trace_that_loses_its_teacher_halts_and_ends_after_the_grace() {
    let mut bench = Bench::new("en");
    bench.teacher_connected = true;
    bench.start(EpisodeMode::Trace, 1.0, 1000);
    let _ = bench.say("forward");
    let _ = bench.step();
    assert!(bench.core.next_step_at().is_some());

    bench.elapsed += Duration::from_millis(100);
    bench.teacher_connected = false;
    bench.core.teacher_presence_changed(&bench.outside());
    assert_eq!(bench.core.next_step_at(), None, "the robot halts at once");
    let deadline = bench.now() + TEACHER_LOST_GRACE;
    assert_eq!(bench.core.teacher_lost_deadline(), Some(deadline));

    bench.elapsed += TEACHER_LOST_GRACE;
    let over = bench.core.teacher_grace_over(&bench.outside());
    let end = over.end.expect("the trace ends");
    assert_eq!(end_reason(&end), "teacher_lost");
    assert_eq!(bench.core.status().phase, "idle");
}

#[test]
fn a_teacher_back_within_the_grace_keeps_the_trace_waiting_for_a_command() {
    let mut bench = Bench::new("en");
    bench.teacher_connected = true;
    bench.start(EpisodeMode::Trace, 1.0, 1000);
    let _ = bench.say("forward");
    let _ = bench.step();
    bench.teacher_connected = false;
    bench.core.teacher_presence_changed(&bench.outside());
    bench.elapsed += Duration::from_secs(1);
    bench.teacher_connected = true;
    bench.core.teacher_presence_changed(&bench.outside());
    assert_eq!(bench.core.teacher_lost_deadline(), None);
    assert_eq!(bench.core.next_step_at(), None, "the halted robot waits");
    assert_eq!(bench.core.status().phase, "trace");
    let _ = bench.say("left");
    assert!(bench.core.step_is_due(bench.now()));
}

#[test]
fn a_trace_given_without_a_connection_has_no_watchdog() {
    let mut bench = Bench::new("en");
    bench.start(EpisodeMode::Trace, 1.0, 1000);
    let _ = bench.say("forward");
    bench.core.teacher_presence_changed(&bench.outside());
    assert_eq!(bench.core.teacher_lost_deadline(), None);
    assert!(bench.core.step_is_due(bench.now()));
}

#[test]
fn real_time_steps_fall_due_one_control_step_over_the_speed_apart() {
    let mut bench = Bench::new("en");
    bench.start(EpisodeMode::Learn, 2.0, 1000);
    let period = Duration::from_secs_f64(bench.control_step_s / 2.0);
    assert_eq!(bench.core.steps_per_turn(), 1);
    for i in 0..4 {
        assert_eq!(bench.core.next_step_at(), Some(bench.start + i * period));
        bench.elapsed = i * period;
        assert!(bench.core.step_is_due(bench.now()));
        let _ = bench.step();
    }
    assert!(!bench
        .core
        .step_is_due(bench.start + 4 * period - Duration::from_millis(1)));
    let episode = bench.core.status().current_episode.expect("running");
    assert_eq!(episode.steps, 4);
    assert_eq!(episode.sim_seconds, 4.0 * bench.control_step_s);

    // After a stall the robot carries on at its pace, without a sprint.
    bench.elapsed = Duration::from_secs(10);
    let _ = bench.step();
    assert_eq!(bench.core.next_step_at(), Some(bench.now() + period));
}

#[test]
fn at_speed_zero_steps_are_due_at_once_and_the_live_view_is_sampled() {
    let mut bench = Bench::new("en");
    bench.start(EpisodeMode::Learn, 0.0, 1000);
    assert_eq!(bench.core.steps_per_turn(), FAST_BURST_STEPS);
    let mut live = 0;
    for _ in 0..10 {
        let stepped = bench.step();
        live += live_steps(&stepped.effects).len();
        assert_eq!(bench.core.next_step_at(), Some(bench.now()));
    }
    assert_eq!(live, 1, "one live step per {FAST_LIVE_INTERVAL:?}");
    bench.elapsed += FAST_LIVE_INTERVAL;
    assert_eq!(live_steps(&bench.step().effects).len(), 1);

    bench.watched = false;
    bench.elapsed += FAST_LIVE_INTERVAL;
    let unwatched = bench.step();
    assert_eq!(
        broadcasts(&unwatched.effects),
        0,
        "nothing is built for nobody"
    );
    assert_eq!(
        step_rows(&unwatched.effects).len(),
        1,
        "the log has every step"
    );
}

#[test]
fn an_uncertain_heard_utterance_applies_nothing_and_a_sure_one_applies() {
    let mut bench = Bench::new("es");
    bench.start(EpisodeMode::Learn, 1.0, 1000);
    let _ = bench.step();
    let heard = |confidence| HeardUtterance {
        words: vec![HeardWord {
            text: "bien".into(),
            confidence,
        }],
        min_confidence: 0.5,
        onset_ago_s: Some(0.2),
    };

    let unsure = bench.core.utterance(
        "bien".into(),
        UtteranceSource::Speech,
        Some(heard(0.2)),
        &bench.outside(),
    );
    let wire = unsure.reply.expect("answered");
    assert_eq!(wire.kind, "uncertain");
    assert!(!wire.applied);
    let guess = wire.guess.expect("the best guess is reported");
    assert_eq!(guess.qualifier.as_deref(), Some("good"));
    assert_eq!(bench.user_reward(), 0.0);
    assert!(
        matches!(&unsure.effects[0], Effect::Write(Write::Utterance(row)) if row.kind == "uncertain"),
        "what was heard is stored all the same"
    );

    let sure = bench.core.utterance(
        "bien".into(),
        UtteranceSource::Speech,
        Some(heard(0.9)),
        &bench.outside(),
    );
    let wire = sure.reply.expect("answered");
    assert_eq!(wire.kind, "qualifier");
    assert!(wire.applied);
    assert!(bench.user_reward() > 0.0);
}

#[test]
fn a_qualifier_between_steps_joins_the_step_before_it() {
    let mut bench = Bench::new("es");
    bench.start(EpisodeMode::Learn, 1.0, 1000);
    let _ = bench.step();
    let wire = bench.say("bien").reply.expect("answered");
    assert!(wire.applied);
    let reward = bench.user_reward();
    assert!(reward > 0.0);
    bench.elapsed += Duration::from_secs(1);
    let stepped = bench.step();
    let rows = step_rows(&stepped.effects);
    assert_eq!(rows.len(), 1);
    assert_eq!((rows[0].step_idx, rows[0].user_reward), (0, reward));
}

#[test]
fn shutting_down_writes_the_last_step_of_the_running_episode() {
    let mut bench = Bench::new("en");
    bench.start(EpisodeMode::Learn, 0.0, 1000);
    let _ = bench.step();
    let _ = bench.step();
    let left = bench.core.shut_down();
    assert_eq!(
        step_rows(&left)
            .iter()
            .map(|r| r.step_idx)
            .collect::<Vec<_>>(),
        vec![1]
    );
    assert_eq!(bench.core.status().phase, "idle");
}

#[test]
fn a_spoken_word_is_placed_at_its_onset_on_the_episode_clock() {
    // 10 s into the episode, a word begun 1 s ago: 10 - 1 + 0.3 = 9.3 s.
    assert!((heard_at_on_episode_clock(10.0, 1.0, Some(1.0)) - 9.3).abs() < 1e-12);
    // At twice real time a wall second is two episode seconds: 10 - 2 + 0.6.
    assert!((heard_at_on_episode_clock(10.0, 2.0, Some(1.0)) - 8.6).abs() < 1e-12);
    // Never later than now, and now when nothing better is known.
    assert_eq!(heard_at_on_episode_clock(10.0, 1.0, Some(0.1)), 10.0);
    assert_eq!(heard_at_on_episode_clock(10.0, 0.0, Some(1.0)), 10.0);
    assert_eq!(heard_at_on_episode_clock(10.0, 1.0, None), 10.0);
}
