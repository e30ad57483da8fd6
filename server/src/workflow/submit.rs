//! Submitting an annotation — the product's core — and the view-analytics heartbeat that feeds
//! its gates.
//!
//! [`submit`] reads top to bottom: authorize, validate against the episode and the protocol,
//! answer a repeated submit idempotently, load the gates' inputs, judge, then either keep the
//! rejected work with its reasons or store the record durably and re-measure the batch (halt
//! rule and reconciliation queue). The rules are pure functions in [`crate::domain`].

use super::{holds, reconcile};
use crate::auth::CurrentUser;
use crate::authz::{self, AssignmentAction};
use crate::db::CurrentProtocol;
use crate::db::{Assignment, Submitted};
use crate::domain::annotation::{self, Record};
use crate::domain::gates::{self, Gate};
use crate::domain::protocol_spec::Protocol;
use crate::domain::status::AssignmentStatus;
use crate::domain::views::{Heartbeat, ViewStats};
use crate::domain::{EpisodeDetail, tier1::Route};
use crate::error::{Error, Result};
use crate::state::AppState;

/// What became of a submit.
#[derive(Debug)]
pub enum SubmitOutcome {
    /// Stored (or already stored with this very record).
    Accepted {
        /// False when the same record had been accepted before (an idempotent repeat).
        created: bool,
        /// The assignment after the submit.
        assignment: Assignment,
        /// The record as stored.
        record: Record,
        /// Every gate's verdict.
        gates: Vec<Gate>,
    },
    /// Refused by a quality gate: kept for the rejection rates; the assignment stays in
    /// progress with the reasons.
    Rejected {
        /// The assignment, still in progress.
        assignment: Assignment,
        /// The record as submitted.
        record: Record,
        /// Every gate's verdict (at least one failed).
        gates: Vec<Gate>,
    },
}

/// Submits the caller's record for an assignment (`docs/gates.md`, `docs/annotate.md`).
pub async fn submit(state: &AppState, user: &CurrentUser, assignment_id: i64, record: Record) -> Result<SubmitOutcome> {
    let (a, e, p) = authz::assignment(state, user, assignment_id, AssignmentAction::Work).await?;
    let CurrentProtocol { version, protocol } =
        state.store.current_protocol(p.id, p.task_type, state.clock.now_ms()).await?;
    annotation::validate(&record, e.episode.frame_count, &protocol)?;
    let text = serde_json::to_string(&record).map_err(Error::internal)?;
    let now = state.clock.now_ms();
    if a.status == AssignmentStatus::Submitted {
        return repeated(state, a, &text, record, version, now).await;
    }
    let inputs = GateInputs::load(state, &a, &e, user).await?;
    let verdicts = gates::check(&record, &inputs.context(&protocol));
    let gates_json = serde_json::to_string(&verdicts).map_err(Error::internal)?;
    if verdicts.iter().any(|g| !g.passed) {
        state.store.reject(&a, &text, &gates_json, version, now).await?;
        let failed: Vec<&str> = verdicts.iter().filter(|g| !g.passed).map(|g| g.code.as_str()).collect();
        tracing::info!(assignment = a.id, gates = ?failed, "submit rejected by quality gates");
        let assignment = state.store.assignment(a.id).await?;
        return Ok(SubmitOutcome::Rejected { assignment, record, gates: verdicts });
    }
    let created = match state.store.submit(&a, &text, record.success, &gates_json, version, now).await? {
        Submitted::Created => true,
        Submitted::Existing(stored) if stored == text => false,
        Submitted::Existing(_) => return Err(different_record()),
    };
    if created {
        // The annotation is durable already, so a failure to re-measure is logged, not
        // returned: the next accepted submit of the batch measures again.
        if let Err(err) = super::remeasure::after_submit(state, p.id, e.episode.batch_id, version, &protocol).await {
            tracing::error!(batch = e.episode.batch_id, error = ?err, "re-measuring the batch after a submit failed");
        }
    }
    let assignment = state.store.assignment(a.id).await?;
    Ok(SubmitOutcome::Accepted { created, assignment, record, gates: verdicts })
}

/// A submit to an assignment that is already accepted: the same record is a no-op that
/// answers as the first time did; another record is a conflict.
async fn repeated(
    state: &AppState,
    a: Assignment,
    text: &str,
    record: Record,
    version: i64,
    now: i64,
) -> Result<SubmitOutcome> {
    match state.store.submit(&a, text, record.success, "[]", version, now).await? {
        Submitted::Existing(stored) if stored != text => return Err(different_record()),
        // Created cannot happen for a submitted assignment (only the first submit inserts).
        Submitted::Created | Submitted::Existing(_) => {}
    }
    let gates = state.store.latest_submission(a.id).await?.map(|s| s.gates.into_inner()).unwrap_or_default();
    Ok(SubmitOutcome::Accepted { created: false, assignment: a, record, gates })
}

fn different_record() -> Error {
    Error::Conflict("this assignment was already submitted with a different record".into())
}

/// After a protocol save: the batch's halt rule and its reconciliation items, from one read
/// (and one decode) of its annotations. After a submit, [`super::remeasure::after_submit`]
/// does the same from the parts it keeps.
pub async fn remeasure(
    state: &AppState,
    project_id: i64,
    batch_id: i64,
    version: i64,
    protocol: &Protocol,
) -> Result<()> {
    let rows = state.store.batch_annotations(batch_id).await?;
    holds::check_batch(state, batch_id, version, protocol, &rows).await?;
    reconcile::sync_batch(state, project_id, &rows, protocol).await?;
    Ok(())
}

/// What the gates judge besides the record, loaded for one assignment.
struct GateInputs {
    views: ViewStats,
    coverage: f64,
    others: Vec<String>,
    prelabel_success: Option<bool>,
    route: Option<Route>,
}

impl GateInputs {
    async fn load(state: &AppState, a: &Assignment, e: &EpisodeDetail, user: &CurrentUser) -> Result<GateInputs> {
        let crate::db::GateReads { views, prelabel_success, route } =
            state.store.gate_reads(a.id, e.episode.id).await?;
        let coverage = views.coverage(&e.episode.reference_camera, e.episode.frame_count);
        let others = state.store.own_batch_instructions(user.user.id, e.episode.id).await?;
        Ok(GateInputs { views, coverage, others, prelabel_success, route })
    }

    fn context<'a>(&'a self, protocol: &'a Protocol) -> gates::Context<'a> {
        gates::Context {
            views: &self.views,
            coverage: self.coverage,
            min_coverage: protocol.thresholds.coverage,
            expected_min_secs: protocol.expected_secs.min,
            speed_fraction: protocol.thresholds.speed,
            phases: &protocol.phases,
            language: protocol.language,
            vocabulary: &protocol.vocabulary,
            own_other_instructions: &self.others,
            episodes_differ: protocol.episodes_differ,
            prelabel_success: self.prelabel_success,
            tier1_route: self.route,
        }
    }
}

/// Records a heartbeat of view analytics for the caller's assignment, as far as the server can
/// confirm it (docs/gates.md); returns the merged figures so far and the episode (for the
/// coverage the page shows).
pub async fn heartbeat(
    state: &AppState,
    user: &CurrentUser,
    assignment_id: i64,
    mut hb: Heartbeat,
) -> Result<(ViewStats, std::sync::Arc<EpisodeDetail>)> {
    let (a, e, _) = authz::assignment(state, user, assignment_id, AssignmentAction::Work).await?;
    hb.check(&e)?;
    // The page's word is checked before it counts: displayed frames only as far as the server
    // sent them to this user; active time within the server's clock (in the store, under the
    // assignment's lock, against the time credited so far).
    hb.displayed = state.deliveries.confirm(user.user.id, e.episode.id, &hb.displayed);
    let stats = state.store.add_heartbeat(&a, &hb, state.clock.now_ms()).await?;
    Ok((stats, e))
}
