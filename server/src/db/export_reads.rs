//! What an export reads about one batch to decide each episode's final label: the accepted
//! annotations with their annotator and active time, the reconciliation items, the tier-1
//! routes with the pre-label they were decided on. One batch at a time, so an export's memory
//! is bounded by its largest batch, not by the project.

use super::{Store, StoreError, with_pool};

/// An accepted annotation as an export reads it.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct LabelRow {
    /// Episode.
    pub episode_id: i64,
    /// Annotator's login name.
    pub username: String,
    /// Overlap slot.
    pub slot: i64,
    /// The record, JSON.
    pub record: String,
    /// Protocol version it was made under.
    pub protocol_version: Option<i64>,
    /// Active annotation time of its assignment, ms.
    pub active_ms: i64,
}

/// A reconciliation item as an export reads it.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct ItemRow {
    /// Episode.
    pub episode_id: i64,
    /// `open` or `resolved`.
    pub status: String,
    /// The reviewer's record, JSON, once resolved.
    pub final_record: Option<String>,
    /// The reviewer's login name.
    pub resolver: Option<String>,
}

/// A tier-1 route with the pre-label it was decided on.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct RouteRow {
    /// Episode.
    pub episode_id: i64,
    /// `auto_accepted`, `spot_check` or `escalated`.
    pub route: String,
    /// Spot-checks: `agreed`, `disagreed` or null.
    pub outcome: Option<String>,
    /// The pre-label's success call.
    pub success: bool,
    /// Its confidence.
    pub confidence: f64,
    /// The protocol version of the decision.
    pub protocol_version: i64,
    /// The pre-label's instruction, segments and events (JSON), if it is still stored.
    pub extra: Option<String>,
}

impl Store {
    /// A batch's episode ids, in id order (the export order within a batch).
    pub async fn batch_episode_ids(&self, batch_id: i64) -> Result<Vec<i64>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_scalar("select id from episodes where batch_id = $1 order by id")
                .bind(batch_id)
                .fetch_all(pool)
                .await?
        }))
    }

    /// A batch's accepted annotations by episode and slot.
    pub async fn batch_labels(&self, batch_id: i64) -> Result<Vec<LabelRow>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select n.episode_id, u.username, a.slot, n.record, n.protocol_version, \
                 coalesce(v.active_ms, 0) as active_ms from annotations n \
                 join assignments a on a.id = n.assignment_id join users u on u.id = n.user_id \
                 join episodes e on e.id = n.episode_id left join assignment_views v on v.assignment_id = a.id \
                 where e.batch_id = $1 order by n.episode_id, a.slot",
            )
            .bind(batch_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// A batch's reconciliation items.
    pub async fn batch_items(&self, batch_id: i64) -> Result<Vec<ItemRow>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select r.episode_id, r.status, r.final_record, u.username as resolver from reconciliations r \
                 join episodes e on e.id = r.episode_id left join users u on u.id = r.resolved_by \
                 where e.batch_id = $1 order by r.episode_id",
            )
            .bind(batch_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// A batch's tier-1 routes.
    pub async fn batch_routes(&self, batch_id: i64) -> Result<Vec<RouteRow>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select r.episode_id, r.route, r.outcome, r.success, r.confidence, r.protocol_version, p.extra \
                 from episode_routes r join episodes e on e.id = r.episode_id \
                 left join prelabels p on p.episode_id = r.episode_id and p.source = r.source \
                 where e.batch_id = $1 order by r.episode_id",
            )
            .bind(batch_id)
            .fetch_all(pool)
            .await?
        }))
    }
}
