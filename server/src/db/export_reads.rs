//! What an export reads about one batch to decide each episode's final label: the accepted
//! annotations with their annotator and active time, the reconciliation items, the tier-1
//! routes with the pre-label they were decided on. One batch at a time, so an export's memory
//! is bounded by its largest batch, not by the project.

use super::{Json, Store, StoreError, with_pool};
use crate::domain::annotation::Record;
use crate::domain::prelabel::PrelabelExtra;
use crate::domain::status::{ItemStatus, SpotCheckOutcome};
use crate::domain::tier1::Route;

/// An accepted annotation as an export reads it.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct LabelRow {
    /// Episode.
    pub episode_id: i64,
    /// Annotator's login name.
    pub username: String,
    /// Overlap slot.
    pub slot: i64,
    /// The record.
    pub record: Json<Record>,
    /// Protocol version it was made under.
    pub protocol_version: Option<i64>,
    /// Active annotation time of its assignment, ms.
    pub active_ms: i64,
}

/// An aggregated label row: episode, annotator's name, slot, protocol version, active ms, record.
type LabelElement = (i64, String, i64, Option<i64>, i64, Record);

/// A reconciliation item as an export reads it.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct ItemRow {
    /// Episode.
    pub episode_id: i64,
    /// Open or resolved.
    pub status: ItemStatus,
    /// The reviewer's record, once resolved.
    pub final_record: Option<Json<Record>>,
    /// The reviewer's login name.
    pub resolver: Option<String>,
}

/// A tier-1 route with the pre-label it was decided on.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct RouteRow {
    /// Episode.
    pub episode_id: i64,
    /// Where tier 1 sent the episode.
    pub route: Route,
    /// Spot-checks: the human's verdict, null while pending.
    pub outcome: Option<SpotCheckOutcome>,
    /// The pre-label's success call.
    pub success: bool,
    /// Its confidence.
    pub confidence: f64,
    /// The protocol version of the decision.
    pub protocol_version: i64,
    /// The pre-label's instruction, segments and events, if it is still stored.
    pub extra: Option<Json<PrelabelExtra>>,
}

/// What a batch's readiness counts besides agreement.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, sqlx::FromRow)]
pub struct BatchCounts {
    /// Batch.
    pub batch_id: i64,
    /// Its reconciliation items still open.
    pub open_items: i64,
    /// Its episodes tier 1 decided (accepted automatically or spot-checked, not escalated).
    pub tier1_routed: i64,
}

impl Store {
    /// Every batch of a project with its open items and tier-1 decisions, in one read.
    pub async fn batch_counts(&self, project_id: i64) -> Result<Vec<BatchCounts>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select b.id as batch_id, \
                 (select count(*) from reconciliations r join episodes e on e.id = r.episode_id \
                  where e.batch_id = b.id and r.status = 'open') as open_items, \
                 (select count(*) from episode_routes t join episodes e on e.id = t.episode_id \
                  where e.batch_id = b.id and t.route <> 'escalated') as tier1_routed \
                 from batches b where b.project_id = $1 order by b.id",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }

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
        // The annotator's name comes with the row (a primary-key look-up): a separate read of
        // the batch's distinct annotators cost a fifth of the label read.
        let element = self.json_row(
            &["n.episode_id", "u.username", "a.slot", "n.protocol_version", "coalesce(v.active_ms, 0)"],
            Some("n.record"),
        );
        // Selected by the annotation's own batch (`annotations_batch`): through the episodes
        // it cost one more look-up per annotation, a quarter of the read.
        let from = "from annotations n join assignments a on a.id = n.assignment_id \
                    join users u on u.id = n.user_id \
                    left join assignment_views v on v.assignment_id = a.id where n.batch_id = $1";
        let rows: Vec<LabelElement> = self.aggregated(&element, from, batch_id, "labels of batch").await?;
        let mut out: Vec<LabelRow> = rows
            .into_iter()
            .map(|(episode_id, username, slot, protocol_version, active_ms, record)| LabelRow {
                episode_id,
                username,
                slot,
                record: Json(record),
                protocol_version,
                active_ms,
            })
            .collect();
        out.sort_unstable_by_key(|l| (l.episode_id, l.slot));
        Ok(out)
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
