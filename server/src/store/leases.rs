//! The `session_leases` table: which instance runs each session, and the
//! fencing that keeps an instance that lost a lease from writing.
//!
//! **Invariants** (see `migrations/*/20261224000000_session_leases.sql`):
//! - A lease is granted only when there is none, when it has expired, or to
//!   its own owner; every grant increments the session's epoch, so an epoch
//!   names one grant to one instance (`session_lease_grants` keeps them).
//! - Granting a lease that had an earlier epoch interrupts the session's
//!   running episodes in the same transaction: their runner is gone or
//!   fenced, and the new one starts from the last committed state.
//! - A store [`Store::fenced_by`] a [`HeldLeases`] checks, inside every
//!   transaction that writes a session's rows, that the session's lease has
//!   the epoch it holds; PostgreSQL locks those lease rows `FOR SHARE` until
//!   the commit, so a takeover waits for the commit and then sees it whole.
//!   A write of a session whose lease moved is refused
//!   ([`StoreError::LeaseLost`]); steps of such a session in a batch are
//!   dropped, the rest stored.

use std::collections::HashMap;
use std::sync::Mutex;

use super::episodes::interrupt_running_episodes_of;
use super::{Backend, Store, StoreError};
use crate::service::clock::now_rfc3339;

/// The leases an instance holds: session id to the epoch it was granted.
#[derive(Debug, Default)]
pub struct HeldLeases {
    epochs: Mutex<HashMap<String, i64>>,
}

impl HeldLeases {
    /// The epoch held for `session_id`, if any.
    pub fn epoch_of(&self, session_id: &str) -> Option<i64> {
        self.lock().get(session_id).copied()
    }

    /// Notes a granted lease.
    pub fn insert(&self, session_id: &str, epoch: i64) {
        self.lock().insert(session_id.to_owned(), epoch);
    }

    /// Forgets the lease of `session_id` if it still has `epoch` (given up
    /// or lost); says whether it did.
    pub fn remove_if(&self, session_id: &str, epoch: i64) -> bool {
        let mut epochs = self.lock();
        if epochs.get(session_id) == Some(&epoch) {
            epochs.remove(session_id);
            true
        } else {
            false
        }
    }

    /// Every held lease, in no order.
    pub fn all(&self) -> Vec<(String, i64)> {
        self.lock()
            .iter()
            .map(|(session_id, epoch)| (session_id.clone(), *epoch))
            .collect()
    }

    /// How many leases are held.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// Whether none is held.
    pub fn is_empty(&self) -> bool {
        self.lock().is_empty()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<String, i64>> {
        // A panic while holding it cannot leave the map half-changed.
        self.epochs
            .lock()
            .unwrap_or_else(|poison| poison.into_inner())
    }
}

/// What asking for a session's lease gave.
#[derive(Clone, Debug, PartialEq)]
pub enum LeaseAcquire {
    /// The lease is this instance's, with this epoch.
    Granted {
        /// The fencing token of this grant.
        epoch: i64,
        /// The instance that held it before, when it was another one.
        took_over_from: Option<String>,
        /// Episodes the previous runner left running, now interrupted.
        interrupted: u64,
    },
    /// Another instance holds it and its lease has not expired.
    HeldBy {
        /// The holder's advertised URL.
        owner: String,
        /// Milliseconds until the lease expires unless it is renewed.
        expires_in_ms: i64,
    },
}

impl Store {
    /// A store whose writes of a session's rows are refused unless `held`
    /// holds that session's current lease (see the module's invariants).
    pub fn fenced_by(&self, held: std::sync::Arc<HeldLeases>) -> Store {
        Store {
            fence: Some(held),
            ..self.clone()
        }
    }

    /// Asks for `session_id`'s lease for `owner` until `now_ms + ttl_ms`.
    /// Granted when there is none, when it has expired or when `owner`
    /// holds it; each grant is a new epoch, and a grant after an earlier one
    /// interrupts the episodes it left running (simulated seconds counted
    /// with `control_step_s`).
    pub async fn acquire_lease(
        &self,
        session_id: &str,
        owner: &str,
        now_ms: i64,
        ttl_ms: i64,
        control_step_s: f64,
    ) -> Result<LeaseAcquire, StoreError> {
        let mut tx = self.begin_write("begin acquire lease").await?;
        let previous: Option<(String, i64, i64)> = sqlx::query_as(&format!(
            "SELECT owner, epoch, expires_at_ms FROM session_leases WHERE session_id = $1{}",
            self.backend.lock_for_update()
        ))
        .bind(session_id)
        .fetch_optional(&mut *tx)
        .await
        .map_err(StoreError::sql("read lease"))?;
        let epoch = match &previous {
            None => {
                let inserted = sqlx::query(
                    "INSERT INTO session_leases (session_id, owner, epoch, expires_at_ms) \
                     VALUES ($1, $2, 1, $3) ON CONFLICT (session_id) DO NOTHING",
                )
                .bind(session_id)
                .bind(owner)
                .bind(now_ms + ttl_ms)
                .execute(&mut *tx)
                .await
                .map_err(StoreError::sql("insert lease"))?;
                if inserted.rows_affected() == 0 {
                    // Another instance inserted it since the read (the insert
                    // waited for its commit): it holds it.
                    return held_by(&mut tx, session_id, now_ms).await;
                }
                1
            }
            Some((holder, _, expires_at_ms)) if holder != owner && *expires_at_ms >= now_ms => {
                return Ok(LeaseAcquire::HeldBy {
                    owner: holder.clone(),
                    expires_in_ms: expires_at_ms - now_ms,
                });
            }
            Some((_, epoch, _)) => {
                // The row is locked (PostgreSQL) or the database is (SQLite):
                // the condition only guards against a store without locks.
                let updated = sqlx::query(
                    "UPDATE session_leases SET owner = $1, epoch = $2, expires_at_ms = $3, \
                     wanted_by = NULL WHERE session_id = $4 AND epoch = $5",
                )
                .bind(owner)
                .bind(epoch + 1)
                .bind(now_ms + ttl_ms)
                .bind(session_id)
                .bind(epoch)
                .execute(&mut *tx)
                .await
                .map_err(StoreError::sql("take over lease"))?;
                if updated.rows_affected() == 0 {
                    return held_by(&mut tx, session_id, now_ms).await;
                }
                epoch + 1
            }
        };
        sqlx::query(
            "INSERT INTO session_lease_grants (session_id, epoch, owner, granted_at) \
             VALUES ($1, $2, $3, $4)",
        )
        .bind(session_id)
        .bind(epoch)
        .bind(owner)
        .bind(now_rfc3339())
        .execute(&mut *tx)
        .await
        .map_err(StoreError::sql("note lease grant"))?;
        let interrupted = if previous.is_some() {
            interrupt_running_episodes_of(&mut tx, session_id, control_step_s).await?
        } else {
            0
        };
        tx.commit()
            .await
            .map_err(StoreError::sql("commit acquire lease"))?;
        let took_over_from = previous
            .map(|(holder, _, _)| holder)
            .filter(|holder| holder != owner);
        Ok(LeaseAcquire::Granted {
            epoch,
            took_over_from,
            interrupted,
        })
    }

    /// Extends every lease of `held` that `owner` still holds at that epoch
    /// to `expires_at_ms`; returns the session ids it extended, each with
    /// the instance that wants it ([`Store::want_lease`]), if any. A lease
    /// missing from the answer was taken over.
    pub async fn renew_leases(
        &self,
        owner: &str,
        held: &[(String, i64)],
        expires_at_ms: i64,
    ) -> Result<Vec<(String, Option<String>)>, StoreError> {
        let mut renewed = Vec::with_capacity(held.len());
        let mut tx = self.begin_write("begin renew leases").await?;
        for chunk in held.chunks(LEASES_PER_STATEMENT) {
            // `$1` the expiry, `$2` the owner; the pairs follow from `$3`.
            let pairs: Vec<String> = (0..chunk.len())
                .map(|index| format!("(${}, ${})", 2 * index + 3, 2 * index + 4))
                .collect();
            let statement = format!(
                "UPDATE session_leases SET expires_at_ms = $1 \
                 WHERE owner = $2 AND (session_id, epoch) IN (VALUES {}) \
                 RETURNING session_id, wanted_by",
                pairs.join(", ")
            );
            let mut update = sqlx::query_as(&statement).bind(expires_at_ms).bind(owner);
            for (session_id, epoch) in chunk {
                update = update.bind(session_id.as_str()).bind(*epoch);
            }
            let extended: Vec<(String, Option<String>)> = update
                .fetch_all(&mut *tx)
                .await
                .map_err(StoreError::sql("renew leases"))?;
            renewed.extend(extended);
        }
        tx.commit()
            .await
            .map_err(StoreError::sql("commit renew leases"))?;
        Ok(renewed)
    }

    /// Notes that instance `by` received a request for `session_id`, whose
    /// lease another instance holds: the holder hands it over once idle.
    pub async fn want_lease(&self, session_id: &str, by: &str) -> Result<(), StoreError> {
        sqlx::query(
            "UPDATE session_leases SET wanted_by = $1 WHERE session_id = $2 AND owner <> $1",
        )
        .bind(by)
        .bind(session_id)
        .execute(&self.pool)
        .await
        .map_err(StoreError::sql("want lease"))?;
        Ok(())
    }

    /// Gives up `session_id`'s lease if `owner` holds it at `epoch`: it
    /// expires now, keeping its epoch, so the next grant is a new one.
    pub async fn release_lease(
        &self,
        session_id: &str,
        owner: &str,
        epoch: i64,
    ) -> Result<(), StoreError> {
        sqlx::query(
            "UPDATE session_leases SET expires_at_ms = 0 \
             WHERE session_id = $1 AND owner = $2 AND epoch = $3",
        )
        .bind(session_id)
        .bind(owner)
        .bind(epoch)
        .execute(&self.pool)
        .await
        .map_err(StoreError::sql("release lease"))?;
        Ok(())
    }

    /// Gives up every lease `owner` holds: at start-up, an instance with the
    /// same advertised URL is gone (two cannot listen on one address). On
    /// SQLite, which serves one instance, every lease is given up.
    pub async fn release_leases_at_start(&self, owner: &str) -> Result<u64, StoreError> {
        let released = match self.backend {
            Backend::Sqlite => {
                sqlx::query("UPDATE session_leases SET expires_at_ms = 0")
                    .execute(&self.pool)
                    .await
            }
            Backend::Postgres => {
                sqlx::query("UPDATE session_leases SET expires_at_ms = 0 WHERE owner = $1")
                    .bind(owner)
                    .execute(&self.pool)
                    .await
            }
        };
        Ok(released
            .map_err(StoreError::sql("release leases at start"))?
            .rows_affected())
    }

    /// The current holder of `session_id`'s lease: owner, epoch, expiry.
    pub async fn lease(&self, session_id: &str) -> Result<Option<(String, i64, i64)>, StoreError> {
        sqlx::query_as(
            "SELECT owner, epoch, expires_at_ms FROM session_leases WHERE session_id = $1",
        )
        .bind(session_id)
        .fetch_optional(&self.pool)
        .await
        .map_err(StoreError::sql("read lease"))
    }

    /// Checks, inside the transaction `tx` that writes rows of `sessions`,
    /// that this store's fence holds each one's current lease; returns those
    /// it does not. Without a fence, none is refused.
    pub(super) async fn sessions_fenced_out(
        &self,
        tx: &mut sqlx::AnyConnection,
        sessions: &[&str],
    ) -> Result<Vec<String>, StoreError> {
        let Some(fence) = &self.fence else {
            return Ok(Vec::new());
        };
        let mut current: HashMap<String, i64> = HashMap::with_capacity(sessions.len());
        for chunk in sessions.chunks(LEASES_PER_STATEMENT) {
            let placeholders: Vec<String> =
                (1..=chunk.len()).map(|index| format!("${index}")).collect();
            let statement = format!(
                "SELECT session_id, epoch FROM session_leases WHERE session_id IN ({}){}",
                placeholders.join(", "),
                self.backend.lock_for_share()
            );
            let mut select = sqlx::query_as::<_, (String, i64)>(&statement);
            for session_id in chunk {
                select = select.bind(*session_id);
            }
            let rows = select
                .fetch_all(&mut *tx)
                .await
                .map_err(StoreError::sql("check leases"))?;
            current.extend(rows);
        }
        Ok(sessions
            .iter()
            .filter(|session_id| {
                let held = fence.epoch_of(session_id);
                held.is_none() || held != current.get(**session_id).copied()
            })
            .map(|session_id| (*session_id).to_owned())
            .collect())
    }

    /// The epoch this store's fence holds for `session_id` (`None` without
    /// a fence or lease), written with an episode's start.
    pub(super) fn fence_epoch(&self, session_id: &str) -> Option<i64> {
        self.fence.as_ref()?.epoch_of(session_id)
    }

    /// Refuses a write of `session_id`'s rows in `tx` unless this store's
    /// fence holds its current lease.
    pub(super) async fn check_fence(
        &self,
        tx: &mut sqlx::AnyConnection,
        session_id: &str,
    ) -> Result<(), StoreError> {
        if self
            .sessions_fenced_out(tx, &[session_id])
            .await?
            .is_empty()
        {
            Ok(())
        } else {
            Err(StoreError::LeaseLost {
                session_id: session_id.to_owned(),
            })
        }
    }
}

/// The holder of a lease another instance was granted while this one asked.
async fn held_by(
    tx: &mut sqlx::AnyConnection,
    session_id: &str,
    now_ms: i64,
) -> Result<LeaseAcquire, StoreError> {
    let (owner, expires_at_ms): (String, i64) =
        sqlx::query_as("SELECT owner, expires_at_ms FROM session_leases WHERE session_id = $1")
            .bind(session_id)
            .fetch_one(&mut *tx)
            .await
            .map_err(StoreError::sql("read lease"))?;
    Ok(LeaseAcquire::HeldBy {
        owner,
        expires_in_ms: (expires_at_ms - now_ms).max(0),
    })
}

/// Sessions per statement that names each: two values each, far below
/// SQLite's 32766 and PostgreSQL's 65535.
const LEASES_PER_STATEMENT: usize = 1024;

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::super::fixtures::{
        episode_end, episode_start, on_both_backends, open_with_running_episode, state_rows,
        step_row, url_of, utterance_row, TestBackend,
    };
    use super::super::{EpisodeStatus, StateTableChange};
    use super::*;

    const TTL_MS: i64 = 6_000;
    const STEP_S: f64 = 0.25;

    fn granted_epoch(answer: LeaseAcquire) -> i64 {
        match answer {
            LeaseAcquire::Granted { epoch, .. } => epoch,
            other => panic!("expected a grant, got {other:?}"),
        }
    }

    async fn a_live_lease_is_not_granted_to_another_and_an_expired_one_is(backend: TestBackend) {
        let (_database, store) = open_with_running_episode(backend).await;
        let first = store
            .acquire_lease("s1", "http://a", 1_000, TTL_MS, STEP_S)
            .await
            .unwrap();
        assert_eq!(
            first,
            LeaseAcquire::Granted {
                epoch: 1,
                took_over_from: None,
                interrupted: 0
            }
        );
        // B asks while A's lease lives: told who holds it and for how long.
        let refused = store
            .acquire_lease("s1", "http://b", 3_000, TTL_MS, STEP_S)
            .await
            .unwrap();
        assert_eq!(
            refused,
            LeaseAcquire::HeldBy {
                owner: "http://a".into(),
                expires_in_ms: 4_000
            }
        );
        // Once it expired, B takes it: a new epoch, episode 1 interrupted.
        let taken = store
            .acquire_lease("s1", "http://b", 7_001, TTL_MS, STEP_S)
            .await
            .unwrap();
        assert_eq!(
            taken,
            LeaseAcquire::Granted {
                epoch: 2,
                took_over_from: Some("http://a".into()),
                interrupted: 1
            }
        );
        assert_eq!(
            store.episodes("s1").await.unwrap()[0].status,
            EpisodeStatus::Interrupted
        );
        // A renews too late: nothing of it is renewed.
        let renewed = store
            .renew_leases("http://a", &[("s1".into(), 1)], 20_000)
            .await
            .unwrap();
        assert!(renewed.is_empty());
        let renewed = store
            .renew_leases("http://b", &[("s1".into(), 2)], 20_000)
            .await
            .unwrap();
        assert_eq!(renewed, [("s1".to_owned(), None)]);
        // A asks for it (requests reach A): B's next renewal says so, and
        // A's next grant clears it.
        store.want_lease("s1", "http://a").await.unwrap();
        let renewed = store
            .renew_leases("http://b", &[("s1".into(), 2)], 20_000)
            .await
            .unwrap();
        assert_eq!(renewed, [("s1".to_owned(), Some("http://a".to_owned()))]);
        assert_eq!(
            store.lease("s1").await.unwrap(),
            Some(("http://b".into(), 2, 20_000))
        );
        // Every grant is on record, one owner an epoch.
        let grants: Vec<(i64, String)> = sqlx::query_as(
            "SELECT epoch, owner FROM session_lease_grants WHERE session_id = $1 ORDER BY epoch",
        )
        .bind("s1")
        .fetch_all(&store.pool)
        .await
        .unwrap();
        assert_eq!(grants, [(1, "http://a".into()), (2, "http://b".into())]);
    }

    async fn a_released_lease_is_granted_at_once_with_a_new_epoch(backend: TestBackend) {
        let (_database, store) = open_with_running_episode(backend).await;
        let epoch = granted_epoch(
            store
                .acquire_lease("s1", "http://a", 1_000, TTL_MS, STEP_S)
                .await
                .unwrap(),
        );
        store.release_lease("s1", "http://a", epoch).await.unwrap();
        let again = store
            .acquire_lease("s1", "http://b", 1_001, TTL_MS, STEP_S)
            .await
            .unwrap();
        assert_eq!(granted_epoch(again), 2);
    }

    async fn an_instance_that_lost_its_lease_writes_nothing_more(backend: TestBackend) {
        let (database, store) = open_with_running_episode(backend).await;
        let now = crate::service::clock::unix_ms_now() as i64;
        let held_by_a = Arc::new(HeldLeases::default());
        let epoch_a = granted_epoch(
            store
                .acquire_lease("s1", "http://a", now, TTL_MS, STEP_S)
                .await
                .unwrap(),
        );
        held_by_a.insert("s1", epoch_a);
        let a = store.fenced_by(held_by_a.clone());
        a.append_steps(&[step_row("s1", 1, 0)]).await.unwrap();
        // B takes over after A's lease expired (A paused, or cut off).
        let b_store = Store::open(&url_of(&database)).await.unwrap();
        let held_by_b = Arc::new(HeldLeases::default());
        let epoch_b = granted_epoch(
            b_store
                .acquire_lease("s1", "http://b", now + TTL_MS + 1, TTL_MS, STEP_S)
                .await
                .unwrap(),
        );
        held_by_b.insert("s1", epoch_b);
        let b = b_store.fenced_by(held_by_b);
        // Everything A still tries is refused or dropped.
        a.append_steps(&[step_row("s1", 1, 1)]).await.unwrap();
        assert_eq!(store.steps("s1", 1).await.unwrap().len(), 1);
        let refused = a
            .finish_episode(
                &episode_end("s1", 1),
                &[],
                &StateTableChange::whole(state_rows("s1", 2, 1.0)),
            )
            .await
            .unwrap_err();
        assert!(matches!(refused, StoreError::LeaseLost { .. }), "{refused}");
        let refused = a.start_episode(&episode_start("s1", 2)).await.unwrap_err();
        assert!(matches!(refused, StoreError::LeaseLost { .. }), "{refused}");
        let refused = a
            .insert_utterance(&utterance_row("s1", None, "hello"))
            .await
            .unwrap_err();
        assert!(matches!(refused, StoreError::LeaseLost { .. }), "{refused}");
        assert!(store.states("s1").await.unwrap().is_empty());
        // B goes on from what was committed: episode 1 interrupted at one step.
        let episodes = store.episodes("s1").await.unwrap();
        assert_eq!(episodes.len(), 1);
        assert_eq!(episodes[0].status, EpisodeStatus::Interrupted);
        assert_eq!(episodes[0].end.as_ref().map(|end| end.steps), Some(1));
        b.start_episode(&episode_start("s1", 2)).await.unwrap();
        b.append_steps(&[step_row("s1", 2, 0)]).await.unwrap();
        assert_eq!(store.steps("s1", 2).await.unwrap().len(), 1);
        let lease_epochs: Vec<Option<i64>> =
            sqlx::query_scalar("SELECT lease_epoch FROM episodes ORDER BY number")
                .fetch_all(&store.pool)
                .await
                .unwrap();
        assert_eq!(lease_epochs, [None, Some(epoch_b)]);
    }

    async fn a_store_without_a_fence_writes_as_before(backend: TestBackend) {
        // The store's other tests run unfenced; this one says so.
        let (_database, store) = open_with_running_episode(backend).await;
        assert!(store.fence.is_none());
        store.append_steps(&[step_row("s1", 1, 0)]).await.unwrap();
        assert_eq!(store.steps("s1", 1).await.unwrap().len(), 1);
    }

    async fn start_up_gives_up_the_leases_of_its_own_url(backend: TestBackend) {
        let (_database, store) = open_with_running_episode(backend).await;
        let far = crate::service::clock::unix_ms_now() as i64 + 60_000;
        granted_epoch(
            store
                .acquire_lease("s1", "http://a", far, TTL_MS, STEP_S)
                .await
                .unwrap(),
        );
        // Another URL gives up nothing on PostgreSQL; SQLite serves one
        // instance and gives up every lease.
        let released = store.release_leases_at_start("http://other").await.unwrap();
        assert_eq!(released, u64::from(backend == TestBackend::Sqlite));
        assert_eq!(store.release_leases_at_start("http://a").await.unwrap(), 1);
        assert_eq!(
            store.lease("s1").await.unwrap().map(|lease| lease.2),
            Some(0)
        );
    }

    on_both_backends!(
        a_live_lease_is_not_granted_to_another_and_an_expired_one_is,
        a_released_lease_is_granted_at_once_with_a_new_epoch,
        an_instance_that_lost_its_lease_writes_nothing_more,
        a_store_without_a_fence_writes_as_before,
        start_up_gives_up_the_leases_of_its_own_url,
    );
}
