//! Frames, thumbnails and sensor data of an episode over HTTP: access, validation, caching
//! headers and framing. The reads are [`EpisodeMedia`]'s; its answers ([`crate::media::views`])
//! are serialised as they are. All times here are **episode time**: ns since the episode's
//! `start_ns`, so that they fit a JavaScript number exactly.

use super::media_responses::{Chunks, IfNoneMatch, cached, etag, not_modified};
use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::domain::EpisodeDetail;
use crate::error::Error;
use crate::http::blocking::blocking;
use crate::http::error::ErrorBody;
use crate::media::EpisodeMedia;
use crate::media::views::{Alignment, FrameValues, StreamWindow};
use crate::state::AppState;
use axum::Json;
use axum::body::Body;
use axum::extract::{Path, Query, State};
use axum::http::header::CACHE_CONTROL;
use axum::http::{HeaderName, HeaderValue};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use std::sync::Arc;
use utoipa::IntoParams;

/// Media type of several frames in one response: for each frame a little-endian `u32` byte
/// length, then the JPEG bytes.
pub const FRAMES_MEDIA_TYPE: &str = "application/x-cairn-frames";

/// The opened media of an episode the request already has access to (see [`authz::episode`]).
async fn media(state: &AppState, e: &Arc<EpisodeDetail>) -> Result<Arc<EpisodeMedia>, Error> {
    state.episodes.media(e).await.map_err(|err| Error::internal_msg(&format!("media of episode {}", e.episode.id), err))
}

fn camera_index(e: &EpisodeDetail, name: &str) -> Result<usize, Error> {
    e.cameras
        .iter()
        .position(|c| c.name == name)
        .ok_or_else(|| Error::NotFound(format!("episode {} has no camera {name:?}", e.episode.id)))
}

/// Frame `index` of a camera (the camera's own frame numbering) as `image/jpeg`.
#[utoipa::path(get, path = "/api/v1/episodes/{id}/cameras/{camera}/frames/{index}", tag = "media",
    params(("id" = i64, Path, description = "Episode id"), ("camera" = String, Path, description = "Camera name"),
        ("index" = u64, Path, description = "Frame index, from 0")),
    responses((status = 200, description = "JPEG", content_type = "image/jpeg"), (status = 304, description = "Not modified"),
        (status = 404, body = ErrorBody)))]
pub async fn frame(
    State(state): State<AppState>,
    user: CurrentUser,
    Path((id, camera, index)): Path<(i64, String, u64)>,
    held: IfNoneMatch,
) -> Result<Response, Error> {
    let e = authz::episode(&state, &user, id, ProjectAction::View).await?;
    let c = camera_index(&e, &camera)?;
    let etag = etag(&e, format_args!("c{c}-f{index}"));
    if held.matches(&etag) {
        return Ok(not_modified(etag));
    }
    let m = media(&state, &e).await?;
    let k = usize::try_from(index).unwrap_or(usize::MAX);
    // One positioned read of a few tens of kB, normally from the page cache: cheaper inline
    // than a hop to the blocking pool. The buffer read is the body (no copy).
    let bytes = m.frame(c, k).map_err(Error::internal)?.ok_or_else(|| {
        Error::NotFound(format!("camera {camera:?} has {} frames; there is no frame {index}", e.cameras[c].frame_count))
    })?;
    let k = i64::try_from(index).unwrap_or(i64::MAX);
    state.deliveries.record(user.user.id, e.episode.id, &camera, k, k);
    Ok(cached(etag, "image/jpeg", Body::from(bytes), &[]))
}

/// A run of full frames.
#[derive(Deserialize, IntoParams)]
pub struct FramesQuery {
    /// First frame.
    pub start: u64,
    /// How many, 1–64 (fewer come back at the end of the camera).
    #[param(minimum = 1, maximum = 64)]
    pub count: u64,
    /// The assignment the annotate page fetches for. Not read by the server: it makes the
    /// URL, and so the browser's cache entry, one per assignment, so that frames cached in an
    /// earlier assignment are fetched (and counted for view coverage) again.
    #[serde(default)]
    #[expect(dead_code, reason = "a cache key for the browser; the server does not need it")]
    pub assignment: Option<i64>,
}

/// A run of thumbnails.
#[derive(Deserialize, IntoParams)]
pub struct ThumbnailsQuery {
    /// First frame.
    pub start: u64,
    /// How many, 1–1024.
    #[param(minimum = 1, maximum = 1024)]
    pub count: u64,
    /// Take every `step`-th frame, 1–100000 (default 1).
    #[serde(default)]
    #[param(minimum = 1, maximum = 100000)]
    pub step: Option<u64>,
}

/// What [`range`] serves: `step` is `None` for full frames.
struct RangeQuery {
    start: u64,
    count: u64,
    step: Option<u64>,
}

async fn range(
    state: AppState,
    user: CurrentUser,
    id: i64,
    camera: String,
    q: RangeQuery,
    held: IfNoneMatch,
    thumbs: bool,
) -> Result<Response, Error> {
    let e = authz::episode(&state, &user, id, ProjectAction::View).await?;
    let c = camera_index(&e, &camera)?;
    let (max, step) = if thumbs { (1024, q.step.unwrap_or(1)) } else { (64, 1) };
    if q.count == 0 || q.count > max {
        return Err(Error::invalid("count", format!("must be between 1 and {max}")));
    }
    if step == 0 || step > 100_000 {
        return Err(Error::invalid("step", "must be between 1 and 100000"));
    }
    let kind = if thumbs { "t" } else { "r" };
    let etag = etag(&e, format_args!("c{c}-{kind}{}-{}-{step}", q.start, q.count));
    if held.matches(&etag) {
        return Ok(not_modified(etag));
    }
    // Opened only now: a request refused above costs no file opens.
    let m = media(&state, &e).await?;
    let (start, count) = (usize::try_from(q.start).unwrap_or(usize::MAX), usize::try_from(q.count).unwrap_or(0));
    let step = usize::try_from(step).unwrap_or(1);
    let frames =
        blocking(move || if thumbs { m.thumbnails(c, start, count, step) } else { m.frames(c, start, count) }).await?;
    if !thumbs && !frames.is_empty() {
        // Full frames count as delivered for the view-coverage gate; thumbnails do not.
        let first = i64::try_from(q.start).unwrap_or(i64::MAX);
        let last = first + i64::try_from(frames.len()).unwrap_or(0) - 1;
        state.deliveries.record(user.user.id, e.episode.id, &camera, first, last);
    }
    let extra = [
        (HeaderName::from_static("x-cairn-start"), HeaderValue::from(q.start)),
        (HeaderName::from_static("x-cairn-count"), HeaderValue::from(frames.len())),
    ];
    Ok(cached(etag, FRAMES_MEDIA_TYPE, Body::new(Chunks::framed(frames)), &extra))
}

/// Several consecutive frames in one response, for prefetching (`application/x-cairn-frames`:
/// per frame a little-endian u32 length and the JPEG). `X-Cairn-Count` says how many came
/// (fewer at the end of the camera).
#[utoipa::path(get, path = "/api/v1/episodes/{id}/cameras/{camera}/frames", tag = "media",
    params(("id" = i64, Path, description = "Episode id"), ("camera" = String, Path, description = "Camera name"), FramesQuery),
    responses((status = 200, description = "Length-prefixed JPEGs", content_type = "application/x-cairn-frames"),
        (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn frames(
    State(state): State<AppState>,
    user: CurrentUser,
    Path((id, camera)): Path<(i64, String)>,
    Query(q): Query<FramesQuery>,
    held: IfNoneMatch,
) -> Result<Response, Error> {
    let q = RangeQuery { start: q.start, count: q.count, step: None };
    range(state, user, id, camera, q, held, false).await
}

/// Thumbnails (160 px wide, colours corrected) for the filmstrip, same framing as `frames`;
/// `step` picks every n-th frame.
#[utoipa::path(get, path = "/api/v1/episodes/{id}/cameras/{camera}/thumbnails", tag = "media",
    params(("id" = i64, Path, description = "Episode id"), ("camera" = String, Path, description = "Camera name"), ThumbnailsQuery),
    responses((status = 200, description = "Length-prefixed JPEGs", content_type = "application/x-cairn-frames"),
        (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn thumbnails(
    State(state): State<AppState>,
    user: CurrentUser,
    Path((id, camera)): Path<(i64, String)>,
    Query(q): Query<ThumbnailsQuery>,
    held: IfNoneMatch,
) -> Result<Response, Error> {
    let q = RangeQuery { start: q.start, count: q.count, step: q.step };
    range(state, user, id, camera, q, held, true).await
}

/// A time window of a stream.
#[derive(Deserialize, IntoParams)]
pub struct WindowQuery {
    /// Window start, episode time ns (default: the start).
    pub start_ns: Option<i64>,
    /// Window end, inclusive, episode time ns (default: the end). A window that ends before
    /// it starts holds no samples.
    pub end_ns: Option<i64>,
    /// Most points per channel (4–20000, default 2000). Fewer samples than this come back
    /// exactly; more come back as min/max buckets.
    #[param(minimum = 4, maximum = 20000)]
    pub max_points: Option<u64>,
}

/// A window of a stream, downsampled to at most `max_points` min/max buckets, or exact.
#[utoipa::path(get, path = "/api/v1/episodes/{id}/streams/{name}", tag = "media",
    params(("id" = i64, Path, description = "Episode id"), ("name" = String, Path, description = "Stream name"), WindowQuery),
    responses((status = 200, body = StreamWindow), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn stream(
    State(state): State<AppState>,
    user: CurrentUser,
    Path((id, name)): Path<(i64, String)>,
    Query(q): Query<WindowQuery>,
) -> Result<Json<StreamWindow>, Error> {
    let e = authz::episode(&state, &user, id, ProjectAction::View).await?;
    let s = e
        .streams
        .iter()
        .position(|s| s.name == name)
        .ok_or_else(|| Error::NotFound(format!("episode {id} has no stream {name:?}")))?;
    let max_points = q.max_points.unwrap_or(2000);
    if !(4..=20_000).contains(&max_points) {
        return Err(Error::invalid("max_points", "must be between 4 and 20000"));
    }
    let t0 = e.episode.start_ns;
    let start = q.start_ns.map_or(i64::MIN, |v| t0.saturating_add(v));
    let end = q.end_ns.map_or(i64::MAX, |v| t0.saturating_add(v));
    let m = media(&state, &e).await?;
    Ok(Json(blocking(move || m.stream_window(s, start, end, max_points)).await?))
}

/// Every stream's values at reference-camera frame `index` (each stream's nearest sample).
#[utoipa::path(get, path = "/api/v1/episodes/{id}/frames/{index}/values", tag = "media",
    params(("id" = i64, Path, description = "Episode id"), ("index" = u64, Path, description = "Reference-camera frame")),
    responses((status = 200, body = FrameValues), (status = 404, body = ErrorBody)))]
pub async fn values_at(
    State(state): State<AppState>,
    user: CurrentUser,
    Path((id, index)): Path<(i64, u64)>,
) -> Result<Json<FrameValues>, Error> {
    let e = authz::episode(&state, &user, id, ProjectAction::View).await?;
    camera_index(&e, &e.episode.reference_camera)?;
    let frames = u64::try_from(e.episode.frame_count).unwrap_or(0);
    if index >= frames {
        return Err(Error::NotFound(format!("the reference camera has {frames} frames; there is no frame {index}")));
    }
    let m = media(&state, &e).await?;
    let k = usize::try_from(index).unwrap_or(usize::MAX);
    Ok(Json(blocking(move || m.values_at(k)).await?))
}

/// The frame ↔ sample alignment of the whole episode: computed at ingest, with the clock
/// offsets a lead applied.
#[utoipa::path(get, path = "/api/v1/episodes/{id}/alignment", tag = "media",
    params(("id" = i64, Path, description = "Episode id")),
    responses((status = 200, body = Alignment), (status = 404, body = ErrorBody)))]
pub async fn alignment(
    State(state): State<AppState>,
    user: CurrentUser,
    crate::http::IdPath(id): crate::http::IdPath,
) -> Result<Response, Error> {
    let e = authz::episode(&state, &user, id, ProjectAction::View).await?;
    camera_index(&e, &e.episode.reference_camera)?;
    let m = media(&state, &e).await?;
    let mut resp = Json(m.alignment()).into_response();
    // Not immutable: a lead's applied clock offset changes it (`workflow::timing`).
    resp.headers_mut().insert(CACHE_CONTROL, HeaderValue::from_static("private, no-cache"));
    Ok(resp)
}
