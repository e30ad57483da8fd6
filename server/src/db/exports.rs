//! Export jobs: one row per export, from `running` to `done` or `failed`.

use super::{BeginWrite, Json, Store, StoreError, with_pool};
use serde::Serialize;
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// An export as stored.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema, sqlx::FromRow)]
pub struct ExportRow {
    /// Export id.
    pub id: i64,
    /// Project.
    pub project_id: i64,
    /// Who started it (null for the command line or a deleted user).
    pub created_by: Option<i64>,
    /// When, unix ms.
    pub created_ms: i64,
    /// `lerobot`, `hdf5` or `jsonl`.
    pub format: String,
    /// The options as checked (`ExportOptions`).
    #[serde(skip)]
    pub options: Json<serde_json::Value>,
    /// Running, done or failed.
    pub state: crate::domain::status::ExportState,
    /// Episodes written so far.
    pub done_episodes: i64,
    /// Episodes to write.
    pub total_episodes: i64,
    /// Episodes exported (once done).
    pub exported: i64,
    /// Excluded episodes by reason code.
    #[serde(skip)]
    pub excluded: Json<BTreeMap<String, i64>>,
    /// Why it failed.
    pub error: Option<String>,
    /// Size of the data files, bytes (once done).
    pub bytes: Option<i64>,
    /// When it finished, unix ms.
    pub finished_ms: Option<i64>,
}

const COLUMNS: &str = "id, project_id, created_by, created_ms, format, options, state, done_episodes, \
     total_episodes, exported, excluded, error, bytes, finished_ms";

impl Store {
    /// Records a new running export; returns its id.
    pub async fn create_export(
        &self,
        project_id: i64,
        by: Option<i64>,
        format: &str,
        options: &str,
        now_ms: i64,
    ) -> Result<i64, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_scalar(
                "insert into exports (project_id, created_by, created_ms, format, options) values ($1, $2, $3, $4, $5) \
                 returning id",
            )
            .bind(project_id)
            .bind(by)
            .bind(now_ms)
            .bind(format)
            .bind(options)
            .fetch_one(pool)
            .await?
        }))
    }

    /// Progress of a running export.
    pub async fn export_progress(&self, id: i64, done: i64, total: i64) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            sqlx::query(
                "update exports set done_episodes = $2, total_episodes = $3 where id = $1 and state = 'running'",
            )
            .bind(id)
            .bind(done)
            .bind(total)
            .execute(pool)
            .await?;
        });
        Ok(())
    }

    /// Marks a running export done, with the episodes it included (the episode browser's
    /// "exported"), in one transaction. `Conflict` when it is no longer running (a restart
    /// marked it failed meanwhile).
    pub async fn finish_export(
        &self,
        id: i64,
        episode_ids: &[i64],
        excluded: &str,
        bytes: i64,
        now_ms: i64,
    ) -> Result<(), StoreError> {
        let exported = i64::try_from(episode_ids.len()).unwrap_or(i64::MAX);
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            let n = sqlx::query(
                "update exports set state = 'done', done_episodes = $2, total_episodes = $2, exported = $2, \
                 excluded = $3, bytes = $4, finished_ms = $5 where id = $1 and state = 'running'",
            )
            .bind(id)
            .bind(exported)
            .bind(excluded)
            .bind(bytes)
            .bind(now_ms)
            .execute(&mut *tx)
            .await?
            .rows_affected();
            if n == 0 {
                return Err(StoreError::Conflict(format!("export {id} is no longer running")));
            }
            for &episode in episode_ids {
                sqlx::query("insert into export_episodes (export_id, episode_id) values ($1, $2)")
                    .bind(id)
                    .bind(episode)
                    .execute(&mut *tx)
                    .await?;
            }
            tx.commit().await?;
        });
        Ok(())
    }

    /// Marks a running export failed with its reason.
    pub async fn fail_export(&self, id: i64, reason: &str, now_ms: i64) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            sqlx::query(
                "update exports set state = 'failed', error = $2, finished_ms = $3 where id = $1 and state = 'running'",
            )
            .bind(id)
            .bind(reason)
            .bind(now_ms)
            .execute(pool)
            .await?;
        });
        Ok(())
    }

    /// At start-up: marks every running export failed (the process that ran it is gone) and
    /// returns their ids, whose folders the caller removes.
    pub async fn fail_running_exports(&self, reason: &str, now_ms: i64) -> Result<Vec<i64>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_scalar(
                "update exports set state = 'failed', error = $1, finished_ms = $2 where state = 'running' returning id",
            )
            .bind(reason)
            .bind(now_ms)
            .fetch_all(pool)
            .await?
        }))
    }

    /// One export.
    pub async fn export(&self, id: i64) -> Result<ExportRow, StoreError> {
        let sql = format!("select {COLUMNS} from exports where id = $1");
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(id).fetch_one(pool).await?))
    }

    /// A project's exports, newest first.
    pub async fn project_exports(&self, project_id: i64) -> Result<Vec<ExportRow>, StoreError> {
        let sql = format!("select {COLUMNS} from exports where project_id = $1 order by id desc");
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(project_id).fetch_all(pool).await?))
    }
}
