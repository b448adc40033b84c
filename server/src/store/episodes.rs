//! The `episodes` table: each episode's start, status and summary, and the
//! transaction that ends an episode.

use sqlx::sqlite::SqliteRow;
use sqlx::Row;

use super::states::{check_states, replace_states};
use super::steps::insert_steps;
use super::{
    EpisodeEndRow, EpisodeRow, EpisodeStartRow, EpisodeStatus, StateRow, StepRow, Store,
    StoreError, BEGIN_WRITE,
};

impl Store {
    /// Stores the start of an episode, with status running. Fails if the
    /// session is unknown or the episode number is taken.
    pub async fn start_episode(&self, row: &EpisodeStartRow) -> Result<(), StoreError> {
        sqlx::query(
            "INSERT INTO episodes (session_id, number, mode, speed, max_steps, started_at, status) \
             VALUES (?, ?, ?, ?, ?, ?, ?)",
        )
        .bind(&row.session_id)
        .bind(row.number)
        .bind(&row.mode)
        .bind(row.speed)
        .bind(row.max_steps)
        .bind(&row.started_at)
        .bind(EpisodeStatus::Running.as_str())
        .execute(&self.pool)
        .await
        .map_err(StoreError::sql("start episode"))?;
        Ok(())
    }

    /// Ends an episode atomically: the remaining steps, the episode's summary
    /// (status ended), and the session's whole state table (upsert every given
    /// state; delete stored states of the session with
    /// `state_id >= states.len()`).
    ///
    /// Either all of it commits or none: after a crash the Q-table on disk is
    /// that of the last ended episode. The episode must be running. `states`
    /// must belong to the episode's session and be given in id order from 0;
    /// `remaining_steps` may belong to any episode (the writer passes the rows
    /// it has buffered).
    pub async fn finish_episode(
        &self,
        end: &EpisodeEndRow,
        remaining_steps: &[StepRow],
        states: &[StateRow],
    ) -> Result<(), StoreError> {
        check_states(&end.session_id, states)?;
        let mut tx = self
            .pool
            .begin_with(BEGIN_WRITE)
            .await
            .map_err(StoreError::sql("begin finish episode"))?;
        // Inside one transaction the order of the writes does not matter to
        // what commits; the summary goes first so a finished or unknown
        // episode is refused before anything else is written.
        let ended = sqlx::query(
            "UPDATE episodes SET status = ?, steps = ?, total_reward = ?, user_reward = ?, \
             reached_goal = ?, collided = ?, end_reason = ?, sim_seconds = ?, path_length_m = ?, \
             feedback_events = ?, states_created = ?, ended_at = ? \
             WHERE session_id = ? AND number = ? AND status = ?",
        )
        .bind(EpisodeStatus::Ended.as_str())
        .bind(end.steps)
        .bind(end.total_reward)
        .bind(end.user_reward)
        .bind(end.reached_goal)
        .bind(end.collided)
        .bind(&end.end_reason)
        .bind(end.sim_seconds)
        .bind(end.path_length_m)
        .bind(end.feedback_events)
        .bind(end.states_created)
        .bind(&end.ended_at)
        .bind(&end.session_id)
        .bind(end.number)
        .bind(EpisodeStatus::Running.as_str())
        .execute(&mut *tx)
        .await
        .map_err(StoreError::sql("end episode"))?;
        if ended.rows_affected() == 0 {
            return Err(StoreError::EpisodeNotRunning {
                session_id: end.session_id.clone(),
                number: end.number,
            });
        }
        replace_states(&mut tx, &end.session_id, states).await?;
        insert_steps(&mut tx, remaining_steps).await?;
        tx.commit()
            .await
            .map_err(StoreError::sql("commit finish episode"))?;
        Ok(())
    }

    /// Marks every running episode interrupted and returns how many there
    /// were. Called at start-up: no episode survives its process.
    pub async fn mark_running_episodes_interrupted(&self) -> Result<u64, StoreError> {
        let done = sqlx::query("UPDATE episodes SET status = ? WHERE status = ?")
            .bind(EpisodeStatus::Interrupted.as_str())
            .bind(EpisodeStatus::Running.as_str())
            .execute(&self.pool)
            .await
            .map_err(StoreError::sql("mark running episodes interrupted"))?;
        Ok(done.rows_affected())
    }

    /// The episodes of a session, by number.
    pub async fn episodes(&self, session_id: &str) -> Result<Vec<EpisodeRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT session_id, number, mode, speed, max_steps, started_at, status, steps, \
             total_reward, user_reward, reached_goal, collided, end_reason, sim_seconds, \
             path_length_m, feedback_events, states_created, ended_at \
             FROM episodes WHERE session_id = ? ORDER BY number",
        )
        .bind(session_id)
        .fetch_all(&self.pool)
        .await
        .map_err(StoreError::sql("list episodes"))?;
        rows.iter().map(episode_from_row).collect()
    }

    /// The highest episode number of a session, 0 if it has none.
    pub async fn last_episode_number(&self, session_id: &str) -> Result<i64, StoreError> {
        sqlx::query_scalar("SELECT COALESCE(MAX(number), 0) FROM episodes WHERE session_id = ?")
            .bind(session_id)
            .fetch_one(&self.pool)
            .await
            .map_err(StoreError::sql("find last episode number"))
    }
}

/// Reads a row of `episodes`; the summary only if the episode ended.
fn episode_from_row(row: &SqliteRow) -> Result<EpisodeRow, StoreError> {
    let read = |source| StoreError::Sql {
        operation: "read episode",
        source,
    };
    let status_text: String = row.try_get("status").map_err(read)?;
    let status =
        EpisodeStatus::from_text(&status_text).ok_or(StoreError::UnknownEpisodeStatus {
            status: status_text,
        })?;
    let start = episode_start_from_row(row).map_err(read)?;
    let end = match status {
        EpisodeStatus::Ended => Some(episode_end_from_row(row, &start).map_err(read)?),
        EpisodeStatus::Running | EpisodeStatus::Interrupted => None,
    };
    Ok(EpisodeRow { start, status, end })
}

/// Reads the columns every episode has.
fn episode_start_from_row(row: &SqliteRow) -> Result<EpisodeStartRow, sqlx::Error> {
    Ok(EpisodeStartRow {
        session_id: row.try_get("session_id")?,
        number: row.try_get("number")?,
        mode: row.try_get("mode")?,
        speed: row.try_get("speed")?,
        max_steps: row.try_get("max_steps")?,
        started_at: row.try_get("started_at")?,
    })
}

/// Reads the summary columns of an ended episode; the schema's check makes
/// them all non-NULL.
fn episode_end_from_row(
    row: &SqliteRow,
    start: &EpisodeStartRow,
) -> Result<EpisodeEndRow, sqlx::Error> {
    Ok(EpisodeEndRow {
        session_id: start.session_id.clone(),
        number: start.number,
        steps: row.try_get("steps")?,
        total_reward: row.try_get("total_reward")?,
        user_reward: row.try_get("user_reward")?,
        reached_goal: row.try_get("reached_goal")?,
        collided: row.try_get("collided")?,
        end_reason: row.try_get("end_reason")?,
        sim_seconds: row.try_get("sim_seconds")?,
        path_length_m: row.try_get("path_length_m")?,
        feedback_events: row.try_get("feedback_events")?,
        states_created: row.try_get("states_created")?,
        ended_at: row.try_get("ended_at")?,
    })
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{
        episode_end, episode_start, open_fresh, open_with_running_episode, session_row, state_rows,
        step_row,
    };
    use super::*;

    #[tokio::test]
    async fn a_started_episode_reads_back_running_without_a_summary() {
        let (_dir, store) = open_with_running_episode().await;
        let episodes = store.episodes("s1").await.unwrap();
        assert_eq!(
            episodes,
            vec![EpisodeRow {
                start: episode_start("s1", 1),
                status: EpisodeStatus::Running,
                end: None
            }]
        );
    }

    #[tokio::test]
    async fn an_ended_episode_reads_back_with_its_summary() {
        let (_dir, store) = open_with_running_episode().await;
        store
            .finish_episode(&episode_end("s1", 1), &[], &[])
            .await
            .unwrap();
        let episodes = store.episodes("s1").await.unwrap();
        assert_eq!(
            episodes,
            vec![EpisodeRow {
                start: episode_start("s1", 1),
                status: EpisodeStatus::Ended,
                end: Some(episode_end("s1", 1)),
            }]
        );
    }

    #[tokio::test]
    async fn episodes_are_listed_by_number() {
        let (_dir, store) = open_fresh().await;
        store.insert_session(&session_row("s1")).await.unwrap();
        for number in [3, 1, 2] {
            store
                .start_episode(&episode_start("s1", number))
                .await
                .unwrap();
        }
        let numbers: Vec<i64> = store
            .episodes("s1")
            .await
            .unwrap()
            .iter()
            .map(|episode| episode.start.number)
            .collect();
        assert_eq!(numbers, vec![1, 2, 3]);
    }

    #[tokio::test]
    async fn the_last_episode_number_is_zero_before_the_first_episode() {
        let (_dir, store) = open_fresh().await;
        store.insert_session(&session_row("s1")).await.unwrap();
        assert_eq!(store.last_episode_number("s1").await.unwrap(), 0);
        store.start_episode(&episode_start("s1", 1)).await.unwrap();
        store.start_episode(&episode_start("s1", 2)).await.unwrap();
        assert_eq!(store.last_episode_number("s1").await.unwrap(), 2);
        assert_eq!(store.last_episode_number("nobody").await.unwrap(), 0);
    }

    #[tokio::test]
    async fn rejects_an_episode_of_an_unknown_session() {
        let (_dir, store) = open_fresh().await;
        let error = store
            .start_episode(&episode_start("nobody", 1))
            .await
            .unwrap_err();
        assert!(matches!(
            error,
            StoreError::Sql {
                operation: "start episode",
                ..
            }
        ));
    }

    #[tokio::test]
    async fn rejects_an_episode_number_started_twice() {
        let (_dir, store) = open_with_running_episode().await;
        assert!(store.start_episode(&episode_start("s1", 1)).await.is_err());
    }

    #[tokio::test]
    async fn marking_interrupted_touches_only_running_episodes() {
        let (_dir, store) = open_with_running_episode().await;
        store
            .finish_episode(&episode_end("s1", 1), &[], &[])
            .await
            .unwrap();
        store.start_episode(&episode_start("s1", 2)).await.unwrap();
        store.insert_session(&session_row("s2")).await.unwrap();
        store.start_episode(&episode_start("s2", 1)).await.unwrap();

        assert_eq!(store.mark_running_episodes_interrupted().await.unwrap(), 2);
        assert_eq!(store.mark_running_episodes_interrupted().await.unwrap(), 0);

        let statuses: Vec<EpisodeStatus> = store
            .episodes("s1")
            .await
            .unwrap()
            .iter()
            .map(|episode| episode.status)
            .collect();
        assert_eq!(
            statuses,
            vec![EpisodeStatus::Ended, EpisodeStatus::Interrupted]
        );
        let s2 = store.episodes("s2").await.unwrap();
        assert_eq!(s2[0].status, EpisodeStatus::Interrupted);
        assert_eq!(s2[0].end, None);
    }

    #[tokio::test]
    async fn finishing_stores_the_remaining_steps_and_the_states() {
        let (_dir, store) = open_with_running_episode().await;
        store.append_steps(&[step_row("s1", 1, 0)]).await.unwrap();
        let remaining = [step_row("s1", 1, 1), step_row("s1", 1, 2)];
        let states = state_rows("s1", 2, 1.5);
        store
            .finish_episode(&episode_end("s1", 1), &remaining, &states)
            .await
            .unwrap();

        let expected_steps = vec![
            step_row("s1", 1, 0),
            step_row("s1", 1, 1),
            step_row("s1", 1, 2),
        ];
        assert_eq!(store.steps("s1", 1).await.unwrap(), expected_steps);
        assert_eq!(store.states("s1").await.unwrap(), states);
        assert_eq!(
            store.episodes("s1").await.unwrap()[0].status,
            EpisodeStatus::Ended
        );
    }

    #[tokio::test]
    async fn finishing_is_atomic_when_a_step_breaks_a_foreign_key() {
        let (_dir, store) = open_with_running_episode().await;
        let first_states = state_rows("s1", 3, 1.0);
        store
            .finish_episode(&episode_end("s1", 1), &[], &first_states)
            .await
            .unwrap();
        store.start_episode(&episode_start("s1", 2)).await.unwrap();

        // The summary, the new states and the first step are written before
        // the step of episode 9, which was never started, fails.
        let remaining = [step_row("s1", 2, 0), step_row("s1", 9, 0)];
        let error = store
            .finish_episode(&episode_end("s1", 2), &remaining, &state_rows("s1", 5, 7.0))
            .await
            .unwrap_err();

        assert!(matches!(
            error,
            StoreError::Sql {
                operation: "insert steps",
                ..
            }
        ));
        assert_eq!(store.states("s1").await.unwrap(), first_states);
        assert!(store.steps("s1", 2).await.unwrap().is_empty());
        let second = &store.episodes("s1").await.unwrap()[1];
        assert_eq!(
            (second.status, &second.end),
            (EpisodeStatus::Running, &None)
        );
    }

    #[tokio::test]
    async fn refuses_to_finish_an_episode_that_is_not_running() {
        let (_dir, store) = open_with_running_episode().await;
        store
            .finish_episode(&episode_end("s1", 1), &[], &[])
            .await
            .unwrap();
        let error = store
            .finish_episode(
                &episode_end("s1", 1),
                &[step_row("s1", 1, 0)],
                &state_rows("s1", 1, 0.0),
            )
            .await
            .unwrap_err();
        assert!(matches!(
            error,
            StoreError::EpisodeNotRunning { number: 1, .. }
        ));
        assert!(store.steps("s1", 1).await.unwrap().is_empty());
        assert!(store.states("s1").await.unwrap().is_empty());

        let unknown = store
            .finish_episode(&episode_end("s1", 4), &[], &[])
            .await
            .unwrap_err();
        assert!(matches!(
            unknown,
            StoreError::EpisodeNotRunning { number: 4, .. }
        ));
    }
}
