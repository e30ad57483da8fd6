//! Exports: start one (202, it runs as a background job), list, read, download one streamed
//! tar archive (leads and admins).

use crate::auth::CurrentUser;
use crate::error::Error;
use crate::export::archive;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use crate::workflow::export::ExportRequest;
use crate::workflow::export_jobs::{self, ExportView};
use axum::Json;
use axum::body::{Body, Bytes, HttpBody};
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use std::pin::Pin;
use std::task::{Context, Poll};

/// Starts an export of the project's ready batches (or those named); 202 with the export,
/// whose `state` moves from `running` to `done` or `failed`.
#[utoipa::path(post, path = "/api/v1/projects/{id}/exports", tag = "exports", request_body = ExportRequest,
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 202, body = ExportView), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 409, description = "Nothing ready to export; the message lists why per batch", body = ErrorBody),
        (status = 422, description = "Unknown format, batch or option; names the field", body = ErrorBody)))]
pub async fn create(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(body): ApiJson<ExportRequest>,
) -> Result<(StatusCode, Json<ExportView>), Error> {
    Ok((StatusCode::ACCEPTED, Json(export_jobs::start(&state, &user, id, &body).await?)))
}

/// A project's exports, newest first.
#[utoipa::path(get, path = "/api/v1/projects/{id}/exports", tag = "exports",
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = [ExportView]), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn list(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<Vec<ExportView>>, Error> {
    Ok(Json(export_jobs::list(&state, &user, id).await?))
}

/// One export: state, progress, counts, and its manifest once done.
#[utoipa::path(get, path = "/api/v1/exports/{id}", tag = "exports",
    params(("id" = i64, Path, description = "Export id")),
    responses((status = 200, body = ExportView), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn show(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<ExportView>, Error> {
    Ok(Json(export_jobs::show(&state, &user, id).await?))
}

/// A finished export as one tar archive, streamed from disk.
#[utoipa::path(get, path = "/api/v1/exports/{id}/download", tag = "exports",
    params(("id" = i64, Path, description = "Export id")),
    responses((status = 200, description = "application/x-tar", content_type = "application/x-tar"),
        (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 409, description = "Still running, or failed", body = ErrorBody)))]
pub async fn download(State(state): State<AppState>, user: CurrentUser, IdPath(id): IdPath) -> Result<Response, Error> {
    let (dir, root) = export_jobs::download(&state, &user, id).await?;
    let d = dir.clone();
    let files = tokio::task::spawn_blocking(move || archive::list(&d))
        .await
        .map_err(|e| Error::Internal(e.into()))?
        .map_err(|e| Error::Internal(anyhow::anyhow!("{}: {e}", dir.display())))?;
    let length = archive::size(&files);
    // A few blocks in flight: the reader waits for the client, memory stays flat.
    let (tx, rx) = tokio::sync::mpsc::channel::<Result<Bytes, std::io::Error>>(4);
    let top = root.clone();
    tokio::task::spawn_blocking(move || {
        let r = archive::stream(&files, &top, |chunk| tx.blocking_send(Ok(Bytes::from(chunk))).is_ok());
        if let Err(e) = r {
            tracing::warn!(error = %e, "export download stopped");
            let _ = tx.blocking_send(Err(e));
        }
    });
    let headers = [
        (header::CONTENT_TYPE, "application/x-tar".to_owned()),
        (header::CONTENT_LENGTH, length.to_string()),
        (header::CONTENT_DISPOSITION, format!("attachment; filename=\"{root}.tar\"")),
    ];
    Ok((headers, Body::new(ChannelBody(rx))).into_response())
}

/// A response body fed by the archive's reader thread.
struct ChannelBody(tokio::sync::mpsc::Receiver<Result<Bytes, std::io::Error>>);

impl HttpBody for ChannelBody {
    type Data = Bytes;
    type Error = std::io::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<http_body::Frame<Bytes>, std::io::Error>>> {
        self.0.poll_recv(cx).map(|o| o.map(|r| r.map(http_body::Frame::data)))
    }
}
