//! An episode's applied clock offsets (`POST /api/v1/episodes/{id}/clock-offsets`, leads) and a
//! project's joint limits per robot (`GET`/`PUT /api/v1/projects/{id}/robot-limits`): the
//! corrections a lead makes to what the checks read (`workflow::timing`).

use crate::auth::CurrentUser;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use crate::workflow::timing::{self, ClockOffset, ClockOffsetRequest, RobotLimitSet};
use axum::Json;
use axum::extract::State;

/// Applies a clock offset to one camera or stream of an episode (leads): its stamp `t` is
/// placed at `t − offset_ms` in the alignment (frame values, stream windows, exports). 0
/// reverts to the recorded timing. Recorded in the audit log with the value it replaced.
#[utoipa::path(post, path = "/api/v1/episodes/{id}/clock-offsets", tag = "episodes", request_body = ClockOffsetRequest,
    params(("id" = i64, Path, description = "Episode id")),
    responses((status = 200, body = ClockOffset), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn set_clock_offset(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(req): ApiJson<ClockOffsetRequest>,
) -> Result<Json<ClockOffset>, Error> {
    Ok(Json(timing::set_clock_offset(&state, &user, id, &req).await?))
}

/// The joint limits the project configures per robot (members).
#[utoipa::path(get, path = "/api/v1/projects/{id}/robot-limits", tag = "projects",
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = RobotLimitSet), (status = 404, body = ErrorBody)))]
pub async fn robot_limits(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<RobotLimitSet>, Error> {
    Ok(Json(timing::robot_limits(&state, &user, id).await?))
}

/// Replaces the project's joint limits per robot (leads); the `joint_limit` check reads them
/// for joint streams whose file carries no limits, from the next check on.
#[utoipa::path(put, path = "/api/v1/projects/{id}/robot-limits", tag = "projects", request_body = RobotLimitSet,
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = RobotLimitSet), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn save_robot_limits(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(set): ApiJson<RobotLimitSet>,
) -> Result<Json<RobotLimitSet>, Error> {
    Ok(Json(timing::save_robot_limits(&state, &user, id, &set).await?))
}
