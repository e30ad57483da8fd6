//! Assignments: the next episode to annotate, autosaved drafts, view-analytics heartbeats,
//! and submission of the annotation record.

use crate::auth::CurrentUser;
use crate::authz::{self, AssignmentAction, ProjectAction};
use crate::db::CurrentProtocol;
use crate::db::{Assignment, AssignmentListed};
use crate::domain::annotation::Record;
use crate::domain::gates::Gate;
use crate::domain::protocol_spec::Protocol;
use crate::domain::status::{AssignmentStatus, SubmitStatus};
use crate::domain::views::{Heartbeat, ViewStats};
use crate::error::{Error, OrNotFound};
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use crate::workflow::{
    self,
    submit::{self, SubmitOutcome},
};
use axum::Json;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

/// An assignment with what the annotate page needs to resume it.
#[derive(Serialize, ToSchema)]
pub struct AssignmentView {
    pub assignment: Assignment,
    /// The last autosaved draft, exactly as saved (null before the first save).
    pub draft: Option<serde_json::Value>,
    /// The submitted record, once submitted.
    pub annotation: Option<serde_json::Value>,
    /// The protocol the record is checked against (the project's current version).
    pub protocol: Protocol,
    pub protocol_version: i64,
    /// View analytics so far.
    pub views: ViewStats,
    /// Fraction of reference-camera frames displayed so far.
    pub coverage: f64,
    /// The gates of the latest submit when it was rejected (the reasons to show).
    pub rejection: Option<Vec<Gate>>,
    /// A reviewer sent the annotation back: their comment (until it is submitted again).
    pub returned: Option<crate::db::SendBack>,
}

fn parse_json(text: Option<String>) -> Result<Option<serde_json::Value>, Error> {
    text.map(|t| serde_json::from_str(&t).map_err(|e| Error::Internal(anyhow::anyhow!("stored JSON: {e}")))).transpose()
}

/// The view of assignment `a` under `protocol` (the project's current one, as the caller
/// read it): its state beyond the row in one read.
fn view_of(
    a: Assignment,
    state_of: crate::db::AssignmentState,
    e: &crate::domain::EpisodeDetail,
    protocol: CurrentProtocol,
) -> Result<AssignmentView, Error> {
    let CurrentProtocol { version: protocol_version, protocol } = protocol;
    let crate::db::AssignmentState { draft, annotation, views, latest, send_back } = state_of;
    let coverage = views.coverage(&e.episode.reference_camera, e.episode.frame_count);
    let rejection = match latest {
        Some(s) if s.status == SubmitStatus::Rejected && a.status != AssignmentStatus::Submitted => {
            Some(s.gates.into_inner())
        }
        _ => None,
    };
    let returned = if a.status == AssignmentStatus::InProgress { send_back } else { None };
    Ok(AssignmentView {
        assignment: a,
        draft: parse_json(draft)?,
        annotation: parse_json(annotation)?,
        protocol,
        protocol_version,
        views,
        coverage,
        rejection,
        returned,
    })
}

/// Hands the caller their next assignment in the project: the one in progress, else a new
/// one on an episode they have not annotated. 204 when there is none.
#[utoipa::path(post, path = "/api/v1/projects/{id}/next", tag = "assignments",
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = AssignmentView), (status = 204, description = "The queue is empty"),
        (status = 404, body = ErrorBody)))]
pub async fn next(State(state): State<AppState>, user: CurrentUser, IdPath(id): IdPath) -> Result<Response, Error> {
    let workflow::next::Next { protocol, assignment: Some(a), .. } = workflow::next::next(&state, &user, id).await?
    else {
        return Ok(StatusCode::NO_CONTENT.into_response());
    };
    let e = state.episode(a.episode_id).await?;
    let state_of = state.store.assignment_state(a.id).await?;
    Ok(Json(view_of(a, state_of, &e, protocol)?).into_response())
}

/// One assignment (the assignee, or a lead of the project).
#[utoipa::path(get, path = "/api/v1/assignments/{id}", tag = "assignments",
    params(("id" = i64, Path, description = "Assignment id")),
    responses((status = 200, body = AssignmentView), (status = 404, body = ErrorBody)))]
pub async fn show(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<AssignmentView>, Error> {
    let (a, e, p) = authz::assignment(&state, &user, id, AssignmentAction::View).await?;
    let protocol = state.store.current_protocol(p.id, p.task_type, state.clock.now_ms()).await?;
    let state_of = state.store.assignment_state(a.id).await?;
    Ok(Json(view_of(a, state_of, &e, protocol)?))
}

/// When a draft was saved.
#[derive(Serialize, ToSchema)]
pub struct Saved {
    /// Unix ms.
    pub saved_ms: i64,
}

/// Autosaves the record in progress (any JSON object; checked only on submit). A reload
/// restores exactly this.
#[utoipa::path(put, path = "/api/v1/assignments/{id}/draft", tag = "assignments", request_body = Object,
    params(("id" = i64, Path, description = "Assignment id")),
    responses((status = 200, body = Saved), (status = 404, body = ErrorBody), (status = 409, description = "Already submitted", body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn draft(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(body): ApiJson<serde_json::Value>,
) -> Result<Json<Saved>, Error> {
    let (a, _, _) = authz::assignment(&state, &user, id, AssignmentAction::Work).await?;
    if !body.is_object() {
        return Err(Error::invalid("body", "a draft is a JSON object"));
    }
    if a.status == AssignmentStatus::Submitted {
        return Err(Error::Conflict("this assignment is already submitted".into()));
    }
    let now = state.clock.now_ms();
    state.store.save_draft(id, &body.to_string(), now).await?;
    Ok(Json(Saved { saved_ms: now }))
}

/// Coverage so far, after a heartbeat.
#[derive(Serialize, ToSchema)]
pub struct HeartbeatReply {
    /// Fraction of reference-camera frames displayed so far.
    pub coverage: f64,
    /// Active time so far, ms.
    pub active_ms: i64,
}

/// View analytics from the annotate page: displayed frame ranges per camera, active time,
/// playback speeds, seeks, time to first input.
#[utoipa::path(post, path = "/api/v1/assignments/{id}/heartbeat", tag = "assignments", request_body = Heartbeat,
    params(("id" = i64, Path, description = "Assignment id")),
    responses((status = 200, body = HeartbeatReply), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn heartbeat(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(hb): ApiJson<Heartbeat>,
) -> Result<Json<HeartbeatReply>, Error> {
    let (stats, e) = submit::heartbeat(&state, &user, id, hb).await?;
    Ok(Json(HeartbeatReply {
        coverage: stats.coverage(&e.episode.reference_camera, e.episode.frame_count),
        active_ms: stats.active_ms,
    }))
}

/// The outcome of a submit.
#[derive(Serialize, ToSchema)]
pub struct Submitted {
    /// `accepted`, or `rejected` by a quality gate (the assignment stays with the annotator).
    pub status: SubmitStatus,
    pub assignment: Assignment,
    /// The record as stored (accepted) or as submitted (rejected).
    pub record: serde_json::Value,
    /// Every gate's verdict.
    pub gates: Vec<Gate>,
}

/// Submits the annotation record. It is validated against the episode and the protocol (422
/// naming the field), then judged by the quality gates (`docs/gates.md`). Accepted: stored
/// durably before the response (201; the same record again answers 200). Rejected: kept for
/// the rejection rates, and the assignment stays in progress with the reasons (200, `status:
/// "rejected"`). A different record after an accepted submit is a 409.
#[utoipa::path(post, path = "/api/v1/assignments/{id}/submit", tag = "assignments", request_body = Record,
    params(("id" = i64, Path, description = "Assignment id")),
    responses((status = 201, body = Submitted), (status = 200, description = "Rejected by a gate, or already accepted with this record", body = Submitted),
        (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn submit(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(record): ApiJson<Record>,
) -> Result<(StatusCode, Json<Submitted>), Error> {
    let as_json = |r: &Record| serde_json::to_value(r).map_err(Error::internal);
    Ok(match submit::submit(&state, &user, id, record).await? {
        SubmitOutcome::Accepted { created, assignment, record, gates } => {
            let status = if created { StatusCode::CREATED } else { StatusCode::OK };
            (status, Json(Submitted { status: SubmitStatus::Accepted, assignment, record: as_json(&record)?, gates }))
        }
        SubmitOutcome::Rejected { assignment, record, gates } => (
            StatusCode::OK,
            Json(Submitted { status: SubmitStatus::Rejected, assignment, record: as_json(&record)?, gates }),
        ),
    })
}

/// Filter for the caller's assignments.
#[derive(Deserialize, IntoParams)]
pub struct MineQuery {
    /// Only this project.
    pub project: Option<i64>,
}

/// The caller's assignments (history and drafts in progress), newest first.
#[utoipa::path(get, path = "/api/v1/me/assignments", tag = "assignments", params(MineQuery),
    responses((status = 200, body = [AssignmentListed]), (status = 401, body = ErrorBody),
        (status = 404, description = "No such project, or not one of yours", body = ErrorBody)))]
pub async fn mine(
    State(state): State<AppState>,
    user: CurrentUser,
    Query(q): Query<MineQuery>,
) -> Result<Json<Vec<AssignmentListed>>, Error> {
    if let Some(p) = q.project {
        authz::project(&state, &user, p, ProjectAction::View).await?;
    }
    Ok(Json(
        state
            .store
            .user_assignments(user.user.id, q.project)
            .await
            .or_not_found(|| Error::NotFound("no assignments".into()))?,
    ))
}
