//! Batches halted by low agreement, and their re-opening.

use super::{Store, StoreError, with_pool};
use serde::Serialize;
use utoipa::ToSchema;

/// A halt of a batch (open while `reopened_ms` is null).
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema, sqlx::FromRow)]
pub struct BatchHold {
    pub id: i64,
    pub batch_id: i64,
    /// Batch name.
    pub batch: String,
    /// When it halted, unix ms.
    pub halted_ms: i64,
    /// The protocol version in force then; a re-open needs a later one.
    pub halted_version: i64,
    /// The agreement figure that halted it.
    pub reason: String,
    /// When a lead re-opened it.
    pub reopened_ms: Option<i64>,
    /// Who.
    pub reopened_by: Option<i64>,
    /// Under which protocol version.
    pub reopened_version: Option<i64>,
    /// Their note.
    pub reopen_note: Option<String>,
}

const COLUMNS: &str = "h.id, h.batch_id, b.name as batch, h.halted_ms, h.halted_version, h.reason, h.reopened_ms, \
     h.reopened_by, h.reopened_version, h.reopen_note";

impl Store {
    /// Halts a batch unless it is halted already; returns whether this call halted it.
    pub async fn halt_batch(&self, batch_id: i64, version: i64, reason: &str, now_ms: i64) -> Result<bool, StoreError> {
        // The partial unique index allows one open hold per batch: a concurrent halt is a no-op.
        let n = with_pool!(self, |pool| {
            sqlx::query(
                "insert into batch_holds (batch_id, halted_ms, halted_version, reason) values ($1, $2, $3, $4) \
                 on conflict do nothing",
            )
            .bind(batch_id)
            .bind(now_ms)
            .bind(version)
            .bind(reason)
            .execute(pool)
            .await?
            .rows_affected()
        });
        Ok(n == 1)
    }

    /// Re-opens a halted batch; `NotFound` when it is not halted.
    pub async fn reopen_batch(
        &self,
        batch_id: i64,
        by: i64,
        version: i64,
        note: &str,
        now_ms: i64,
    ) -> Result<BatchHold, StoreError> {
        let n = with_pool!(self, |pool| {
            sqlx::query(
                "update batch_holds set reopened_ms = $1, reopened_by = $2, reopened_version = $3, reopen_note = $4 \
                 where batch_id = $5 and reopened_ms is null",
            )
            .bind(now_ms)
            .bind(by)
            .bind(version)
            .bind(note)
            .bind(batch_id)
            .execute(pool)
            .await?
            .rows_affected()
        });
        if n == 0 {
            return Err(StoreError::NotFound);
        }
        let sql = format!(
            "select {COLUMNS} from batch_holds h join batches b on b.id = h.batch_id where h.batch_id = $1 \
             order by h.id desc limit 1"
        );
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(batch_id).fetch_one(pool).await?))
    }

    /// Every hold of a project's batches, oldest first.
    pub async fn project_holds(&self, project_id: i64) -> Result<Vec<BatchHold>, StoreError> {
        let sql = format!(
            "select {COLUMNS} from batch_holds h join batches b on b.id = h.batch_id where b.project_id = $1 order by h.id"
        );
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(project_id).fetch_all(pool).await?))
    }

    /// The batch's holds, oldest first.
    pub async fn batch_holds(&self, batch_id: i64) -> Result<Vec<BatchHold>, StoreError> {
        let sql = format!(
            "select {COLUMNS} from batch_holds h join batches b on b.id = h.batch_id where h.batch_id = $1 order by h.id"
        );
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(batch_id).fetch_all(pool).await?))
    }
}
