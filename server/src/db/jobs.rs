//! Background jobs over episodes (the episode checks, the detectors): one claims table each,
//! the same life cycle. A row is the claim (`running`), then the result (`done` / `failed`)
//! at the version of the code that produced it; an episode without a row, with a row of an
//! older version, or with a claim older than the stale bound (its worker died) is work.

use super::{BeginWrite, Store, StoreError, with_pool};

/// A claims table.
#[derive(Clone, Copy, Debug)]
pub enum JobTable {
    /// `episode_checks` (tier 0).
    Checks,
    /// `episode_detections` (the built-in detectors).
    Detections,
}

impl JobTable {
    fn name(self) -> &'static str {
        match self {
            JobTable::Checks => "episode_checks",
            JobTable::Detections => "episode_detections",
        }
    }
}

impl Store {
    /// Claims up to `limit` episodes of `table`'s job (of `project` only, when given): none
    /// at `version` yet, an older version, or a claim older than `stale_before_ms`. A claim
    /// another worker took meanwhile is skipped.
    pub(crate) async fn claim_jobs(
        &self,
        table: JobTable,
        version: i64,
        limit: i64,
        now_ms: i64,
        stale_before_ms: i64,
        project: Option<i64>,
    ) -> Result<Vec<i64>, StoreError> {
        let t = table.name();
        let pick = format!(
            "select e.id from episodes e left join {t} c on c.episode_id = e.id \
             where (c.episode_id is null or c.version < $1 or (c.state = 'running' and c.claimed_ms < $2)) \
             and ($4 = 0 or e.project_id = $4) order by e.id limit $3"
        );
        let claim = format!(
            "insert into {t} (episode_id, version, state, claimed_ms) values ($1, $2, 'running', $3) \
             on conflict (episode_id) do update set version = excluded.version, state = 'running', \
             claimed_ms = excluded.claimed_ms, finished_ms = null, error = null \
             where {t}.version < excluded.version or ({t}.state = 'running' and {t}.claimed_ms < $4)"
        );
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            let ids: Vec<i64> = sqlx::query_scalar(&pick)
                .bind(version)
                .bind(stale_before_ms)
                .bind(limit)
                .bind(project.unwrap_or(0))
                .fetch_all(&mut *tx)
                .await?;
            let mut out = Vec::with_capacity(ids.len());
            for id in ids {
                let n = sqlx::query(&claim)
                    .bind(id)
                    .bind(version)
                    .bind(now_ms)
                    .bind(stale_before_ms)
                    .execute(&mut *tx)
                    .await?
                    .rows_affected();
                if n == 1 {
                    out.push(id);
                }
            }
            tx.commit().await?;
            Ok(out)
        })
    }
}
