//! The reconciliation queue.

use super::{Json, Store, StoreError, with_pool};
use crate::domain::reconcile::Reason;
use serde::Serialize;
use utoipa::ToSchema;

/// A reconciliation item as stored.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema, sqlx::FromRow)]
pub struct Reconciliation {
    pub id: i64,
    pub project_id: i64,
    pub episode_id: i64,
    /// Why.
    #[serde(skip)]
    pub reasons: Json<Vec<Reason>>,
    /// Open or resolved.
    pub status: crate::domain::status::ItemStatus,
    /// The final record, once resolved (as stored: the API shows it unchanged).
    #[serde(skip)]
    pub final_record: Option<Json<serde_json::Value>>,
    /// Why the reviewer decided so.
    pub rationale: Option<String>,
    /// Who decided.
    pub resolved_by: Option<i64>,
    /// When, unix ms.
    pub resolved_ms: Option<i64>,
    /// When the item was opened, unix ms.
    pub created_ms: i64,
}

/// A submitted annotation of an episode, as the reviewer compares them.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct EpisodeAnnotation {
    /// Annotator.
    pub user_id: i64,
    /// Their login name.
    pub username: String,
    /// The record as stored (the API shows it unchanged).
    pub record: Json<serde_json::Value>,
}

const COLUMNS: &str =
    "id, project_id, episode_id, reasons, status, final_record, rationale, resolved_by, resolved_ms, created_ms";

impl Store {
    /// Opens an item for an episode unless it has one already.
    pub async fn open_reconciliation(
        &self,
        project_id: i64,
        episode_id: i64,
        reasons: &str,
        now_ms: i64,
    ) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            sqlx::query(
                "insert into reconciliations (project_id, episode_id, reasons, created_ms) values ($1, $2, $3, $4) \
                 on conflict (episode_id) do nothing",
            )
            .bind(project_id)
            .bind(episode_id)
            .bind(reasons)
            .bind(now_ms)
            .execute(pool)
            .await?;
        });
        Ok(())
    }

    /// The episodes of a batch that have an item (open or resolved): a sync opens items only
    /// for the others, so re-measuring after every submit costs one read when nothing changed.
    pub async fn reconciliation_episodes(&self, batch_id: i64) -> Result<Vec<i64>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_scalar(
                "select r.episode_id from reconciliations r join episodes e on e.id = r.episode_id where e.batch_id = $1",
            )
            .bind(batch_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// The item of one episode of the project, if it has one.
    pub async fn episode_item(&self, project_id: i64, episode_id: i64) -> Result<Option<Reconciliation>, StoreError> {
        let sql = format!("select {COLUMNS} from reconciliations where project_id = $1 and episode_id = $2");
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(project_id).bind(episode_id).fetch_optional(pool).await?))
    }

    /// A project's items, open ones first.
    pub async fn reconciliations(&self, project_id: i64) -> Result<Vec<Reconciliation>, StoreError> {
        let sql = format!("select {COLUMNS} from reconciliations where project_id = $1 order by status, id");
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(project_id).fetch_all(pool).await?))
    }

    /// How many of the project's episodes have at least two submitted annotations (what the
    /// queue can compare).
    pub async fn compared_episodes(&self, project_id: i64) -> Result<i64, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_scalar(
                "select count(*) from (select n.episode_id from annotations n join episodes e on e.id = n.episode_id \
                 where e.project_id = $1 group by n.episode_id having count(*) >= 2) c",
            )
            .bind(project_id)
            .fetch_one(pool)
            .await?
        }))
    }

    /// One item.
    pub async fn reconciliation(&self, id: i64) -> Result<Reconciliation, StoreError> {
        let sql = format!("select {COLUMNS} from reconciliations where id = $1");
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(id).fetch_one(pool).await?))
    }

    /// Resolves an open item with the final record; `Conflict` when it was already resolved.
    pub async fn resolve_reconciliation(
        &self,
        id: i64,
        record: &str,
        rationale: &str,
        by: i64,
        now_ms: i64,
    ) -> Result<Reconciliation, StoreError> {
        let sql = format!(
            "update reconciliations set status = 'resolved', final_record = $1, rationale = $2, resolved_by = $3, resolved_ms = $4 \
             where id = $5 and status = 'open' returning {COLUMNS}"
        );
        let row: Option<Reconciliation> = with_pool!(self, |pool| {
            sqlx::query_as(&sql)
                .bind(record)
                .bind(rationale)
                .bind(by)
                .bind(now_ms)
                .bind(id)
                .fetch_optional(pool)
                .await?
        });
        row.ok_or_else(|| StoreError::Conflict(format!("reconciliation {id} is already resolved")))
    }

    /// The submitted annotations of an episode, by slot.
    pub async fn episode_annotations(&self, episode_id: i64) -> Result<Vec<EpisodeAnnotation>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select n.user_id, u.username, n.record from annotations n join assignments a on a.id = n.assignment_id \
                 join users u on u.id = n.user_id where n.episode_id = $1 order by a.slot",
            )
            .bind(episode_id)
            .fetch_all(pool)
            .await?
        }))
    }
}
