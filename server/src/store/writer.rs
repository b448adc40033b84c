//! The writer: one tokio task that batches the sessions' log so logging a
//! step never waits for the disk.
//!
//! Commands are processed in the order they were sent. Steps and utterances
//! wait in a buffer that is written in one transaction when it holds
//! `max_batch_rows`, when `max_delay` has passed since its first row, and
//! before any other command, so order is kept. An episode's end takes its
//! session's buffered rows into its own transaction. A write that fails for its data (a broken
//! constraint) is logged and, where the command carries a `done` channel,
//! reported there; it never stops the task.
//!
//! A write that fails for the storage (a full disk, a read-only file, an
//! input/output error: [`StoreError::storage_fault`]) is kept and tried
//! again, with pauses growing to [`MAX_RETRY_PAUSE`], until it succeeds;
//! everything sent after it waits behind it in the queue, so nothing is lost
//! and the order is kept. Meanwhile [`WriterHandle::storage_fault`] names the
//! fault, so the service refuses new work instead of piling it up, and the
//! log says once that the storage failed and once that it is back. When
//! every handle is gone the task writes what it holds and exits.

use std::future::Future;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::mpsc::error::TrySendError;
use tokio::sync::{mpsc, oneshot, watch};
use tokio::time::Instant;

use super::group::GroupWrite;
use super::{
    EpisodeEndRow, EpisodeStartRow, ErrorChain, LogRow, StateTableChange, StepRow, StorageFault,
    Store, StoreError, UtteranceRow,
};

/// The first pause before a write that failed for the storage is tried again.
pub const FIRST_RETRY_PAUSE: Duration = Duration::from_millis(100);
/// The longest pause between two tries of a write the storage refuses: how
/// long, at most, the writer takes to notice that the disk is writable again.
pub const MAX_RETRY_PAUSE: Duration = Duration::from_secs(1);

/// Tunables of the writer.
#[derive(Clone, Debug, PartialEq)]
pub struct WriterParams {
    /// Buffered rows (steps and utterances) that trigger a write. At least
    /// 1 is used.
    pub max_batch_rows: usize,
    /// Longest a row waits in the buffer before it is written.
    pub max_delay: Duration,
    /// Commands the queue holds before `send` waits and `try_send` fails.
    /// At least 1 is used.
    pub queue_capacity: usize,
}

impl Default for WriterParams {
    fn default() -> WriterParams {
        WriterParams {
            max_batch_rows: 512,
            max_delay: Duration::from_millis(200),
            // Several seconds of steps of a few sessions at full speed.
            queue_capacity: 8192,
        }
    }
}

/// What the writer can be asked to do.
#[derive(Debug)]
pub enum WriteCommand {
    /// Store the start of an episode.
    StartEpisode(EpisodeStartRow),
    /// Buffer a step, to be written with others.
    Step(StepRow),
    /// Buffer something the teacher said, to be written with the steps.
    Utterance(UtteranceRow),
    /// End an episode with `Store::finish_episode`, taking the session's
    /// buffered rows into the same transaction.
    FinishEpisode {
        /// The episode's summary.
        end: EpisodeEndRow,
        /// What the end changes in the session's state table.
        states: StateTableChange,
        /// Told whether the episode's end committed.
        done: oneshot::Sender<Result<(), StoreError>>,
    },
    /// Mark every running episode interrupted (at start-up: none survives
    /// its process), with `Store::mark_running_episodes_interrupted`.
    MarkRunningEpisodesInterrupted {
        /// Simulated seconds of one control step, for the summaries.
        control_step_s: f64,
        /// Told how many episodes were marked.
        done: oneshot::Sender<Result<u64, StoreError>>,
    },
    /// Write the buffered rows now.
    Flush {
        /// Told whether every buffered row committed.
        done: oneshot::Sender<Result<(), StoreError>>,
    },
}

/// A handle on a running writer, cheap to clone. The writer stops once every
/// clone is dropped.
#[derive(Clone, Debug)]
pub struct WriterHandle {
    commands: mpsc::Sender<WriteCommand>,
    /// Never sent on; its sender is dropped when the task exits.
    stopped: watch::Receiver<()>,
    /// The storage fault the writer is waiting out, `None` while writes succeed.
    fault: watch::Receiver<Option<StorageFault>>,
    /// Writes that failed for the storage, each try counted.
    storage_errors: Arc<AtomicU64>,
}

/// Starts a writer task on the current tokio runtime.
pub fn spawn_writer(store: Store, params: WriterParams) -> WriterHandle {
    let (commands, receiver) = mpsc::channel(params.queue_capacity.max(1));
    let (stopped_sender, stopped) = watch::channel(());
    let (fault_sender, fault) = watch::channel(None);
    let storage_errors = Arc::new(AtomicU64::new(0));
    let health = Health {
        store: store.clone(),
        fault: fault_sender,
        storage_errors: storage_errors.clone(),
    };
    tokio::spawn(async move {
        run_writer(store, params, receiver, health).await;
        drop(stopped_sender);
    });
    WriterHandle {
        commands,
        stopped,
        fault,
        storage_errors,
    }
}

impl WriterHandle {
    /// Queues a command, waiting while the queue is full. Fails only if the
    /// writer has stopped.
    pub async fn send(&self, command: WriteCommand) -> Result<(), StoreError> {
        self.commands
            .send(command)
            .await
            .map_err(|_| StoreError::WriterClosed)
    }

    /// Queues a command without waiting. If the queue is full or the writer
    /// has stopped, the command comes back in the error (boxed, as commands
    /// are large; it converts into a `StoreError` with `?`).
    pub fn try_send(&self, command: WriteCommand) -> Result<(), Box<TrySendError<WriteCommand>>> {
        self.commands.try_send(command).map_err(Box::new)
    }

    /// Ends an episode (see `WriteCommand::FinishEpisode`) and waits until
    /// its transaction has committed or failed.
    pub async fn finish_episode(
        &self,
        end: EpisodeEndRow,
        states: StateTableChange,
    ) -> Result<(), StoreError> {
        let (done, answer) = oneshot::channel();
        self.send(WriteCommand::FinishEpisode { end, states, done })
            .await?;
        answer.await.map_err(|_| StoreError::WriterClosed)?
    }

    /// The storage fault the writer is waiting out (its queued writes kept
    /// in memory until they can be stored), or `None` while writes succeed.
    pub fn storage_fault(&self) -> Option<StorageFault> {
        *self.fault.borrow()
    }

    /// A receiver that sees every change of [`WriterHandle::storage_fault`].
    pub fn storage_fault_changes(&self) -> watch::Receiver<Option<StorageFault>> {
        self.fault.clone()
    }

    /// How many writes have failed for the storage since the start, every
    /// try counted.
    pub fn storage_errors(&self) -> u64 {
        self.storage_errors.load(Ordering::Relaxed)
    }

    /// Marks every running episode interrupted (see
    /// `WriteCommand::MarkRunningEpisodesInterrupted`) and waits until done.
    pub async fn mark_running_episodes_interrupted(
        &self,
        control_step_s: f64,
    ) -> Result<u64, StoreError> {
        let (done, answer) = oneshot::channel();
        self.send(WriteCommand::MarkRunningEpisodesInterrupted {
            control_step_s,
            done,
        })
        .await?;
        answer.await.map_err(|_| StoreError::WriterClosed)?
    }

    /// Writes every row queued so far and waits until they have committed.
    pub async fn flush(&self) -> Result<(), StoreError> {
        let (done, answer) = oneshot::channel();
        self.send(WriteCommand::Flush { done }).await?;
        answer.await.map_err(|_| StoreError::WriterClosed)?
    }

    /// Writes everything queued so far, then drops this handle. If it was the
    /// last one, also waits until the task has exited, so a clean shutdown
    /// can await this before closing the store.
    pub async fn close(self) -> Result<(), StoreError> {
        let flushed = self.flush().await;
        let WriterHandle {
            commands,
            mut stopped,
            ..
        } = self;
        let was_last = commands.strong_count() == 1;
        drop(commands);
        if was_last {
            // `changed` fails once the task has dropped the sender, the only
            // thing it ever does with it.
            let _ = stopped.changed().await;
        }
        flushed
    }
}

/// A write waiting in the writer's group.
enum Pending {
    Start(EpisodeStartRow),
    Log(LogRow),
    End {
        end: EpisodeEndRow,
        states: StateTableChange,
        /// Told whether the end committed.
        done: oneshot::Sender<Result<(), StoreError>>,
    },
}

impl Pending {
    fn as_group_write(&self) -> GroupWrite<'_> {
        match self {
            Pending::Start(row) => GroupWrite::Start(row),
            Pending::Log(row) => GroupWrite::Log(row),
            Pending::End { end, states, .. } => GroupWrite::End(end, states),
        }
    }
}

/// The writes waiting to be committed together, and when they must be.
#[derive(Default)]
struct PendingGroup {
    writes: Vec<Pending>,
    /// Told once every write before them has committed or been lost.
    flushes: Vec<oneshot::Sender<Result<(), StoreError>>>,
    /// When the first log row has waited `max_delay`; `None` when none waits.
    deadline: Option<Instant>,
    /// A start, an end or a flush waits: commit without waiting for more.
    due_now: bool,
}

impl PendingGroup {
    /// Adds a write or a flush. Log rows wait for more (up to the delay);
    /// anything else makes the group due at once.
    fn add(&mut self, command: WriteCommand, max_delay: Duration) {
        let pending = match command {
            WriteCommand::Step(row) => Pending::Log(LogRow::Step(row)),
            WriteCommand::Utterance(row) => Pending::Log(LogRow::Utterance(row)),
            WriteCommand::StartEpisode(row) => Pending::Start(row),
            WriteCommand::FinishEpisode { end, states, done } => Pending::End { end, states, done },
            WriteCommand::Flush { done } => {
                self.flushes.push(done);
                self.due_now = true;
                return;
            }
            WriteCommand::MarkRunningEpisodesInterrupted { .. } => {
                unreachable!("the writer runs the marking on its own, never in a group")
            }
        };
        match pending {
            Pending::Log(_) if self.deadline.is_none() => {
                self.deadline = Some(Instant::now() + max_delay);
            }
            Pending::Log(_) => {}
            _ => self.due_now = true,
        }
        self.writes.push(pending);
    }

    /// Empties the group, returning its writes and flushes.
    fn take(&mut self) -> PendingGroup {
        std::mem::take(self)
    }
}

/// The writer's view of the storage: it publishes the fault it is waiting
/// out, counts failed tries and logs the changes.
struct Health {
    store: Store,
    fault: watch::Sender<Option<StorageFault>>,
    storage_errors: Arc<AtomicU64>,
}

impl Health {
    /// A try of `what` failed for the storage.
    fn failed(&self, fault: StorageFault, what: &str, error: &StoreError) {
        self.storage_errors.fetch_add(1, Ordering::Relaxed);
        // A connection opened read-only stays so; later tries need new ones.
        self.store.retire_connections();
        if *self.fault.borrow() != Some(fault) {
            tracing::error!(
                cause = fault.name(),
                error = %ErrorChain(error),
                "storage unavailable: {}; {what} failed and is kept in memory, \
                 with every write after it, and tried again until it succeeds",
                fault.describe(),
            );
            self.fault.send_replace(Some(fault));
        }
    }

    /// A write succeeded: if the storage had failed, it is back.
    fn succeeded(&self) {
        if let Some(fault) = self.fault.send_replace(None) {
            tracing::warn!(
                cause = fault.name(),
                storage_errors = self.storage_errors.load(Ordering::Relaxed),
                "storage writable again: the writes kept in memory are being stored",
            );
        }
    }
}

/// Runs `attempt` until it succeeds or fails for a reason other than the
/// storage (that error is the caller's to report). While the storage fails,
/// `health` says so, and the pause between tries grows from
/// [`FIRST_RETRY_PAUSE`] to [`MAX_RETRY_PAUSE`]. Every attempt must be safe
/// to repeat: each is one transaction, which a failure rolls back whole.
async fn until_stored<T, F, Fut>(
    health: &Health,
    what: &str,
    mut attempt: F,
) -> Result<T, StoreError>
where
    F: FnMut() -> Fut,
    Fut: Future<Output = Result<T, StoreError>>,
{
    let mut pause = FIRST_RETRY_PAUSE;
    loop {
        match attempt().await {
            Err(error) => match error.storage_fault() {
                Some(fault) => {
                    health.failed(fault, what, &error);
                    tokio::time::sleep(pause).await;
                    pause = (pause * 2).min(MAX_RETRY_PAUSE);
                }
                None => return Err(error),
            },
            Ok(value) => {
                health.succeeded();
                return Ok(value);
            }
        }
    }
}

/// The writer task: processes commands in order until every handle is gone.
///
/// Group commit: log rows wait up to `max_delay` for others; a start, an
/// end or a flush is committed at once, together with everything queued by
/// then (taken without waiting, up to `max_batch_rows` writes a group). So
/// under load one transaction carries many sessions' rows, starts and ends,
/// and when idle a start or an end is stored as soon as it is sent.
async fn run_writer(
    store: Store,
    params: WriterParams,
    mut commands: mpsc::Receiver<WriteCommand>,
    health: Health,
) {
    let max_batch_rows = params.max_batch_rows.max(1);
    let mut group = PendingGroup::default();
    loop {
        let next = match group.deadline {
            None => commands.recv().await,
            Some(deadline) => tokio::select! {
                // The deadline first, so a steady stream of commands cannot
                // hold buffered rows back past it.
                biased;
                () = tokio::time::sleep_until(deadline) => {
                    commit_pending(&store, &health, group.take()).await;
                    continue;
                }
                command = commands.recv() => command,
            },
        };
        let Some(mut command) = next else { break };
        loop {
            if let WriteCommand::MarkRunningEpisodesInterrupted {
                control_step_s,
                done,
            } = command
            {
                commit_pending(&store, &health, group.take()).await;
                let marked = until_stored(&health, "mark running episodes interrupted", || {
                    store.mark_running_episodes_interrupted(control_step_s)
                })
                .await;
                let _ = done.send(marked);
            } else {
                group.add(command, params.max_delay);
            }
            if group.writes.len() >= max_batch_rows {
                commit_pending(&store, &health, group.take()).await;
            }
            if !group.due_now {
                break;
            }
            // Due now: take in what else is queued, to commit it all at once.
            match commands.try_recv() {
                Ok(queued) => command = queued,
                Err(_) => {
                    commit_pending(&store, &health, group.take()).await;
                    break;
                }
            }
        }
    }
    commit_pending(&store, &health, group.take()).await;
}

/// Commits `group` in one transaction, tried again while the storage fails.
/// If it is refused for its data (a broken constraint, an end of an episode
/// not running, a lease lost), its writes are committed again in smaller
/// transactions (`commit_piece_by_piece`), so that only the bad ones are
/// lost, each logged; each end is told its own outcome, each flush whether
/// anything before it was lost.
async fn commit_pending(store: &Store, health: &Health, group: PendingGroup) {
    let PendingGroup {
        writes, flushes, ..
    } = group;
    let mut losses = Losses::default();
    if !writes.is_empty() {
        let refs: Vec<GroupWrite<'_>> = writes.iter().map(Pending::as_group_write).collect();
        let committed = until_stored(health, "write group", || store.commit_group(&refs)).await;
        drop(refs);
        match committed {
            Ok(()) => {
                for write in writes {
                    if let Pending::End { done, .. } = write {
                        // The caller may have stopped waiting.
                        let _ = done.send(Ok(()));
                    }
                }
            }
            Err(error) => {
                tracing::debug!(
                    writes = writes.len(),
                    error = %ErrorChain(&error),
                    "store writer: a group was refused; committing it piece by piece",
                );
                commit_piece_by_piece(store, health, writes, &mut losses).await;
            }
        }
    }
    for flush in flushes {
        let _ = flush.send(losses.answer());
    }
}

/// Writes lost in one group: how many, and the first one's error.
#[derive(Default)]
struct Losses {
    lost: usize,
    first_error: Option<StoreError>,
}

impl Losses {
    fn add(&mut self, error: StoreError) {
        self.lost += 1;
        self.first_error.get_or_insert(error);
    }

    /// A flush's answer: the first error for the first flush, a count for
    /// any later one of the same group.
    fn answer(&mut self) -> Result<(), StoreError> {
        match (self.lost, self.first_error.take()) {
            (0, _) => Ok(()),
            (_, Some(error)) => Err(error),
            (lost, None) => Err(StoreError::WritesLost { lost }),
        }
    }
}

/// Commits a refused group's writes in pieces, in their order: each end
/// with its session's log rows sent before it (as its own transaction
/// would have taken them, so an end that fails takes its last steps with
/// it), each start alone, and the other log rows by session, a row at a
/// time if their session's rows together are refused.
async fn commit_piece_by_piece(
    store: &Store,
    health: &Health,
    writes: Vec<Pending>,
    losses: &mut Losses,
) {
    // Each session's log rows since its last start or end in the group, in
    // the order the sessions first sent one.
    let mut rows_of: Vec<(String, Vec<LogRow>)> = Vec::new();
    for write in writes {
        match write {
            Pending::Log(row) => match rows_of.iter_mut().find(|(id, _)| id == row.session_id()) {
                Some((_, rows)) => rows.push(row),
                None => rows_of.push((row.session_id().to_owned(), vec![row])),
            },
            Pending::Start(row) => {
                let before = take_rows_of(&mut rows_of, &row.session_id);
                commit_log_rows(store, health, before, losses).await;
                let one = [GroupWrite::Start(&row)];
                if let Err(error) =
                    until_stored(health, "start episode", || store.commit_group(&one)).await
                {
                    report_lost(&Pending::Start(row.clone()), &error);
                    losses.add(error);
                }
            }
            Pending::End { end, states, done } => {
                let own = take_rows_of(&mut rows_of, &end.session_id);
                let committed = until_stored(health, "finish episode", || {
                    store.finish_episode(&end, &own, &states)
                })
                .await;
                let answer = match committed {
                    Ok(()) => Ok(()),
                    Err(error) => {
                        tracing::error!(
                            session_id = %end.session_id,
                            episode_number = end.number,
                            rows = own.len(),
                            states_changed = states.changed.len(),
                            error = %ErrorChain(&error),
                            "store writer: finish episode failed, with the rows sent before it",
                        );
                        losses.lost += own.len();
                        Err(error)
                    }
                };
                // The end's caller gets its error; a flush is told of the loss.
                if answer.is_err() {
                    losses.lost += 1;
                }
                let _ = done.send(answer);
            }
        }
    }
    for (_, rows) in rows_of {
        commit_log_rows(store, health, rows, losses).await;
    }
}

/// Takes `session_id`'s rows out of `rows_of` (none if it has none there).
fn take_rows_of(rows_of: &mut Vec<(String, Vec<LogRow>)>, session_id: &str) -> Vec<LogRow> {
    rows_of
        .iter()
        .position(|(id, _)| id == session_id)
        .map(|index| rows_of.remove(index).1)
        .unwrap_or_default()
}

/// Commits one session's log rows in one transaction, or, if that is
/// refused, a row at a time so that only the bad rows are lost.
async fn commit_log_rows(store: &Store, health: &Health, rows: Vec<LogRow>, losses: &mut Losses) {
    if rows.is_empty() {
        return;
    }
    if until_stored(health, "append log", || store.append_log(&rows))
        .await
        .is_ok()
    {
        return;
    }
    for row in rows {
        let one = std::slice::from_ref(&row);
        if let Err(error) = until_stored(health, "append a log row", || store.append_log(one)).await
        {
            let row = Pending::Log(row);
            report_lost(&row, &error);
            losses.add(error);
        }
    }
}

/// Says in the log which write was lost, and why.
fn report_lost(write: &Pending, error: &StoreError) {
    match write {
        Pending::Start(row) => tracing::error!(
            session_id = %row.session_id,
            episode_number = row.number,
            error = %ErrorChain(error),
            "store writer: start episode failed",
        ),
        Pending::Log(LogRow::Step(step)) => tracing::error!(
            session_id = %step.session_id,
            episode_number = step.episode_number,
            step_idx = step.step_idx,
            error = %ErrorChain(error),
            "store writer: step lost",
        ),
        Pending::Log(LogRow::Utterance(utterance)) => tracing::error!(
            session_id = %utterance.session_id,
            episode_number = ?utterance.episode_number,
            error = %ErrorChain(error),
            "store writer: utterance lost",
        ),
        Pending::End { end, states, .. } => tracing::error!(
            session_id = %end.session_id,
            episode_number = end.number,
            states_changed = states.changed.len(),
            error = %ErrorChain(error),
            "store writer: finish episode failed",
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{
        assert_refused_whole_as_not_running, episode_end, episode_start, first_episode_status,
        on_both_backends, open_fresh, open_with_running_episode, session_row, state_rows, step_row,
        url_of, utterance_row, TestBackend,
    };
    use super::super::EpisodeStatus;
    use super::*;

    /// Long enough that no test sees a write by delay unless it asks for one.
    const NEVER: Duration = Duration::from_secs(3600);

    fn params(max_batch_rows: usize, max_delay: Duration) -> WriterParams {
        WriterParams {
            max_batch_rows,
            max_delay,
            queue_capacity: 64,
        }
    }

    /// Waits until episode `number` of `"s1"` has at least `n` stored steps
    /// and returns them. The bound only keeps a broken writer from hanging
    /// the test; nothing here measures time.
    /// Sends step `step_idx` of episode `number` of `session_id` and fails
    /// the test if the writer refuses it.
    async fn send_step(writer: &WriterHandle, session_id: &str, number: i64, step_idx: i64) {
        writer
            .send(WriteCommand::Step(step_row(session_id, number, step_idx)))
            .await
            .unwrap();
    }

    async fn wait_for_steps(store: &Store, number: i64, n: usize) -> Vec<StepRow> {
        for _ in 0..1000 {
            let steps = store.steps("s1", number).await.unwrap();
            if steps.len() >= n {
                return steps;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        panic!("the writer never stored {n} steps");
    }

    async fn writes_a_full_batch_without_being_asked(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let writer = spawn_writer(store.clone(), params(4, NEVER));
        for step_idx in 0..5 {
            send_step(&writer, "s1", 1, step_idx).await;
        }
        let steps = wait_for_steps(&store, 1, 4).await;
        // The fifth waits for the next batch, an hour away.
        assert_eq!(steps.len(), 4);
        writer.close().await.unwrap();
        assert_eq!(store.steps("s1", 1).await.unwrap().len(), 5);
    }

    async fn writes_a_partial_batch_once_its_delay_has_passed(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let writer = spawn_writer(store.clone(), params(512, Duration::from_millis(20)));
        for step_idx in 0..3 {
            send_step(&writer, "s1", 1, step_idx).await;
        }
        let steps = wait_for_steps(&store, 1, 3).await;
        assert_eq!(
            steps,
            (0..3)
                .map(|step_idx| step_row("s1", 1, step_idx))
                .collect::<Vec<_>>()
        );
    }

    async fn flush_writes_the_buffered_steps_before_it_answers(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let writer = spawn_writer(store.clone(), params(512, NEVER));
        for step_idx in 0..3 {
            writer
                .try_send(WriteCommand::Step(step_row("s1", 1, step_idx)))
                .unwrap();
        }
        writer.flush().await.unwrap();
        assert_eq!(store.steps("s1", 1).await.unwrap().len(), 3);
    }

    async fn closing_the_last_handle_writes_the_buffer_and_stops_the_task(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let writer = spawn_writer(store.clone(), params(512, NEVER));
        let stopped = writer.stopped.clone();
        send_step(&writer, "s1", 1, 0).await;
        writer.close().await.unwrap();
        assert_eq!(store.steps("s1", 1).await.unwrap().len(), 1);
        // The task has exited, dropping the sender of `stopped`.
        assert!(stopped.has_changed().is_err());
    }

    async fn closing_one_of_two_handles_leaves_the_writer_running(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let writer = spawn_writer(store.clone(), params(512, NEVER));
        let other = writer.clone();
        send_step(&writer, "s1", 1, 0).await;
        writer.close().await.unwrap();
        send_step(&other, "s1", 1, 1).await;
        other.close().await.unwrap();
        assert_eq!(store.steps("s1", 1).await.unwrap().len(), 2);
    }

    async fn dropping_every_handle_writes_the_buffer(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let writer = spawn_writer(store.clone(), params(512, NEVER));
        send_step(&writer, "s1", 1, 0).await;
        send_step(&writer, "s1", 1, 1).await;
        drop(writer);
        assert_eq!(wait_for_steps(&store, 1, 2).await.len(), 2);
    }

    async fn commands_are_applied_in_the_order_they_were_sent(backend: TestBackend) {
        let (_dir, store) = open_fresh(backend).await;
        store.insert_session(&session_row("s1")).await.unwrap();
        let writer = spawn_writer(store.clone(), params(4, NEVER));
        // Nothing is awaited in between: a step written before its episode
        // started, or an end before its steps, would break a foreign key or
        // leave the steps out.
        writer
            .send(WriteCommand::StartEpisode(episode_start("s1", 1)))
            .await
            .unwrap();
        for step_idx in 0..10 {
            send_step(&writer, "s1", 1, step_idx).await;
        }
        writer
            .send(WriteCommand::Utterance(utterance_row(
                "s1",
                Some(1),
                "good",
            )))
            .await
            .unwrap();
        let (done, first_end) = oneshot::channel();
        let end = episode_end("s1", 1);
        let states = StateTableChange::whole(state_rows("s1", 3, 0.5));
        writer
            .send(WriteCommand::FinishEpisode { end, states, done })
            .await
            .unwrap();
        writer
            .send(WriteCommand::StartEpisode(episode_start("s1", 2)))
            .await
            .unwrap();
        send_step(&writer, "s1", 2, 0).await;
        writer.close().await.unwrap();

        first_end.await.unwrap().unwrap();
        let episodes = store.episodes("s1").await.unwrap();
        assert_eq!(episodes[0].status, EpisodeStatus::Ended);
        assert_eq!(episodes[1].status, EpisodeStatus::Running);
        assert_eq!(store.steps("s1", 1).await.unwrap().len(), 10);
        assert_eq!(store.steps("s1", 2).await.unwrap().len(), 1);
        assert_eq!(store.states("s1").await.unwrap(), state_rows("s1", 3, 0.5));
        assert_eq!(store.utterances("s1").await.unwrap().len(), 1);
    }

    async fn an_episode_end_takes_its_buffered_steps_into_its_transaction(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let writer = spawn_writer(store.clone(), params(512, NEVER));
        for step_idx in 0..3 {
            send_step(&writer, "s1", 1, step_idx).await;
        }
        // Episode 1 is already ended when the writer gets to it, so its end
        // fails and its buffered steps go with it.
        store
            .finish_episode(
                &episode_end("s1", 1),
                &[],
                &StateTableChange::whole(Vec::new()),
            )
            .await
            .unwrap();
        let error = writer
            .finish_episode(
                episode_end("s1", 1),
                StateTableChange::whole(state_rows("s1", 2, 1.0)),
            )
            .await
            .unwrap_err();
        assert_refused_whole_as_not_running(&store, error).await;
    }

    async fn a_bad_step_loses_only_itself_and_the_writer_carries_on(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let writer = spawn_writer(store.clone(), params(512, NEVER));
        send_step(&writer, "s1", 1, 0).await;
        // Episode 9 was never started.
        send_step(&writer, "s1", 9, 0).await;
        send_step(&writer, "s1", 1, 1).await;
        assert!(writer.flush().await.is_err());
        assert_eq!(store.steps("s1", 1).await.unwrap().len(), 2);

        // A failing command without an answer channel is only logged.
        writer
            .send(WriteCommand::StartEpisode(episode_start("s1", 1)))
            .await
            .unwrap();
        send_step(&writer, "s1", 1, 2).await;
        writer
            .finish_episode(
                episode_end("s1", 1),
                StateTableChange::whole(state_rows("s1", 1, 1.0)),
            )
            .await
            .unwrap();
        assert_eq!(store.steps("s1", 1).await.unwrap().len(), 3);
        assert_eq!(first_episode_status(&store).await, EpisodeStatus::Ended);
    }

    async fn a_bad_step_of_another_session_does_not_fail_an_episode_end(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        store.insert_session(&session_row("s2")).await.unwrap();
        let writer = spawn_writer(store.clone(), params(512, NEVER));
        send_step(&writer, "s1", 1, 0).await;
        // Session s2 has no episode 1.
        send_step(&writer, "s2", 1, 0).await;
        writer
            .finish_episode(
                episode_end("s1", 1),
                StateTableChange::whole(state_rows("s1", 2, 1.0)),
            )
            .await
            .unwrap();
        assert_eq!(store.steps("s1", 1).await.unwrap().len(), 1);
        assert_eq!(store.states("s1").await.unwrap().len(), 2);
    }

    #[tokio::test]
    async fn a_write_the_storage_refuses_is_kept_and_tried_again_not_dropped() {
        let (dir, store) = open_with_running_episode(TestBackend::Sqlite).await;
        // The same file opened read-only: every write fails with
        // SQLITE_READONLY, as on a file system mounted read-only.
        let read_only = Store::open(&format!("{}?mode=ro", url_of(&dir)))
            .await
            .unwrap();
        let writer = spawn_writer(read_only, params(512, NEVER));
        assert_eq!(writer.storage_fault(), None);
        send_step(&writer, "s1", 1, 0).await;
        let (done, mut flushed) = oneshot::channel();
        writer.send(WriteCommand::Flush { done }).await.unwrap();
        writer
            .storage_fault_changes()
            .wait_for(Option::is_some)
            .await
            .unwrap();
        assert_eq!(writer.storage_fault(), Some(StorageFault::ReadOnly));
        // It goes on trying; the bound only keeps a broken writer from
        // hanging the test.
        for _ in 0..1000 {
            if writer.storage_errors() >= 2 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        assert!(writer.storage_errors() >= 2);
        // The flush is not answered: its step is kept, not reported lost.
        assert!(matches!(
            flushed.try_recv(),
            Err(oneshot::error::TryRecvError::Empty)
        ));
        assert!(store.steps("s1", 1).await.unwrap().is_empty());
    }

    #[test]
    fn errors_of_the_data_are_no_storage_fault() {
        assert_eq!(StoreError::WriterClosed.storage_fault(), None);
        let closed = StoreError::Sql {
            operation: "append steps",
            source: sqlx::Error::PoolClosed,
        };
        assert_eq!(closed.storage_fault(), None);
    }

    async fn a_closed_store_fails_writes_but_not_the_writer(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let writer = spawn_writer(store.clone(), params(512, NEVER));
        store.close().await;
        send_step(&writer, "s1", 1, 0).await;
        assert!(matches!(writer.flush().await, Err(StoreError::Sql { .. })));
        writer.close().await.unwrap();
    }

    on_both_backends!(
        writes_a_full_batch_without_being_asked,
        writes_a_partial_batch_once_its_delay_has_passed,
        flush_writes_the_buffered_steps_before_it_answers,
        closing_the_last_handle_writes_the_buffer_and_stops_the_task,
        closing_one_of_two_handles_leaves_the_writer_running,
        dropping_every_handle_writes_the_buffer,
        commands_are_applied_in_the_order_they_were_sent,
        an_episode_end_takes_its_buffered_steps_into_its_transaction,
        a_bad_step_loses_only_itself_and_the_writer_carries_on,
        a_bad_step_of_another_session_does_not_fail_an_episode_end,
        a_closed_store_fails_writes_but_not_the_writer,
    );
}
