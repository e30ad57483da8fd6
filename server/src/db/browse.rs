//! What the episode browser and the batch review read about a project's episodes, one query per
//! table (each a single pass over the project's rows); `workflow::browse` joins them.

use super::{Json, Store, StoreError, with_pool};
use crate::domain::annotation::Record;

/// An episode as the browser lists it.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct BrowseEpisode {
    pub id: i64,
    pub source_name: String,
    pub batch_id: i64,
    /// Batch name.
    pub batch: String,
    pub frame_count: i64,
    pub duration_ns: i64,
    pub operator: Option<String>,
    pub task: Option<String>,
}

/// An assignment: who holds the episode and how far they are.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct BrowseAssignment {
    pub episode_id: i64,
    pub username: String,
    pub status: crate::domain::status::AssignmentStatus,
}

/// A submitted annotation's record, with its annotator.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct BrowseAnnotation {
    pub episode_id: i64,
    pub username: String,
    pub record: Json<Record>,
}

/// An episode's most confident pre-label.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct BrowsePrelabel {
    pub episode_id: i64,
    pub source: String,
    pub success: bool,
    pub confidence: f64,
}

impl Store {
    /// The project's episodes, by id.
    pub async fn browse_episodes(&self, project_id: i64) -> Result<Vec<BrowseEpisode>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select e.id, e.source_name, e.batch_id, b.name as batch, e.frame_count, e.duration_ns, e.operator, e.task \
                 from episodes e join batches b on b.id = e.batch_id where e.project_id = $1 order by e.id",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// The project's assignments.
    pub async fn browse_assignments(&self, project_id: i64) -> Result<Vec<BrowseAssignment>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select a.episode_id, u.username, a.status from assignments a join users u on u.id = a.user_id \
                 where a.project_id = $1 order by a.episode_id, a.slot",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// The project's submitted annotations (withdrawn ones are gone).
    pub async fn browse_annotations(&self, project_id: i64) -> Result<Vec<BrowseAnnotation>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select n.episode_id, u.username, n.record from annotations n join episodes e on e.id = n.episode_id \
                 join users u on u.id = n.user_id where e.project_id = $1 order by n.episode_id, n.id",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// Each episode's most confident pre-label.
    pub async fn browse_prelabels(&self, project_id: i64) -> Result<Vec<BrowsePrelabel>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select p.episode_id, p.source, p.success, p.confidence from prelabels p \
                 where p.project_id = $1 and p.id = (select q.id from prelabels q where q.episode_id = p.episode_id and q.judges_success \
                 order by q.confidence desc, q.id limit 1) order by p.episode_id",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// The project's episodes that a finished export included.
    pub async fn exported_episodes(&self, project_id: i64) -> Result<Vec<i64>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_scalar(
                "select distinct x.episode_id from export_episodes x join episodes e on e.id = x.episode_id \
                 where e.project_id = $1 order by x.episode_id",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }
}
