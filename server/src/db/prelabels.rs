//! Automated pre-labels.

use super::{BeginWrite, Store, StoreError, with_pool};

/// One pre-label to store.
pub struct NewPrelabel<'a> {
    pub episode_id: i64,
    pub success: bool,
    /// Confidence, 0–1.
    pub confidence: f64,
    /// Instruction, segments, events (JSON object).
    pub extra: &'a str,
}

/// An episode's most confident pre-label.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow)]
pub struct BestPrelabel {
    /// Its success call.
    pub success: bool,
    /// Its confidence, 0–1.
    pub confidence: f64,
    /// The automation that made it.
    pub source: String,
}

/// Keeps `episodes.prelabel_confidence` (the lowest confidence of the episode's pre-labels,
/// null without any; the uncertainty-ordered queue sorts by it) in step with a write of the
/// episode's pre-labels: run in the same transaction, after it, with `$1` the episode.
pub(crate) const CONFIDENCE_SQL: &str = "update episodes set prelabel_confidence = \
     (select min(p.confidence) from prelabels p where p.episode_id = $1) where id = $1";

impl Store {
    /// Stores (or replaces, per episode and source) pre-labels, in one transaction, with each
    /// episode's lowest pre-label confidence.
    pub async fn upsert_prelabels(
        &self,
        project_id: i64,
        source: &str,
        labels: &[NewPrelabel<'_>],
        now_ms: i64,
    ) -> Result<usize, StoreError> {
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            for l in labels {
                sqlx::query(
                    "insert into prelabels (project_id, episode_id, source, success, confidence, extra, created_ms) \
                     values ($1, $2, $3, $4, $5, $6, $7) on conflict (episode_id, source) do update set \
                     success = excluded.success, confidence = excluded.confidence, extra = excluded.extra, created_ms = excluded.created_ms",
                )
                .bind(project_id)
                .bind(l.episode_id)
                .bind(source)
                .bind(l.success)
                .bind(l.confidence)
                .bind(l.extra)
                .bind(now_ms)
                .execute(&mut *tx)
                .await?;
                sqlx::query(CONFIDENCE_SQL).bind(l.episode_id).execute(&mut *tx).await?;
            }
            tx.commit().await?;
            Ok(labels.len())
        })
    }

    /// The most confident pre-label of an episode's success, if any: (success, confidence, source).
    pub async fn prelabel(&self, episode_id: i64) -> Result<Option<BestPrelabel>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as("select success, confidence, source from prelabels where episode_id = $1 and judges_success order by confidence desc, id limit 1")
                .bind(episode_id)
                .fetch_optional(pool)
                .await?
        }))
    }

    /// An episode of a project by its source name.
    pub async fn episode_by_source(&self, project_id: i64, source_name: &str) -> Result<Option<i64>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_scalar("select id from episodes where project_id = $1 and source_name = $2 order by id limit 1")
                .bind(project_id)
                .bind(source_name)
                .fetch_optional(pool)
                .await?
        }))
    }
}
