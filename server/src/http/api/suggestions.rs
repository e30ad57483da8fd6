//! `GET /api/v1/assignments/{id}/suggestions`: the detectors' output for the annotate page,
//! when the protocol lets annotators see it (`workflow::suggestions`).

use crate::auth::CurrentUser;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::state::AppState;
use crate::workflow::suggestions::{self, Suggestions};
use axum::Json;
use axum::extract::State;

/// The detectors' suggested events, phases and success call for the episode of one of the
/// caller's assignments (the assignee only: 404 for anyone else). 403 unless the protocol
/// enables `detectors.suggestions_for_annotators`: tier-2 annotators are blind by default.
#[utoipa::path(get, path = "/api/v1/assignments/{id}/suggestions", tag = "assignments",
    params(("id" = i64, Path, description = "Assignment id")),
    responses((status = 200, body = Suggestions), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn show(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<Suggestions>, Error> {
    Ok(Json(suggestions::for_assignment(&state, &user, id).await?))
}
