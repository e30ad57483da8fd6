//! The built-in detectors in the store: the work list (episodes without a result at the
//! current detector version, or whose claim went stale), their results written as pre-labels
//! in one transaction, the phase models per project and lane, and an episode's pre-labels
//! for the API.

use super::{BeginWrite, Store, StoreError, with_pool};
use serde::Serialize;
use utoipa::ToSchema;

/// A detector row kept under its detector version (`prelabel_versions`).
const VERSION_INSERT: &str = "insert into prelabel_versions \
     (project_id, episode_id, source, version, success, confidence, judges_success, extra, created_ms) \
     values ($1, $2, $3, $4, $5, $6, $7, $8, $9)";

/// One detector's pre-label to store.
pub struct DetectedLabel<'a> {
    /// `cairn.contact`, `cairn.phases` or `cairn.success`.
    pub source: &'a str,
    /// The success detector's call (carried by every row, judged only by `cairn.success`).
    pub success: bool,
    /// This detector's confidence, 0–1.
    pub confidence: f64,
    /// Whether this row is a judgement of success (the gate, tier 1 and the pages read it).
    pub judges_success: bool,
    /// Segments, events and their confidences (JSON object).
    pub extra: String,
}

/// One detector row of a project: (episode, source, extra JSON, success, judges_success).
pub type DetectionRow = (i64, String, String, bool, bool);

/// A stored pre-label of an episode, as the API shows it.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow)]
pub struct StoredPrelabel {
    pub source: String,
    pub success: bool,
    pub confidence: f64,
    pub judges_success: bool,
    pub extra: String,
    pub created_ms: i64,
}

/// How far the detectors got on a project.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, ToSchema)]
pub struct DetectProgress {
    pub episodes: i64,
    pub done: i64,
    pub failed: i64,
}

impl Store {
    /// Claims up to `limit` episodes for the detectors: none at `version` yet, an older
    /// version, or a claim older than `stale_before_ms`. A claim another worker took
    /// meanwhile is skipped.
    pub async fn claim_detections(
        &self,
        version: i64,
        limit: i64,
        now_ms: i64,
        stale_before_ms: i64,
        project: Option<i64>,
    ) -> Result<Vec<i64>, StoreError> {
        self.claim_jobs(super::jobs::JobTable::Detections, version, limit, now_ms, stale_before_ms, project).await
    }

    /// Stores an episode's detector result in one transaction: its pre-labels replace the
    /// detectors' earlier ones (a source that found nothing this time is removed); an error
    /// marks it failed and keeps no pre-labels. The episode's lowest pre-label confidence
    /// follows in the same transaction. The same rows replace this `version`'s in
    /// `prelabel_versions`, and other versions' rows stay there, so that the correction rate
    /// of an earlier detector version survives a re-run.
    pub async fn store_detection(
        &self,
        project_id: i64,
        episode_id: i64,
        version: i64,
        result: Result<&[DetectedLabel<'_>], &str>,
        now_ms: i64,
    ) -> Result<(), StoreError> {
        let insert = "insert into prelabels (project_id, episode_id, source, success, confidence, extra, created_ms, judges_success) \
             values ($1, $2, $3, $4, $5, $6, $7, $8)";
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            sqlx::query("delete from prelabels where episode_id = $1 and source in ('cairn.contact', 'cairn.phases', 'cairn.success')")
                .bind(episode_id)
                .execute(&mut *tx)
                .await?;
            for l in result.unwrap_or_default() {
                sqlx::query(insert)
                    .bind(project_id)
                    .bind(episode_id)
                    .bind(l.source)
                    .bind(l.success)
                    .bind(l.confidence)
                    .bind(&l.extra)
                    .bind(now_ms)
                    .bind(l.judges_success)
                    .execute(&mut *tx)
                    .await?;
            }
            sqlx::query("delete from prelabel_versions where episode_id = $1 and version = $2")
                .bind(episode_id)
                .bind(version)
                .execute(&mut *tx)
                .await?;
            for l in result.unwrap_or_default() {
                sqlx::query(VERSION_INSERT)
                    .bind(project_id)
                    .bind(episode_id)
                    .bind(l.source)
                    .bind(version)
                    .bind(l.success)
                    .bind(l.confidence)
                    .bind(l.judges_success)
                    .bind(&l.extra)
                    .bind(now_ms)
                    .execute(&mut *tx)
                    .await?;
            }
            sqlx::query(super::prelabels::CONFIDENCE_SQL).bind(episode_id).execute(&mut *tx).await?;
            let (state, error) = match result {
                Ok(_) => ("done", None),
                Err(e) => ("failed", Some(e)),
            };
            sqlx::query(
                "insert into episode_detections (episode_id, version, state, claimed_ms, finished_ms, error) \
                 values ($1, $2, $3, $4, $4, $5) on conflict (episode_id) do update set version = excluded.version, \
                 state = excluded.state, finished_ms = excluded.finished_ms, error = excluded.error",
            )
            .bind(episode_id)
            .bind(version)
            .bind(state)
            .bind(now_ms)
            .bind(error)
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
        });
        Ok(())
    }

    /// Every pre-label of an episode (imported and detected), most confident first.
    pub async fn episode_prelabels(&self, episode_id: i64) -> Result<Vec<StoredPrelabel>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select source, success, confidence, judges_success, extra, created_ms from prelabels \
                 where episode_id = $1 order by confidence desc, source",
            )
            .bind(episode_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// The detectors' pre-labels of a project by episode, every row: (episode, source, extra
    /// JSON, success, judges_success). Whoever counts success calls filters on the last.
    pub async fn project_detections(&self, project_id: i64) -> Result<Vec<DetectionRow>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select episode_id, source, extra, success, judges_success from prelabels where project_id = $1 \
                 and source in ('cairn.contact', 'cairn.phases', 'cairn.success') order by episode_id, source",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// A project's stored phase model of a lane ('' for one lane), as JSON.
    pub async fn phase_model(&self, project_id: i64, lane: &str) -> Result<Option<String>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_scalar("select model from phase_models where project_id = $1 and lane = $2")
                .bind(project_id)
                .bind(lane)
                .fetch_optional(pool)
                .await?
        }))
    }

    /// Stores (or replaces) a project's phase model of a lane.
    pub async fn put_phase_model(
        &self,
        project_id: i64,
        lane: &str,
        model: &str,
        now_ms: i64,
    ) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            sqlx::query(
                "insert into phase_models (project_id, lane, model, fitted_ms) values ($1, $2, $3, $4) \
                 on conflict (project_id, lane) do update set model = excluded.model, fitted_ms = excluded.fitted_ms",
            )
            .bind(project_id)
            .bind(lane)
            .bind(model)
            .bind(now_ms)
            .execute(pool)
            .await?;
        });
        Ok(())
    }

    /// Episodes of a project, done, failed at `version`.
    pub async fn detect_progress(&self, project_id: i64, version: i64) -> Result<DetectProgress, StoreError> {
        let sql = "select count(e.id), \
             coalesce(sum(case when d.state = 'done' and d.version = $2 then 1 else 0 end), 0), \
             coalesce(sum(case when d.state = 'failed' and d.version = $2 then 1 else 0 end), 0) \
             from episodes e left join episode_detections d on d.episode_id = e.id where e.project_id = $1";
        Ok(with_pool!(self, |pool| {
            let (episodes, done, failed): (i64, i64, i64) =
                sqlx::query_as(sql).bind(project_id).bind(version).fetch_one(pool).await?;
            DetectProgress { episodes, done, failed }
        }))
    }
}
