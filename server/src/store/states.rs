//! The `states` table: each session's learner states, their scans and
//! Q-values, as of the last ended episode.

use sqlx::any::AnyRow;
use sqlx::AnyConnection;
use sqlx::Row;

use super::readings::{decode_readings, encode_readings};
use super::{values_placeholders, Backend, StateRow, StateTableChange, Store, StoreError};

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

/// Checks that `change` can be applied to the state table of `session_id`:
/// its rows are the session's, in increasing id order, each below the
/// table's new length. (That no new id is missing is checked once applied,
/// by `apply_state_change`.)
pub(super) fn check_state_change(
    session_id: &str,
    change: &StateTableChange,
) -> Result<(), StoreError> {
    let mut previous: Option<i64> = None;
    for (index, state) in change.changed.iter().enumerate() {
        if state.session_id != session_id {
            return Err(StoreError::StateOfOtherSession {
                expected: session_id.to_owned(),
                found: state.session_id.clone(),
                state_id: state.state_id,
            });
        }
        let in_order = previous.is_none_or(|previous| state.state_id > previous);
        if !in_order || state.state_id < 0 || state.state_id >= change.n_states {
            return Err(StoreError::StatesOutOfOrder {
                index,
                state_id: state.state_id,
                n_states: change.n_states,
            });
        }
        previous = Some(state.state_id);
    }
    Ok(())
}

/// States per upsert statement: eleven values each, far below SQLite's
/// limit of 32766.
const STATE_ROWS_PER_STATEMENT: usize = 64;

/// Applies `change` (checked by `check_state_change`) to the stored state
/// table of `session_id`, on `conn` inside the caller's transaction, and
/// refuses it if the table then lacks one of its ids: a change that left
/// out a new state would otherwise leave a gap the session could not be
/// loaded from.
pub(super) async fn apply_state_change(
    conn: &mut AnyConnection,
    backend: Backend,
    session_id: &str,
    change: &StateTableChange,
) -> Result<(), StoreError> {
    for chunk in change.changed.chunks(STATE_ROWS_PER_STATEMENT) {
        // Several rows a statement: on PostgreSQL each statement is a round
        // trip to the server, on SQLite one to sqlx's connection thread.
        let statement = format!(
            "INSERT INTO states (session_id, state_id, prototype, mean, sq_dev, count, q_forward, \
             q_backward, q_left, q_right, created_in_episode) VALUES {} \
             ON CONFLICT (session_id, state_id) DO UPDATE SET \
             prototype = excluded.prototype, mean = excluded.mean, sq_dev = excluded.sq_dev, \
             count = excluded.count, q_forward = excluded.q_forward, \
             q_backward = excluded.q_backward, q_left = excluded.q_left, \
             q_right = excluded.q_right, created_in_episode = excluded.created_in_episode",
            values_placeholders(backend, chunk.len(), 11)
        );
        let mut upsert = sqlx::query(&statement);
        for state in chunk {
            upsert = upsert
                .bind(state.session_id.as_str())
                .bind(state.state_id)
                .bind(encode_readings(&state.prototype))
                .bind(state.mean.as_deref().map(encode_readings))
                .bind(state.sq_dev.as_deref().map(encode_readings))
                .bind(state.count)
                .bind(state.q[0])
                .bind(state.q[1])
                .bind(state.q[2])
                .bind(state.q[3])
                .bind(state.created_in_episode);
        }
        upsert
            .execute(&mut *conn)
            .await
            .map_err(StoreError::sql("save states"))?;
    }
    sqlx::query("DELETE FROM states WHERE session_id = $1 AND state_id >= $2")
        .bind(session_id)
        .bind(change.n_states)
        .execute(&mut *conn)
        .await
        .map_err(StoreError::sql("delete stale states"))?;
    let stored: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM states WHERE session_id = $1")
        .bind(session_id)
        .fetch_one(&mut *conn)
        .await
        .map_err(StoreError::sql("count states"))?;
    if stored != change.n_states {
        return Err(StoreError::StateTableIncomplete {
            session_id: session_id.to_owned(),
            n_states: change.n_states,
            stored,
        });
    }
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
        end_episode_changing(store, number, &StateTableChange::whole(states.to_vec())).await;
    }

    /// Ends episode `number` of `"s1"` (starting it first unless it is 1)
    /// with `change` to its state table.
    async fn end_episode_changing(store: &Store, number: i64, change: &StateTableChange) {
        if number > 1 {
            store
                .start_episode(&episode_start("s1", number))
                .await
                .unwrap();
        }
        store
            .finish_episode(&episode_end("s1", number), &[], change)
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
            .finish_episode(
                &episode_end("s2", 1),
                &[],
                &StateTableChange::whole(theirs.clone()),
            )
            .await
            .unwrap();

        end_episode_with(&store, 1, &state_rows("s1", 1, 1.0)).await;
        assert_eq!(store.states("s2").await.unwrap(), theirs);
    }

    async fn a_change_of_a_few_states_leaves_the_others_as_stored(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let first = state_rows("s1", 4, 1.0);
        end_episode_with(&store, 1, &first).await;
        // Episode 2 changed state 1 and created state 4.
        let mut changed_one = first[1].clone();
        changed_one.q = [9.0, -9.0, 0.5, 0.25];
        changed_one.count += 3;
        let mut created = state_row("s1", 4, 6.0);
        created.created_in_episode = 2;
        let change = StateTableChange {
            n_states: 5,
            changed: vec![changed_one.clone(), created.clone()],
        };
        end_episode_changing(&store, 2, &change).await;
        let expected = vec![
            first[0].clone(),
            changed_one,
            first[2].clone(),
            first[3].clone(),
            created,
        ];
        assert_eq!(store.states("s1").await.unwrap(), expected);
    }

    async fn rejects_a_change_that_leaves_out_a_new_state(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        // Three states, but only the first two sent: the table would have a
        // gap at 2 that no session could be loaded from.
        let change = StateTableChange {
            n_states: 3,
            changed: state_rows("s1", 2, 1.0),
        };
        let error = store
            .finish_episode(&episode_end("s1", 1), &[], &change)
            .await
            .unwrap_err();
        assert!(
            matches!(
                error,
                StoreError::StateTableIncomplete {
                    n_states: 3,
                    stored: 2,
                    ..
                }
            ),
            "{error}"
        );
        // Nothing was written: the episode still runs, no state is stored.
        assert!(store.episodes("s1").await.unwrap()[0].end.is_none());
        assert!(store.states("s1").await.unwrap().is_empty());
    }

    async fn rejects_changed_states_out_of_order_or_past_the_end(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let backwards = StateTableChange {
            n_states: 3,
            changed: vec![state_row("s1", 2, 1.0), state_row("s1", 0, 1.0)],
        };
        let past_the_end = StateTableChange {
            n_states: 2,
            changed: vec![state_row("s1", 0, 1.0), state_row("s1", 2, 1.0)],
        };
        for change in [backwards, past_the_end] {
            let error = store
                .finish_episode(&episode_end("s1", 1), &[], &change)
                .await
                .unwrap_err();
            assert!(
                matches!(error, StoreError::StatesOutOfOrder { index: 1, .. }),
                "{error}"
            );
        }
        // Nothing was written: the episode still runs.
        assert!(store.episodes("s1").await.unwrap()[0].end.is_none());
    }

    async fn rejects_states_of_another_session(backend: TestBackend) {
        let (_dir, store) = open_with_running_episode(backend).await;
        let error = store
            .finish_episode(
                &episode_end("s1", 1),
                &[],
                &StateTableChange::whole(state_rows("s2", 1, 1.0)),
            )
            .await
            .unwrap_err();
        assert!(matches!(error, StoreError::StateOfOtherSession { .. }));
    }

    on_both_backends!(
        prototype_readings_round_trip_bit_for_bit,
        every_field_of_a_state_round_trips,
        a_later_episode_updates_grows_and_shrinks_the_state_table,
        states_of_other_sessions_are_left_alone,
        a_change_of_a_few_states_leaves_the_others_as_stored,
        rejects_a_change_that_leaves_out_a_new_state,
        rejects_changed_states_out_of_order_or_past_the_end,
        rejects_states_of_another_session,
    );
}
