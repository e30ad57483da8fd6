//! Submitted annotations and submits as agreement and the dashboard read them: per project or
//! batch, with their slot, protocol version and time; the submits with their gate verdicts;
//! queue sizes.

use super::{Json, Store, StoreError, with_pool};
use crate::domain::annotation::Record;
use crate::domain::gates::Gate;

/// One submitted annotation, as agreement sees it.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct BatchAnnotation {
    pub batch_id: i64,
    /// Batch name.
    pub batch: String,
    pub episode_id: i64,
    /// The episode's reference-camera frames.
    pub frame_count: i64,
    /// Annotator.
    pub user_id: i64,
    /// The assignment's overlap slot.
    pub slot: i64,
    /// The annotation's id (part of its batch's [`crate::state::Fingerprint`]).
    pub annotation_id: i64,
    /// The record.
    pub record: Json<Record>,
    /// The protocol version it was made under.
    pub protocol_version: Option<i64>,
    /// When it was submitted, unix ms.
    pub created_ms: i64,
}

/// The modulus of the creation times in a [`Fingerprint`] (the query spells it out).
pub const CREATED_MODULUS: i64 = 1_000_000_007;

/// What identifies a batch's set of annotations: how many, and the sum and largest of their
/// ids and of their creation times.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Fingerprint {
    /// Annotations.
    pub count: i64,
    /// Sum of their ids.
    pub id_sum: i64,
    /// Largest id.
    pub id_max: i64,
    /// Sum of their creation times (unix ms) modulo [`CREATED_MODULUS`], so that the
    /// database's sum cannot overflow.
    pub created_sum: i64,
}

impl Fingerprint {
    /// The fingerprint of a batch's rows, as the database computes it for the same rows.
    pub fn of(rows: &[BatchAnnotation]) -> Fingerprint {
        rows.iter().fold(Fingerprint::default(), |f, r| Fingerprint {
            count: f.count + 1,
            id_sum: f.id_sum.wrapping_add(r.annotation_id),
            id_max: f.id_max.max(r.annotation_id),
            created_sum: f.created_sum.wrapping_add(r.created_ms % CREATED_MODULUS),
        })
    }
}

/// An aggregated annotation: batch, episode, frame count, annotator, slot, annotation id,
/// protocol version, time, record (the order of `annotations_of`' element).
type AnnotationElement = (i64, i64, i64, i64, i64, i64, Option<i64>, i64, Record);

const ANNOTATIONS: &str = "select e.batch_id, b.name as batch, e.id as episode_id, e.frame_count, a.user_id, a.slot, \
     n.id as annotation_id, n.record, n.protocol_version, n.created_ms from annotations n join assignments a on a.id = n.assignment_id \
     join episodes e on e.id = n.episode_id join batches b on b.id = e.batch_id";

impl Store {
    /// Every submitted annotation of a project, by batch, episode and slot.
    pub async fn project_annotations(&self, project_id: i64) -> Result<Vec<BatchAnnotation>, StoreError> {
        let sql = format!("{ANNOTATIONS} where e.project_id = $1 order by b.name, e.id, a.slot");
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(project_id).fetch_all(pool).await?))
    }

    /// Every submitted annotation of one batch, by episode and slot. Read as one aggregated
    /// row (`db/aggregated.rs`): this runs after every accepted submit and for every batch
    /// of an export.
    pub async fn batch_annotations(&self, batch_id: i64) -> Result<Vec<BatchAnnotation>, StoreError> {
        self.annotations_of(batch_id, "n.batch_id = $1", batch_id).await
    }

    /// Every submitted annotation of one episode of the batch, by slot: what the re-measure
    /// after a submit reloads of the episodes that changed (`workflow/remeasure.rs`).
    pub async fn batch_episode_annotations(
        &self,
        batch_id: i64,
        episode_id: i64,
    ) -> Result<Vec<BatchAnnotation>, StoreError> {
        let mut rows = self.annotations_of(batch_id, "n.episode_id = $1", episode_id).await?;
        rows.retain(|r| r.batch_id == batch_id);
        Ok(rows)
    }

    /// The annotations of batch `batch_id` matching `filter` (`$1 = id`), by episode and slot.
    async fn annotations_of(&self, batch_id: i64, filter: &str, id: i64) -> Result<Vec<BatchAnnotation>, StoreError> {
        let Some(batch): Option<String> = with_pool!(self, |pool| {
            sqlx::query_scalar("select name from batches where id = $1").bind(batch_id).fetch_optional(pool).await?
        }) else {
            return Ok(Vec::new());
        };
        let element = self.json_row(
            &[
                "e.batch_id",
                "e.id",
                "e.frame_count",
                "a.user_id",
                "a.slot",
                "n.id",
                "n.protocol_version",
                "n.created_ms",
            ],
            Some("n.record"),
        );
        let from = format!(
            "from annotations n join assignments a on a.id = n.assignment_id \
             join episodes e on e.id = n.episode_id where {filter}"
        );
        let rows: Vec<AnnotationElement> = self.aggregated(&element, &from, id, "annotations of").await?;
        let mut out: Vec<BatchAnnotation> = rows
            .into_iter()
            .map(
                |(
                    batch_id,
                    episode_id,
                    frame_count,
                    user_id,
                    slot,
                    annotation_id,
                    protocol_version,
                    created_ms,
                    record,
                )| {
                    BatchAnnotation {
                        batch_id,
                        batch: batch.clone(),
                        episode_id,
                        frame_count,
                        user_id,
                        slot,
                        annotation_id,
                        record: Json(record),
                        protocol_version,
                        created_ms,
                    }
                },
            )
            .collect();
        out.sort_unstable_by_key(|a| (a.episode_id, a.slot));
        Ok(out)
    }

    /// The fingerprint of each episode's annotations in one batch (episodes with none are
    /// absent): what tells the re-measure after a submit which episodes' parts to rebuild.
    /// One aggregate over the batch's annotation rows, no record read.
    pub async fn episode_fingerprints(&self, batch_id: i64) -> Result<Vec<(i64, Fingerprint)>, StoreError> {
        let sql = "select n.episode_id as key_id, count(*) as count, cast(coalesce(sum(n.id), 0) as bigint) as id_sum, \
                   coalesce(max(n.id), 0) as id_max, cast(coalesce(sum(n.created_ms % 1000000007), 0) as bigint) as created_sum \
                   from annotations n where n.batch_id = $1 group by n.episode_id";
        self.fingerprints(sql, batch_id).await
    }

    /// The fingerprint of each batch's annotations (batches with none are absent), computed
    /// by the database over the rows [`Store::batch_annotations`] reads (its join with the
    /// assignments drops nothing: every annotation has one, and an annotation's `batch_id` is
    /// its episode's): what decides whether a remembered measurement still holds
    /// (`state/agreement_cache.rs`).
    pub async fn batch_fingerprints(&self, project_id: i64) -> Result<Vec<(i64, Fingerprint)>, StoreError> {
        // One ordered range scan of `annotations_batch` per batch, grouped in index order: a
        // join through the episodes cost an index seek per annotation and a sort of all of
        // them (0.2 s for 100 000 annotations after an export had filled the page cache with
        // records; migration 20261226000040).
        let sql = "select batch_id as key_id, count(*) as count, cast(coalesce(sum(id), 0) as bigint) as id_sum, \
                   coalesce(max(id), 0) as id_max, cast(coalesce(sum(created_ms % 1000000007), 0) as bigint) as created_sum \
                   from annotations where batch_id in (select id from batches where project_id = $1) \
                   group by batch_id";
        self.fingerprints(sql, project_id).await
    }

    /// Per batch of the project with annotations: how many episodes have at least one
    /// (the agreement report's "episodes"), counted by the database over `annotations_batch`.
    pub async fn batch_annotated_episodes(&self, project_id: i64) -> Result<Vec<(i64, i64)>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select batch_id, count(distinct episode_id) from annotations \
                 where batch_id in (select id from batches where project_id = $1) group by batch_id",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// Runs a fingerprint query (`key_id` and the four sums, `$1 = id`): one row per key.
    async fn fingerprints(&self, sql: &str, id: i64) -> Result<Vec<(i64, Fingerprint)>, StoreError> {
        let rows: Vec<FingerprintRow> = with_pool!(self, |pool| sqlx::query_as(sql).bind(id).fetch_all(pool).await?);
        Ok(rows
            .into_iter()
            .map(|r| {
                (
                    r.key_id,
                    Fingerprint { count: r.count, id_sum: r.id_sum, id_max: r.id_max, created_sum: r.created_sum },
                )
            })
            .collect())
    }
}

/// A batch's fingerprint as the database returns it (PostgreSQL's `sum` of `bigint` is
/// `numeric`, hence the casts in the query).
#[derive(sqlx::FromRow)]
struct FingerprintRow {
    /// The batch (or the episode) the rows are of.
    key_id: i64,
    count: i64,
    id_sum: i64,
    id_max: i64,
    created_sum: i64,
}

/// A project's queue sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, sqlx::FromRow)]
pub struct QueueSizes {
    pub episodes: i64,
    /// Assignments in progress.
    pub in_progress: i64,
    /// Assignments submitted.
    pub submitted: i64,
    /// Open reconciliation items.
    pub to_reconcile: i64,
}

/// A submit as the dashboard counts it.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct SubmissionRow {
    /// Annotator.
    pub user_id: i64,
    /// Their name.
    pub username: String,
    /// Accepted or rejected.
    pub status: crate::domain::status::SubmitStatus,
    /// Every gate's verdict.
    pub gates: Json<Vec<Gate>>,
    /// Active time of the assignment so far, ms.
    pub active_ms: Option<i64>,
}

impl Store {
    /// Every submit of a project, with its annotator and the assignment's active time.
    pub async fn project_submissions(&self, project_id: i64) -> Result<Vec<SubmissionRow>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select a.user_id, u.username, s.status, s.gates, v.active_ms from submissions s \
                 join assignments a on a.id = s.assignment_id join users u on u.id = a.user_id \
                 left join assignment_views v on v.assignment_id = a.id where a.project_id = $1 order by s.id",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// A project's queue sizes.
    pub async fn queue_sizes(&self, project_id: i64) -> Result<QueueSizes, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select (select count(*) from episodes where project_id = $1) as episodes, \
                 (select count(*) from assignments where project_id = $1 and status = 'in_progress') as in_progress, \
                 (select count(*) from assignments where project_id = $1 and status = 'submitted') as submitted, \
                 (select count(*) from reconciliations where project_id = $1 and status = 'open') as to_reconcile",
            )
            .bind(project_id)
            .fetch_one(pool)
            .await?
        }))
    }
}
