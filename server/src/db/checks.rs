//! Episode checks in the store: the work list (episodes without a result at the current check
//! version, or whose claim went stale), claims, results with their flags, and the flags'
//! reads for the API and the pages.

use super::{BeginWrite, Store, StoreError, with_pool};
use crate::domain::check_outliers::EpisodeMetrics;
use crate::domain::checks::{Flag, Severity};
use serde::Serialize;
use utoipa::ToSchema;

/// A stored flag with its episode.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema, sqlx::FromRow)]
pub struct StoredFlag {
    pub episode_id: i64,
    pub code: String,
    /// `info`, `warn` or `exclude`.
    pub severity: String,
    pub camera: Option<String>,
    pub stream: Option<String>,
    pub channel: Option<String>,
    pub start_frame: i64,
    pub end_frame: i64,
    pub value: f64,
    pub threshold: f64,
    pub detail: String,
}

/// The episode checks per batch, for the dashboard.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct BatchChecks {
    /// Per batch (by name): its episodes and those checked at the current version.
    pub totals: Vec<(String, i64, i64)>,
    /// Per batch and code: the episodes with a finding of it.
    pub codes: Vec<(String, String, i64)>,
}

const FLAG_COLUMNS: &str = "f.episode_id, f.code, f.severity, f.camera, f.stream, f.channel, f.start_frame, f.end_frame, f.value, f.threshold, f.detail";

/// Inserts one finding of episode `$id` in transaction `$tx` (a macro: the transaction's type
/// depends on the backend of [`with_pool`]).
macro_rules! insert_flag {
    ($tx:ident, $id:expr, $f:expr) => {
        sqlx::query(
            "insert into episode_flags (episode_id, code, severity, camera, stream, channel, start_frame, \
             end_frame, value, threshold, detail) values ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11)",
        )
        .bind($id)
        .bind(&$f.code)
        .bind($f.severity.as_str())
        .bind(&$f.camera)
        .bind(&$f.stream)
        .bind(&$f.channel)
        .bind($f.start_frame)
        .bind($f.end_frame)
        .bind($f.value)
        .bind($f.threshold)
        .bind(&$f.detail)
        .execute(&mut *$tx)
        .await?
    };
}

impl Store {
    /// Claims up to `limit` episodes to check: none at `version` yet, a result of an older
    /// version, or a claim older than `stale_before_ms` (its worker died). Claims are rows of
    /// `episode_checks` in state `running`; a claim another worker took meanwhile is skipped.
    pub async fn claim_checks(
        &self,
        version: i64,
        limit: i64,
        now_ms: i64,
        stale_before_ms: i64,
        project: Option<i64>,
    ) -> Result<Vec<i64>, StoreError> {
        self.claim_jobs(super::jobs::JobTable::Checks, version, limit, now_ms, stale_before_ms, project).await
    }

    /// Stores an episode's result: its flags replace the earlier ones (its batch's `outlier`
    /// findings are re-judged after, by [`Store::replace_outliers`]), with the metrics the batch
    /// comparison reads, in one transaction; an error marks it failed (with the reason) and
    /// keeps no flags.
    pub async fn store_check(
        &self,
        episode_id: i64,
        version: i64,
        result: Result<(&[Flag], &EpisodeMetrics), &str>,
        now_ms: i64,
    ) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            sqlx::query("delete from episode_flags where episode_id = $1").bind(episode_id).execute(&mut *tx).await?;
            for f in result.map(|r| r.0).unwrap_or_default() {
                insert_flag!(tx, episode_id, f);
            }
            let (state, error) = match result {
                Ok(_) => ("done", None),
                Err(e) => ("failed", Some(e)),
            };
            let m = result.ok().map(|r| r.1);
            let known = |v: f64| v.is_finite().then_some(v);
            sqlx::query(
                "insert into episode_checks (episode_id, version, state, claimed_ms, finished_ms, error, \
                 duration_s, path_length, idle_s) values ($1, $2, $3, $4, $4, $5, $6, $7, $8) \
                 on conflict (episode_id) do update set version = excluded.version, state = excluded.state, \
                 finished_ms = excluded.finished_ms, error = excluded.error, duration_s = excluded.duration_s, \
                 path_length = excluded.path_length, idle_s = excluded.idle_s",
            )
            .bind(episode_id)
            .bind(version)
            .bind(state)
            .bind(now_ms)
            .bind(error)
            .bind(m.and_then(|m| known(m.duration_s)))
            .bind(m.and_then(|m| known(m.path_length)))
            .bind(m.and_then(|m| known(m.idle_s)))
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
        });
        Ok(())
    }

    /// The batch comparison's inputs: every episode of batch `batch_id` checked at `version`,
    /// with its metrics (NaN where unknown) and last reference frame.
    pub async fn batch_metrics(
        &self,
        batch_id: i64,
        version: i64,
    ) -> Result<Vec<(i64, EpisodeMetrics, i64)>, StoreError> {
        let sql = "select e.id, c.duration_s, c.path_length, c.idle_s, e.frame_count from episodes e \
             join episode_checks c on c.episode_id = e.id where e.batch_id = $1 and c.version = $2 \
             and c.state = 'done' order by e.id";
        type Row = (i64, Option<f64>, Option<f64>, Option<f64>, i64);
        let rows: Vec<Row> =
            with_pool!(self, |pool| sqlx::query_as(sql).bind(batch_id).bind(version).fetch_all(pool).await?);
        let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
        Ok(rows
            .into_iter()
            .map(|(id, d, p, i, frames)| {
                (id, EpisodeMetrics { duration_s: nan(d), path_length: nan(p), idle_s: nan(i) }, (frames - 1).max(0))
            })
            .collect())
    }

    /// Replaces the `outlier` findings of batch `batch_id`'s episodes with `flags` (episode,
    /// finding), in one transaction.
    pub async fn replace_outliers(&self, batch_id: i64, flags: &[(i64, Flag)]) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            sqlx::query(
                "delete from episode_flags where code = 'outlier' and episode_id in \
                 (select id from episodes where batch_id = $1)",
            )
            .bind(batch_id)
            .execute(&mut *tx)
            .await?;
            for (id, f) in flags {
                insert_flag!(tx, id, f);
            }
            tx.commit().await?;
        });
        Ok(())
    }

    /// An episode's flags, by frame.
    pub async fn episode_flags(&self, episode_id: i64) -> Result<Vec<StoredFlag>, StoreError> {
        let sql =
            format!("select {FLAG_COLUMNS} from episode_flags f where f.episode_id = $1 order by f.start_frame, f.id");
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(episode_id).fetch_all(pool).await?))
    }

    /// A project's flags, optionally of one code, severity and batch name, by episode and frame.
    pub async fn project_flags(
        &self,
        project_id: i64,
        code: Option<&str>,
        severity: Option<Severity>,
        batch: Option<&str>,
    ) -> Result<Vec<StoredFlag>, StoreError> {
        let sql = format!(
            "select {FLAG_COLUMNS} from episode_flags f join episodes e on e.id = f.episode_id \
             join batches b on b.id = e.batch_id where e.project_id = $1 and ($2 = '' or f.code = $2) \
             and ($3 = '' or f.severity = $3) and ($4 = '' or b.name = $4) order by f.episode_id, f.start_frame, f.id"
        );
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(&sql)
                .bind(project_id)
                .bind(code.unwrap_or(""))
                .bind(severity.map_or("", Severity::as_str))
                .bind(batch.unwrap_or(""))
                .fetch_all(pool)
                .await?
        }))
    }

    /// Per batch of the project (by name): its episodes, those checked at `version`, and per
    /// check code the episodes with at least one finding of it.
    pub async fn batch_check_counts(&self, project_id: i64, version: i64) -> Result<BatchChecks, StoreError> {
        let totals = "select b.name, count(e.id), \
             coalesce(sum(case when c.state = 'done' and c.version = $2 then 1 else 0 end), 0) \
             from batches b join episodes e on e.batch_id = b.id left join episode_checks c on c.episode_id = e.id \
             where b.project_id = $1 group by b.name order by b.name";
        let codes = "select b.name, f.code, count(distinct f.episode_id) from episode_flags f \
             join episodes e on e.id = f.episode_id join batches b on b.id = e.batch_id \
             where e.project_id = $1 group by b.name, f.code order by b.name, f.code";
        Ok(with_pool!(self, |pool| {
            let t: Vec<(String, i64, i64)> =
                sqlx::query_as(totals).bind(project_id).bind(version).fetch_all(pool).await?;
            let c: Vec<(String, String, i64)> = sqlx::query_as(codes).bind(project_id).fetch_all(pool).await?;
            BatchChecks { totals: t, codes: c }
        }))
    }
}
