//! The lead's dashboard: agreement per batch and type with its status and its course over
//! time, halted batches and their re-opening, tier 1, gate rejection rates, queue sizes, and
//! per-annotator figures.

use super::sparkline::{self, Spark};
use super::{Nav, VERSION, fmt_ms, render, see_other};
use crate::auth::{CurrentUser, PageUser};
use crate::authz::{self, ProjectAction};
use crate::domain::Project;
use crate::http::IdPath;
use crate::http::api::agreement;
use crate::http::error::{AppError, PageError};
use crate::http::json::ApiForm;
use crate::state::AppState;
use crate::workflow::{self, history::BatchHistory};
use askama::Template;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;
use serde::Deserialize;
use std::collections::BTreeMap;

/// The annotation types as columns, in order.
const TYPES: [&str; 8] = [
    "success",
    "failure_cause",
    "partial_credit",
    "segments",
    "segment_boundaries",
    "events",
    "instruction",
    "instruction_uniqueness",
];
const GATES: [&str; 6] = [
    "view_coverage",
    "speed_run",
    "prelabel_disagreement",
    "missing_phase",
    "instruction_vocabulary",
    "instruction_copy_paste",
];

/// Per annotator: submits, rejections, rejections by gate, active times (ms).
type Tally = (usize, usize, BTreeMap<String, usize>, Vec<i64>);

struct Cell {
    value: String,
    status: &'static str,
    title: String,
    spark: Option<Spark>,
}

struct BatchRow {
    name: String,
    episodes: usize,
    /// `open`, `halted`, or `re-opened` (under a later protocol version).
    state: &'static str,
    cells: Vec<Cell>,
}

/// A halt of a batch, with what the lead can do about it.
struct HoldRow {
    batch_id: i64,
    batch: String,
    halted: String,
    halted_version: i64,
    reason: String,
    /// Who re-opened it, when, under which version, and why.
    reopened: Option<String>,
    /// Open, the viewer is a lead, and the protocol has a later version: the form is shown.
    can_reopen: bool,
    /// Open, the viewer is a lead, but no revision yet: a link to the protocol page instead.
    needs_revision: bool,
}

/// Tier-1 figures of a batch.
struct Tier1Row {
    batch: String,
    auto_accepted: i64,
    pending: i64,
    agreed: i64,
    disagreed: i64,
    rate: String,
    /// Spot-checks agree less than 90%: the automation is not good enough for tier 1.
    warn: bool,
}

struct GateRow {
    code: &'static str,
    count: usize,
    rate: String,
}

struct AnnotatorRow {
    name: String,
    submits: usize,
    rejected: usize,
    by_gate: String,
    median_active: String,
}

#[derive(Template)]
#[template(path = "dashboard.html")]
struct DashboardPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    project: Project,
    protocol_version: i64,
    ship: f64,
    reconcile: f64,
    type_names: Vec<String>,
    batches: Vec<BatchRow>,
    gates: Vec<GateRow>,
    rejection_summary: String,
    rejection_warning: bool,
    episodes: i64,
    overlap: i64,
    unassigned: i64,
    in_progress: i64,
    submitted: i64,
    to_reconcile: i64,
    annotators: Vec<AnnotatorRow>,
    expected_min: u32,
    holds: Vec<HoldRow>,
    tier1_enabled: bool,
    tier1_settings: String,
    tier1: Vec<Tier1Row>,
    held_slots: i64,
    auto_accepted: i64,
    error: Option<String>,
}

/// `GET /projects/{id}/dashboard` (reviewers, leads, admin).
pub async fn show(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
) -> Result<Response, PageError> {
    page(&state, &user, id, StatusCode::OK, None).await
}

/// The re-open form.
#[derive(Deserialize)]
pub struct ReopenForm {
    note: String,
}

/// `POST /projects/{id}/batches/{batch_id}/reopen` (leads): re-opens a halted batch; a refusal
/// (no protocol revision yet, an empty note) re-renders the dashboard with the reason.
pub async fn reopen(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    Path((id, batch_id)): Path<(i64, i64)>,
    ApiForm(f): ApiForm<ReopenForm>,
) -> Result<Response, PageError> {
    let project = authz::project(&state, &user, id, ProjectAction::ManageProtocol).await?;
    match workflow::holds::reopen(&state, &user, &project, batch_id, &f.note).await {
        Ok(_) => Ok(see_other(&format!("/projects/{id}/dashboard"))),
        Err(e @ (AppError::Invalid { .. } | AppError::Conflict(_))) => {
            let (status, _) = e.status_and_code();
            page(&state, &user, id, status, Some(e.public_message())).await
        }
        Err(e) => Err(e.into()),
    }
}

fn cells(b: &agreement::BatchAgreement, history: Option<&BatchHistory>, ship: f64, reconcile: f64) -> Vec<Cell> {
    TYPES
        .iter()
        .map(|t| match b.types.iter().find(|x| x.kind == *t) {
            Some(x) => Cell {
                value: match (x.value, x.raw_agreement) {
                    (Some(v), _) => format!("{v:.3}"),
                    (None, Some(r)) => format!("undefined (raw {r:.2})"),
                    (None, None) => "–".into(),
                },
                status: x.status,
                title: format!(
                    "{} over {} items, {} raters{}",
                    x.statistic,
                    x.items,
                    x.raters,
                    x.note.map(|n| format!(": {n}")).unwrap_or_default()
                ),
                spark: history.and_then(|h| sparkline::of(&h.points, t, ship, reconcile)),
            },
            None => Cell { value: "–".into(), status: "insufficient", title: String::new(), spark: None },
        })
        .collect()
}

async fn page(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
    status: StatusCode,
    error: Option<String>,
) -> Result<Response, PageError> {
    let project = authz::project(state, user, id, ProjectAction::ViewAgreement).await?;
    let (protocol_version, protocol) =
        state.store.current_protocol(id, project.task_type, state.clock.now_ms()).await?;
    let (ship, reconcile) = (protocol.thresholds.ship, protocol.thresholds.reconcile);
    let report = agreement::compute(state, &project).await?;
    let history = agreement::history_of(state, &project).await?;
    let batches = report
        .batches
        .iter()
        .map(|b| BatchRow {
            name: b.batch.clone(),
            episodes: b.episodes,
            state: if b.halted {
                "halted"
            } else if b.holds.is_empty() {
                "open"
            } else {
                "re-opened"
            },
            cells: cells(b, history.iter().find(|h| h.batch_id == b.batch_id), ship, reconcile),
        })
        .collect();
    let lead = authz::project(state, user, id, ProjectAction::ManageProtocol).await.is_ok();
    let holds = report
        .batches
        .iter()
        .flat_map(|b| b.holds.iter())
        .map(|h| HoldRow {
            batch_id: h.batch_id,
            batch: h.batch.clone(),
            halted: fmt_ms(h.halted_ms),
            halted_version: h.halted_version,
            reason: h.reason.clone(),
            reopened: h.reopened_ms.map(|at| {
                format!(
                    "re-opened {} under protocol v{}: {}",
                    fmt_ms(at),
                    h.reopened_version.unwrap_or(0),
                    h.reopen_note.as_deref().unwrap_or("")
                )
            }),
            can_reopen: lead && h.reopened_ms.is_none() && protocol_version > h.halted_version,
            needs_revision: lead && h.reopened_ms.is_none() && protocol_version <= h.halted_version,
        })
        .collect();
    let tier1: Vec<Tier1Row> = state
        .store
        .project_tier1(id)
        .await?
        .into_iter()
        .map(|t| {
            let checked = t.agreed + t.disagreed;
            let share = if checked == 0 { None } else { Some(t.agreed as f64 / checked as f64) };
            Tier1Row {
                batch: t.batch,
                auto_accepted: t.auto_accepted,
                pending: t.pending,
                agreed: t.agreed,
                disagreed: t.disagreed,
                rate: share.map(|r| format!("{:.0}%", r * 100.0)).unwrap_or_else(|| "–".into()),
                warn: share.is_some_and(|r| r < 0.9),
            }
        })
        .collect();
    let subs = state.store.project_submissions(id).await?;
    let failed = |gates: &str| -> Vec<String> {
        serde_json::from_str::<Vec<crate::domain::gates::Gate>>(gates)
            .unwrap_or_default()
            .into_iter()
            .filter(|g| !g.passed)
            .map(|g| g.code.into_owned())
            .collect()
    };
    let total = subs.len();
    let rejected = subs.iter().filter(|s| s.status == "rejected").count();
    let pct = |n: usize| if total == 0 { "–".to_owned() } else { format!("{:.1}%", 100.0 * n as f64 / total as f64) };
    let gates = GATES
        .iter()
        .map(|g| {
            let count = subs.iter().filter(|s| failed(&s.gates).iter().any(|x| x == g)).count();
            GateRow { code: g, count, rate: pct(count) }
        })
        .collect();
    let rate = if total == 0 { 0.0 } else { rejected as f64 / total as f64 };
    let (rejection_summary, rejection_warning) = if total == 0 {
        ("No submissions yet.".to_owned(), false)
    } else if rejected == 0 {
        (
            format!(
                "0 of {total} submits rejected: gates that never reject are probably too permissive (healthy: 8–12%)."
            ),
            true,
        )
    } else {
        (
            format!("{rejected} of {total} submits rejected ({:.1}%; healthy: 8–12%).", rate * 100.0),
            !(0.08..=0.12).contains(&rate),
        )
    };
    crate::http::api::reconciliation::sync(state, &project).await?;
    let (episodes, in_progress, submitted, to_reconcile) = state.store.queue_sizes(id).await?;
    let (unassigned, held_slots) = state.store.open_slots(id, protocol.overlap).await?;
    let mut per: BTreeMap<String, Tally> = BTreeMap::new();
    for s in &subs {
        let e = per.entry(s.username.clone()).or_default();
        e.0 += 1;
        if s.status == "rejected" {
            e.1 += 1;
            for g in failed(&s.gates) {
                *e.2.entry(g).or_default() += 1;
            }
        }
        e.3.push(s.active_ms.unwrap_or(0));
    }
    let annotators = per
        .into_iter()
        .map(|(name, (submits, rejected, by, mut active))| {
            active.sort_unstable();
            let median = active.get(active.len() / 2).copied().unwrap_or(0);
            AnnotatorRow {
                name,
                submits,
                rejected,
                by_gate: if by.is_empty() {
                    "–".into()
                } else {
                    by.iter().map(|(g, n)| format!("{g} ×{n}")).collect::<Vec<_>>().join(", ")
                },
                median_active: format!("{:.0} s", median as f64 / 1000.0),
            }
        })
        .collect();
    let t1 = protocol.tier1;
    let page = DashboardPage {
        nav: Nav::of(user),
        section: "projects",
        version: VERSION,
        project,
        protocol_version,
        ship,
        reconcile,
        type_names: TYPES.iter().map(|t| t.replace('_', " ")).collect(),
        batches,
        gates,
        rejection_summary,
        rejection_warning,
        unassigned,
        held_slots,
        auto_accepted: tier1.iter().map(|t| t.auto_accepted).sum(),
        episodes,
        overlap: protocol.overlap,
        in_progress,
        submitted,
        to_reconcile,
        annotators,
        expected_min: protocol.expected_secs.min,
        holds,
        tier1_enabled: t1.enabled,
        tier1_settings: format!(
            "pre-labels with confidence ≥ {} are accepted automatically; {:.0}% of each batch is spot-checked",
            t1.min_confidence,
            t1.spot_check * 100.0
        ),
        tier1,
        error,
    };
    Ok(render(status, &page))
}
