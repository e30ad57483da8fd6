//! The current user: `GET /api/v1/me`, password change, API tokens.

use crate::auth::CurrentUser;
use crate::domain::{ApiToken, Project, User};
use crate::error::{Error, OrNotFound};
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use axum::Json;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The current user and the projects they can see.
#[derive(Serialize, ToSchema)]
pub struct MeResponse {
    pub user: User,
    /// Projects visible to the user (all, for an admin).
    pub projects: Vec<Project>,
}

/// Who am I.
#[utoipa::path(get, path = "/api/v1/me", tag = "me",
    responses((status = 200, body = MeResponse), (status = 401, body = ErrorBody)))]
pub async fn me(State(state): State<AppState>, user: CurrentUser) -> Result<Json<MeResponse>, Error> {
    let projects = state.store.projects_visible_to(&user.user).await?;
    Ok(Json(MeResponse { user: user.user, projects }))
}

/// A password change.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PasswordChange {
    /// The password in use now.
    pub current_password: String,
    /// The new password, 12 to 1024 characters.
    #[schema(min_length = 12, max_length = 1024)]
    pub new_password: String,
}

/// Changes the password; other sessions of the user end.
#[utoipa::path(post, path = "/api/v1/me/password", tag = "me", request_body = PasswordChange,
    responses((status = 204, description = "Changed"), (status = 401, body = ErrorBody),
        (status = 422, description = "Wrong current password or weak new one", body = ErrorBody)))]
pub async fn change_password(
    State(state): State<AppState>,
    user: CurrentUser,
    ApiJson(req): ApiJson<PasswordChange>,
) -> Result<StatusCode, Error> {
    crate::workflow::accounts::change_password(&state, &user, &req.current_password, &req.new_password).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// A new token's label.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TokenRequest {
    /// What the token is for: at most 100 characters, without control characters.
    #[serde(default)]
    #[schema(max_length = 100, pattern = r"^[^\u0000-\u001f\u007f-\u009f]*$")]
    pub label: String,
}

/// A new token: its metadata and the secret, shown this once.
#[derive(Serialize, ToSchema)]
pub struct NewToken {
    /// Metadata.
    #[serde(flatten)]
    pub meta: ApiToken,
    /// The secret, for `Authorization: Bearer …`. Not retrievable later.
    pub token: String,
}

/// The user's API tokens (metadata only).
#[utoipa::path(get, path = "/api/v1/me/tokens", tag = "me",
    responses((status = 200, body = [ApiToken]), (status = 401, body = ErrorBody)))]
pub async fn list_tokens(State(state): State<AppState>, user: CurrentUser) -> Result<Json<Vec<ApiToken>>, Error> {
    Ok(Json(state.store.list_tokens(user.user.id).await?))
}

/// Creates an API token carrying the user's role.
#[utoipa::path(post, path = "/api/v1/me/tokens", tag = "me", request_body = TokenRequest,
    responses((status = 201, body = NewToken), (status = 401, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create_token(
    State(state): State<AppState>,
    user: CurrentUser,
    ApiJson(req): ApiJson<TokenRequest>,
) -> Result<(StatusCode, Json<NewToken>), Error> {
    let (meta, token) = crate::workflow::accounts::create_token(&state, &user, &req.label).await?;
    Ok((StatusCode::CREATED, Json(NewToken { meta, token })))
}

/// Revokes one of the user's tokens.
#[utoipa::path(delete, path = "/api/v1/me/tokens/{id}", tag = "me", params(("id" = i64, Path, description = "Token id")),
    responses((status = 204, description = "Revoked"), (status = 404, body = ErrorBody)))]
pub async fn delete_token(
    State(state): State<AppState>,
    user: CurrentUser,
    Path(id): Path<i64>,
) -> Result<StatusCode, Error> {
    state
        .store
        .delete_token(user.user.id, id)
        .await
        .or_not_found(|| Error::NotFound(format!("token {id} not found")))?;
    Ok(StatusCode::NO_CONTENT)
}
