//! The shell carrying out the core's effects: writes go to the store's
//! writer in order, broadcasts to every watcher at once, and an episode's end
//! is committed and only then announced.
//!
//! The storage-fault policy, the shell's half (the core's is
//! `core/storage_fault.rs`): the session never waits on the disk. If the
//! writer reports a storage fault before an episode's end has committed, the
//! requester gets a 503 at once, the writer keeps the end and retries it, and
//! a small task announces the end once it has committed.

use tokio::sync::{oneshot, watch};

use crate::service::error::ApiError;
use crate::store::{StorageFault, StoreError, WriteCommand};

use super::broadcast_to;
use super::effect::{Effect, EndCommit, HeldEnd, Outcome, Write};
use super::task::SessionTask;

impl SessionTask {
    /// Carries out `outcome`: its effects in order, then its episode end,
    /// then its reply (or the error that kept the end from committing, or
    /// from reaching the writer).
    pub(super) async fn carry_out<T>(&mut self, outcome: Outcome<T>) -> Result<T, ApiError> {
        let Outcome {
            effects,
            end,
            reply,
        } = outcome;
        for effect in effects {
            self.carry_out_effect(effect).await?;
        }
        if let Some(end) = end {
            self.commit_end(end).await?;
        }
        reply
    }

    /// One write or broadcast. A write fails only if the writer has stopped.
    pub(super) async fn carry_out_effect(&mut self, effect: Effect) -> Result<(), ApiError> {
        match effect {
            Effect::Write(write) => self
                .writer
                .send(write_command(write))
                .await
                .map_err(|error| ApiError::Internal(format!("writer: {error}"))),
            Effect::Broadcast(message) => {
                broadcast_to(&self.events, message.into_message());
                Ok(())
            }
        }
    }

    /// Commits an episode's end (its steps, summary and the states it changed
    /// in one transaction) and announces it once committed. If the storage
    /// fails first the answer is a 503 at once: the writer keeps the end and
    /// stores it when it can, and only then is `episode_ended` broadcast.
    async fn commit_end(&mut self, end: EndCommit) -> Result<(), ApiError> {
        let (end, states, held) = end.into_parts();
        let states_changed = states.changed.len();
        let (done, mut committed) = oneshot::channel();
        self.writer
            .send(WriteCommand::FinishEpisode { end, states, done })
            .await
            .map_err(|error| ApiError::Internal(format!("writer: {error}")))?;
        let mut storage = self.writer.storage_fault_changes();
        let outcome = tokio::select! {
            biased;
            committed = &mut committed => Ok(committed),
            fault = storage_failing(&mut storage) => Err(fault),
        };
        let committed = match outcome {
            Ok(committed) => committed,
            Err(fault) => {
                // Whether it commits is told to the announcing task alone, so
                // the next end writes the whole table, whatever this one does.
                self.core.end_not_committed();
                let number = held.summary().number;
                self.announce_when_stored(committed, held);
                return Err(ApiError::StorageUnavailable(format!(
                    "{}: episode {number} has ended and is kept in memory until it can be stored; \
                     its end is announced then",
                    fault.describe(),
                )));
            }
        };
        let committed = match committed {
            Ok(Ok(())) => Ok(()),
            Ok(Err(error)) => Err(ApiError::Internal(format!("finish episode: {error}"))),
            Err(_) => Err(ApiError::Internal("writer dropped an episode".into())),
        };
        if committed.is_err() {
            self.core.end_not_committed();
        }
        let summary = held.summary();
        let (session, number, steps) = (self.core.id(), summary.number, summary.steps);
        let end_reason = summary.end_reason.clone().unwrap_or_default();
        let announcement = held.release(committed)?;
        tracing::info!(
            session = %session,
            number,
            steps,
            end = end_reason,
            states_changed,
            "episode ended"
        );
        broadcast_to(&self.events, announcement);
        Ok(())
    }

    /// Waits, off the session's task, for an episode's end that the storage
    /// held up, and announces it once it has committed.
    fn announce_when_stored(
        &self,
        committed: oneshot::Receiver<Result<(), StoreError>>,
        held: HeldEnd,
    ) {
        let events = self.events.clone();
        let session = self.core.id().to_string();
        let number = held.summary().number;
        tokio::spawn(async move {
            let answer = committed.await;
            match answer {
                Ok(committed) => match held.release(committed) {
                    Ok(announcement) => {
                        tracing::info!(
                            session = %session,
                            number,
                            "episode stored once the storage was back"
                        );
                        broadcast_to(&events, announcement);
                    }
                    Err(error) => tracing::error!(
                        %error,
                        session = %session,
                        number,
                        "could not store an episode's end"
                    ),
                },
                Err(_) => tracing::error!(
                    session = %session,
                    number,
                    "the writer dropped an episode's end"
                ),
            }
        });
    }
}

/// The writer's command for a write.
fn write_command(write: Write) -> WriteCommand {
    match write {
        Write::StartEpisode(row) => WriteCommand::StartEpisode(row),
        Write::Step(row) => WriteCommand::Step(row),
        Write::Utterance(row) => WriteCommand::Utterance(row),
    }
}

/// Resolves with the storage fault once the writer reports one (at once if
/// it already does); never, if the writer has stopped.
async fn storage_failing(storage: &mut watch::Receiver<Option<StorageFault>>) -> StorageFault {
    loop {
        if let Some(fault) = *storage.borrow_and_update() {
            return fault;
        }
        if storage.changed().await.is_err() {
            std::future::pending::<()>().await;
        }
    }
}
