//! The `episodes` table: each episode's start, status and summary, and the
//! transaction that ends an episode (a group, `group.rs`).

use sqlx::any::AnyRow;
use sqlx::{AnyConnection, Row};

use super::group::GroupWrite;
use super::{
    EpisodeEndRow, EpisodeRow, EpisodeStartRow, EpisodeStatus, LogRow, StateTableChange, Store,
    StoreError,
};

impl Store {
    /// Stores the start of an episode, with status running. Fails if the
    /// session is unknown or the episode number is taken.
    pub async fn start_episode(&self, row: &EpisodeStartRow) -> Result<(), StoreError> {
        self.commit_group(&[GroupWrite::Start(row)]).await
    }

    /// Ends an episode atomically: the remaining log rows, the episode's
    /// summary (status ended), and the change of the session's state table
    /// (upsert the changed states; delete stored states of the session with
    /// `state_id >= n_states`; refuse the whole if the table then lacks an id).
    ///
    /// Either all of it commits or none: after a crash the Q-table on disk is
    /// that of the last ended episode. The episode must be running. The
    /// changed states must belong to the episode's session and be given in
    /// increasing id order; `remaining` may belong to any episode.
    pub async fn finish_episode(
        &self,
        end: &EpisodeEndRow,
        remaining: &[LogRow],
        states: &StateTableChange,
    ) -> Result<(), StoreError> {
        let mut writes: Vec<GroupWrite<'_>> = remaining.iter().map(GroupWrite::Log).collect();
        writes.push(GroupWrite::End(end, states));
        self.commit_group(&writes).await
    }

    /// Marks every running episode interrupted and returns how many there
    /// were. None survives its process: at start-up, every episode still
    /// running was left by a process that stopped. Each gets a summary made
    /// from what it committed: its steps and their rewards, the distance
    /// between their poses, the words said in it, `steps * control_step_s`
    /// simulated seconds, `end_reason` "interrupted", and as `ended_at` the
    /// time its last steps committed (its start if it had none). Episodes
    /// interrupted before summaries were made get theirs too.
    pub async fn mark_running_episodes_interrupted(
        &self,
        control_step_s: f64,
    ) -> Result<u64, StoreError> {
        let mut tx = self.begin_write("begin mark interrupted").await?;
        // Sessions another instance runs now keep their episodes running.
        let left: Vec<(String, i64, String, Option<String>)> = sqlx::query_as(
            "SELECT session_id, number, started_at, last_step_at FROM episodes \
             WHERE (status = $1 OR (status = $2 AND end_reason IS NULL)) \
             AND session_id NOT IN (SELECT session_id FROM session_leases WHERE expires_at_ms >= $3)",
        )
        .bind(EpisodeStatus::Running.as_str())
        .bind(EpisodeStatus::Interrupted.as_str())
        .bind(crate::service::clock::unix_ms_now() as i64)
        .fetch_all(&mut *tx)
        .await
        .map_err(StoreError::sql("find running episodes"))?;
        interrupt_episodes(&mut tx, &left, control_step_s).await?;
        tx.commit()
            .await
            .map_err(StoreError::sql("commit mark interrupted"))?;
        Ok(left.len() as u64)
    }

    /// The episodes of a session, by number.
    pub async fn episodes(&self, session_id: &str) -> Result<Vec<EpisodeRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT session_id, number, mode, speed, max_steps, started_at, status, steps, \
             total_reward, user_reward, reached_goal, collided, end_reason, sim_seconds, \
             path_length_m, feedback_events, states_created, ended_at \
             FROM episodes WHERE session_id = $1 ORDER BY number",
        )
        .bind(session_id)
        .fetch_all(&self.pool)
        .await
        .map_err(StoreError::sql("list episodes"))?;
        rows.iter().map(episode_from_row).collect()
    }

    /// The highest episode number of a session, 0 if it has none.
    pub async fn last_episode_number(&self, session_id: &str) -> Result<i64, StoreError> {
        sqlx::query_scalar("SELECT COALESCE(MAX(number), 0) FROM episodes WHERE session_id = $1")
            .bind(session_id)
            .fetch_one(&self.pool)
            .await
            .map_err(StoreError::sql("find last episode number"))
    }
}

/// The `end_reason` of an episode a stopped process left running.
pub const INTERRUPTED_END_REASON: &str = "interrupted";

/// Inserts `rows` with status running, on `conn` inside the caller's
/// transaction, each with the lease epoch `store`'s fence holds for it.
pub(super) async fn start_episodes_in(
    conn: &mut AnyConnection,
    store: &Store,
    rows: &[&EpisodeStartRow],
) -> Result<(), StoreError> {
    for row in rows {
        sqlx::query(
            "INSERT INTO episodes (session_id, number, mode, speed, max_steps, started_at, status, \
             lease_epoch) VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
        )
        .bind(&row.session_id)
        .bind(row.number)
        .bind(&row.mode)
        .bind(row.speed)
        .bind(row.max_steps)
        .bind(&row.started_at)
        .bind(EpisodeStatus::Running.as_str())
        .bind(store.fence_epoch(&row.session_id))
        .execute(&mut *conn)
        .await
        .map_err(StoreError::sql("start episode"))?;
    }
    Ok(())
}

/// Writes an episode's summary with status ended, on `conn` inside the
/// caller's transaction; refuses an episode that is not running.
pub(super) async fn end_episode_in(
    conn: &mut AnyConnection,
    end: &EpisodeEndRow,
) -> Result<(), StoreError> {
    let ended = sqlx::query(
        "UPDATE episodes SET status = $1, steps = $2, total_reward = $3, user_reward = $4, \
         reached_goal = $5, collided = $6, end_reason = $7, sim_seconds = $8, path_length_m = $9, \
         feedback_events = $10, states_created = $11, ended_at = $12 \
         WHERE session_id = $13 AND number = $14 AND status = $15",
    )
    .bind(EpisodeStatus::Ended.as_str())
    .bind(end.steps)
    .bind(end.total_reward)
    .bind(end.user_reward)
    .bind(i64::from(end.reached_goal))
    .bind(i64::from(end.collided))
    .bind(&end.end_reason)
    .bind(end.sim_seconds)
    .bind(end.path_length_m)
    .bind(end.feedback_events)
    .bind(end.states_created)
    .bind(&end.ended_at)
    .bind(&end.session_id)
    .bind(end.number)
    .bind(EpisodeStatus::Running.as_str())
    .execute(&mut *conn)
    .await
    .map_err(StoreError::sql("end episode"))?;
    if ended.rows_affected() == 0 {
        return Err(StoreError::EpisodeNotRunning {
            session_id: end.session_id.clone(),
            number: end.number,
        });
    }
    Ok(())
}

/// Interrupts the running episodes of `session_id` in `tx`, as
/// [`Store::mark_running_episodes_interrupted`] does those of every session:
/// a new lease's holder does it for the one it takes over. Returns how many.
pub(super) async fn interrupt_running_episodes_of(
    tx: &mut sqlx::AnyConnection,
    session_id: &str,
    control_step_s: f64,
) -> Result<u64, StoreError> {
    let left: Vec<(String, i64, String, Option<String>)> = sqlx::query_as(
        "SELECT session_id, number, started_at, last_step_at FROM episodes \
         WHERE session_id = $1 AND (status = $2 OR (status = $3 AND end_reason IS NULL))",
    )
    .bind(session_id)
    .bind(EpisodeStatus::Running.as_str())
    .bind(EpisodeStatus::Interrupted.as_str())
    .fetch_all(&mut *tx)
    .await
    .map_err(StoreError::sql("find running episodes"))?;
    interrupt_episodes(tx, &left, control_step_s).await?;
    Ok(left.len() as u64)
}

/// Gives each of `left` (session, number, start, last step's time) the
/// summary of what it committed, status interrupted.
async fn interrupt_episodes(
    tx: &mut sqlx::AnyConnection,
    left: &[(String, i64, String, Option<String>)],
    control_step_s: f64,
) -> Result<(), StoreError> {
    for (session_id, number, started_at, last_step_at) in left {
        let steps: Vec<(f64, f64, i64, f64, f64)> = sqlx::query_as(
            "SELECT x_m, y_m, state_is_new, reward, user_reward FROM steps \
             WHERE session_id = $1 AND episode_number = $2 ORDER BY step_idx",
        )
        .bind(session_id)
        .bind(number)
        .fetch_all(&mut *tx)
        .await
        .map_err(StoreError::sql("read an interrupted episode's steps"))?;
        let words: i64 = sqlx::query_scalar(
            "SELECT COUNT(*) FROM utterances WHERE session_id = $1 AND episode_number = $2",
        )
        .bind(session_id)
        .bind(number)
        .fetch_one(&mut *tx)
        .await
        .map_err(StoreError::sql("count an interrupted episode's words"))?;
        let path_length_m: f64 = steps
            .windows(2)
            .map(|pair| (pair[1].0 - pair[0].0).hypot(pair[1].1 - pair[0].1))
            .sum();
        sqlx::query(
            "UPDATE episodes SET status = $1, steps = $2, total_reward = $3, user_reward = $4, \
             reached_goal = 0, collided = 0, end_reason = $5, sim_seconds = $6, \
             path_length_m = $7, feedback_events = $8, states_created = $9, ended_at = $10 \
             WHERE session_id = $11 AND number = $12",
        )
        .bind(EpisodeStatus::Interrupted.as_str())
        .bind(steps.len() as i64)
        .bind(steps.iter().map(|step| step.3).sum::<f64>())
        .bind(steps.iter().map(|step| step.4).sum::<f64>())
        .bind(INTERRUPTED_END_REASON)
        .bind(steps.len() as f64 * control_step_s)
        .bind(path_length_m)
        .bind(words)
        .bind(steps.iter().filter(|step| step.2 != 0).count() as i64)
        .bind(last_step_at.as_ref().unwrap_or(started_at))
        .bind(session_id)
        .bind(number)
        .execute(&mut *tx)
        .await
        .map_err(StoreError::sql("mark an episode interrupted"))?;
    }
    Ok(())
}

/// Reads a row of `episodes`; the summary only if the episode ended or was
/// interrupted (and then made from its committed steps).
fn episode_from_row(row: &AnyRow) -> Result<EpisodeRow, StoreError> {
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
        EpisodeStatus::Ended | EpisodeStatus::Interrupted => {
            Some(episode_end_from_row(row, &start).map_err(read)?)
        }
        EpisodeStatus::Running => None,
    };
    Ok(EpisodeRow { start, status, end })
}

/// Reads the columns every episode has.
fn episode_start_from_row(row: &AnyRow) -> Result<EpisodeStartRow, sqlx::Error> {
    Ok(EpisodeStartRow {
        session_id: row.try_get("session_id")?,
        number: row.try_get("number")?,
        mode: row.try_get("mode")?,
        speed: row.try_get("speed")?,
        max_steps: row.try_get("max_steps")?,
        started_at: row.try_get("started_at")?,
    })
}

/// Reads the summary columns of an ended episode (the schema's check makes
/// them all non-NULL) or of an interrupted one (all set together when it was
/// marked).
fn episode_end_from_row(
    row: &AnyRow,
    start: &EpisodeStartRow,
) -> Result<EpisodeEndRow, sqlx::Error> {
    Ok(EpisodeEndRow {
        session_id: start.session_id.clone(),
        number: start.number,
        steps: row.try_get("steps")?,
        total_reward: row.try_get("total_reward")?,
        user_reward: row.try_get("user_reward")?,
        reached_goal: row.try_get::<i64, _>("reached_goal")? != 0,
        collided: row.try_get::<i64, _>("collided")? != 0,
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
        assert_refused_whole_as_not_running, episode_end, episode_start, first_episode_status,
        on_both_backends, open_fresh, open_with_running_episode, session_row, state_rows, step_row,
        TestBackend,
    };
    use super::*;

    async fn a_started_episode_reads_back_running_without_a_summary(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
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

    async fn an_ended_episode_reads_back_with_its_summary(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        store
            .finish_episode(
                &episode_end("s1", 1),
                &[],
                &StateTableChange::whole(Vec::new()),
            )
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

    async fn episodes_are_listed_by_number(backend: TestBackend) {
        let (_dir, store) = open_fresh(backend).await;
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

    async fn the_last_episode_number_is_zero_before_the_first_episode(backend: TestBackend) {
        let (_dir, store) = open_fresh(backend).await;
        store.insert_session(&session_row("s1")).await.unwrap();
        assert_eq!(store.last_episode_number("s1").await.unwrap(), 0);
        store.start_episode(&episode_start("s1", 1)).await.unwrap();
        store.start_episode(&episode_start("s1", 2)).await.unwrap();
        assert_eq!(store.last_episode_number("s1").await.unwrap(), 2);
        assert_eq!(store.last_episode_number("nobody").await.unwrap(), 0);
    }

    async fn rejects_an_episode_of_an_unknown_session(backend: TestBackend) {
        let (_dir, store) = open_fresh(backend).await;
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

    async fn rejects_an_episode_number_started_twice(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        assert!(store.start_episode(&episode_start("s1", 1)).await.is_err());
    }

    async fn marking_interrupted_touches_only_running_episodes(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        store
            .finish_episode(
                &episode_end("s1", 1),
                &[],
                &StateTableChange::whole(Vec::new()),
            )
            .await
            .unwrap();
        store.start_episode(&episode_start("s1", 2)).await.unwrap();
        store.insert_session(&session_row("s2")).await.unwrap();
        store.start_episode(&episode_start("s2", 1)).await.unwrap();

        assert_eq!(
            store.mark_running_episodes_interrupted(0.25).await.unwrap(),
            2
        );
        assert_eq!(
            store.mark_running_episodes_interrupted(0.25).await.unwrap(),
            0
        );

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
        // It committed nothing: a summary of no steps, ended when it began.
        let end = s2[0].end.clone().expect("a summary");
        assert_eq!(
            (end.steps, end.end_reason.as_str()),
            (0, INTERRUPTED_END_REASON)
        );
        assert_eq!(end.ended_at, s2[0].start.started_at);
    }

    async fn finishing_stores_the_remaining_steps_and_the_states(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        store.append_steps(&[step_row("s1", 1, 0)]).await.unwrap();
        let remaining = [
            LogRow::Step(step_row("s1", 1, 1)),
            LogRow::Step(step_row("s1", 1, 2)),
        ];
        let states = state_rows("s1", 2, 1.5);
        store
            .finish_episode(
                &episode_end("s1", 1),
                &remaining,
                &StateTableChange::whole(states.clone()),
            )
            .await
            .unwrap();

        let expected_steps = vec![
            step_row("s1", 1, 0),
            step_row("s1", 1, 1),
            step_row("s1", 1, 2),
        ];
        assert_eq!(store.steps("s1", 1).await.unwrap(), expected_steps);
        assert_eq!(store.states("s1").await.unwrap(), states);
        assert_eq!(first_episode_status(&store).await, EpisodeStatus::Ended);
    }

    async fn finishing_is_atomic_when_a_step_breaks_a_foreign_key(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let first_states = state_rows("s1", 3, 1.0);
        store
            .finish_episode(
                &episode_end("s1", 1),
                &[],
                &StateTableChange::whole(first_states.clone()),
            )
            .await
            .unwrap();
        store.start_episode(&episode_start("s1", 2)).await.unwrap();

        // The summary, the new states and the first step are written before
        // the step of episode 9, which was never started, fails.
        let remaining = [
            LogRow::Step(step_row("s1", 2, 0)),
            LogRow::Step(step_row("s1", 9, 0)),
        ];
        let error = store
            .finish_episode(
                &episode_end("s1", 2),
                &remaining,
                &StateTableChange::whole(state_rows("s1", 5, 7.0)),
            )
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

    async fn refuses_to_finish_an_episode_that_is_not_running(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        store
            .finish_episode(
                &episode_end("s1", 1),
                &[],
                &StateTableChange::whole(Vec::new()),
            )
            .await
            .unwrap();
        let error = store
            .finish_episode(
                &episode_end("s1", 1),
                &[LogRow::Step(step_row("s1", 1, 0))],
                &StateTableChange::whole(state_rows("s1", 1, 0.0)),
            )
            .await
            .unwrap_err();
        assert_refused_whole_as_not_running(&store, error).await;

        let unknown = store
            .finish_episode(
                &episode_end("s1", 4),
                &[],
                &StateTableChange::whole(Vec::new()),
            )
            .await
            .unwrap_err();
        assert!(matches!(
            unknown,
            StoreError::EpisodeNotRunning { number: 4, .. }
        ));
    }

    on_both_backends!(
        a_started_episode_reads_back_running_without_a_summary,
        an_ended_episode_reads_back_with_its_summary,
        episodes_are_listed_by_number,
        the_last_episode_number_is_zero_before_the_first_episode,
        rejects_an_episode_of_an_unknown_session,
        rejects_an_episode_number_started_twice,
        marking_interrupted_touches_only_running_episodes,
        finishing_stores_the_remaining_steps_and_the_states,
        finishing_is_atomic_when_a_step_breaks_a_foreign_key,
        refuses_to_finish_an_episode_that_is_not_running,
    );
}
