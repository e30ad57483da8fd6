//! Episodes of a project: listing, batches, one episode, upload and server-side import.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::domain::{Batch, EpisodeDetail, EpisodeSummary, batch_name, parse_row_interval, validate_row_interval};
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::ingest::import::{ImportPathError, resolve_import};
use crate::ingest::pipeline::{Outcome, Request};
use crate::ingest::ros_topics::TopicMap;
use crate::ingest::source::ReadOptions;
use crate::ingest::spool::SpoolFile;
use crate::state::AppState;
use axum::Json;
use axum::extract::{Multipart, Query, State};
use axum::http::StatusCode;
use serde::{Deserialize, Serialize};
use tokio::io::AsyncWriteExt;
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
    fn of(results: Vec<Outcome>) -> Self {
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
const MAX_TOPICS_BYTES: usize = 1 << 20;

fn read_options(state: &AppState, dt: Option<f64>, topics: Option<TopicMap>) -> Result<ReadOptions, Error> {
    let dt_secs = dt.unwrap_or(0.02);
    validate_row_interval(dt_secs)?;
    Ok(ReadOptions { dt_secs, aloha_jpeg_bgr: state.config.aloha_jpeg_bgr, topics, ..ReadOptions::default() })
}

/// A topic mapping's text (`topics`, as `cairn ingest --topics` reads a file: TOML, or JSON
/// when `json` says so or the text starts with `{`), checked; the error names the field and
/// says what the command line says.
fn topic_map(text: &str, json: Option<bool>) -> Result<Option<TopicMap>, Error> {
    if text.trim().is_empty() {
        return Ok(None);
    }
    if text.len() > MAX_TOPICS_BYTES {
        return Err(Error::invalid("topics", format!("the topic mapping is larger than {MAX_TOPICS_BYTES} bytes")));
    }
    TopicMap::parse(text, json).map(Some).map_err(|e| Error::invalid("topics", e))
}

/// Uploads one episode file (multipart: an optional `batch` text field and a `file` field;
/// `dt` for ALOHA's row interval; `topics` for a ROS 2 bag's topic mapping). The file is streamed to disk, then parsed out of process.
/// The upload form (`multipart/form-data`), as the document describes it; the handler reads
/// the parts as they stream in.
#[derive(ToSchema)]
#[expect(dead_code, reason = "a schema: the handler reads the multipart stream itself")]
pub struct UploadForm {
    /// Batch (default "default"): 1–100 characters, not blank, without control characters.
    #[schema(
        max_length = 100,
        pattern = r"^[^\u0000-\u001f\u007f-\u009f]*[^\u0000-\u0020\u007f-\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000][^\u0000-\u001f\u007f-\u009f]*$"
    )]
    batch: Option<String>,
    /// Row interval for ALOHA files, seconds: at least 0.000001, below 10 (default 0.02).
    #[schema(minimum = 0.000001, exclusive_maximum = 10.0)]
    dt: Option<f64>,
    /// ROS 2 bags: the topic mapping, as `cairn ingest --topics` reads it (TOML, or JSON: a file
    /// part named `*.json`, or text starting with `{`; docs/formats.md), at most 1 MiB.
    #[schema(max_length = 1048576)]
    topics: Option<String>,
    /// The episode file (HDF5, or a bare ROS 2 `.mcap`).
    #[schema(value_type = String, format = Binary)]
    file: Vec<u8>,
}

/// 201 for a new episode, 200 when the project already has this content, 422 when the file
/// is refused (the message names the dataset at fault). A file of several episodes
/// (robomimic) is answered with an [`IngestReport`], one result per episode: 201 when any is
/// new, 200 when the project had them all, 422 when every one was refused.
#[utoipa::path(post, path = "/api/v1/projects/{id}/episodes", tag = "episodes",
    params(("id" = i64, Path, description = "Project id")),
    request_body(content = UploadForm, content_type = "multipart/form-data"),
    responses((status = 201, body = Outcome, description = "A new episode (a file of several: an IngestReport)"),
        (status = 200, description = "Already present (a file of several: an IngestReport)", body = Outcome),
        (status = 403, body = ErrorBody), (status = 404, body = ErrorBody), (status = 413, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn upload(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    mut form: Multipart,
) -> Result<axum::response::Response, Error> {
    use axum::response::IntoResponse;
    authz::project(&state, &user, id, ProjectAction::Ingest).await?;
    // The spooled file is removed when `spool` is dropped: on every return, and when the
    // client disconnects and this future is dropped mid-upload.
    let dir = state.ingestor.spool_dir.clone();
    let spool = tokio::task::spawn_blocking(move || SpoolFile::create(&dir))
        .await
        .map_err(|e| Error::Internal(e.into()))?
        .map_err(|e| Error::Internal(e.into()))?;
    let mut outcomes = receive_and_ingest(&state, &user, id, &mut form, &spool).await?;
    drop(spool);
    if outcomes.len() > 1 {
        let report = IngestReport::of(outcomes);
        return match (report.ingested, report.already_present) {
            (0, 0) => {
                let errors: Vec<&str> = report
                    .results
                    .iter()
                    .filter_map(|o| if let Outcome::Failed { error, .. } = o { Some(error.as_str()) } else { None })
                    .collect();
                Err(Error::invalid("file", errors.join("; ")))
            }
            (0, _) => Ok((StatusCode::OK, Json(report)).into_response()),
            _ => Ok((StatusCode::CREATED, Json(report)).into_response()),
        };
    }
    match outcomes.pop() {
        Some(outcome @ Outcome::Ingested { .. }) => Ok((StatusCode::CREATED, Json(outcome)).into_response()),
        Some(outcome @ Outcome::AlreadyPresent { .. }) => Ok((StatusCode::OK, Json(outcome)).into_response()),
        Some(Outcome::Failed { error, .. }) => Err(Error::invalid("file", error)),
        None => Err(Error::invalid("file", "the file holds no episode")),
    }
}

async fn receive_and_ingest(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    form: &mut Multipart,
    spool: &SpoolFile,
) -> Result<Vec<Outcome>, Error> {
    let too_large =
        || Error::PayloadTooLarge(format!("uploads are limited to {} bytes", state.config.max_upload_bytes));
    let (mut batch, mut dt, mut name, mut topics) = ("default".to_owned(), None, None, None);
    while let Some(mut field) = form.next_field().await.map_err(|e| multipart_error(&e))? {
        match field.name() {
            Some("batch") => batch = field.text().await.map_err(|e| multipart_error(&e))?,
            Some("dt") => {
                let text = field.text().await.map_err(|e| multipart_error(&e))?;
                dt = Some(parse_row_interval(&text)?);
            }
            Some("topics") => {
                let json = field.file_name().map(|n| n.ends_with(".json"));
                let mut text = Vec::new();
                while let Some(chunk) = field.chunk().await.map_err(|e| multipart_error(&e))? {
                    if text.len() + chunk.len() > MAX_TOPICS_BYTES {
                        return Err(Error::invalid(
                            "topics",
                            format!("the topic mapping is larger than {MAX_TOPICS_BYTES} bytes"),
                        ));
                    }
                    text.extend_from_slice(&chunk);
                }
                let text = String::from_utf8(text).map_err(|_| Error::invalid("topics", "is not UTF-8 text"))?;
                topics = topic_map(&text, json)?;
            }
            Some("file") if name.is_some() => {
                return Err(Error::invalid("file", "only one file per upload"));
            }
            Some("file") => {
                let file_name = field
                    .file_name()
                    .unwrap_or("upload.hdf5")
                    .chars()
                    .filter(|c| !c.is_control())
                    .take(200)
                    .collect::<String>();
                let file = spool.file().try_clone().map_err(|e| Error::Internal(e.into()))?;
                let mut out = tokio::fs::File::from_std(file);
                let mut written = 0u64;
                while let Some(chunk) = field.chunk().await.map_err(|e| multipart_error(&e))? {
                    written += chunk.len() as u64;
                    if written > state.config.max_upload_bytes {
                        return Err(too_large());
                    }
                    out.write_all(&chunk).await.map_err(|e| Error::Internal(e.into()))?;
                }
                out.sync_all().await.map_err(|e| Error::Internal(e.into()))?;
                name = Some(file_name);
            }
            Some(other) => {
                return Err(Error::invalid(other.to_owned(), "unknown form field; expected batch, dt, topics or file"));
            }
            None => return Err(Error::BadRequest("a multipart field without a name".into())),
        }
    }
    let name = name.ok_or_else(|| Error::invalid("file", "the form has no file field"))?;
    let req = Request {
        project_id,
        batch: batch_name(&batch)?,
        path: spool.path().to_path_buf(),
        source_name: name,
        created_by: Some(user.user.id),
        options: read_options(state, dt, topics)?,
    };
    Ok(state.ingestor.ingest_file(req, |_| {}).await?)
}

fn multipart_error(e: &axum::extract::multipart::MultipartError) -> Error {
    if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
        Error::PayloadTooLarge("upload too large".into())
    } else {
        Error::BadRequest(format!("malformed multipart body: {}", e.body_text()))
    }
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
