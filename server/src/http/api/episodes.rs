//! Episodes of a project: listing, batches, one episode, server-side import (uploads:
//! [`super::upload`]).

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::domain::{Batch, EpisodeDetail, EpisodeSummary, batch_name, validate_row_interval};
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::ingest::import::{ImportPathError, resolve_import};
use crate::ingest::pipeline::{Outcome, Request};
use crate::ingest::ros_topics::TopicMap;
use crate::ingest::source::ReadOptions;
use crate::state::AppState;
use axum::Json;
use axum::extract::{Query, State};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

/// Paging and filtering of the episode list.
#[derive(Deserialize, IntoParams)]
pub struct ListQuery {
    /// Only this batch.
    pub batch: Option<String>,
    /// Page, from 1.
    #[serde(default = "one")]
    #[param(minimum = 1)]
    pub page: i64,
    /// Episodes per page (1–500).
    #[serde(default = "fifty")]
    #[param(minimum = 1, maximum = 500)]
    pub per_page: i64,
}

fn one() -> i64 {
    1
}
fn fifty() -> i64 {
    50
}

/// One page of episodes.
#[derive(Serialize, ToSchema)]
pub struct EpisodePage {
    pub episodes: Vec<EpisodeSummary>,
    /// Episodes matching the filter.
    pub total: i64,
    /// This page.
    pub page: i64,
    /// Page size.
    pub per_page: i64,
}

/// A project's episodes, paged, optionally of one batch.
#[utoipa::path(get, path = "/api/v1/projects/{id}/episodes", tag = "episodes",
    params(("id" = i64, Path, description = "Project id"), ListQuery),
    responses((status = 200, body = EpisodePage), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn list(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    Query(q): Query<ListQuery>,
) -> Result<Json<EpisodePage>, Error> {
    authz::project(&state, &user, id, ProjectAction::View).await?;
    if q.page < 1 {
        return Err(Error::invalid("page", "must be at least 1"));
    }
    if !(1..=500).contains(&q.per_page) {
        return Err(Error::invalid("per_page", "must be between 1 and 500"));
    }
    let crate::db::EpisodeList { episodes, total } =
        state.store.list_episodes(id, q.batch.as_deref(), q.per_page, (q.page - 1) * q.per_page).await?;
    Ok(Json(EpisodePage { episodes, total, page: q.page, per_page: q.per_page }))
}

/// A project's batches.
#[utoipa::path(get, path = "/api/v1/projects/{id}/batches", tag = "episodes",
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = [Batch]), (status = 404, body = ErrorBody)))]
pub async fn batches(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<Vec<Batch>>, Error> {
    authz::project(&state, &user, id, ProjectAction::View).await?;
    Ok(Json(state.store.batches(id).await?))
}

/// One episode: cameras, streams, timing.
#[utoipa::path(get, path = "/api/v1/episodes/{id}", tag = "episodes",
    params(("id" = i64, Path, description = "Episode id")),
    responses((status = 200, body = EpisodeDetail), (status = 404, body = ErrorBody)))]
pub async fn show(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<EpisodeDetail>, Error> {
    let e = authz::episode(&state, &user, id, ProjectAction::View).await?;
    Ok(Json((*e).clone()))
}

/// The result of an ingest request.
#[derive(Serialize, ToSchema)]
pub struct IngestReport {
    /// New episodes.
    pub ingested: usize,
    /// Episodes the project already had.
    pub already_present: usize,
    /// Files (or episodes of a file of several) refused.
    pub failed: usize,
    /// Per file, or per episode of a file of several.
    pub results: Vec<Outcome>,
}

impl IngestReport {
    pub(super) fn of(results: Vec<Outcome>) -> Self {
        let count = |f: fn(&Outcome) -> bool| results.iter().filter(|o| f(o)).count();
        IngestReport {
            ingested: count(|o| matches!(o, Outcome::Ingested { .. })),
            already_present: count(|o| matches!(o, Outcome::AlreadyPresent { .. })),
            failed: count(|o| matches!(o, Outcome::Failed { .. })),
            results,
        }
    }
}

/// The largest topic mapping accepted, bytes.
pub(super) const MAX_TOPICS_BYTES: usize = 1 << 20;

pub(super) fn read_options(state: &AppState, dt: Option<f64>, topics: Option<TopicMap>) -> Result<ReadOptions, Error> {
    let dt_secs = dt.unwrap_or(0.02);
    validate_row_interval(dt_secs)?;
    Ok(ReadOptions { dt_secs, aloha_jpeg_bgr: state.config.aloha_jpeg_bgr, topics, ..ReadOptions::default() })
}

/// A topic mapping's text (`topics`, as `cairn ingest --topics` reads a file: TOML, or JSON
/// when `json` says so or the text starts with `{`), checked; the error names the field and
/// says what the command line says.
pub(super) fn topic_map(text: &str, json: Option<bool>) -> Result<Option<TopicMap>, Error> {
    if text.trim().is_empty() {
        return Ok(None);
    }
    if text.len() > MAX_TOPICS_BYTES {
        return Err(Error::invalid("topics", format!("the topic mapping is larger than {MAX_TOPICS_BYTES} bytes")));
    }
    TopicMap::parse(text, json).map(Some).map_err(|e| Error::invalid("topics", e))
}

/// An import from a folder on the server.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ImportRequest {
    /// A file or folder inside one of the configured `import_roots`.
    pub path: String,
    /// Batch (default "default"): 1–100 characters, not blank, without control characters.
    #[serde(default)]
    #[schema(
        max_length = 100,
        pattern = r"^[^\u0000-\u001f\u007f-\u009f]*[^\u0000-\u0020\u007f-\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000][^\u0000-\u001f\u007f-\u009f]*$"
    )]
    pub batch: Option<String>,
    /// Row interval for ALOHA files, seconds: at least 0.000001, below 10 (default 0.02).
    #[serde(default)]
    #[schema(minimum = 0.000001, exclusive_maximum = 10.0)]
    pub dt: Option<f64>,
    /// ROS 2 bags: the topic mapping's text, as `cairn ingest --topics` reads a file (TOML, or
    /// JSON when it starts with `{`; docs/formats.md), at most 1 MiB. It applies to every bag
    /// of the import.
    #[serde(default)]
    #[schema(max_length = 1048576)]
    pub topics: Option<String>,
}

/// Imports episode files from a folder on the server (recursively). Only paths inside the
/// configured `import_roots` are read: every file is opened below its root without following
/// links, files with several hard links are refused (unless `import_allow_hard_links`), and
/// the checked file is copied before it is parsed (`docs/security.md`).
#[utoipa::path(post, path = "/api/v1/projects/{id}/import", tag = "episodes", request_body = ImportRequest,
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = IngestReport), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn import(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(req): ApiJson<ImportRequest>,
) -> Result<Json<IngestReport>, Error> {
    authz::project(&state, &user, id, ProjectAction::Ingest).await?;
    let batch = batch_name(req.batch.as_deref().unwrap_or("default"))?;
    let topics = topic_map(req.topics.as_deref().unwrap_or(""), None)?;
    let options = read_options(&state, req.dt, topics)?;
    let target = resolve_import(&state.config.import_roots, &req.path).map_err(|e| match e {
        ImportPathError::Disabled => Error::Forbidden(e.to_string()),
        ImportPathError::Refused(field) => field.into(),
    })?;
    let template = Request {
        project_id: id,
        batch,
        path: std::path::PathBuf::new(),
        source_name: String::new(),
        created_by: Some(user.user.id),
        options,
    };
    let results =
        crate::ingest::import::ingest_all(&state.ingestor, target, state.config.import_allow_hard_links, template)
            .await
            .map_err(|e| match e {
                crate::ingest::import::ImportError::List(e) => Error::invalid("path", e),
                crate::ingest::import::ImportError::Store(e) => e.into(),
            })?;
    Ok(Json(IngestReport::of(results)))
}
