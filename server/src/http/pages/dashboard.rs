//! The lead's dashboard: agreement per batch and type with its status and its course over
//! time, halted batches and their re-opening, tier 1, gate rejection rates, queue sizes, the
//! automation's correction rates, and per-annotator figures.

use super::dashboard_rows::{self as rows, AnnotatorRow, BatchRow, GateRow, HoldRow, Tier1Row};
use super::exports::{self, ExportForm, ExportLine, ReadinessRow};
use super::{Nav, VERSION, render, see_other};
use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::domain::Project;
use crate::domain::status::AgreementKind;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::extract::PageUser;
use crate::http::json::ApiForm;
use crate::http::pages::PageError;
use crate::state::AppState;
use crate::workflow;
use askama::Template;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;
use serde::Deserialize;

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
    /// Time per annotation type: the type names, then a row per batch.
    effort_names: [&'static str; 7],
    effort: Vec<super::dashboard_effort::EffortRow>,
    /// The episode checks: per batch, checked episodes and the share flagged per code.
    checks: super::dashboard_checks::ChecksCard,
    /// The automation: correction rates per source and batch, the detectors' evaluation.
    automation: super::dashboard_corrections::AutomationCards,
    event_frames: i64,
    boundary_frames: i64,
    /// Failure causes: the cause names, then per batch and per operator its row of shares.
    cause_names: [&'static str; 5],
    cause_tables: Vec<(&'static str, Vec<CauseLine>)>,
    expected_min: u32,
    expected_max: u32,
    holds: Vec<HoldRow>,
    tier1_enabled: bool,
    tier1_settings: String,
    tier1: Vec<Tier1Row>,
    held_slots: i64,
    auto_accepted: i64,
    error: Option<String>,
    /// Leads and admins: batch readiness and the project's exports.
    export: Option<(Vec<ReadinessRow>, Vec<ExportLine>)>,
}

/// One group's failure causes as the page shows them: "n (p%)" of its annotations per cause,
/// and the largest share marked when it is 40% or more (the lead's "retrain the operator").
struct CauseLine {
    group: String,
    annotations: usize,
    failures: usize,
    cells: Vec<(String, bool)>,
}

impl CauseLine {
    fn of(r: &crate::workflow::failure_causes::CauseRow) -> CauseLine {
        let share = |n: usize| if r.annotations == 0 { 0.0 } else { n as f64 / r.annotations as f64 };
        let top = r.by_cause.iter().copied().max().unwrap_or(0);
        let cells = r
            .by_cause
            .iter()
            .map(|&n| {
                let text = if n == 0 { "–".to_owned() } else { format!("{n} ({:.0}%)", 100.0 * share(n)) };
                (text, n > 0 && n == top && share(n) >= 0.4)
            })
            .collect();
        CauseLine { group: r.group.clone(), annotations: r.annotations, failures: r.failures(), cells }
    }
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
    match workflow::holds::reopen(&state, &user, id, batch_id, &f.note).await {
        Ok(_) => Ok(see_other(&format!("/projects/{id}/dashboard"))),
        Err(e @ (Error::Invalid { .. } | Error::Conflict(_))) => {
            let (status, _) = e.status_and_code();
            page(&state, &user, id, status, Some(e.public_message())).await
        }
        Err(e) => Err(e.into()),
    }
}

/// `POST /projects/{id}/exports` (leads): starts an export and returns to the dashboard's
/// export list; a refusal re-renders the dashboard with the reason.
pub async fn export(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    ApiForm(f): ApiForm<ExportForm>,
) -> Result<Response, PageError> {
    match workflow::export_jobs::start(&state, &user, id, &f.request()).await {
        Ok(_) => Ok(see_other(&format!("/projects/{id}/dashboard#exports"))),
        Err(e @ (Error::Invalid { .. } | Error::Conflict(_))) => {
            let (status, _) = e.status_and_code();
            page(&state, &user, id, status, Some(e.public_message())).await
        }
        Err(e) => Err(e.into()),
    }
}

async fn page(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
    status: StatusCode,
    error: Option<String>,
) -> Result<Response, PageError> {
    let d = workflow::dashboard::load(state, user, id).await?;
    let protocol = &d.protocol;
    let (ship, reconcile) = (protocol.thresholds.ship, protocol.thresholds.reconcile);
    let batches = rows::batches(&d.report, &d.history, &d.readiness, ship, reconcile);
    let lead = authz::may(user, ProjectAction::ManageProtocol);
    let holds = rows::holds(&d.report, lead, d.protocol_version);
    let auto_accepted = d.tier1.iter().map(|t| t.auto_accepted).sum();
    let tier1 = rows::tier1(d.tier1);
    let (gates, rejection_summary, rejection_warning) = rows::gates(&d.submissions);
    let annotators = rows::annotators(&d.submissions, d.protocol.expected_secs.max);
    let (sizes, slots, t1) = (d.sizes, d.slots, protocol.tier1);
    let export = d.exports.map(|exports| exports::section(d.readiness, exports));
    let page = DashboardPage {
        nav: Nav::of(user),
        section: "projects",
        version: VERSION,
        project: d.project,
        protocol_version: d.protocol_version,
        ship,
        reconcile,
        type_names: AgreementKind::ALL.iter().map(|t| t.as_str().replace('_', " ")).collect(),
        batches,
        gates,
        rejection_summary,
        rejection_warning,
        unassigned: slots.unassigned,
        held_slots: slots.held,
        auto_accepted,
        episodes: sizes.episodes,
        overlap: protocol.overlap,
        in_progress: sizes.in_progress,
        submitted: sizes.submitted,
        to_reconcile: sizes.to_reconcile,
        annotators,
        effort_names: crate::domain::effort::TypeTimes::NAMES,
        effort: super::dashboard_effort::rows(&d.type_times),
        checks: super::dashboard_checks::card(&d.checks.totals, &d.checks.codes),
        event_frames: protocol.thresholds.event_frames,
        boundary_frames: protocol.thresholds.boundary_frames,
        automation: super::dashboard_corrections::cards(
            &d.corrections,
            protocol.thresholds.event_frames,
            protocol.thresholds.boundary_frames,
        ),
        cause_names: crate::domain::protocol::FAILURE_CAUSES,
        cause_tables: vec![
            ("Batch", d.causes.0.iter().map(CauseLine::of).collect()),
            ("Operator", d.causes.1.iter().map(CauseLine::of).collect()),
        ],
        expected_min: protocol.expected_secs.min,
        expected_max: protocol.expected_secs.max,
        holds,
        tier1_enabled: t1.enabled,
        tier1_settings: format!(
            "pre-labels with confidence ≥ {} are accepted automatically; {:.0}% of each batch is spot-checked",
            t1.min_confidence,
            t1.spot_check * 100.0
        ),
        tier1,
        error,
        export,
    };
    Ok(render(status, &page))
}
