//! The `steps` table: every control step of every episode.

use sqlx::any::AnyRow;
use sqlx::AnyConnection;
use sqlx::Row;

use super::{
    query_with_missing_reals, values_placeholders, Backend, LogRow, StepRow, Store, StoreError,
};
use crate::service::clock::now_rfc3339;

/// Rows per `INSERT` statement. Fewer statements mean fewer round trips to
/// sqlx's connection thread; 64 rows bind 1024 values, far below SQLite's
/// limit of 32766.
const STEP_ROWS_PER_STATEMENT: usize = 64;

/// Episodes per `UPDATE` of their last step's time: two values each, far
/// below SQLite's limit of 32766.
const EPISODES_PER_UPDATE: usize = 1024;

impl Store {
    /// Stores a batch of steps in one transaction: all of them or none.
    pub async fn append_steps(&self, rows: &[StepRow]) -> Result<(), StoreError> {
        let rows: Vec<LogRow> = rows.iter().cloned().map(LogRow::Step).collect();
        self.append_log(&rows).await
    }

    /// The steps of an episode, by index.
    pub async fn steps(
        &self,
        session_id: &str,
        episode_number: i64,
    ) -> Result<Vec<StepRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT session_id, episode_number, step_idx, x_m, y_m, heading_rad, state_id, \
             state_is_new, first_action, first_weight, second_action, second_weight, linear_m_s, \
             angular_rad_s, reward, user_reward \
             FROM steps WHERE session_id = $1 AND episode_number = $2 ORDER BY step_idx",
        )
        .bind(session_id)
        .bind(episode_number)
        .fetch_all(&self.pool)
        .await
        .map_err(StoreError::sql("list steps"))?;
        rows.iter()
            .map(step_from_row)
            .collect::<Result<_, _>>()
            .map_err(StoreError::sql("read step"))
    }
}

/// Inserts `rows` on `conn`, inside whatever transaction the caller holds,
/// and notes when each of their episodes' latest steps committed.
pub(super) async fn insert_steps(
    conn: &mut AnyConnection,
    backend: Backend,
    rows: &[&StepRow],
) -> Result<(), StoreError> {
    if rows.is_empty() {
        return Ok(());
    }
    for chunk in rows.chunks(STEP_ROWS_PER_STATEMENT) {
        let statement = format!(
            "INSERT INTO steps (session_id, episode_number, step_idx, x_m, y_m, heading_rad, \
             state_id, state_is_new, first_action, first_weight, second_action, second_weight, \
             linear_m_s, angular_rad_s, reward, user_reward) VALUES {}",
            values_placeholders(backend, chunk.len(), 16)
        );
        let mut insert = query_with_missing_reals(backend, &statement);
        for row in chunk {
            insert = insert
                .bind(row.session_id.as_str())
                .bind(row.episode_number)
                .bind(row.step_idx)
                .bind(row.x_m)
                .bind(row.y_m)
                .bind(row.heading_rad)
                .bind(row.state_id)
                .bind(i64::from(row.state_is_new))
                .bind(row.first_action.as_deref())
                .bind(row.first_weight)
                .bind(row.second_action.as_deref())
                .bind(row.second_weight)
                .bind(row.linear_m_s)
                .bind(row.angular_rad_s)
                .bind(row.reward)
                .bind(row.user_reward);
        }
        insert
            .execute(&mut *conn)
            .await
            .map_err(StoreError::sql("insert steps"))?;
    }
    // When each episode's latest steps committed: the end of an episode a
    // crash interrupts (see `mark_running_episodes_interrupted`).
    let mut episodes: Vec<(&str, i64)> = rows
        .iter()
        .map(|row| (row.session_id.as_str(), row.episode_number))
        .collect();
    episodes.dedup();
    episodes.sort_unstable();
    episodes.dedup();
    // One statement for the whole batch: a batch of many sessions' steps
    // touches as many episodes, and a statement each was the writer's
    // ceiling (a round trip to sqlx's connection thread per episode: at
    // 2,000 real-time sessions, 8,000 a second; docs/performance.md). The
    // time is this process's clock, as every other time in the database.
    let now = now_rfc3339();
    for chunk in episodes.chunks(EPISODES_PER_UPDATE) {
        // `$1` is the time; the episodes' pairs follow from `$2`.
        let pairs: Vec<String> = (0..chunk.len())
            .map(|index| format!("(${}, ${})", 2 * index + 2, 2 * index + 3))
            .collect();
        let statement = format!(
            "UPDATE episodes SET last_step_at = $1 WHERE (session_id, number) IN (VALUES {})",
            pairs.join(", ")
        );
        let mut update = sqlx::query(&statement).bind(now.as_str());
        for (session_id, episode_number) in chunk {
            update = update.bind(*session_id).bind(*episode_number);
        }
        update
            .execute(&mut *conn)
            .await
            .map_err(StoreError::sql("note the last step's time"))?;
    }
    Ok(())
}

/// Reads a row of `steps`.
fn step_from_row(row: &AnyRow) -> Result<StepRow, sqlx::Error> {
    Ok(StepRow {
        session_id: row.try_get("session_id")?,
        episode_number: row.try_get("episode_number")?,
        step_idx: row.try_get("step_idx")?,
        x_m: row.try_get("x_m")?,
        y_m: row.try_get("y_m")?,
        heading_rad: row.try_get("heading_rad")?,
        state_id: row.try_get("state_id")?,
        state_is_new: row.try_get::<i64, _>("state_is_new")? != 0,
        first_action: row.try_get("first_action")?,
        first_weight: row.try_get("first_weight")?,
        second_action: row.try_get("second_action")?,
        second_weight: row.try_get("second_weight")?,
        linear_m_s: row.try_get("linear_m_s")?,
        angular_rad_s: row.try_get("angular_rad_s")?,
        reward: row.try_get("reward")?,
        user_reward: row.try_get("user_reward")?,
    })
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{
        episode_start, on_both_backends, open_fresh, open_with_running_episode, session_row,
        step_row, TestBackend,
    };
    use super::*;

    async fn one_batch_notes_the_last_step_of_every_episode_in_it_and_of_no_other(
        backend: TestBackend,
    ) {
        let (_dir, store) = open_fresh(backend).await;
        for session in ["s1", "s2", "s3"] {
            store.insert_session(&session_row(session)).await.unwrap();
            for number in [1, 2] {
                store
                    .start_episode(&episode_start(session, number))
                    .await
                    .unwrap();
            }
        }
        store
            .append_steps(&[
                step_row("s1", 1, 0),
                step_row("s2", 2, 0),
                step_row("s1", 1, 1),
            ])
            .await
            .unwrap();
        let noted: Vec<(String, i64)> = sqlx::query_as(
            "SELECT session_id, number FROM episodes WHERE last_step_at IS NOT NULL \
             ORDER BY session_id, number",
        )
        .fetch_all(&store.pool)
        .await
        .unwrap();
        assert_eq!(noted, [("s1".to_string(), 1), ("s2".to_string(), 2)]);
    }

    async fn steps_read_back_as_they_were_stored(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let rows: Vec<StepRow> = (0..10)
            .map(|step_idx| step_row("s1", 1, step_idx))
            .collect();
        store.append_steps(&rows).await.unwrap();
        assert_eq!(store.steps("s1", 1).await.unwrap(), rows);
    }

    async fn steps_are_read_by_index_whatever_the_order_they_came_in(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        store
            .append_steps(&[step_row("s1", 1, 2), step_row("s1", 1, 0)])
            .await
            .unwrap();
        store.append_steps(&[step_row("s1", 1, 1)]).await.unwrap();
        let indices: Vec<i64> = store
            .steps("s1", 1)
            .await
            .unwrap()
            .iter()
            .map(|step| step.step_idx)
            .collect();
        assert_eq!(indices, vec![0, 1, 2]);
    }

    async fn a_batch_longer_than_one_statement_is_stored_whole(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let n = 3 * STEP_ROWS_PER_STATEMENT as i64 + 5;
        let rows: Vec<StepRow> = (0..n).map(|step_idx| step_row("s1", 1, step_idx)).collect();
        store.append_steps(&rows).await.unwrap();
        assert_eq!(store.steps("s1", 1).await.unwrap(), rows);
    }

    async fn a_batch_with_one_bad_row_stores_none_of_it(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let mut rows: Vec<StepRow> = (0..100)
            .map(|step_idx| step_row("s1", 1, step_idx))
            .collect();
        // Episode 9 was never started: the foreign key fails in the second statement.
        rows.push(step_row("s1", 9, 0));
        let error = store.append_steps(&rows).await.unwrap_err();
        assert!(matches!(
            error,
            StoreError::Sql {
                operation: "insert steps",
                ..
            }
        ));
        assert!(store.steps("s1", 1).await.unwrap().is_empty());
    }

    async fn rejects_a_step_index_stored_twice(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        store.append_steps(&[step_row("s1", 1, 0)]).await.unwrap();
        assert!(store.append_steps(&[step_row("s1", 1, 0)]).await.is_err());
    }

    async fn steps_of_other_episodes_are_not_listed(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        store
            .start_episode(&super::super::fixtures::episode_start("s1", 2))
            .await
            .unwrap();
        store
            .append_steps(&[
                step_row("s1", 1, 0),
                step_row("s1", 2, 0),
                step_row("s1", 2, 1),
            ])
            .await
            .unwrap();
        assert_eq!(store.steps("s1", 1).await.unwrap().len(), 1);
        assert_eq!(store.steps("s1", 2).await.unwrap().len(), 2);
        assert!(store.steps("s1", 3).await.unwrap().is_empty());
    }

    async fn a_missing_weight_and_a_number_in_its_place_both_store(backend: TestBackend) {
        // Alternating, so every connection of the pool runs the statement
        // with each (see `query_with_missing_reals`).
        let (_dir, store) = open_with_running_episode(backend).await;
        let rows: Vec<StepRow> = (0..40)
            .map(|step_idx| {
                let mut row = step_row("s1", 1, step_idx);
                row.second_weight = (step_idx % 2 == 1).then_some(0.5);
                row
            })
            .collect();
        for row in &rows {
            store.append_steps(std::slice::from_ref(row)).await.unwrap();
        }
        assert_eq!(store.steps("s1", 1).await.unwrap(), rows);
    }

    on_both_backends!(
        a_missing_weight_and_a_number_in_its_place_both_store,
        one_batch_notes_the_last_step_of_every_episode_in_it_and_of_no_other,
        steps_read_back_as_they_were_stored,
        steps_are_read_by_index_whatever_the_order_they_came_in,
        a_batch_longer_than_one_statement_is_stored_whole,
        a_batch_with_one_bad_row_stores_none_of_it,
        rejects_a_step_index_stored_twice,
        steps_of_other_episodes_are_not_listed,
    );
}
