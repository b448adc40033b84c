//! A session's log as the writer stores it: steps and utterances, many
//! sessions' at once, in one transaction.
//!
//! One transaction for both kinds, because a transaction each was the
//! writer's ceiling under load: with a thousand sessions saying "good" every
//! two seconds, each utterance cut the step batch short and took a
//! transaction of its own (docs/performance.md).

use sqlx::AnyConnection;

use super::steps::insert_steps;
use super::utterances::insert_utterances;
use super::{LogRow, StepRow, Store, StoreError, UtteranceRow};

impl Store {
    /// Stores `rows` in one transaction: all of them or none. Utterances
    /// keep their order (they are listed in it); steps carry their own
    /// index. Every row must name an episode already stored, or none.
    pub async fn append_log(&self, rows: &[LogRow]) -> Result<(), StoreError> {
        if rows.is_empty() {
            return Ok(());
        }
        let mut tx = self.begin_write("begin append log").await?;
        self.insert_fenced_log(&mut tx, rows).await?;
        tx.commit()
            .await
            .map_err(StoreError::sql("commit append log"))?;
        Ok(())
    }

    /// Inserts those of `rows` whose session's lease this store's fence
    /// holds, inside the caller's transaction; the others are dropped and
    /// said in the log (their session runs elsewhere now, from its last
    /// committed state: these rows are of a runner that lost it).
    pub(super) async fn insert_fenced_log(
        &self,
        conn: &mut AnyConnection,
        rows: &[LogRow],
    ) -> Result<(), StoreError> {
        if self.fence.is_none() || rows.is_empty() {
            return insert_log(conn, self, rows.iter()).await;
        }
        let mut sessions: Vec<&str> = rows.iter().map(LogRow::session_id).collect();
        sessions.sort_unstable();
        sessions.dedup();
        let refused = self.sessions_fenced_out(conn, &sessions).await?;
        if refused.is_empty() {
            return insert_log(conn, self, rows.iter()).await;
        }
        let kept = rows
            .iter()
            .filter(|row| !refused.iter().any(|session| session == row.session_id()));
        tracing::warn!(
            sessions = ?refused,
            dropped = rows.len() - kept.clone().count(),
            "log rows of sessions whose lease moved to another instance are not stored",
        );
        insert_log(conn, self, kept).await
    }
}

/// Inserts `rows` on `conn`: the steps, then the utterances in their order.
/// Neither refers to the other, so splitting the kinds keeps every
/// constraint and makes two statements per 64 rows, not one per run of a
/// kind.
async fn insert_log<'a>(
    conn: &mut AnyConnection,
    store: &Store,
    rows: impl Iterator<Item = &'a LogRow>,
) -> Result<(), StoreError> {
    let mut steps: Vec<&StepRow> = Vec::new();
    let mut utterances: Vec<&UtteranceRow> = Vec::new();
    for row in rows {
        match row {
            LogRow::Step(step) => steps.push(step),
            LogRow::Utterance(utterance) => utterances.push(utterance),
        }
    }
    insert_steps(conn, store.backend(), &steps).await?;
    insert_utterances(conn, store.backend(), &utterances).await
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{
        on_both_backends, open_with_running_episode, step_row, utterance_row, TestBackend,
    };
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

    on_both_backends!(
        steps_and_utterances_of_one_batch_are_all_stored_in_order,
        a_bad_utterance_stores_none_of_its_batch,
    );
}
