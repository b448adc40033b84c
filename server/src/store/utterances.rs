//! The `utterances` table: everything the teacher said, in order.

use sqlx::any::AnyRow;
use sqlx::{AnyConnection, Row};

use super::{
    query_with_missing_reals, values_placeholders, Backend, Store, StoreError, UtteranceRow,
};

impl Store {
    /// Stores something the teacher said. An utterance that names an episode
    /// must come after that episode's start (send both through one writer to
    /// keep them in order); one that names none may come at any time.
    pub async fn insert_utterance(&self, row: &UtteranceRow) -> Result<(), StoreError> {
        let mut tx = self.begin_write("begin insert utterance").await?;
        self.check_fence(&mut tx, &row.session_id).await?;
        insert_utterances(&mut tx, self.backend(), &[row]).await?;
        tx.commit()
            .await
            .map_err(StoreError::sql("commit insert utterance"))?;
        Ok(())
    }

    /// The utterances of a session, in the order they were stored.
    pub async fn utterances(&self, session_id: &str) -> Result<Vec<UtteranceRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT session_id, episode_number, step_idx, text, source, kind, words_json, action, \
             reward, created_at FROM utterances WHERE session_id = $1 ORDER BY id",
        )
        .bind(session_id)
        .fetch_all(&self.pool)
        .await
        .map_err(StoreError::sql("list utterances"))?;
        rows.iter()
            .map(utterance_from_row)
            .collect::<Result<_, _>>()
            .map_err(StoreError::sql("read utterance"))
    }
}

/// Utterances per `INSERT` statement: ten values each, far below SQLite's
/// limit of 32766.
const UTTERANCE_ROWS_PER_STATEMENT: usize = 64;

/// Inserts `rows` on `conn` in their order, inside whatever transaction the
/// caller holds.
pub(super) async fn insert_utterances(
    conn: &mut AnyConnection,
    backend: Backend,
    rows: &[&UtteranceRow],
) -> Result<(), StoreError> {
    for chunk in rows.chunks(UTTERANCE_ROWS_PER_STATEMENT) {
        let statement = format!(
            "INSERT INTO utterances (session_id, episode_number, step_idx, text, source, kind, \
             words_json, action, reward, created_at) VALUES {}",
            values_placeholders(backend, chunk.len(), 10)
        );
        let mut insert = query_with_missing_reals(backend, &statement);
        for row in chunk {
            insert = insert
                .bind(row.session_id.as_str())
                .bind(row.episode_number)
                .bind(row.step_idx)
                .bind(row.text.as_str())
                .bind(row.source.as_str())
                .bind(row.kind.as_str())
                .bind(row.words_json.as_str())
                .bind(row.action.as_deref())
                .bind(row.reward)
                .bind(row.created_at.as_str());
        }
        insert
            .execute(&mut *conn)
            .await
            .map_err(StoreError::sql("insert utterance"))?;
    }
    Ok(())
}

/// Reads a row of `utterances`.
fn utterance_from_row(row: &AnyRow) -> Result<UtteranceRow, sqlx::Error> {
    Ok(UtteranceRow {
        session_id: row.try_get("session_id")?,
        episode_number: row.try_get("episode_number")?,
        step_idx: row.try_get("step_idx")?,
        text: row.try_get("text")?,
        source: row.try_get("source")?,
        kind: row.try_get("kind")?,
        words_json: row.try_get("words_json")?,
        action: row.try_get("action")?,
        reward: row.try_get("reward")?,
        created_at: row.try_get("created_at")?,
    })
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{
        on_both_backends, open_with_running_episode, session_row, utterance_row, TestBackend,
    };

    async fn utterances_read_back_in_the_order_they_were_stored(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let between = utterance_row("s1", None, "hello robot");
        let during = utterance_row("s1", Some(1), "go forward");
        let mut spoken = utterance_row("s1", Some(1), "good");
        spoken.source = "speech".to_owned();
        spoken.action = None;
        for row in [&between, &during, &spoken] {
            store.insert_utterance(row).await.unwrap();
        }
        assert_eq!(
            store.utterances("s1").await.unwrap(),
            vec![between, during, spoken]
        );
    }

    async fn utterances_of_other_sessions_are_not_listed(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        store.insert_session(&session_row("s2")).await.unwrap();
        store
            .insert_utterance(&utterance_row("s2", None, "hi"))
            .await
            .unwrap();
        assert!(store.utterances("s1").await.unwrap().is_empty());
    }

    async fn rejects_an_utterance_of_an_episode_not_started(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        assert!(store
            .insert_utterance(&utterance_row("s1", Some(2), "left"))
            .await
            .is_err());
    }

    async fn rejects_an_utterance_from_an_unknown_source(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let mut row = utterance_row("s1", None, "left");
        row.source = "telepathy".to_owned();
        assert!(store.insert_utterance(&row).await.is_err());
    }

    on_both_backends!(
        utterances_read_back_in_the_order_they_were_stored,
        utterances_of_other_sessions_are_not_listed,
        rejects_an_utterance_of_an_episode_not_started,
        rejects_an_utterance_from_an_unknown_source,
    );
}
