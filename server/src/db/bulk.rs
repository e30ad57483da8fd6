//! A lead's bulk actions on selected episodes of a batch review: accept their pre-labels as
//! tier 1, send them to tier 2, exclude them (with a reason) or include them again. Each runs
//! in one transaction, episode by episode, and says per episode what it did or why not.

use super::{BeginWrite, Store, StoreError, with_pool};
use serde::Serialize;
use utoipa::ToSchema;

/// Whether episode `e` is excluded (handed to nobody, never exported): by a lead, or by an
/// episode check of severity `exclude` that no lead overrode.
pub(super) const EXCLUDED_SQL: &str = "(exists (select 1 from episode_exclusions x where x.episode_id = e.id) \
     or (exists (select 1 from episode_flags xf where xf.episode_id = e.id and xf.severity = 'exclude') \
     and not exists (select 1 from check_overrides xo where xo.episode_id = e.id)))";

/// What a bulk action did to one episode, or why it left it as it was.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, ToSchema)]
pub struct BulkItem {
    pub episode_id: i64,
    /// Whether the action changed the episode.
    pub changed: bool,
    /// Why not, when it did not ("no pre-label", "annotators have started it").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub why_not: Option<String>,
}

impl BulkItem {
    fn changed(episode_id: i64) -> Self {
        BulkItem { episode_id, changed: true, why_not: None }
    }
    fn unchanged(episode_id: i64, why: &str) -> Self {
        BulkItem { episode_id, changed: false, why_not: Some(why.to_owned()) }
    }
}

/// The most confident pre-label of an episode and how many live assignments it has.
#[derive(sqlx::FromRow)]
struct Facts {
    live: i64,
    route: Option<String>,
    source: Option<String>,
    success: Option<bool>,
    confidence: Option<f64>,
}

const FACTS: &str = "select (select count(*) from assignments a where a.episode_id = e.id and a.status <> 'skipped') as live, \
     r.route, p.source, p.success, p.confidence from episodes e left join episode_routes r on r.episode_id = e.id \
     left join prelabels p on p.id = (select q.id from prelabels q where q.episode_id = e.id and q.judges_success order by q.confidence desc, q.id limit 1) \
     where e.id = $1";

const UPSERT_ROUTE: &str = "insert into episode_routes (episode_id, project_id, route, source, success, confidence, protocol_version, decided_ms) \
     values ($1, $2, $3, $4, $5, $6, $7, $8) on conflict (episode_id) do update set route = excluded.route, \
     source = excluded.source, success = excluded.success, confidence = excluded.confidence, \
     protocol_version = excluded.protocol_version, decided_ms = excluded.decided_ms, outcome = null, outcome_ms = null";

impl Store {
    /// The ids among `ids` that are not episodes of the project.
    pub async fn foreign_episodes(&self, project_id: i64, ids: &[i64]) -> Result<Vec<i64>, StoreError> {
        let mut out = Vec::new();
        for &id in ids {
            let found: Option<i64> = with_pool!(self, |pool| {
                sqlx::query_scalar("select id from episodes where id = $1 and project_id = $2")
                    .bind(id)
                    .bind(project_id)
                    .fetch_optional(pool)
                    .await?
            });
            if found.is_none() {
                out.push(id);
            }
        }
        Ok(out)
    }

    /// Tier-1 routes for `ids`: `approve` accepts each on its most confident pre-label (none
    /// while annotators hold it), otherwise each goes to the protocol's full overlap
    /// (`escalated`), pinned so that a later pre-label import does not route it again.
    pub async fn route_episodes(
        &self,
        project_id: i64,
        ids: &[i64],
        approve: bool,
        protocol_version: i64,
        now_ms: i64,
    ) -> Result<Vec<BulkItem>, StoreError> {
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            let mut out = Vec::with_capacity(ids.len());
            for &id in ids {
                let f: Facts = sqlx::query_as(FACTS).bind(id).fetch_one(&mut *tx).await?;
                let (Some(source), Some(success), Some(confidence)) = (f.source, f.success, f.confidence) else {
                    let why = if approve { "no pre-label to accept" } else { "already tier 2 (no pre-label)" };
                    out.push(BulkItem::unchanged(id, why));
                    continue;
                };
                let route = if approve { "auto_accepted" } else { "escalated" };
                if f.route.as_deref() == Some(route) {
                    let why = if approve { "already accepted on its pre-label" } else { "already tier 2" };
                    out.push(BulkItem::unchanged(id, why));
                    continue;
                }
                if approve && f.live > 0 {
                    out.push(BulkItem::unchanged(id, "annotators have started it"));
                    continue;
                }
                sqlx::query(UPSERT_ROUTE)
                    .bind(id)
                    .bind(project_id)
                    .bind(route)
                    .bind(source)
                    .bind(success)
                    .bind(confidence)
                    .bind(protocol_version)
                    .bind(now_ms)
                    .execute(&mut *tx)
                    .await?;
                out.push(BulkItem::changed(id));
            }
            tx.commit().await?;
            Ok(out)
        })
    }

    /// Excludes `ids` with `reason` (a new reason replaces an earlier one).
    pub async fn exclude_episodes(
        &self,
        project_id: i64,
        ids: &[i64],
        reason: &str,
        by: i64,
        now_ms: i64,
    ) -> Result<Vec<BulkItem>, StoreError> {
        let sql = "insert into episode_exclusions (episode_id, project_id, reason, excluded_by, created_ms) \
             values ($1, $2, $3, $4, $5) on conflict (episode_id) do update set reason = excluded.reason, \
             excluded_by = excluded.excluded_by, created_ms = excluded.created_ms";
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            for &id in ids {
                sqlx::query(sql).bind(id).bind(project_id).bind(reason).bind(by).bind(now_ms).execute(&mut *tx).await?;
            }
            tx.commit().await?;
        });
        Ok(ids.iter().map(|&id| BulkItem::changed(id)).collect())
    }

    /// Includes `ids` again: lifts a lead's exclusion, and overrides the `exclude` findings of
    /// the episode checks (recorded, so a later re-check does not exclude it again).
    pub async fn include_episodes(
        &self,
        project_id: i64,
        ids: &[i64],
        by: i64,
        now_ms: i64,
    ) -> Result<Vec<BulkItem>, StoreError> {
        let override_sql = "insert into check_overrides (episode_id, project_id, decided_by, created_ms) \
             select $1, $2, $3, $4 where exists (select 1 from episode_flags f where f.episode_id = $1 \
             and f.severity = 'exclude') on conflict (episode_id) do nothing";
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            let mut out = Vec::with_capacity(ids.len());
            for &id in ids {
                let lifted = sqlx::query("delete from episode_exclusions where episode_id = $1 and project_id = $2")
                    .bind(id)
                    .bind(project_id)
                    .execute(&mut *tx)
                    .await?
                    .rows_affected();
                let overridden = sqlx::query(override_sql)
                    .bind(id)
                    .bind(project_id)
                    .bind(by)
                    .bind(now_ms)
                    .execute(&mut *tx)
                    .await?
                    .rows_affected();
                out.push(if lifted + overridden > 0 {
                    BulkItem::changed(id)
                } else {
                    BulkItem::unchanged(id, "not excluded")
                });
            }
            tx.commit().await?;
            Ok(out)
        })
    }

    /// The project's excluded episodes: (episode, reason, who).
    pub async fn exclusions(&self, project_id: i64) -> Result<Vec<(i64, String, Option<String>)>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select x.episode_id, x.reason, u.username from episode_exclusions x \
                 left join users u on u.id = x.excluded_by where x.project_id = $1 order by x.episode_id",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// A batch's excluded episodes with their reasons: a lead's, or the `exclude` finding of an
    /// episode check that no lead overrode ("check: …").
    pub async fn batch_exclusions(&self, batch_id: i64) -> Result<Vec<(i64, String)>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select x.episode_id, x.reason from episode_exclusions x join episodes e on e.id = x.episode_id \
                 where e.batch_id = $1 union all \
                 select f.episode_id, 'check: ' || f.detail from episode_flags f join episodes e on e.id = f.episode_id \
                 where e.batch_id = $1 and f.severity = 'exclude' \
                 and not exists (select 1 from check_overrides o where o.episode_id = f.episode_id) \
                 and not exists (select 1 from episode_exclusions x2 where x2.episode_id = f.episode_id)",
            )
            .bind(batch_id)
            .fetch_all(pool)
            .await?
        }))
    }
}
