//! What the episode browser, the batch review and the episode page read about some of a
//! project's episodes ([`Scope`]: one page of the list, one batch, one episode), one query
//! per table; `workflow::browse` joins them. The list's filtering, sorting and paging is
//! `db/browse_query.rs`.

use super::{Json, Store, StoreError, with_pool};
use crate::domain::annotation::Record;

/// Which of the project's episodes a read covers.
#[derive(Clone, Debug, PartialEq)]
pub enum Scope {
    /// These episodes (one page of the list, one episode).
    Episodes(Vec<i64>),
    /// Every episode of a batch.
    Batch(i64),
}

impl Scope {
    /// The condition on an episode-id column `col` (ids are integers, written in the SQL).
    fn on(&self, col: &str) -> String {
        match self {
            Scope::Episodes(ids) if ids.is_empty() => "1 = 0".to_owned(),
            Scope::Episodes(ids) => {
                let list: Vec<String> = ids.iter().map(i64::to_string).collect();
                format!("{col} in ({})", list.join(", "))
            }
            Scope::Batch(b) => format!("{col} in (select id from episodes where batch_id = {b})"),
        }
    }
}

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

/// An episode's reconciliation item: its status and final record.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct BrowseItem {
    pub episode_id: i64,
    pub status: crate::domain::status::ItemStatus,
    pub final_record: Option<Json<serde_json::Value>>,
}

/// The per-episode flags of the browser: open skips (episode, who, why), exclusions
/// (episode, why, who), tier-1 routes (episode, route as stored), check findings
/// (episode, code) and the episodes a finished export included.
#[derive(Clone, Debug, Default)]
pub struct BrowseMarks {
    pub skips: Vec<(i64, String, String)>,
    pub exclusions: Vec<(i64, String, Option<String>)>,
    pub routes: Vec<(i64, String)>,
    pub flags: Vec<(i64, String)>,
    pub exported: Vec<i64>,
}

impl Store {
    /// The episodes of `scope` in the project, by id.
    pub async fn browse_episodes(&self, project_id: i64, scope: &Scope) -> Result<Vec<BrowseEpisode>, StoreError> {
        let sql = format!(
            "select e.id, e.source_name, e.batch_id, b.name as batch, e.frame_count, e.duration_ns, e.operator, e.task \
             from episodes e join batches b on b.id = e.batch_id where e.project_id = $1 and {} order by e.id",
            scope.on("e.id")
        );
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(project_id).fetch_all(pool).await?))
    }

    /// Their assignments, by episode and slot.
    pub async fn browse_assignments(
        &self,
        project_id: i64,
        scope: &Scope,
    ) -> Result<Vec<BrowseAssignment>, StoreError> {
        let sql = format!(
            "select a.episode_id, u.username, a.status from assignments a join users u on u.id = a.user_id \
             where a.project_id = $1 and {} order by a.episode_id, a.slot",
            scope.on("a.episode_id")
        );
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(project_id).fetch_all(pool).await?))
    }

    /// Their submitted annotations (withdrawn ones are gone), by episode and id.
    pub async fn browse_annotations(
        &self,
        project_id: i64,
        scope: &Scope,
    ) -> Result<Vec<BrowseAnnotation>, StoreError> {
        let sql = format!(
            "select n.episode_id, u.username, n.record from annotations n join episodes e on e.id = n.episode_id \
             join users u on u.id = n.user_id where e.project_id = $1 and {} order by n.episode_id, n.id",
            scope.on("n.episode_id")
        );
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(project_id).fetch_all(pool).await?))
    }

    /// Each one's most confident pre-label.
    pub async fn browse_prelabels(&self, project_id: i64, scope: &Scope) -> Result<Vec<BrowsePrelabel>, StoreError> {
        let sql = format!(
            "select p.episode_id, p.source, p.success, p.confidence from prelabels p \
             where p.project_id = $1 and {} and p.id = (select q.id from prelabels q where q.episode_id = p.episode_id \
             and q.judges_success order by q.confidence desc, q.id limit 1) order by p.episode_id",
            scope.on("p.episode_id")
        );
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(project_id).fetch_all(pool).await?))
    }

    /// Their reconciliation items.
    pub async fn browse_items(&self, project_id: i64, scope: &Scope) -> Result<Vec<BrowseItem>, StoreError> {
        let sql = format!(
            "select episode_id, status, final_record from reconciliations where project_id = $1 and {} order by status, id",
            scope.on("episode_id")
        );
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(project_id).fetch_all(pool).await?))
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

    /// Their open skips, exclusions, routes, findings and exports (see [`BrowseMarks`]).
    pub async fn browse_marks(&self, project_id: i64, scope: &Scope) -> Result<BrowseMarks, StoreError> {
        let skips = format!(
            "select s.episode_id, u.username, s.reason from episode_skips s join users u on u.id = s.user_id \
             where s.project_id = $1 and s.returned_ms is null and {} order by s.id",
            scope.on("s.episode_id")
        );
        let exclusions = format!(
            "select x.episode_id, x.reason, u.username from episode_exclusions x left join users u on u.id = x.excluded_by \
             where x.project_id = $1 and {} order by x.episode_id",
            scope.on("x.episode_id")
        );
        let routes = format!(
            "select episode_id, route from episode_routes where project_id = $1 and {} order by episode_id",
            scope.on("episode_id")
        );
        let flags = format!(
            "select f.episode_id, f.code from episode_flags f join episodes e on e.id = f.episode_id \
             where e.project_id = $1 and {} order by f.episode_id, f.start_frame, f.id",
            scope.on("f.episode_id")
        );
        let exported = format!(
            "select distinct x.episode_id from export_episodes x join episodes e on e.id = x.episode_id \
             where e.project_id = $1 and {} order by x.episode_id",
            scope.on("x.episode_id")
        );
        Ok(with_pool!(self, |pool| {
            BrowseMarks {
                skips: sqlx::query_as(&skips).bind(project_id).fetch_all(pool).await?,
                exclusions: sqlx::query_as(&exclusions).bind(project_id).fetch_all(pool).await?,
                routes: sqlx::query_as(&routes).bind(project_id).fetch_all(pool).await?,
                flags: sqlx::query_as(&flags).bind(project_id).fetch_all(pool).await?,
                exported: sqlx::query_scalar(&exported).bind(project_id).fetch_all(pool).await?,
            }
        }))
    }
}
