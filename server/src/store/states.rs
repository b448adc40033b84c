//! The `states` table: each session's learner states, their scans and
//! Q-values, as of the last ended episode.

use sqlx::any::AnyRow;
use sqlx::AnyConnection;
use sqlx::Row;

use super::readings::{decode_readings, encode_readings};
use super::{StateRow, Store, StoreError};

impl Store {
    /// The states of a session, by id.
    pub async fn states(&self, session_id: &str) -> Result<Vec<StateRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT session_id, state_id, prototype, mean, sq_dev, count, q_forward, q_backward, \
             q_left, q_right, created_in_episode \
             FROM states WHERE session_id = $1 ORDER BY state_id",
        )
        .bind(session_id)
        .fetch_all(&self.pool)
        .await
        .map_err(StoreError::sql("list states"))?;
        rows.iter().map(state_from_row).collect()
    }
}

/// Checks that `states` is a whole state table of `session_id`: its rows
/// numbered 0, 1, 2, ... in order, so that deleting the ids from
/// `states.len()` on leaves exactly these.
pub(super) fn check_states(session_id: &str, states: &[StateRow]) -> Result<(), StoreError> {
    for (index, state) in states.iter().enumerate() {
        if state.session_id != session_id {
            return Err(StoreError::StateOfOtherSession {
                expected: session_id.to_owned(),
                found: state.session_id.clone(),
                state_id: state.state_id,
            });
        }
        if usize::try_from(state.state_id).ok() != Some(index) {
            return Err(StoreError::StateIdNotIndex {
                index,
                state_id: state.state_id,
            });
        }
    }
    Ok(())
}

/// Makes the stored state table of `session_id` equal `states` (checked by
/// `check_states`), on `conn` inside the caller's transaction.
pub(super) async fn replace_states(
    conn: &mut AnyConnection,
    session_id: &str,
    states: &[StateRow],
) -> Result<(), StoreError> {
    for state in states {
        // The `WHERE` skips rows that did not change, so an episode that
        // visits few states rewrites few pages of a large table.
        sqlx::query(
            "INSERT INTO states (session_id, state_id, prototype, mean, sq_dev, count, q_forward, \
             q_backward, q_left, q_right, created_in_episode) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11) \
             ON CONFLICT (session_id, state_id) DO UPDATE SET \
             prototype = excluded.prototype, mean = excluded.mean, sq_dev = excluded.sq_dev, \
             count = excluded.count, q_forward = excluded.q_forward, \
             q_backward = excluded.q_backward, q_left = excluded.q_left, \
             q_right = excluded.q_right, created_in_episode = excluded.created_in_episode \
             WHERE states.prototype IS DISTINCT FROM excluded.prototype \
             OR states.mean IS DISTINCT FROM excluded.mean \
             OR states.sq_dev IS DISTINCT FROM excluded.sq_dev \
             OR states.count IS DISTINCT FROM excluded.count \
             OR states.q_forward IS DISTINCT FROM excluded.q_forward \
             OR states.q_backward IS DISTINCT FROM excluded.q_backward \
             OR states.q_left IS DISTINCT FROM excluded.q_left \
             OR states.q_right IS DISTINCT FROM excluded.q_right \
             OR states.created_in_episode IS DISTINCT FROM excluded.created_in_episode",
        )
        .bind(&state.session_id)
        .bind(state.state_id)
        .bind(encode_readings(&state.prototype))
        .bind(state.mean.as_deref().map(encode_readings))
        .bind(state.sq_dev.as_deref().map(encode_readings))
        .bind(state.count)
        .bind(state.q[0])
        .bind(state.q[1])
        .bind(state.q[2])
        .bind(state.q[3])
        .bind(state.created_in_episode)
        .execute(&mut *conn)
        .await
        .map_err(StoreError::sql("save state"))?;
    }
    // `check_states` numbered the states 0..len, so what is left above is stale.
    let n_states = i64::try_from(states.len()).unwrap_or(i64::MAX);
    sqlx::query("DELETE FROM states WHERE session_id = $1 AND state_id >= $2")
        .bind(session_id)
        .bind(n_states)
        .execute(&mut *conn)
        .await
        .map_err(StoreError::sql("delete stale states"))?;
    Ok(())
}

/// Reads a row of `states`, decoding its BLOBs of readings.
fn state_from_row(row: &AnyRow) -> Result<StateRow, StoreError> {
    let read = |source| StoreError::Sql {
        operation: "read state",
        source,
    };
    let prototype: Vec<u8> = row.try_get("prototype").map_err(read)?;
    let mean: Option<Vec<u8>> = row.try_get("mean").map_err(read)?;
    let sq_dev: Option<Vec<u8>> = row.try_get("sq_dev").map_err(read)?;
    Ok(StateRow {
        session_id: row.try_get("session_id").map_err(read)?,
        state_id: row.try_get("state_id").map_err(read)?,
        prototype: decode_readings("prototype", &prototype)?,
        mean: mean
            .map(|blob| decode_readings("mean", &blob))
            .transpose()?,
        sq_dev: sq_dev
            .map(|blob| decode_readings("sq_dev", &blob))
            .transpose()?,
        count: row.try_get("count").map_err(read)?,
        q: [
            row.try_get("q_forward").map_err(read)?,
            row.try_get("q_backward").map_err(read)?,
            row.try_get("q_left").map_err(read)?,
            row.try_get("q_right").map_err(read)?,
        ],
        created_in_episode: row.try_get("created_in_episode").map_err(read)?,
    })
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{
        episode_end, episode_start, on_both_backends, open_with_running_episode, session_row,
        state_row, state_rows, TestBackend, N_BEAMS,
    };
    use super::*;

    /// Ends episode `number` of `"s1"` (starting it first unless it is 1)
    /// with `states` as the state table.
    async fn end_episode_with(store: &Store, number: i64, states: &[StateRow]) {
        if number > 1 {
            store
                .start_episode(&episode_start("s1", number))
                .await
                .unwrap();
        }
        store
            .finish_episode(&episode_end("s1", number), &[], states)
            .await
            .unwrap();
    }

    async fn prototype_readings_round_trip_bit_for_bit(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        // Every kind of f32 a scan could hold, including ones that a
        // conversion through f64 or text would alter.
        let specials = [
            f32::NAN,
            -0.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MIN_POSITIVE / 3.0,
            f32::MAX,
        ];
        let prototype: Vec<f32> = (0..N_BEAMS)
            .map(|beam| {
                specials
                    .get(beam)
                    .copied()
                    .unwrap_or(0.1 + beam as f32 / 7.0)
            })
            .collect();
        let mut state = state_row("s1", 0, 0.25);
        state.prototype = prototype.clone();
        state.mean = Some(prototype.iter().rev().copied().collect());
        end_episode_with(&store, 1, &[state.clone()]).await;

        let stored = store.states("s1").await.unwrap();
        let bits = |values: &[f32]| {
            values
                .iter()
                .map(|value| value.to_bits())
                .collect::<Vec<u32>>()
        };
        assert_eq!(stored[0].prototype.len(), 180);
        assert_eq!(bits(&stored[0].prototype), bits(&prototype));
        assert_eq!(
            bits(stored[0].mean.as_deref().unwrap()),
            bits(state.mean.as_deref().unwrap())
        );
        assert_eq!(stored[0].sq_dev, state.sq_dev);
    }

    async fn every_field_of_a_state_round_trips(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let states = state_rows("s1", 4, -3.5);
        end_episode_with(&store, 1, &states).await;
        assert_eq!(store.states("s1").await.unwrap(), states);
    }

    async fn a_later_episode_updates_grows_and_shrinks_the_state_table(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        end_episode_with(&store, 1, &state_rows("s1", 3, 1.0)).await;

        let grown = state_rows("s1", 5, 2.0);
        end_episode_with(&store, 2, &grown).await;
        assert_eq!(store.states("s1").await.unwrap(), grown);

        let shrunk = state_rows("s1", 2, 3.0);
        end_episode_with(&store, 3, &shrunk).await;
        assert_eq!(store.states("s1").await.unwrap(), shrunk);

        end_episode_with(&store, 4, &[]).await;
        assert!(store.states("s1").await.unwrap().is_empty());
    }

    async fn states_of_other_sessions_are_left_alone(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        store.insert_session(&session_row("s2")).await.unwrap();
        store.start_episode(&episode_start("s2", 1)).await.unwrap();
        let theirs = state_rows("s2", 3, 9.0);
        store
            .finish_episode(&episode_end("s2", 1), &[], &theirs)
            .await
            .unwrap();

        end_episode_with(&store, 1, &state_rows("s1", 1, 1.0)).await;
        assert_eq!(store.states("s2").await.unwrap(), theirs);
    }

    async fn rejects_states_not_numbered_from_zero(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let gapped = vec![state_row("s1", 0, 1.0), state_row("s1", 2, 1.0)];
        let error = store
            .finish_episode(&episode_end("s1", 1), &[], &gapped)
            .await
            .unwrap_err();
        assert!(matches!(
            error,
            StoreError::StateIdNotIndex {
                index: 1,
                state_id: 2
            }
        ));
        // Nothing was written: the episode still runs.
        assert!(store.episodes("s1").await.unwrap()[0].end.is_none());
    }

    async fn rejects_states_of_another_session(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let error = store
            .finish_episode(&episode_end("s1", 1), &[], &state_rows("s2", 1, 1.0))
            .await
            .unwrap_err();
        assert!(matches!(error, StoreError::StateOfOtherSession { .. }));
    }

    on_both_backends!(
        prototype_readings_round_trip_bit_for_bit,
        every_field_of_a_state_round_trips,
        a_later_episode_updates_grows_and_shrinks_the_state_table,
        states_of_other_sessions_are_left_alone,
        rejects_states_not_numbered_from_zero,
        rejects_states_of_another_session,
    );
}
