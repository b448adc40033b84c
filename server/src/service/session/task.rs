//! The async shell around the session's core: one tokio task that waits on
//! the mailbox, the pacing timer, the watchdog's timer, the teachers'
//! connections and the writer's health, turns each into a call of the core,
//! and carries out what the core returns (`persist.rs`). It decides nothing
//! itself: when the next step is due and when the watchdog fires are the
//! core's answers ([`SessionCore::next_step_at`],
//! [`SessionCore::teacher_lost_deadline`]).

use std::sync::atomic::Ordering;
use std::sync::Arc;

use tokio::sync::{broadcast, mpsc};
use tokio::time::Instant;

use crate::service::clock::unix_ms_now;
use crate::service::error::ApiError;
use crate::service::wire::ServerMessage;
use crate::store::WriterHandle;

use super::core::SessionCore;
use super::effect::{Outcome, Outside};
use super::{SessionCommand, TeacherPresence};

/// The session's task: its core, and what it talks to.
pub(super) struct SessionTask {
    pub(super) core: SessionCore,
    pub(super) writer: WriterHandle,
    pub(super) events: broadcast::Sender<Arc<ServerMessage>>,
    teachers: Arc<TeacherPresence>,
}

impl SessionTask {
    /// A task around `core`.
    pub(super) fn new(
        core: SessionCore,
        writer: WriterHandle,
        events: broadcast::Sender<Arc<ServerMessage>>,
        teachers: Arc<TeacherPresence>,
    ) -> SessionTask {
        SessionTask {
            core,
            writer,
            events,
            teachers,
        }
    }

    /// Runs until every handle is gone.
    pub(super) async fn run(mut self, mut mailbox: mpsc::Receiver<SessionCommand>) {
        let teachers = self.teachers.clone();
        let mut storage = self.writer.storage_fault_changes();
        let mut writer_running = true;
        loop {
            let next_step_at = self.core.next_step_at().map(Instant::from_std);
            let teacher_lost_deadline = self.core.teacher_lost_deadline().map(Instant::from_std);
            tokio::select! {
                command = mailbox.recv() => match command {
                    Some(command) => self.handle(command).await,
                    None => break,
                },
                _ = teachers.changed.notified() => {
                    let outside = self.look();
                    self.core.teacher_presence_changed(&outside);
                }
                changed = storage.changed(), if writer_running => match changed {
                    Ok(()) => {
                        let outcome = self.core.storage_changed(&self.look());
                        self.carry_out_logged(outcome).await;
                    }
                    Err(_) => writer_running = false,
                },
                _ = tokio::time::sleep_until(teacher_lost_deadline.unwrap_or_else(Instant::now)),
                    if teacher_lost_deadline.is_some() => {
                    let outcome = self.core.teacher_grace_over(&self.look());
                    self.carry_out_logged(outcome).await;
                }
                _ = tokio::time::sleep_until(next_step_at.unwrap_or_else(Instant::now)),
                    if next_step_at.is_some() => self.take_due_steps().await,
            }
        }
        // Every handle is gone (the server is stopping): what has been
        // written stays; a running episode is marked interrupted at the next start.
        for effect in self.core.shut_down() {
            let _ = self.carry_out_effect(effect).await;
        }
    }

    /// What the core needs to know of the world, now.
    fn look(&self) -> Outside {
        Outside {
            now: std::time::Instant::now(),
            unix_ms: unix_ms_now(),
            storage_fault: self.writer.storage_fault(),
            teacher_connected: self.teachers.connections.load(Ordering::SeqCst) > 0,
            watched: self.events.receiver_count() > 0,
        }
    }

    /// The pacing: takes the steps that are due, one in real time, a burst
    /// at speed 0, each with a fresh look at the world (so a fast episode
    /// stops within one step of the writer's first failure).
    async fn take_due_steps(&mut self) {
        for _ in 0..self.core.steps_per_turn() {
            let outside = self.look();
            if !self.core.step_is_due(outside.now) {
                return;
            }
            let outcome = self.core.step(&outside);
            self.carry_out_logged(outcome).await;
        }
    }

    /// Carries out an outcome nobody waits for, logging what went wrong.
    async fn carry_out_logged(&mut self, outcome: Outcome<()>) {
        match self.carry_out(outcome).await {
            Ok(()) => {}
            Err(error @ ApiError::StorageUnavailable(_)) => {
                tracing::warn!(%error, session = %self.core.id(), "episode end waits for the storage");
            }
            Err(error) => {
                tracing::error!(%error, session = %self.core.id(), "could not end episode");
            }
        }
    }

    /// One request: the core decides, the shell carries it out and replies.
    async fn handle(&mut self, command: SessionCommand) {
        match command {
            SessionCommand::Status(reply) => {
                let _ = reply.send(self.core.status());
            }
            SessionCommand::Policy(reply) => {
                let _ = reply.send(self.core.policy());
            }
            SessionCommand::State { state_id, reply } => {
                let _ = reply.send(self.core.state(state_id));
            }
            SessionCommand::StartEpisode {
                mode,
                speed,
                max_steps,
                reply,
            } => {
                let outcome = self
                    .core
                    .start_episode(mode, speed, max_steps, &self.look());
                let _ = reply.send(self.carry_out(outcome).await);
            }
            SessionCommand::StopEpisode(reply) => {
                let outcome = self.core.stop_episode(&self.look());
                let _ = reply.send(self.carry_out(outcome).await);
            }
            SessionCommand::Utterance {
                text,
                source,
                heard,
                reply,
            } => {
                let outcome = self.core.utterance(text, source, heard, &self.look());
                let _ = reply.send(self.carry_out(outcome).await);
            }
            SessionCommand::Command {
                action,
                source,
                reply,
            } => {
                let outcome = self.core.command(action, source, &self.look());
                let _ = reply.send(self.carry_out(outcome).await);
            }
            SessionCommand::Qualifier {
                word,
                source,
                reply,
            } => {
                let outcome = self.core.qualifier(word, source, &self.look());
                let _ = reply.send(self.carry_out(outcome).await);
            }
        }
    }
}
