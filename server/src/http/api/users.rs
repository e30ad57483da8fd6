//! User administration (admins): `GET/POST /api/v1/users`, `PATCH /api/v1/users/{id}`.

use crate::auth::CurrentUser;
use crate::domain::{Role, User};
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use crate::workflow::users::{self, UserChange};
use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A new account.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewUser {
    /// Login name: 1–64 letters, digits, `.`, `_`, `-`, starting with a letter or digit.
    #[schema(min_length = 1, max_length = 64, pattern = r"^[A-Za-z0-9][A-Za-z0-9._-]*$")]
    pub username: String,
    /// Global role.
    pub role: Role,
}

/// An account and, when one was generated, its password (shown this once).
#[derive(Serialize, ToSchema)]
pub struct UserWithPassword {
    /// The account.
    pub user: User,
    /// The generated password, when this call made one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub password: Option<String>,
}

/// Every account, by name (admins).
#[utoipa::path(get, path = "/api/v1/users", tag = "admin",
    responses((status = 200, body = [User]), (status = 403, body = ErrorBody)))]
pub async fn list(State(state): State<AppState>, user: CurrentUser) -> Result<Json<Vec<User>>, Error> {
    Ok(Json(users::list(&state, &user).await?))
}

/// Creates an account with a generated password, returned once (admins).
#[utoipa::path(post, path = "/api/v1/users", tag = "admin", request_body = NewUser,
    responses((status = 201, body = UserWithPassword), (status = 403, body = ErrorBody),
        (status = 409, description = "Name taken", body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create(
    State(state): State<AppState>,
    user: CurrentUser,
    ApiJson(body): ApiJson<NewUser>,
) -> Result<(StatusCode, Json<UserWithPassword>), Error> {
    let (created, password) = users::create(&state, &user, &body.username, body.role).await?;
    Ok((StatusCode::CREATED, Json(UserWithPassword { user: created, password: Some(password) })))
}

/// Changes an account (admins): role, disabled, a password reset (the new password returned
/// once). An admin cannot disable or demote their own account (409).
#[utoipa::path(patch, path = "/api/v1/users/{id}", tag = "admin", request_body = UserChange,
    params(("id" = i64, Path, description = "User id")),
    responses((status = 200, body = UserWithPassword), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 409, description = "Your own account", body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn update(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(change): ApiJson<UserChange>,
) -> Result<Json<UserWithPassword>, Error> {
    let (changed, password) = users::update(&state, &user, id, &change).await?;
    Ok(Json(UserWithPassword { user: changed, password }))
}
