//! The `worlds` table: the worlds people uploaded.

use sqlx::any::AnyRow;
use sqlx::Row;

use super::rows::{WorldDelete, WorldInsert, WorldRow, WorldSourceRow};
use super::{query_with_missing_reals, Backend, Store, StoreError};

/// Every column of `worlds`, in the order `world_from_row` reads them.
const WORLD_COLUMNS: &str = "name, content_sha256, description, floorplan_png, size_w_m, size_h_m, \
     start_x_m, start_y_m, start_heading_deg, goal_x_m, goal_y_m, goal_radius_m, world_toml, created_at";

impl Store {
    /// Stores an uploaded world unless its name is taken. The same name with
    /// the same content is not an error: the upload was repeated. One
    /// transaction, so two uploads of one name cannot both store theirs.
    pub async fn insert_world(&self, row: &WorldRow) -> Result<WorldInsert, StoreError> {
        let context = "insert world";
        let mut tx = self.begin_write(context).await?;
        let outcome = insert_world_in(&mut tx, self.backend(), row)
            .await
            .map_err(StoreError::sql(context))?;
        // Anything but an insert wrote nothing; dropping `tx` rolls it back.
        if outcome == WorldInsert::Inserted {
            tx.commit().await.map_err(StoreError::sql(context))?;
        }
        Ok(outcome)
    }

    /// Every uploaded world, by name.
    pub async fn worlds(&self) -> Result<Vec<WorldRow>, StoreError> {
        let rows = sqlx::query(&format!("SELECT {WORLD_COLUMNS} FROM worlds ORDER BY name"))
            .fetch_all(&self.pool)
            .await
            .map_err(StoreError::sql("list worlds"))?;
        rows.iter()
            .map(world_from_row)
            .collect::<Result<_, _>>()
            .map_err(StoreError::sql("read world"))
    }

    /// Deletes an uploaded world unless a session uses it, checked and done
    /// in one transaction.
    pub async fn delete_world(&self, name: &str) -> Result<WorldDelete, StoreError> {
        let context = "delete world";
        let mut tx = self.begin_write(context).await?;
        let outcome = delete_world_in(&mut tx, name)
            .await
            .map_err(StoreError::sql(context))?;
        if outcome == WorldDelete::Deleted {
            tx.commit().await.map_err(StoreError::sql(context))?;
        }
        Ok(outcome)
    }
}

async fn insert_world_in(
    connection: &mut sqlx::AnyConnection,
    backend: Backend,
    row: &WorldRow,
) -> Result<WorldInsert, sqlx::Error> {
    let stored: Option<String> =
        sqlx::query_scalar("SELECT content_sha256 FROM worlds WHERE name = $1")
            .bind(&row.name)
            .fetch_optional(&mut *connection)
            .await?;
    match stored {
        Some(sha256) if sha256 == row.content_sha256 => return Ok(WorldInsert::AlreadyStored),
        Some(_) => return Ok(WorldInsert::NameTaken),
        None => {}
    }
    let statement = format!(
        "INSERT INTO worlds ({WORLD_COLUMNS}) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14)"
    );
    let query = query_with_missing_reals(backend, &statement)
        .bind(&row.name)
        .bind(&row.content_sha256)
        .bind(&row.description);
    let query = match &row.source {
        WorldSourceRow::Floorplan {
            png,
            size_m,
            start,
            goal,
        } => query
            .bind(png)
            .bind(size_m[0])
            .bind(size_m[1])
            .bind(start[0])
            .bind(start[1])
            .bind(start[2])
            .bind(goal[0])
            .bind(goal[1])
            .bind(goal[2])
            .bind(None::<String>),
        WorldSourceRow::Toml(text) => query
            .bind(None::<Vec<u8>>)
            .bind(None::<f64>)
            .bind(None::<f64>)
            .bind(None::<f64>)
            .bind(None::<f64>)
            .bind(None::<f64>)
            .bind(None::<f64>)
            .bind(None::<f64>)
            .bind(None::<f64>)
            .bind(text),
    };
    query
        .bind(&row.created_at)
        .execute(&mut *connection)
        .await?;
    Ok(WorldInsert::Inserted)
}

async fn delete_world_in(
    connection: &mut sqlx::AnyConnection,
    name: &str,
) -> Result<WorldDelete, sqlx::Error> {
    let exists: Option<String> = sqlx::query_scalar("SELECT name FROM worlds WHERE name = $1")
        .bind(name)
        .fetch_optional(&mut *connection)
        .await?;
    if exists.is_none() {
        return Ok(WorldDelete::NotFound);
    }
    let users: i64 = sqlx::query_scalar("SELECT count(*) FROM sessions WHERE world = $1")
        .bind(name)
        .fetch_one(&mut *connection)
        .await?;
    if users > 0 {
        return Ok(WorldDelete::InUse(users));
    }
    sqlx::query("DELETE FROM worlds WHERE name = $1")
        .bind(name)
        .execute(&mut *connection)
        .await?;
    Ok(WorldDelete::Deleted)
}

/// Reads a row selected with `WORLD_COLUMNS`.
fn world_from_row(row: &AnyRow) -> Result<WorldRow, sqlx::Error> {
    let toml: Option<String> = row.try_get("world_toml")?;
    let source = match toml {
        Some(text) => WorldSourceRow::Toml(text),
        None => WorldSourceRow::Floorplan {
            png: row.try_get("floorplan_png")?,
            size_m: [row.try_get("size_w_m")?, row.try_get("size_h_m")?],
            start: [
                row.try_get("start_x_m")?,
                row.try_get("start_y_m")?,
                row.try_get("start_heading_deg")?,
            ],
            goal: [
                row.try_get("goal_x_m")?,
                row.try_get("goal_y_m")?,
                row.try_get("goal_radius_m")?,
            ],
        },
    };
    Ok(WorldRow {
        name: row.try_get("name")?,
        content_sha256: row.try_get("content_sha256")?,
        description: row.try_get("description")?,
        source,
        created_at: row.try_get("created_at")?,
    })
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{on_both_backends, open_fresh, session_row, TestBackend};
    use super::*;

    fn floorplan_row(name: &str, sha256: &str) -> WorldRow {
        WorldRow {
            name: name.into(),
            content_sha256: sha256.into(),
            description: "a wing".into(),
            source: WorldSourceRow::Floorplan {
                png: vec![0x89, b'P', b'N', b'G'],
                size_m: [40.0, 20.0],
                start: [-18.0, 0.0, 90.0],
                goal: [18.0, 5.0, 0.5],
            },
            created_at: "2026-12-22T10:00:00Z".into(),
        }
    }

    async fn an_uploaded_world_reads_back_as_it_was_stored_and_a_repeat_changes_nothing(
        backend: TestBackend,
    ) {
        let (_dir, store) = open_fresh(backend).await;
        let wing = floorplan_row("wing", "aa");
        let file = WorldRow {
            name: "lab".into(),
            source: WorldSourceRow::Toml("name = \"lab\"".into()),
            ..floorplan_row("lab", "bb")
        };
        assert_eq!(
            store.insert_world(&wing).await.unwrap(),
            WorldInsert::Inserted
        );
        assert_eq!(
            store.insert_world(&file).await.unwrap(),
            WorldInsert::Inserted
        );
        assert_eq!(
            store.insert_world(&wing).await.unwrap(),
            WorldInsert::AlreadyStored
        );
        assert_eq!(
            store
                .insert_world(&floorplan_row("wing", "cc"))
                .await
                .unwrap(),
            WorldInsert::NameTaken
        );
        assert_eq!(store.worlds().await.unwrap(), vec![file, wing]);
    }

    async fn a_world_a_session_uses_is_not_deleted(backend: TestBackend) {
        let (_dir, store) = open_fresh(backend).await;
        store
            .insert_world(&floorplan_row("wing", "aa"))
            .await
            .unwrap();
        let mut session = session_row("s1");
        session.world = "wing".into();
        store.insert_session(&session).await.unwrap();
        assert_eq!(
            store.delete_world("wing").await.unwrap(),
            WorldDelete::InUse(1)
        );
        assert_eq!(store.worlds().await.unwrap().len(), 1);
        assert_eq!(
            store.delete_world("hall").await.unwrap(),
            WorldDelete::NotFound
        );
        store
            .insert_world(&floorplan_row("hall", "bb"))
            .await
            .unwrap();
        assert_eq!(
            store.delete_world("hall").await.unwrap(),
            WorldDelete::Deleted
        );
        assert_eq!(store.worlds().await.unwrap().len(), 1);
    }

    on_both_backends!(
        an_uploaded_world_reads_back_as_it_was_stored_and_a_repeat_changes_nothing,
        a_world_a_session_uses_is_not_deleted,
    );
}
