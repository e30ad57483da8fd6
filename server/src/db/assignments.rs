//! Assignments, drafts, view analytics and submitted annotations.

use super::{Backend, Json, Store, StoreError, with_pool, write_tx};
use crate::domain::status::{AssignmentStatus, SubmitStatus};
use crate::domain::views::{self, Heartbeat, ViewStats};
use serde::Serialize;
use utoipa::ToSchema;

/// The latest submit of an assignment.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow)]
pub struct LatestSubmission {
    /// Accepted or rejected.
    pub status: SubmitStatus,
    /// Every gate's verdict.
    pub gates: Json<Vec<crate::domain::gates::Gate>>,
}

/// What [`Store::submit`] did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Submitted {
    /// This call stored the annotation.
    Created,
    /// The assignment was submitted already; its stored record (JSON text, unchanged).
    Existing(String),
}

/// An assignment: one annotator, one episode.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema, sqlx::FromRow)]
pub struct Assignment {
    pub id: i64,
    pub project_id: i64,
    pub episode_id: i64,
    /// Annotator.
    pub user_id: i64,
    /// In progress or submitted.
    pub status: AssignmentStatus,
    /// Overlap slot.
    pub slot: i64,
    /// Creation time, unix ms.
    pub created_ms: i64,
    /// Last change, unix ms.
    pub updated_ms: i64,
    /// Last autosave, unix ms.
    pub draft_ms: Option<i64>,
    /// Submission time, unix ms.
    pub submitted_ms: Option<i64>,
}

/// An assignment as the queue page lists it.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema, sqlx::FromRow)]
pub struct AssignmentListed {
    #[sqlx(flatten)]
    #[serde(flatten)]
    pub assignment: Assignment,
    /// The episode's source file name.
    pub source_name: String,
    /// The episode's batch.
    pub batch: String,
}

/// A stored `assignment_views` row, JSON columns decoded.
#[derive(sqlx::FromRow)]
struct ViewsRow {
    displayed: Json<std::collections::BTreeMap<String, Vec<[i64; 2]>>>,
    active_ms: i64,
    speeds: Json<Vec<f64>>,
    seeks: i64,
    first_input_ms: Option<i64>,
    heartbeats: i64,
    /// Server time of the last heartbeat.
    updated_ms: i64,
    type_ms: Json<crate::domain::effort::TypeTimes>,
}

const VIEWS_COLUMNS: &str = "displayed, active_ms, speeds, seeks, first_input_ms, heartbeats, updated_ms, type_ms";

/// The totals of a stored `assignment_views` row (none yet: all zero).
fn stats_of(row: Option<ViewsRow>) -> ViewStats {
    match row {
        Some(r) => ViewStats {
            displayed: r.displayed.into_inner(),
            active_ms: r.active_ms,
            speeds: r.speeds.into_inner(),
            seeks: r.seeks,
            first_input_ms: r.first_input_ms,
            heartbeats: r.heartbeats,
            type_ms: r.type_ms.into_inner(),
        },
        None => ViewStats::default(),
    }
}

const COLUMNS: &str = "a.id, a.project_id, a.episode_id, a.user_id, a.status, a.slot, a.created_ms, a.updated_ms, a.draft_ms, a.submitted_ms";

/// The pick of [`Store::next_assignment_ordered`] (binds: $1 project, $2 user, $3 overlap, and
/// with `by_uncertainty` $4 the level of live assignments walked). Public for the test that
/// checks its query plan (`tests/next_pick.rs`).
#[doc(hidden)]
pub fn next_pick_sql(by_uncertainty: bool) -> String {
    // An episode takes as many annotators as its tier-1 route allows (none once accepted
    // automatically, one for a spot-check, the overlap otherwise), and none while its batch
    // is halted.
    let cap = super::routes::capacity_sql("$3");
    // The pick walks the index `episodes_pick` (migration 20261226000010) in queue order:
    // `pick_blocked` and `live_assignments` are kept by triggers, so the walk starts at the
    // first open episode of the fewest-assignments level and visits, beyond it, only the
    // episodes this user already has (O(log n) in the project, plus the caller's own work).
    // The original conditions are still checked on the rows visited: the columns order and
    // skip, they never admit an episode on their own.
    let filters = format!(
        "e.project_id = $1 and e.pick_blocked = 0 and e.live_assignments < $3 \
         and not exists (select 1 from assignments a where a.episode_id = e.id and a.user_id = $2) \
         and (select count(*) from assignments a where a.episode_id = e.id and a.status <> 'skipped') < {cap} \
         and not {} \
         and not exists (select 1 from episode_skips s where s.episode_id = e.id and s.returned_ms is null)",
        super::routes::HELD_SQL
    );
    let from = "from episodes e left join episode_routes r on r.episode_id = e.id";
    // Fewest assignments first, then ingest order.
    if !by_uncertainty {
        return format!("select e.id, {cap} as cap {from} where {filters} order by e.live_assignments, e.id limit 1");
    }
    // Uncertainty first: the least confident episode (without a pre-label after all that have
    // one), ties by fewest assignments, then ingest order. One index walk per level of live
    // assignments (`episodes_pick_uncertain`: confidence order within a level, so that the
    // full episodes of a low-confidence stretch are never walked), and the best of the
    // levels' winners. Written as `is null` first rather than `nulls last`, which older
    // SQLite lacks.
    format!(
        "select e.id, {cap} as cap, (e.prelabel_confidence is null) as unlabelled, e.prelabel_confidence {from} \
         where {filters} and e.live_assignments = $4 \
         order by (e.prelabel_confidence is null), e.prelabel_confidence, e.id limit 1"
    )
}

impl Store {
    /// The user's next assignment in a project: the one in progress, or a new one on the
    /// episode with the fewest assignments that the user has not had yet and that has fewer
    /// than two annotators (tier-2 double annotation). `None` when there is nothing left.
    pub async fn next_assignment(
        &self,
        project_id: i64,
        user_id: i64,
        now_ms: i64,
    ) -> Result<Option<Assignment>, StoreError> {
        self.next_assignment_with(project_id, user_id, 2, now_ms).await
    }

    /// [`Store::next_assignment`] with an explicit overlap (annotators per episode). Safe
    /// under concurrency: a slot or a (user, episode) pair that a concurrent call took first
    /// violates a unique key, and this call retries with fresh counts.
    pub async fn next_assignment_with(
        &self,
        project_id: i64,
        user_id: i64,
        overlap: i64,
        now_ms: i64,
    ) -> Result<Option<Assignment>, StoreError> {
        self.next_assignment_ordered(project_id, user_id, overlap, false, now_ms).await
    }

    /// [`Store::next_assignment_with`], and with `by_uncertainty` (the protocol's
    /// `queue.by_uncertainty`) the least confident episode first: by
    /// `episodes.prelabel_confidence` (the lowest of its pre-labels), episodes without a
    /// pre-label after all that have one; ties in the usual order (fewest assignments, then
    /// ingest order).
    pub async fn next_assignment_ordered(
        &self,
        project_id: i64,
        user_id: i64,
        overlap: i64,
        by_uncertainty: bool,
        now_ms: i64,
    ) -> Result<Option<Assignment>, StoreError> {
        for _ in 0..50 {
            match self.try_next_assignment(project_id, user_id, overlap, by_uncertainty, now_ms).await {
                Err(StoreError::Conflict(_)) => tokio::task::yield_now().await,
                other => return other,
            }
        }
        Err(StoreError::Conflict("too much contention for the next assignment; try again".into()))
    }

    async fn try_next_assignment(
        &self,
        project_id: i64,
        user_id: i64,
        overlap: i64,
        by_uncertainty: bool,
        now_ms: i64,
    ) -> Result<Option<Assignment>, StoreError> {
        let current = format!(
            "select {COLUMNS} from assignments a where a.project_id = $1 and a.user_id = $2 and a.status = 'in_progress' \
             order by a.id limit 1"
        );
        let pick = next_pick_sql(false);
        let pick_level = next_pick_sql(true);
        // The slot is the episode's assignment count at insert time, and the row is written only
        // while its live (not skipped) assignments are below the overlap: a concurrent insert
        // either takes the same slot (unique violation) or fills the episode (no row), and this
        // call retries either way. Skipped assignments keep their slots, so slots stay unique.
        let insert = format!(
            "insert into assignments (project_id, episode_id, user_id, status, slot, created_ms, updated_ms) \
             select $1, $2, $3, 'in_progress', c.n, $4, $4 \
             from (select count(*) as n, coalesce(sum(case when status = 'skipped' then 0 else 1 end), 0) as live \
             from assignments where episode_id = $2) c \
             where c.live < $5 returning {}",
            COLUMNS.replace("a.", "")
        );
        // One user's concurrent calls (a double click) must agree on one assignment: lock the
        // user's row on PostgreSQL (SQLite's BEGIN IMMEDIATE already serialises writers). The
        // project row is share-locked so that tier-1 routing (which locks it for update) never
        // routes an episode that a concurrent `next` is handing out; `next` calls do not block
        // each other on it.
        let (lock_user, lock_project) = match self.backend {
            Backend::Sqlite(_) => ("select id from users where id = $1", "select id from projects where id = $1"),
            Backend::Postgres(_) => {
                ("select id from users where id = $1 for update", "select id from projects where id = $1 for share")
            }
        };
        write_tx!(self, |conn| {
            sqlx::query(lock_project).bind(project_id).fetch_one(&mut *conn).await?;
            sqlx::query(lock_user).bind(user_id).fetch_one(&mut *conn).await?;
            if let Some(a) = sqlx::query_as::<_, Assignment>(&current)
                .bind(project_id)
                .bind(user_id)
                .fetch_optional(&mut *conn)
                .await?
            {
                return Ok(Some(a));
            }
            let picked = if by_uncertainty {
                let mut best: Option<((bool, f64, i64, i64), i64)> = None;
                for level in 0..overlap {
                    let row = sqlx::query_as::<_, (i64, i64, bool, Option<f64>)>(&pick_level)
                        .bind(project_id)
                        .bind(user_id)
                        .bind(overlap)
                        .bind(level)
                        .fetch_optional(&mut *conn)
                        .await?;
                    if let Some((id, cap, unlabelled, confidence)) = row {
                        let key = (unlabelled, confidence.unwrap_or(0.0), level, id);
                        if best.as_ref().is_none_or(|(k, _)| queue_order(&key, k).is_lt()) {
                            best = Some((key, cap));
                        }
                    }
                }
                best.map(|((_, _, _, id), cap)| (id, cap))
            } else {
                sqlx::query_as::<_, (i64, i64)>(&pick)
                    .bind(project_id)
                    .bind(user_id)
                    .bind(overlap)
                    .fetch_optional(&mut *conn)
                    .await?
            };
            let Some((episode_id, cap)) = picked else {
                return Ok(None);
            };
            let inserted: Option<Assignment> = sqlx::query_as(&insert)
                .bind(project_id)
                .bind(episode_id)
                .bind(user_id)
                .bind(now_ms)
                .bind(cap)
                .fetch_optional(&mut *conn)
                .await?;
            let Some(a) = inserted else {
                return Err(StoreError::Conflict("the episode filled up meanwhile".into()));
            };
            Ok(Some(a))
        })
    }

    /// One assignment.
    pub async fn assignment(&self, id: i64) -> Result<Assignment, StoreError> {
        let sql = format!("select {COLUMNS} from assignments a where a.id = $1");
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql).bind(id).fetch_one(pool).await?))
    }

    /// The assignment's autosaved draft (JSON text), if any.
    pub async fn draft(&self, id: i64) -> Result<Option<String>, StoreError> {
        Ok(with_pool!(self, |pool| sqlx::query_scalar("select draft from assignments where id = $1")
            .bind(id)
            .fetch_one(pool)
            .await?))
    }

    /// Replaces the draft.
    pub async fn save_draft(&self, id: i64, draft: &str, now_ms: i64) -> Result<(), StoreError> {
        let draft = draft.to_owned();
        write_tx!(self, |conn| {
            sqlx::query("update assignments set draft = $1, draft_ms = $2, updated_ms = $2 where id = $3")
                .bind(&draft)
                .bind(now_ms)
                .bind(id)
                .execute(&mut *conn)
                .await?;
            Ok(())
        })
    }

    /// Adds a heartbeat to the assignment's view analytics and returns the totals. The read
    /// and the write are one transaction (row-locked on PostgreSQL), so concurrent heartbeats
    /// do not lose each other's ranges.
    pub async fn add_heartbeat(&self, a: &Assignment, hb: &Heartbeat, now_ms: i64) -> Result<ViewStats, StoreError> {
        let (id, created_ms, hb) = (a.id, a.created_ms, hb.clone());
        let lock = match self.backend {
            Backend::Sqlite(_) => "",
            Backend::Postgres(_) => " for update",
        };
        let select = format!("select {VIEWS_COLUMNS} from assignment_views where assignment_id = $1{lock}");
        let corrupt = |e: serde_json::Error| StoreError::Corrupt(format!("view analytics: {e}"));
        write_tx!(self, |conn| {
            // Lock the assignment row first so that the first two heartbeats cannot both insert.
            sqlx::query(&format!("select id from assignments where id = $1{lock}"))
                .bind(id)
                .fetch_one(&mut *conn)
                .await?;
            let row: Option<ViewsRow> = sqlx::query_as(&select).bind(id).fetch_optional(&mut *conn).await?;
            let previous_ms = row.as_ref().map(|r| r.updated_ms);
            let mut stats = stats_of(row);
            let credited = views::credit_active(hb.active_ms, now_ms, created_ms, previous_ms, stats.active_ms);
            stats.add(&hb, credited);
            let displayed = serde_json::to_string(&stats.displayed).map_err(corrupt)?;
            let speeds = serde_json::to_string(&stats.speeds).map_err(corrupt)?;
            let type_ms = serde_json::to_string(&stats.type_ms).map_err(corrupt)?;
            sqlx::query(
                "insert into assignment_views (assignment_id, displayed, active_ms, speeds, seeks, first_input_ms, heartbeats, updated_ms, type_ms) \
                 values ($1, $2, $3, $4, $5, $6, $7, $8, $9) on conflict (assignment_id) do update set displayed = excluded.displayed, \
                 active_ms = excluded.active_ms, speeds = excluded.speeds, seeks = excluded.seeks, \
                 first_input_ms = excluded.first_input_ms, heartbeats = excluded.heartbeats, updated_ms = excluded.updated_ms, \
                 type_ms = excluded.type_ms",
            )
            .bind(id)
            .bind(&displayed)
            .bind(stats.active_ms)
            .bind(&speeds)
            .bind(stats.seeks)
            .bind(stats.first_input_ms)
            .bind(stats.heartbeats)
            .bind(now_ms)
            .bind(&type_ms)
            .execute(&mut *conn)
            .await?;
            Ok(stats)
        })
    }

    /// The assignment's view analytics so far.
    pub async fn views(&self, id: i64) -> Result<ViewStats, StoreError> {
        let row: Option<ViewsRow> = with_pool!(self, |pool| {
            sqlx::query_as(&format!("select {VIEWS_COLUMNS} from assignment_views where assignment_id = $1"))
                .bind(id)
                .fetch_optional(pool)
                .await?
        });
        Ok(stats_of(row))
    }

    /// Stores the annotation of an assignment and marks it submitted, in one transaction.
    /// Says whether this call stored it or the assignment was submitted already (with the
    /// earlier record, unchanged): the same answer on both databases, also when identical
    /// submits race (the loser's insert does nothing and it reads the winner's). On a tier-1
    /// spot-check, the same transaction records whether `success` agrees with the pre-label
    /// and escalates the episode to tier 2 when it does not, so no disagreement is lost.
    pub async fn submit(
        &self,
        a: &Assignment,
        record: &str,
        success: bool,
        gates: &str,
        protocol_version: i64,
        now_ms: i64,
    ) -> Result<Submitted, StoreError> {
        let existing = "select record from annotations where assignment_id = $1";
        let (a, record, gates) = (a.clone(), record.to_owned(), gates.to_owned());
        write_tx!(self, |conn| {
            if let Some(record) = sqlx::query_scalar(existing).bind(a.id).fetch_optional(&mut *conn).await? {
                return Ok(Submitted::Existing(record));
            }
            // PostgreSQL: a concurrent identical submit may have inserted since the check; the
            // insert then waits for it and does nothing, and the winner's record is read.
            let inserted = sqlx::query("insert into annotations (assignment_id, episode_id, user_id, record, created_ms, protocol_version, batch_id) \
                 values ($1, $2, $3, $4, $5, $6, (select batch_id from episodes where id = $2)) on conflict (assignment_id) do nothing")
                .bind(a.id)
                .bind(a.episode_id)
                .bind(a.user_id)
                .bind(&record)
                .bind(now_ms)
                .bind(protocol_version)
                .execute(&mut *conn)
                .await?
                .rows_affected();
            if inserted == 0 {
                // Nothing was written: reading the winner's record in the same transaction
                // (a new statement sees what committed) and committing is the rollback.
                let record = sqlx::query_scalar(existing).bind(a.id).fetch_one(&mut *conn).await?;
                return Ok(Submitted::Existing(record));
            }
            sqlx::query("insert into submissions (assignment_id, record, status, gates, created_ms, protocol_version) values ($1, $2, 'accepted', $3, $4, $5)")
                .bind(a.id)
                .bind(&record)
                .bind(&gates)
                .bind(now_ms)
                .bind(protocol_version)
                .execute(&mut *conn)
                .await?;
            sqlx::query(
                "update assignments set status = 'submitted', submitted_ms = $1, updated_ms = $1 where id = $2",
            )
            .bind(now_ms)
            .bind(a.id)
            .execute(&mut *conn)
            .await?;
            sqlx::query(
                "update episode_routes set outcome = case when success = $1 then 'agreed' else 'disagreed' end, \
                 route = case when success = $1 then route else 'escalated' end, outcome_ms = $2 \
                 where episode_id = $3 and route = 'spot_check' and outcome is null",
            )
            .bind(success)
            .bind(now_ms)
            .bind(a.episode_id)
            .execute(&mut *conn)
            .await?;
            Ok(Submitted::Created)
        })
    }

    /// Keeps a submit that the quality gates rejected; the assignment stays with its annotator.
    pub async fn reject(
        &self,
        a: &Assignment,
        record: &str,
        gates: &str,
        protocol_version: i64,
        now_ms: i64,
    ) -> Result<(), StoreError> {
        let (id, record, gates) = (a.id, record.to_owned(), gates.to_owned());
        write_tx!(self, |conn| {
            sqlx::query("insert into submissions (assignment_id, record, status, gates, created_ms, protocol_version) values ($1, $2, 'rejected', $3, $4, $5)")
                .bind(id)
                .bind(&record)
                .bind(&gates)
                .bind(now_ms)
                .bind(protocol_version)
                .execute(&mut *conn)
                .await?;
            sqlx::query("update assignments set updated_ms = $1 where id = $2")
                .bind(now_ms)
                .bind(id)
                .execute(&mut *conn)
                .await?;
            Ok(())
        })
    }

    /// Deletes the rejected submits made before `before_ms` of assignments that are no longer
    /// in progress (`rejected_submissions_keep_days`); returns how many went. The rejections of
    /// an assignment still being worked on stay: the annotator is shown the latest.
    pub async fn purge_rejected_submissions(&self, before_ms: i64) -> Result<u64, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query(
                "delete from submissions where status = 'rejected' and created_ms < $1 \
                 and assignment_id in (select id from assignments where status <> 'in_progress')",
            )
            .bind(before_ms)
            .execute(pool)
            .await?
            .rows_affected()
        }))
    }

    /// The assignment's latest submit: its status and gate verdicts, decoded.
    pub async fn latest_submission(&self, assignment_id: i64) -> Result<Option<LatestSubmission>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as("select status, gates from submissions where assignment_id = $1 order by id desc limit 1")
                .bind(assignment_id)
                .fetch_optional(pool)
                .await?
        }))
    }

    /// The instructions an annotator gave the other episodes of a batch (accepted annotations).
    pub async fn own_batch_instructions(&self, user_id: i64, episode_id: i64) -> Result<Vec<String>, StoreError> {
        // The instruction alone, taken out of the stored JSON by the database: decoding every
        // record of the annotator's batch was linear in it, per submit (docs/benchmarks.md).
        // Stored records are validated `Record`s, so the field is always a string.
        let instruction = match self.backend {
            Backend::Sqlite(_) => "json_extract(n.record, '$.instruction')",
            Backend::Postgres(_) => "(n.record::json ->> 'instruction')",
        };
        let sql = format!(
            "select coalesce({instruction}, '') from annotations n join episodes e on e.id = n.episode_id \
             where n.user_id = $1 and n.episode_id <> $2 and e.batch_id = (select batch_id from episodes where id = $2)"
        );
        Ok(with_pool!(self, |pool| { sqlx::query_scalar(&sql).bind(user_id).bind(episode_id).fetch_all(pool).await? }))
    }

    /// The protocol version an assignment's annotation was made under.
    pub async fn annotation_protocol_version(&self, assignment_id: i64) -> Result<Option<i64>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_scalar("select protocol_version from annotations where assignment_id = $1")
                .bind(assignment_id)
                .fetch_optional(pool)
                .await?
                .flatten()
        }))
    }

    /// The stored annotation of an assignment (JSON text), if submitted.
    pub async fn annotation(&self, assignment_id: i64) -> Result<Option<String>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_scalar("select record from annotations where assignment_id = $1")
                .bind(assignment_id)
                .fetch_optional(pool)
                .await?
        }))
    }

    /// A user's assignments, newest first, optionally in one project.
    pub async fn user_assignments(
        &self,
        user_id: i64,
        project_id: Option<i64>,
    ) -> Result<Vec<AssignmentListed>, StoreError> {
        let filter = if project_id.is_some() { "and a.project_id = $2" } else { "and $2 = $2" };
        let sql = format!(
            "select {COLUMNS}, e.source_name, b.name as batch from assignments a join episodes e on e.id = a.episode_id \
             join batches b on b.id = e.batch_id where a.user_id = $1 {filter} order by a.updated_ms desc, a.id desc limit 500"
        );
        Ok(with_pool!(self, |pool| sqlx::query_as(&sql)
            .bind(user_id)
            .bind(project_id.unwrap_or(0))
            .fetch_all(pool)
            .await?))
    }
}

/// The uncertainty queue's order on (no pre-label, confidence, live assignments, id).
fn queue_order(a: &(bool, f64, i64, i64), b: &(bool, f64, i64, i64)) -> std::cmp::Ordering {
    a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)).then(a.3.cmp(&b.3))
}
