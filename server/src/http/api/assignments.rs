//! Assignments: the next episode to annotate, autosaved drafts, view-analytics heartbeats,
//! and submission of the annotation record.

use crate::auth::CurrentUser;
use crate::authz::{self, AssignmentAction, ProjectAction};
use crate::db::{Assignment, AssignmentListed};
use crate::domain::annotation::{self, Record};
use crate::domain::gates::{self, Gate};
use crate::domain::protocol_spec::Protocol;
use crate::domain::views::{Heartbeat, ViewStats};
use crate::error::{Error, OrNotFound};
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use axum::Json;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

/// An assignment with what the annotate page needs to resume it.
#[derive(Serialize, ToSchema)]
pub struct AssignmentView {
    /// The assignment.
    pub assignment: Assignment,
    /// The last autosaved draft, exactly as saved (null before the first save).
    pub draft: Option<serde_json::Value>,
    /// The submitted record, once submitted.
    pub annotation: Option<serde_json::Value>,
    /// The protocol the record is checked against (the project's current version).
    pub protocol: Protocol,
    /// Its version.
    pub protocol_version: i64,
    /// View analytics so far.
    pub views: ViewStats,
    /// Fraction of reference-camera frames displayed so far.
    pub coverage: f64,
    /// The gates of the latest submit when it was rejected (the reasons to show).
    pub rejection: Option<Vec<Gate>>,
}

fn parse_json(text: Option<String>) -> Result<Option<serde_json::Value>, Error> {
    text.map(|t| serde_json::from_str(&t).map_err(|e| Error::Internal(anyhow::anyhow!("stored JSON: {e}")))).transpose()
}

async fn view_of(
    state: &AppState,
    a: Assignment,
    frames: i64,
    reference: &str,
    project: &crate::domain::Project,
) -> Result<AssignmentView, Error> {
    let (protocol_version, protocol) =
        state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?;
    let draft = parse_json(state.store.draft(a.id).await?)?;
    let annotation = parse_json(state.store.annotation(a.id).await?)?;
    let views = state.store.views(a.id).await?;
    let coverage = views.coverage(reference, frames);
    let rejection = match state.store.latest_submission(a.id).await? {
        Some((status, gates)) if status == "rejected" && a.status != "submitted" => {
            Some(serde_json::from_str(&gates).map_err(|e| Error::Internal(anyhow::anyhow!("stored gates: {e}")))?)
        }
        _ => None,
    };
    Ok(AssignmentView { assignment: a, draft, annotation, protocol, protocol_version, views, coverage, rejection })
}

/// Hands the caller their next assignment in the project: the one in progress, else a new
/// one on an episode they have not annotated. 204 when there is none.
#[utoipa::path(post, path = "/api/v1/projects/{id}/next", tag = "assignments",
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = AssignmentView), (status = 204, description = "The queue is empty"),
        (status = 404, body = ErrorBody)))]
pub async fn next(State(state): State<AppState>, user: CurrentUser, IdPath(id): IdPath) -> Result<Response, Error> {
    let project = authz::project(&state, &user, id, ProjectAction::View).await?;
    let (_, protocol) = state.store.current_protocol(id, project.task_type, state.clock.now_ms()).await?;
    let Some(a) = state.store.next_assignment_with(id, user.user.id, protocol.overlap, state.clock.now_ms()).await?
    else {
        return Ok(StatusCode::NO_CONTENT.into_response());
    };
    let e = state.episode(a.episode_id).await?;
    Ok(Json(view_of(&state, a, e.episode.frame_count, &e.episode.reference_camera, &project).await?).into_response())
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
    Ok(Json(view_of(&state, a, e.episode.frame_count, &e.episode.reference_camera, &p).await?))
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
    if a.status == "submitted" {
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

fn check_heartbeat(hb: &Heartbeat, e: &crate::domain::EpisodeDetail) -> Result<(), Error> {
    for (cam, ranges) in &hb.displayed {
        let c = e
            .cameras
            .iter()
            .find(|c| &c.name == cam)
            .ok_or_else(|| Error::invalid(format!("displayed.{cam}"), "no such camera"))?;
        if ranges.len() > 10_000 {
            return Err(Error::invalid(format!("displayed.{cam}"), "too many ranges in one heartbeat"));
        }
        for (i, [a, b]) in ranges.iter().enumerate() {
            if *a < 0 || a > b || *b >= c.frame_count {
                return Err(Error::invalid(
                    format!("displayed.{cam}[{i}]"),
                    format!("must be [first, last] with 0 <= first <= last < {}", c.frame_count),
                ));
            }
        }
    }
    if !(0..=600_000).contains(&hb.active_ms) {
        return Err(Error::invalid("active_ms", "must be between 0 and 600000 per heartbeat"));
    }
    if hb.speeds.iter().any(|s| !(s.is_finite() && *s > 0.0 && *s <= 16.0)) || hb.speeds.len() > 32 {
        return Err(Error::invalid("speeds", "playback speeds are between 0 and 16"));
    }
    if hb.seeks < 0 || hb.first_input_ms.is_some_and(|t| t < 0) {
        return Err(Error::invalid("seeks", "counts and times cannot be negative"));
    }
    Ok(())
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
    let (_, e, _) = authz::assignment(&state, &user, id, AssignmentAction::Work).await?;
    check_heartbeat(&hb, &e)?;
    let stats = state.store.add_heartbeat(id, &hb, state.clock.now_ms()).await?;
    Ok(Json(HeartbeatReply {
        coverage: stats.coverage(&e.episode.reference_camera, e.episode.frame_count),
        active_ms: stats.active_ms,
    }))
}

/// The outcome of a submit.
#[derive(Serialize, ToSchema)]
pub struct Submitted {
    /// `accepted`, or `rejected` by a quality gate (the assignment stays with the annotator).
    pub status: &'static str,
    /// The assignment.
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
    let (a, e, p) = authz::assignment(&state, &user, id, AssignmentAction::Work).await?;
    let (version, protocol) = state.store.current_protocol(p.id, p.task_type, state.clock.now_ms()).await?;
    annotation::validate(&record, e.episode.frame_count, &protocol)?;
    let text = serde_json::to_string(&record).map_err(Error::internal)?;
    let now = state.clock.now_ms();
    if a.status == "submitted" {
        // Already accepted: the same record is a no-op, another one a conflict.
        let (stored, _) = state.store.submit(&a, &text, record.success, "[]", version, now).await?;
        if stored != text {
            return Err(Error::Conflict("this assignment was already submitted with a different record".into()));
        }
        let record = serde_json::from_str(&stored).map_err(Error::internal)?;
        let gates = match state.store.latest_submission(id).await? {
            Some((_, g)) => serde_json::from_str(&g).unwrap_or_default(),
            None => Vec::new(),
        };
        return Ok((StatusCode::OK, Json(Submitted { status: "accepted", assignment: a, record, gates })));
    }
    let views = state.store.views(id).await?;
    let coverage = views.coverage(&e.episode.reference_camera, e.episode.frame_count);
    let others = state.store.own_batch_instructions(user.user.id, e.episode.id).await?;
    let route = state.store.episode_route(e.episode.id).await?;
    let ctx = gates::Context {
        views: &views,
        coverage,
        min_coverage: protocol.thresholds.coverage,
        expected_min_secs: protocol.expected_secs.min,
        speed_fraction: protocol.thresholds.speed,
        phases: &protocol.phases,
        language: protocol.language,
        vocabulary: &protocol.vocabulary,
        own_other_instructions: &others,
        episodes_differ: protocol.episodes_differ,
        prelabel_success: state.store.prelabel(e.episode.id).await?.map(|p| p.0),
        tier1_route: route.as_ref().map(|r| r.route.as_str()),
    };
    let verdicts = gates::check(&record, &ctx);
    let gates_json = serde_json::to_string(&verdicts).map_err(Error::internal)?;
    let record_json: serde_json::Value = serde_json::from_str(&text).map_err(Error::internal)?;
    if verdicts.iter().any(|g| !g.passed) {
        state.store.reject(&a, &text, &gates_json, version, now).await?;
        let failed: Vec<&str> = verdicts.iter().filter(|g| !g.passed).map(|g| g.code.as_ref()).collect();
        tracing::info!(assignment = id, gates = ?failed, "submit rejected by quality gates");
        let a = state.store.assignment(id).await?;
        return Ok((
            StatusCode::OK,
            Json(Submitted { status: "rejected", assignment: a, record: record_json, gates: verdicts }),
        ));
    }
    let (stored, created) = state.store.submit(&a, &text, record.success, &gates_json, version, now).await?;
    if !created && stored != text {
        return Err(Error::Conflict("this assignment was already submitted with a different record".into()));
    }
    if created {
        // Agreement is re-measured as annotations arrive: this may halt the batch. The
        // annotation is durable already, so a failure here is logged, not returned (the next
        // accepted submit of the batch measures again).
        if let Err(err) = crate::workflow::holds::check_batch(&state, e.episode.batch_id, version, &protocol).await {
            tracing::error!(batch = e.episode.batch_id, error = ?err, "re-measuring the batch's agreement failed");
        }
    }
    let a = state.store.assignment(id).await?;
    let status = if created { StatusCode::CREATED } else { StatusCode::OK };
    Ok((status, Json(Submitted { status: "accepted", assignment: a, record: record_json, gates: verdicts })))
}

/// Filter for the caller's assignments.
#[derive(Deserialize, IntoParams)]
pub struct MineQuery {
    /// Only this project.
    pub project: Option<i64>,
}

/// The caller's assignments (history and drafts in progress), newest first.
#[utoipa::path(get, path = "/api/v1/me/assignments", tag = "assignments", params(MineQuery),
    responses((status = 200, body = [AssignmentListed]), (status = 401, body = ErrorBody)))]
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
