//! The lead's dashboard: agreement per batch and type with its status, gate rejection rates,
//! queue sizes, and per-annotator figures.

use super::{Nav, VERSION, render};
use crate::auth::PageUser;
use crate::authz::{self, ProjectAction};
use crate::domain::Project;
use crate::http::IdPath;
use crate::http::api::agreement;
use crate::http::error::PageError;
use crate::state::AppState;
use askama::Template;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::Response;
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
}

struct BatchRow {
    name: String,
    episodes: usize,
    cells: Vec<Cell>,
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
}

/// `GET /projects/{id}/dashboard` (reviewers, leads, admin).
pub async fn show(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
) -> Result<Response, PageError> {
    let project = authz::project(&state, &user, id, ProjectAction::ViewAgreement).await?;
    let (protocol_version, protocol) =
        state.store.current_protocol(id, project.task_type, state.clock.now_ms()).await?;
    let report = agreement::compute(&state, &project).await?;
    let batches = report
        .batches
        .iter()
        .map(|b| BatchRow {
            name: b.batch.clone(),
            episodes: b.episodes,
            cells: TYPES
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
                    },
                    None => Cell { value: "–".into(), status: "insufficient", title: String::new() },
                })
                .collect(),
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
    crate::http::api::reconciliation::sync(&state, &project).await?;
    let (episodes, in_progress, submitted, to_reconcile) = state.store.queue_sizes(id).await?;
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
    let page = DashboardPage {
        nav: Nav::of(&user),
        section: "projects",
        version: VERSION,
        project,
        protocol_version,
        ship: protocol.thresholds.ship,
        reconcile: protocol.thresholds.reconcile,
        type_names: TYPES.iter().map(|t| t.replace('_', " ")).collect(),
        batches,
        gates,
        rejection_summary,
        rejection_warning,
        unassigned: (episodes * protocol.overlap - in_progress - submitted).max(0),
        episodes,
        overlap: protocol.overlap,
        in_progress,
        submitted,
        to_reconcile,
        annotators,
        expected_min: protocol.expected_secs.min,
    };
    Ok(render(StatusCode::OK, &page))
}
