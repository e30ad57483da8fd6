//! Flagged and skipped episodes: an annotator releases an assignment they cannot label, with a
//! reason; the episode is held out of `next` for everyone until a lead returns it to the pool.

use super::{BeginWrite, Store, StoreError, with_pool};
use serde::Serialize;
use utoipa::ToSchema;

/// An episode an annotator flagged and skipped, waiting for a lead.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, ToSchema, sqlx::FromRow)]
pub struct SkippedEpisode {
    /// The episode.
    pub episode_id: i64,
    /// Its source file.
    pub source_name: String,
    /// Its batch.
    pub batch: String,
    /// Who skipped it.
    pub username: String,
    /// Why ("the wrist camera is black from frame 40").
    pub reason: String,
    /// When, unix ms.
    pub skipped_ms: i64,
    /// The assignment that was released.
    pub assignment_id: i64,
}

impl Store {
    /// Releases an in-progress assignment as skipped, with its reason, in one transaction.
    /// `Conflict` when it is no longer in progress (submitted or skipped already).
    pub async fn skip_assignment(&self, assignment_id: i64, reason: &str, now_ms: i64) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            let released = sqlx::query(
                "update assignments set status = 'skipped', updated_ms = $2 where id = $1 and status = 'in_progress'",
            )
            .bind(assignment_id)
            .bind(now_ms)
            .execute(&mut *tx)
            .await?
            .rows_affected();
            if released != 1 {
                return Err(StoreError::Conflict("the assignment is no longer in progress".into()));
            }
            sqlx::query(
                "insert into episode_skips (assignment_id, project_id, episode_id, user_id, reason, created_ms) \
                 select id, project_id, episode_id, user_id, $2, $3 from assignments where id = $1",
            )
            .bind(assignment_id)
            .bind(reason)
            .bind(now_ms)
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
        });
        Ok(())
    }

    /// The project's skipped episodes not yet returned to the pool, oldest first.
    pub async fn open_skips(&self, project_id: i64) -> Result<Vec<SkippedEpisode>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select s.episode_id, e.source_name, b.name as batch, u.username, s.reason, s.created_ms as skipped_ms, \
                 s.assignment_id from episode_skips s join episodes e on e.id = s.episode_id \
                 join batches b on b.id = e.batch_id join users u on u.id = s.user_id \
                 where s.project_id = $1 and s.returned_ms is null order by s.id",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// Returns a skipped episode of the project to the pool; `NotFound` when it has no open skip.
    pub async fn return_skipped(
        &self,
        project_id: i64,
        episode_id: i64,
        by: i64,
        now_ms: i64,
    ) -> Result<(), StoreError> {
        let n = with_pool!(self, |pool| {
            sqlx::query(
                "update episode_skips set returned_ms = $3, returned_by = $4 \
                 where project_id = $1 and episode_id = $2 and returned_ms is null",
            )
            .bind(project_id)
            .bind(episode_id)
            .bind(now_ms)
            .bind(by)
            .execute(pool)
            .await?
            .rows_affected()
        });
        if n == 0 { Err(StoreError::NotFound) } else { Ok(()) }
    }
}
