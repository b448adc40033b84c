//! The `sessions` table: one row per teaching session.

use sqlx::any::AnyRow;
use sqlx::Row;

use super::{SessionRow, Store, StoreError};

/// Every column of `sessions`, in the order `session_from_row` reads them.
const SESSION_COLUMNS: &str = "id, token_sha256, world, language, params_json, n_beams, created_at";

impl Store {
    /// Stores a new session. Fails if its id is taken.
    pub async fn insert_session(&self, row: &SessionRow) -> Result<(), StoreError> {
        sqlx::query(
            "INSERT INTO sessions (id, token_sha256, world, language, params_json, n_beams, created_at) \
             VALUES ($1, $2, $3, $4, $5, $6, $7)",
        )
        .bind(&row.id)
        .bind(&row.token_sha256)
        .bind(&row.world)
        .bind(&row.language)
        .bind(&row.params_json)
        .bind(row.n_beams)
        .bind(&row.created_at)
        .execute(&self.pool)
        .await
        .map_err(StoreError::sql("insert session"))?;
        Ok(())
    }

    /// Every session, oldest first.
    pub async fn sessions(&self) -> Result<Vec<SessionRow>, StoreError> {
        let rows = sqlx::query(&format!(
            "SELECT {SESSION_COLUMNS} FROM sessions ORDER BY created_at, id"
        ))
        .fetch_all(&self.pool)
        .await
        .map_err(StoreError::sql("list sessions"))?;
        rows.iter()
            .map(session_from_row)
            .collect::<Result<_, _>>()
            .map_err(StoreError::sql("read session"))
    }

    /// The session `id`, if there is one.
    pub async fn session(&self, id: &str) -> Result<Option<SessionRow>, StoreError> {
        let row = sqlx::query(&format!(
            "SELECT {SESSION_COLUMNS} FROM sessions WHERE id = $1"
        ))
        .bind(id)
        .fetch_optional(&self.pool)
        .await
        .map_err(StoreError::sql("find session"))?;
        row.as_ref()
            .map(session_from_row)
            .transpose()
            .map_err(StoreError::sql("read session"))
    }
}

/// Reads a row selected with `SESSION_COLUMNS`.
fn session_from_row(row: &AnyRow) -> Result<SessionRow, sqlx::Error> {
    Ok(SessionRow {
        id: row.try_get("id")?,
        token_sha256: row.try_get("token_sha256")?,
        world: row.try_get("world")?,
        language: row.try_get("language")?,
        params_json: row.try_get("params_json")?,
        n_beams: row.try_get("n_beams")?,
        created_at: row.try_get("created_at")?,
    })
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{on_both_backends, open_fresh, session_row, TestBackend};
    use super::*;

    async fn a_session_reads_back_as_it_was_stored(backend: TestBackend) {
        let (_dir, store) = open_fresh(backend).await;
        let row = session_row("s1");
        store.insert_session(&row).await.unwrap();
        assert_eq!(store.session("s1").await.unwrap(), Some(row));
    }

    async fn an_unknown_session_is_none(backend: TestBackend) {
        let (_dir, store) = open_fresh(backend).await;
        assert_eq!(store.session("nobody").await.unwrap(), None);
    }

    async fn sessions_are_listed_oldest_first(backend: TestBackend) {
        let (_dir, store) = open_fresh(backend).await;
        let mut late = session_row("a-late");
        late.created_at = "2026-12-15T09:00:00Z".to_owned();
        let mut early = session_row("z-early");
        early.created_at = "2026-12-13T09:00:00Z".to_owned();
        store.insert_session(&late).await.unwrap();
        store.insert_session(&early).await.unwrap();
        assert_eq!(store.sessions().await.unwrap(), vec![early, late]);
    }

    async fn rejects_a_second_session_with_the_same_id(backend: TestBackend) {
        let (_dir, store) = open_fresh(backend).await;
        store.insert_session(&session_row("s1")).await.unwrap();
        let error = store.insert_session(&session_row("s1")).await.unwrap_err();
        assert!(matches!(
            error,
            StoreError::Sql {
                operation: "insert session",
                ..
            }
        ));
    }

    on_both_backends!(
        a_session_reads_back_as_it_was_stored,
        an_unknown_session_is_none,
        sessions_are_listed_oldest_first,
        rejects_a_second_session_with_the_same_id,
    );
}
