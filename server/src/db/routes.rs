//! Tier-1 routes of episodes (automatic acceptance and spot-checks).

use super::{Backend, BeginWrite, Store, StoreError, with_pool};
use crate::domain::tier1::{BatchRouted, Candidate, Route};
use serde::Serialize;
use utoipa::ToSchema;

/// How many annotators an episode takes (aliases `e` episodes, `r` its left-joined route):
/// none while a lead excludes it or once accepted automatically, one for a spot-check, the overlap (`overlap`, a bind
/// parameter) otherwise — an escalated episode included.
pub(super) fn capacity_sql(overlap: &str) -> String {
    format!(
        "(case when {} then 0 when r.route = 'auto_accepted' then 0 when r.route = 'spot_check' then 1 else {overlap} end)",
        super::bulk::EXCLUDED_SQL
    )
}

/// Whether the episode `e`'s batch is halted.
pub(super) const HELD_SQL: &str =
    "exists (select 1 from batch_holds h where h.batch_id = e.batch_id and h.reopened_ms is null)";

const ROUTE_COLUMNS: &str = "episode_id, route, source, success, confidence, protocol_version, decided_ms, outcome";

/// Annotator slots not handed out yet.
#[derive(Clone, Copy, Debug, PartialEq, Eq, sqlx::FromRow)]
pub struct OpenSlots {
    /// In open batches.
    pub unassigned: i64,
    /// In halted batches (waiting for a re-opening).
    pub held: i64,
}

/// An episode's tier-1 route as stored.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema, sqlx::FromRow)]
pub struct EpisodeRoute {
    pub episode_id: i64,
    /// Where tier 1 sent it.
    pub route: crate::domain::tier1::Route,
    /// The pre-label's source.
    pub source: String,
    /// Its success call.
    pub success: bool,
    pub confidence: f64,
    /// The protocol version the decision was made under.
    pub protocol_version: i64,
    /// When, unix ms.
    pub decided_ms: i64,
    /// Spot-checks: the human's verdict, null while pending.
    pub outcome: Option<crate::domain::status::SpotCheckOutcome>,
}

/// Tier-1 figures of a batch, for the dashboard.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, ToSchema, sqlx::FromRow)]
pub struct BatchTier1 {
    pub batch_id: i64,
    /// Batch name.
    pub batch: String,
    /// Accepted on their pre-label.
    pub auto_accepted: i64,
    /// Spot-checks not annotated yet.
    pub pending: i64,
    /// Spot-checks that agreed with the pre-label.
    pub agreed: i64,
    /// Spot-checks that disagreed (escalated to tier 2).
    pub disagreed: i64,
}

impl Store {
    /// Routes a project's tier-1 candidates (confident pre-label, not routed, no assignment)
    /// in one transaction: `plan` gets the candidates and what each batch already has, and
    /// returns a route per episode. An episode that an annotator started meanwhile is skipped.
    /// Returns how many episodes were routed.
    pub async fn route_tier1(
        &self,
        project_id: i64,
        min_confidence: f64,
        protocol_version: i64,
        now_ms: i64,
        plan: impl FnOnce(&[Candidate], &[BatchRouted]) -> Vec<(i64, Route)>,
    ) -> Result<usize, StoreError> {
        let lock = match self.backend {
            Backend::Sqlite(_) => "select id from projects where id = $1",
            Backend::Postgres(_) => "select id from projects where id = $1 for update",
        };
        let candidates = "select e.id as episode_id, e.batch_id, p.success, p.confidence, p.source from episodes e \
             join prelabels p on p.id = (select q.id from prelabels q where q.episode_id = e.id and q.judges_success order by q.confidence desc, q.id limit 1) \
             where e.project_id = $1 and p.confidence >= $2 \
             and not exists (select 1 from episode_routes r where r.episode_id = e.id) \
             and not exists (select 1 from assignments a where a.episode_id = e.id) order by e.batch_id, e.id";
        let counts = "select e.batch_id, count(*) as routed, \
             sum(case when r.route = 'auto_accepted' then 0 else 1 end) as spot \
             from episode_routes r join episodes e on e.id = r.episode_id where r.project_id = $1 group by e.batch_id";
        let insert = "insert into episode_routes (episode_id, project_id, route, source, success, confidence, protocol_version, decided_ms) \
             select $1, $2, $3, $4, $5, $6, $7, $8 where not exists (select 1 from assignments where episode_id = $1) \
             on conflict (episode_id) do nothing";
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            sqlx::query(lock).bind(project_id).fetch_one(&mut *tx).await?;
            let found: Vec<Candidate> =
                sqlx::query_as(candidates).bind(project_id).bind(min_confidence).fetch_all(&mut *tx).await?;
            if found.is_empty() {
                tx.commit().await?;
                return Ok(0);
            }
            let before: Vec<BatchRouted> = sqlx::query_as(counts).bind(project_id).fetch_all(&mut *tx).await?;
            let mut n = 0;
            for (episode_id, route) in plan(&found, &before) {
                let Some(c) = found.iter().find(|c| c.episode_id == episode_id) else { continue };
                n += sqlx::query(insert)
                    .bind(episode_id)
                    .bind(project_id)
                    .bind(route.as_str())
                    .bind(&c.source)
                    .bind(c.success)
                    .bind(c.confidence)
                    .bind(protocol_version)
                    .bind(now_ms)
                    .execute(&mut *tx)
                    .await?
                    .rows_affected() as usize;
            }
            tx.commit().await?;
            Ok(n)
        })
    }

    /// An episode's tier-1 route, if it has one.
    pub async fn episode_route(&self, episode_id: i64) -> Result<Option<EpisodeRoute>, StoreError> {
        let sql = format!("select {ROUTE_COLUMNS} from episode_routes where episode_id = $1");
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(episode_id).fetch_optional(pool).await?))
    }

    /// Annotator slots not handed out yet. An episode has as many slots as its route allows
    /// (none accepted automatically, one for a spot-check, the overlap otherwise). The slots
    /// taken are `episodes.live_assignments` (its assignments not skipped, kept by triggers:
    /// `migrations/*/20261226000010_pick_index.sql`), not a count per episode: 1.6–1.9 s of
    /// every dashboard at 100 000 episodes (`docs/benchmarks.md`, "A large project").
    pub async fn open_slots(&self, project_id: i64, overlap: i64) -> Result<OpenSlots, StoreError> {
        let sql = format!(
            "select cast(coalesce(sum(case when x.held = 0 and x.cap > x.n then x.cap - x.n else 0 end), 0) as bigint) as unassigned, \
             cast(coalesce(sum(case when x.held = 1 and x.cap > x.n then x.cap - x.n else 0 end), 0) as bigint) as held \
             from (select {} as cap, e.live_assignments as n, \
             (case when {HELD_SQL} then 1 else 0 end) as held \
             from episodes e left join episode_routes r on r.episode_id = e.id where e.project_id = $1) x",
            capacity_sql("$2")
        );
        Ok(with_pool!(self, |pool| { sqlx::query_as(&sql).bind(project_id).bind(overlap).fetch_one(pool).await? }))
    }

    /// Every tier-1 route of a project, by episode.
    pub async fn project_routes(&self, project_id: i64) -> Result<Vec<EpisodeRoute>, StoreError> {
        let sql = format!("select {ROUTE_COLUMNS} from episode_routes where project_id = $1 order by episode_id");
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(project_id).fetch_all(pool).await?))
    }

    /// Tier-1 figures per batch of a project.
    pub async fn project_tier1(&self, project_id: i64) -> Result<Vec<BatchTier1>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select e.batch_id, b.name as batch, \
                 sum(case when r.route = 'auto_accepted' then 1 else 0 end) as auto_accepted, \
                 sum(case when r.route = 'spot_check' and r.outcome is null then 1 else 0 end) as pending, \
                 sum(case when r.outcome = 'agreed' then 1 else 0 end) as agreed, \
                 sum(case when r.outcome = 'disagreed' then 1 else 0 end) as disagreed \
                 from episode_routes r join episodes e on e.id = r.episode_id join batches b on b.id = e.batch_id \
                 where r.project_id = $1 group by e.batch_id, b.name order by b.name",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }
}
