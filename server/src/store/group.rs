//! A group of the sessions' writes committed in one transaction: episode
//! starts, log rows (steps and utterances) and episode ends, of many
//! sessions at once. The writer commits what has queued up as one group
//! ("group commit"); the single writes (`start_episode`, `append_log`,
//! `finish_episode`) are groups of one.
//!
//! Why together: one transaction a write was the writer's ceiling under load.
//! With a thousand sessions saying "good" every two seconds, each utterance
//! cut the step batch short and took a transaction of its own, and each
//! episode's start and end took theirs while the sessions behind them waited
//! (docs/performance.md).

use sqlx::AnyConnection;

use super::episodes::{end_episode_in, start_episodes_in};
use super::states::{apply_state_change, check_state_change};
use super::steps::insert_steps;
use super::utterances::insert_utterances;
use super::{
    EpisodeEndRow, EpisodeStartRow, LogRow, StateTableChange, StepRow, Store, StoreError,
    UtteranceRow,
};

/// One write of a group.
#[derive(Clone, Copy, Debug)]
pub enum GroupWrite<'a> {
    /// An episode's start, with status running.
    Start(&'a EpisodeStartRow),
    /// A step or an utterance.
    Log(&'a LogRow),
    /// An episode's end: its summary and what it changed in its session's
    /// state table.
    End(&'a EpisodeEndRow, &'a StateTableChange),
}

impl GroupWrite<'_> {
    fn session_id(&self) -> &str {
        match self {
            GroupWrite::Start(row) => &row.session_id,
            GroupWrite::Log(row) => row.session_id(),
            GroupWrite::End(end, _) => &end.session_id,
        }
    }
}

impl Store {
    /// Commits `writes` in one transaction: all of them or none. In it the
    /// starts go first, then the log rows, then the ends, so a group may hold
    /// an episode's start, its steps and its end (none refers to a later
    /// kind). Utterances keep their order (they are listed in it); steps
    /// carry their own index.
    ///
    /// Refused whole: an end whose episode is not running
    /// (`EpisodeNotRunning`), a state change that is out of order or would
    /// leave a gap, a broken constraint, and a start or an end of a session
    /// whose lease this store's fence does not hold (`LeaseLost`). Log rows
    /// of such a session are dropped instead, and said in the log: the
    /// session runs elsewhere now, from its last committed state.
    pub async fn commit_group(&self, writes: &[GroupWrite<'_>]) -> Result<(), StoreError> {
        if writes.is_empty() {
            return Ok(());
        }
        for write in writes {
            if let GroupWrite::End(end, states) = write {
                check_state_change(&end.session_id, states)?;
            }
        }
        let mut tx = self.begin_write("begin write group").await?;
        let refused = self.fenced_out_of(&mut tx, writes).await?;
        let kept = |write: &&GroupWrite<'_>| !refused.iter().any(|id| id == write.session_id());
        let starts: Vec<&EpisodeStartRow> = writes
            .iter()
            .filter(kept)
            .filter_map(|write| match write {
                GroupWrite::Start(row) => Some(*row),
                _ => None,
            })
            .collect();
        start_episodes_in(&mut tx, self, &starts).await?;
        let mut steps: Vec<&StepRow> = Vec::new();
        let mut utterances: Vec<&UtteranceRow> = Vec::new();
        for write in writes.iter().filter(kept) {
            match write {
                GroupWrite::Log(LogRow::Step(row)) => steps.push(row),
                GroupWrite::Log(LogRow::Utterance(row)) => utterances.push(row),
                _ => {}
            }
        }
        insert_steps(&mut tx, self.backend(), &steps).await?;
        insert_utterances(&mut tx, self.backend(), &utterances).await?;
        for write in writes {
            if let GroupWrite::End(end, states) = write {
                end_episode_in(&mut tx, end).await?;
                apply_state_change(&mut tx, self.backend(), &end.session_id, states).await?;
            }
        }
        tx.commit()
            .await
            .map_err(StoreError::sql("commit write group"))?;
        Ok(())
    }

    /// The sessions among `writes` whose lease this store's fence does not
    /// hold: an error if one of them has a start or an end in the group,
    /// else the sessions whose log rows are to be dropped.
    async fn fenced_out_of(
        &self,
        conn: &mut AnyConnection,
        writes: &[GroupWrite<'_>],
    ) -> Result<Vec<String>, StoreError> {
        if self.fence.is_none() {
            return Ok(Vec::new());
        }
        let mut sessions: Vec<&str> = writes.iter().map(GroupWrite::session_id).collect();
        sessions.sort_unstable();
        sessions.dedup();
        let refused = self.sessions_fenced_out(conn, &sessions).await?;
        if refused.is_empty() {
            return Ok(refused);
        }
        if let Some(write) = writes.iter().find(|write| {
            !matches!(write, GroupWrite::Log(_))
                && refused.iter().any(|id| id == write.session_id())
        }) {
            return Err(StoreError::LeaseLost {
                session_id: write.session_id().to_owned(),
            });
        }
        tracing::warn!(
            sessions = ?refused,
            "log rows of sessions whose lease moved to another instance are not stored",
        );
        Ok(refused)
    }

    /// Stores `rows` in one transaction: all of them or none (see
    /// [`Store::commit_group`]). Every row must name an episode already
    /// stored, or none.
    pub async fn append_log(&self, rows: &[LogRow]) -> Result<(), StoreError> {
        let writes: Vec<GroupWrite<'_>> = rows.iter().map(GroupWrite::Log).collect();
        self.commit_group(&writes).await
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{
        episode_end, episode_start, on_both_backends, open_with_running_episode, state_rows,
        step_row, utterance_row, TestBackend,
    };
    use super::super::EpisodeStatus;
    use super::*;

    async fn steps_and_utterances_of_one_batch_are_all_stored_in_order(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let said = [
            utterance_row("s1", Some(1), "go forward"),
            utterance_row("s1", Some(1), "good"),
            utterance_row("s1", None, "stop"),
        ];
        let rows = vec![
            LogRow::Utterance(said[0].clone()),
            LogRow::Step(step_row("s1", 1, 0)),
            LogRow::Step(step_row("s1", 1, 1)),
            LogRow::Utterance(said[1].clone()),
            LogRow::Step(step_row("s1", 1, 2)),
            LogRow::Utterance(said[2].clone()),
        ];
        store.append_log(&rows).await.unwrap();
        assert_eq!(store.utterances("s1").await.unwrap(), said.to_vec());
        let steps = store.steps("s1", 1).await.unwrap();
        assert_eq!(
            steps.iter().map(|step| step.step_idx).collect::<Vec<_>>(),
            [0, 1, 2]
        );
    }

    async fn a_bad_utterance_stores_none_of_its_batch(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let mut unknown_source = utterance_row("s1", None, "left");
        unknown_source.source = "telepathy".to_owned();
        let rows = vec![
            LogRow::Step(step_row("s1", 1, 0)),
            LogRow::Utterance(utterance_row("s1", Some(1), "good")),
            LogRow::Utterance(unknown_source),
        ];
        assert!(store.append_log(&rows).await.is_err());
        assert!(store.steps("s1", 1).await.unwrap().is_empty());
        assert!(store.utterances("s1").await.unwrap().is_empty());
    }

    async fn one_group_ends_an_episode_and_starts_runs_and_ends_the_next(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let first_end = episode_end("s1", 1);
        let first_states = StateTableChange::whole(state_rows("s1", 2, 1.0));
        let second_start = episode_start("s1", 2);
        let steps = [
            LogRow::Step(step_row("s1", 1, 0)),
            LogRow::Step(step_row("s1", 2, 0)),
            LogRow::Utterance(utterance_row("s1", Some(2), "good")),
        ];
        let second_end = episode_end("s1", 2);
        let second_states = StateTableChange::whole(state_rows("s1", 3, 2.0));
        // In the order a session sends them; the store reorders by kind.
        let writes = [
            GroupWrite::Log(&steps[0]),
            GroupWrite::End(&first_end, &first_states),
            GroupWrite::Start(&second_start),
            GroupWrite::Log(&steps[1]),
            GroupWrite::Log(&steps[2]),
            GroupWrite::End(&second_end, &second_states),
        ];
        store.commit_group(&writes).await.unwrap();
        let episodes = store.episodes("s1").await.unwrap();
        assert_eq!(
            episodes.iter().map(|e| e.status).collect::<Vec<_>>(),
            [EpisodeStatus::Ended, EpisodeStatus::Ended]
        );
        assert_eq!(store.steps("s1", 1).await.unwrap().len(), 1);
        assert_eq!(store.steps("s1", 2).await.unwrap().len(), 1);
        assert_eq!(store.utterances("s1").await.unwrap().len(), 1);
        assert_eq!(store.states("s1").await.unwrap(), state_rows("s1", 3, 2.0));
    }

    async fn an_end_that_cannot_commit_refuses_its_whole_group(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let step = LogRow::Step(step_row("s1", 1, 0));
        let not_started = episode_end("s1", 7);
        let no_states = StateTableChange::whole(Vec::new());
        let writes = [
            GroupWrite::Log(&step),
            GroupWrite::End(&not_started, &no_states),
        ];
        let error = store.commit_group(&writes).await.unwrap_err();
        assert!(
            matches!(error, StoreError::EpisodeNotRunning { number: 7, .. }),
            "{error}"
        );
        assert!(store.steps("s1", 1).await.unwrap().is_empty());
    }

    on_both_backends!(
        steps_and_utterances_of_one_batch_are_all_stored_in_order,
        a_bad_utterance_stores_none_of_its_batch,
        one_group_ends_an_episode_and_starts_runs_and_ends_the_next,
        an_end_that_cannot_commit_refuses_its_whole_group,
    );
}
