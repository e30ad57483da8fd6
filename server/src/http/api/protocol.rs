//! The project's versioned protocol: read it, save a new version (leads), attach edge-case
//! notes (reviewers).

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::CurrentProtocol;
use crate::db::{ProtocolNote, ProtocolVersion};
use crate::domain::protocol_spec::Protocol;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The current protocol with its history.
#[derive(Serialize, ToSchema)]
pub struct ProtocolView {
    /// Current version.
    pub version: i64,
    /// Its body.
    pub protocol: Protocol,
    /// Every version, newest first.
    pub versions: Vec<ProtocolVersion>,
    /// Edge-case notes, newest first.
    pub notes: Vec<ProtocolNote>,
}

async fn view(state: &AppState, project: &crate::domain::Project) -> Result<ProtocolView, Error> {
    let CurrentProtocol { version, protocol } =
        state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?;
    Ok(ProtocolView {
        version,
        protocol,
        versions: state.store.protocol_versions(project.id).await?,
        notes: state.store.protocol_notes(project.id).await?,
    })
}

/// The project's current protocol (version 1 is its task type's defaults).
#[utoipa::path(get, path = "/api/v1/projects/{id}/protocol", tag = "protocol",
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = ProtocolView), (status = 404, body = ErrorBody)))]
pub async fn show(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<ProtocolView>, Error> {
    let project = authz::project(&state, &user, id, ProjectAction::View).await?;
    Ok(Json(view(&state, &project).await?))
}

/// Saves a new protocol version (leads). New annotations are made under it; earlier ones keep
/// the version they were made under.
#[utoipa::path(put, path = "/api/v1/projects/{id}/protocol", tag = "protocol", request_body = Protocol,
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 201, body = ProtocolView), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn save(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(p): ApiJson<Protocol>,
) -> Result<(StatusCode, Json<ProtocolView>), Error> {
    crate::workflow::protocols::save_protocol(&state, &user, id, &p).await?;
    let project = authz::project(&state, &user, id, ProjectAction::View).await?;
    Ok((StatusCode::CREATED, Json(view(&state, &project).await?)))
}

/// An edge-case note.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewNote {
    /// The version it amends, one that exists (default: the current one).
    #[serde(default)]
    #[schema(minimum = 1)]
    pub version: Option<i64>,
    /// The note ("a cup knocked over but upright at the end counts as success"), 1–4000
    /// characters, not blank.
    #[schema(
        max_length = 4000,
        pattern = r"[^\u0009-\u000d\u0020\u0085\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000]"
    )]
    pub text: String,
}

/// Attaches an edge-case note to a protocol version (reviewers, leads).
#[utoipa::path(post, path = "/api/v1/projects/{id}/protocol/notes", tag = "protocol", request_body = NewNote,
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 201, body = ProtocolNote), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn note(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(n): ApiJson<NewNote>,
) -> Result<(StatusCode, Json<ProtocolNote>), Error> {
    Ok((
        StatusCode::CREATED,
        Json(crate::workflow::protocols::add_protocol_note(&state, &user, id, n.version, &n.text).await?),
    ))
}
