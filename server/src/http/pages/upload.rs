//! The lead's ingest page (`/projects/{id}/upload`): upload one or many episode files with a
//! progress bar and the result per file, or import from the server folders the configuration
//! allows. The page's script calls the API (`POST /api/v1/projects/{id}/episodes` per file,
//! `POST /api/v1/projects/{id}/import`), so the browser and pipelines ingest the same way.

use super::{Nav, VERSION, render};
use crate::authz::{self, ProjectAction};
use crate::http::IdPath;
use crate::http::extract::PageUser;
use crate::http::pages::PageError;
use crate::state::AppState;
use askama::Template;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::Response;

#[derive(Template)]
#[template(path = "upload.html")]
struct UploadPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    project: crate::domain::Project,
    batches: Vec<String>,
    roots: Vec<String>,
    max_mib: u64,
}

/// `GET /projects/{id}/upload` (leads, admins).
pub async fn show(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
) -> Result<Response, PageError> {
    let project = authz::project(&state, &user, id, ProjectAction::Ingest).await?;
    let batches = state.store.batches(id).await?.into_iter().map(|b| b.name).collect();
    let roots = state.config.import_roots.iter().map(|p| p.display().to_string()).collect();
    let page = UploadPage {
        nav: Nav::of(&user),
        section: "projects",
        version: VERSION,
        project,
        batches,
        roots,
        max_mib: state.config.max_upload_bytes.div_ceil(1 << 20),
    };
    Ok(render(StatusCode::OK, &page))
}
