//! Upload of episodes: one episode file, or a folder sent as many `file` parts named by
//! their relative paths (a rosbag2 folder split into several `.mcap` files, a LeRobot
//! dataset), staged by [`crate::ingest::upload_tree`] and ingested as `cairn ingest DIR`
//! ingests a folder.

use super::episodes::{IngestReport, MAX_TOPICS_BYTES, read_options, topic_map};
use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::domain::{batch_name, parse_row_interval};
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::ingest::pipeline::{Outcome, Request};
use crate::ingest::upload_tree::{UploadTree, relative_path};
use crate::state::AppState;
use axum::Json;
use axum::extract::{Multipart, State};
use axum::http::StatusCode;
use axum::response::IntoResponse;
use tokio::io::AsyncWriteExt;
use utoipa::ToSchema;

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
    /// part named `*.json`, or text starting with `{`; docs/formats.md), at most 1 MiB. Sent
    /// before the files, it is checked before they stream in.
    #[schema(max_length = 1048576)]
    topics: Option<String>,
    /// One episode file (HDF5, or a bare ROS 2 `.mcap`; its file name is recorded), or several
    /// parts each named by its path relative to the uploaded folder (`bag/metadata.yaml`,
    /// `bag/bag_0.mcap`, …: what a browser sends for a folder picker). A folder is read as
    /// `cairn ingest DIR` reads one: a rosbag2 folder, a LeRobot dataset, episode files. Paths
    /// must be relative, without `..`, `.` or empty components, each sent once; at most 10000
    /// parts, all together within `max_upload_bytes`.
    #[schema(value_type = Vec<String>, format = Binary)]
    file: Vec<Vec<u8>>,
}

/// 201 for a new episode, 200 when the project already has this content, 422 when the file
/// is refused (the message names the dataset at fault). An upload of several episodes (a
/// robomimic file, a folder, a LeRobot dataset) is answered with an [`IngestReport`], one
/// result per episode: 201 when any is new, 200 when the project had them all, 422 when
/// every one was refused. A refused path, or a folder that holds no episode, is 422 naming
/// the field `file`, and nothing is kept.
#[utoipa::path(post, path = "/api/v1/projects/{id}/episodes", tag = "episodes",
    params(("id" = i64, Path, description = "Project id")),
    request_body(content = UploadForm, content_type = "multipart/form-data"),
    responses((status = 201, body = Outcome, description = "A new episode (several: an IngestReport)"),
        (status = 200, description = "Already present (several: an IngestReport)", body = Outcome),
        (status = 403, body = ErrorBody), (status = 404, body = ErrorBody), (status = 413, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn upload(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    mut form: Multipart,
) -> Result<axum::response::Response, Error> {
    authz::project(&state, &user, id, ProjectAction::Ingest).await?;
    // The staged files are removed when `tree` is dropped: on every return, and when the
    // client disconnects and this future is dropped mid-upload.
    let dir = state.ingestor.spool_dir.clone();
    let tree = tokio::task::spawn_blocking(move || UploadTree::create(&dir))
        .await
        .map_err(|e| Error::Internal(e.into()))?
        .map_err(|e| Error::Internal(e.into()))?;
    let mut outcomes = receive_and_ingest(&state, &user, id, &mut form, tree).await?;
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

/// The form's other fields, as read.
struct Fields {
    batch: String,
    dt: Option<f64>,
    topics: Option<crate::ingest::ros_topics::TopicMap>,
}

async fn receive_and_ingest(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    form: &mut Multipart,
    mut tree: UploadTree,
) -> Result<Vec<Outcome>, Error> {
    let limit = state.config.max_upload_bytes;
    let too_large = || Error::PayloadTooLarge(format!("uploads are limited to {limit} bytes"));
    let mut f = Fields { batch: "default".to_owned(), dt: None, topics: None };
    let mut written = 0u64;
    while let Some(mut field) = form.next_field().await.map_err(|e| multipart_error(&e))? {
        match field.name() {
            Some("batch") => f.batch = field.text().await.map_err(|e| multipart_error(&e))?,
            Some("dt") => {
                let text = field.text().await.map_err(|e| multipart_error(&e))?;
                f.dt = Some(parse_row_interval(&text)?);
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
                f.topics = topic_map(&text, json)?;
            }
            Some("file") => {
                // A file part without a name is what a bare `curl -F file=@-` sends; it is the
                // one episode file of the upload as before.
                let name = field.file_name().unwrap_or("upload.hdf5").to_owned();
                let rel = relative_path(&name).map_err(|why| Error::invalid("file", format!("path {name:?} {why}")))?;
                let at = tree.add(&rel).map_err(|why| Error::invalid("file", format!("path {name:?} {why}")))?;
                let mut out = tokio::fs::File::create(&at).await.map_err(|e| Error::Internal(e.into()))?;
                while let Some(chunk) = field.chunk().await.map_err(|e| multipart_error(&e))? {
                    written += chunk.len() as u64;
                    if written > limit {
                        return Err(too_large());
                    }
                    out.write_all(&chunk).await.map_err(|e| Error::Internal(e.into()))?;
                }
                // Flushed, not synced: a staged file lives for this request only (a crash
                // leaves it to the start-up sweep), and thousands of fsyncs would slow a folder.
                out.flush().await.map_err(|e| Error::Internal(e.into()))?;
            }
            Some(other) => {
                return Err(Error::invalid(other.to_owned(), "unknown form field; expected batch, dt, topics or file"));
            }
            None => return Err(Error::BadRequest("a multipart field without a name".into())),
        }
    }
    if tree.is_empty() {
        return Err(Error::invalid("file", "the form has no file field"));
    }
    // One file is read whatever its name, by its content (as before); a folder is searched
    // for its inputs by name (`*.hdf5`, `*.h5`, `*.mcap`, datasets, rosbag2 folders).
    let inputs = match tree.single() {
        Some(rel) => vec![(tree.path().join(rel), rel.display().to_string())],
        None => {
            let root = tree.path().to_path_buf();
            let listed = tokio::task::spawn_blocking(move || crate::ingest::upload_tree::inputs_of(&root))
                .await
                .map_err(|e| Error::Internal(e.into()))?
                .map_err(|e| Error::Internal(e.into()))?;
            if listed.is_empty() {
                return Err(Error::invalid(
                    "file",
                    format!(
                        "the {} uploaded files hold no episode: no *.hdf5, *.h5 or *.mcap file, no rosbag2 folder \
                         (metadata.yaml and its .mcap files) and no LeRobot dataset (meta/info.json)",
                        tree.len()
                    ),
                ));
            }
            listed
        }
    };
    let options = read_options(state, f.dt, f.topics)?;
    let batch = batch_name(&f.batch)?;
    let mut results = Vec::new();
    for (path, source_name) in inputs {
        let req = Request {
            project_id,
            batch: batch.clone(),
            path,
            source_name,
            created_by: Some(user.user.id),
            options: options.clone(),
        };
        results.extend(state.ingestor.ingest_file(req, |_| {}).await?);
    }
    drop(tree);
    Ok(results)
}

fn multipart_error(e: &axum::extract::multipart::MultipartError) -> Error {
    if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
        Error::PayloadTooLarge("upload too large".into())
    } else {
        Error::BadRequest(format!("malformed multipart body: {}", e.body_text()))
    }
}
