//! An annotator's progress in a project, per batch: what they did, what they hold, and what is
//! left that `next` could still hand them (the same rules as `next`: not theirs already, a slot
//! free under the episode's capacity, the batch not halted, the episode not flagged).

use super::routes::{HELD_SQL, capacity_sql};
use super::{Json, Store, StoreError, with_pool};
use crate::domain::effort::TypeTimes;

/// One batch of an annotator's progress.
#[derive(Clone, Debug, PartialEq, Eq, sqlx::FromRow)]
pub struct BatchProgress {
    /// Batch name.
    pub batch: String,
    /// Its episodes.
    pub episodes: i64,
    /// The annotator's accepted submits in it.
    pub done: i64,
    /// Their assignments in progress in it.
    pub in_progress: i64,
    /// Episodes `next` could still hand them.
    pub remaining: i64,
    /// Their mean active time per submitted episode, ms (null before the first).
    pub mean_active_ms: Option<i64>,
}

impl Store {
    /// Per batch of `project_id`, by name: `user_id`'s progress under an overlap of `overlap`.
    pub async fn user_progress(
        &self,
        project_id: i64,
        user_id: i64,
        overlap: i64,
    ) -> Result<Vec<BatchProgress>, StoreError> {
        let cap = capacity_sql("$3");
        let sql = format!(
            "select b.name as batch, count(e.id) as episodes, \
             coalesce(sum(case when exists (select 1 from assignments a where a.episode_id = e.id and a.user_id = $2 \
               and a.status = 'submitted') then 1 else 0 end), 0) as done, \
             coalesce(sum(case when exists (select 1 from assignments a where a.episode_id = e.id and a.user_id = $2 \
               and a.status = 'in_progress') then 1 else 0 end), 0) as in_progress, \
             coalesce(sum(case when not exists (select 1 from assignments a where a.episode_id = e.id and a.user_id = $2) \
               and (select count(*) from assignments a where a.episode_id = e.id and a.status <> 'skipped') < {cap} \
               and not {HELD_SQL} \
               and not exists (select 1 from episode_skips s where s.episode_id = e.id and s.returned_ms is null) \
               then 1 else 0 end), 0) as remaining, \
             cast((select avg(v.active_ms) from assignment_views v join assignments a on a.id = v.assignment_id \
               join episodes x on x.id = a.episode_id where x.batch_id = b.id and a.user_id = $2 \
               and a.status = 'submitted') as bigint) as mean_active_ms \
             from batches b join episodes e on e.batch_id = b.id left join episode_routes r on r.episode_id = e.id \
             where b.project_id = $1 group by b.id, b.name order by b.name"
        );
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(&sql).bind(project_id).bind(user_id).bind(overlap).fetch_all(pool).await?
        }))
    }

    /// Per submitted assignment of the project: its batch and its active time per annotation
    /// type (the dashboard's "Time per annotation type"), by batch name.
    pub async fn type_times(&self, project_id: i64) -> Result<Vec<(String, Json<TypeTimes>)>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select b.name, v.type_ms from assignments a join episodes e on e.id = a.episode_id \
                 join batches b on b.id = e.batch_id join assignment_views v on v.assignment_id = a.id \
                 where a.project_id = $1 and a.status = 'submitted' order by b.name, a.id",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }
}
