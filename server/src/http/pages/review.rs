//! The lead's batch review (`/projects/{id}/batches/{batch_id}/review`): the batch's episodes
//! with their automated pre-labels, tier-1 routes, states and flags, and bulk actions on the
//! selected ones (accept the pre-labels as tier 1, send to tier 2, exclude with a reason,
//! include again), the same operation as `POST /api/v1/projects/{id}/bulk`.

use super::episodes::{flags, prelabel_text};
use super::{Nav, VERSION, render};
use crate::authz::{self, ProjectAction};
use crate::domain::tier1::Route;
use crate::error::Error;
use crate::http::extract::PageUser;
use crate::http::json::ApiForm;
use crate::http::pages::PageError;
use crate::state::AppState;
use crate::workflow::browse::facts;
use crate::workflow::bulk::{self, BulkAction, BulkReport};
use askama::Template;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;

struct Row {
    id: i64,
    source: String,
    frames: i64,
    state: &'static str,
    state_key: &'static str,
    prelabel: String,
    route: &'static str,
    annotations: usize,
    flags: Vec<String>,
    selected: bool,
}

#[derive(Template)]
#[template(path = "review.html")]
struct ReviewPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    project: crate::domain::Project,
    batch_id: i64,
    batch: String,
    browse_href: String,
    rows: Vec<Row>,
    with_prelabel: usize,
    accepted: usize,
    excluded: usize,
    notice: Option<String>,
    unchanged: Vec<String>,
    error: Option<String>,
    reason: String,
}

fn route_text(r: Option<Route>) -> &'static str {
    match r {
        Some(Route::AutoAccepted) => "accepted (tier 1)",
        Some(Route::SpotCheck) => "spot-check",
        Some(Route::Escalated) => "tier 2",
        None => "",
    }
}

/// What the page shows after a POST: the report or the refusal, and the form's values.
#[derive(Default)]
struct Outcome {
    report: Option<BulkReport>,
    error: Option<String>,
    selected: Vec<i64>,
    reason: String,
}

async fn page(
    state: &AppState,
    user: &crate::auth::CurrentUser,
    id: i64,
    batch_id: i64,
    out: Outcome,
    status: StatusCode,
) -> Result<Response, PageError> {
    authz::project(state, user, id, ProjectAction::Triage).await?;
    let (project, here) = facts(state, user, id, &crate::db::Scope::Batch(batch_id)).await?;
    let batch = match here.first() {
        Some(e) => e.batch.clone(),
        None => return Err(Error::NotFound(format!("batch {batch_id} has no episodes in this project")).into()),
    };
    let rows: Vec<Row> = here
        .iter()
        .map(|e| Row {
            id: e.id,
            source: e.source_name.clone(),
            frames: e.frame_count,
            state: e.state().label(),
            state_key: e.state().as_str(),
            prelabel: prelabel_text(e),
            route: route_text(e.route),
            annotations: e.annotations,
            flags: flags(e),
            selected: out.selected.contains(&e.id),
        })
        .collect();
    let (notice, unchanged) = match &out.report {
        Some(r) => {
            let n = r.changed;
            let words = r.action.done_words();
            let notice = format!("{n} episode{} {words}.", if n == 1 { "" } else { "s" });
            let unchanged = r
                .items
                .iter()
                .filter(|i| !i.changed)
                .map(|i| format!("episode {}: {}", i.episode_id, i.why_not.as_deref().unwrap_or("unchanged")))
                .collect();
            (Some(notice), unchanged)
        }
        None => (None, Vec::new()),
    };
    let body = ReviewPage {
        nav: Nav::of(user),
        section: "projects",
        version: VERSION,
        with_prelabel: here.iter().filter(|e| e.prelabel.is_some()).count(),
        accepted: here.iter().filter(|e| e.route == Some(Route::AutoAccepted)).count(),
        excluded: here.iter().filter(|e| e.excluded.is_some()).count(),
        project,
        batch_id,
        browse_href: format!("/projects/{id}/episodes?batch={}", super::encode_component(&batch)),
        batch,
        rows,
        notice,
        unchanged,
        error: out.error,
        reason: out.reason,
    };
    Ok(render(status, &body))
}

/// `GET /projects/{id}/batches/{batch_id}/review` (leads).
pub async fn show(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    Path((id, batch_id)): Path<(i64, i64)>,
) -> Result<Response, PageError> {
    page(&state, &user, id, batch_id, Outcome::default(), StatusCode::OK).await
}

/// `POST /projects/{id}/batches/{batch_id}/review`: `action`, one `episode` per selected
/// episode, and `reason` (for `exclude`). The page comes back with what changed, or with the
/// refusal and the selection kept.
pub async fn apply(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    Path((id, batch_id)): Path<(i64, i64)>,
    ApiForm(pairs): ApiForm<Vec<(String, String)>>,
) -> Result<Response, PageError> {
    let mut out = Outcome::default();
    let mut action = None;
    for (k, v) in pairs {
        match k.as_str() {
            "episode" => out
                .selected
                .push(v.parse().map_err(|_| Error::invalid("episode", format!("{v:?} is not an episode id")))?),
            "action" => action = Some(v),
            "reason" => out.reason = v,
            _ => {}
        }
    }
    let action = match action.as_deref() {
        Some("approve") => BulkAction::Approve,
        Some("send_to_tier2") => BulkAction::SendToTier2,
        Some("exclude") => BulkAction::Exclude,
        Some("include") => BulkAction::Include,
        other => return Err(Error::invalid("action", format!("{other:?} is not a bulk action")).into()),
    };
    let reason = (!out.reason.is_empty()).then_some(out.reason.as_str());
    match bulk::apply(&state, &user, id, action, &out.selected, reason).await {
        Ok(report) => {
            out.report = Some(report);
            out.selected.clear();
            out.reason.clear();
            page(&state, &user, id, batch_id, out, StatusCode::OK).await
        }
        Err(e @ Error::Invalid { .. }) => {
            let (status, _) = e.status_and_code();
            out.error = Some(e.public_message());
            page(&state, &user, id, batch_id, out, status).await
        }
        Err(e) => Err(e.into()),
    }
}
