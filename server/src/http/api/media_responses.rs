//! How media answers go out: strong ETags and `304 Not Modified`, the immutable caching
//! headers, and the bodies, built for the frame route's hot path. Frame bytes go to the
//! socket as they were read ([`Bytes`], no copy); a run of frames is sent as its frames and
//! their length prefixes in turn ([`Chunks`]), not copied into one buffer; header values are
//! static except the ETag, which is written once into the buffer the header then owns.

use crate::domain::EpisodeDetail;
use axum::body::Body;
use axum::extract::FromRequestParts;
use axum::http::header::{CACHE_CONTROL, CONTENT_TYPE, ETAG, IF_NONE_MATCH};
use axum::http::request::Parts;
use axum::http::{HeaderName, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use bytes::Bytes;
use http_body::{Frame, SizeHint};
use std::collections::VecDeque;
use std::convert::Infallible;
use std::fmt::Write;
use std::pin::Pin;
use std::task::{Context, Poll};

/// Episode media never changes, so responses may be cached for good (privately: they are
/// behind authentication).
pub const IMMUTABLE: &str = "private, max-age=31536000, immutable";

/// The request's `If-None-Match`, if any (only that header is taken from the request).
pub struct IfNoneMatch(Option<HeaderValue>);

impl<S: Send + Sync> FromRequestParts<S> for IfNoneMatch {
    type Rejection = Infallible;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        Ok(IfNoneMatch(parts.headers.get(IF_NONE_MATCH).cloned()))
    }
}

impl IfNoneMatch {
    /// Whether the client already holds `etag`.
    pub fn matches(&self, etag: &HeaderValue) -> bool {
        let Some(v) = self.0.as_ref().and_then(|v| v.to_str().ok()) else { return false };
        let want = etag.as_bytes();
        v.split(',').any(|t| t.trim().as_bytes() == want)
    }
}

/// The strong ETag of one of `e`'s media answers: its media key's first 16 characters (the
/// content hash of the source file) and `what` (which frames, which camera).
pub fn etag(e: &EpisodeDetail, what: std::fmt::Arguments<'_>) -> HeaderValue {
    let key = &e.media_key[..16.min(e.media_key.len())];
    let mut s = String::with_capacity(key.len() + 40);
    let _ = write!(s, "\"{key}-{what}\"");
    // The media key is hex and `what` is ASCII; the fallback is for a corrupt key only.
    HeaderValue::from_maybe_shared(Bytes::from(s)).unwrap_or(HeaderValue::from_static("\"unknown\""))
}

/// `304 Not Modified` for `etag`.
pub fn not_modified(etag: HeaderValue) -> Response {
    let mut resp = StatusCode::NOT_MODIFIED.into_response();
    resp.headers_mut().insert(ETAG, etag);
    resp.headers_mut().insert(CACHE_CONTROL, HeaderValue::from_static(IMMUTABLE));
    resp
}

/// A `200` of `body` with the immutable caching headers, `etag`, and `extra` headers.
pub fn cached(
    etag: HeaderValue,
    content_type: &'static str,
    body: Body,
    extra: &[(HeaderName, HeaderValue)],
) -> Response {
    let mut resp = Response::new(body);
    let h = resp.headers_mut();
    // Room for these and the security headers added on the way out, without regrowing.
    h.reserve(12 + extra.len());
    h.insert(CONTENT_TYPE, HeaderValue::from_static(content_type));
    h.insert(CACHE_CONTROL, HeaderValue::from_static(IMMUTABLE));
    h.insert(ETAG, etag);
    for (k, v) in extra {
        h.insert(k.clone(), v.clone());
    }
    resp
}

/// A body of byte chunks sent one after the other, its length known up front (so the
/// response carries `Content-Length`).
pub struct Chunks {
    chunks: VecDeque<Bytes>,
    left: u64,
}

impl Chunks {
    /// `application/x-cairn-frames` of `frames`: per frame a little-endian `u32` length,
    /// then the bytes. The prefixes share one small buffer; the frames are sent as they are.
    pub fn framed(frames: Vec<Bytes>) -> Chunks {
        let prefixes: Vec<u8> =
            frames.iter().flat_map(|f| u32::try_from(f.len()).unwrap_or(u32::MAX).to_le_bytes()).collect();
        let prefixes = Bytes::from(prefixes);
        let mut chunks = VecDeque::with_capacity(2 * frames.len());
        for (i, f) in frames.into_iter().enumerate() {
            chunks.push_back(prefixes.slice(4 * i..4 * i + 4));
            chunks.push_back(f);
        }
        let left = chunks.iter().map(|c| c.len() as u64).sum();
        Chunks { chunks, left }
    }
}

impl http_body::Body for Chunks {
    type Data = Bytes;
    type Error = Infallible;

    fn poll_frame(mut self: Pin<&mut Self>, _: &mut Context<'_>) -> Poll<Option<Result<Frame<Bytes>, Infallible>>> {
        let next = self.chunks.pop_front();
        if let Some(c) = &next {
            self.left -= c.len() as u64;
        }
        Poll::Ready(next.map(|c| Ok(Frame::data(c))))
    }

    fn is_end_stream(&self) -> bool {
        self.chunks.is_empty()
    }

    fn size_hint(&self) -> SizeHint {
        SizeHint::with_exact(self.left)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use http_body_util::BodyExt;

    #[tokio::test]
    async fn framed_runs_are_length_prefixed_and_sized() {
        let frames = vec![Bytes::from_static(b"abc"), Bytes::new(), Bytes::from_static(b"de")];
        let body = Chunks::framed(frames);
        assert_eq!(http_body::Body::size_hint(&body).exact(), Some(4 + 3 + 4 + 4 + 2));
        let bytes = body.collect().await.map(|c| c.to_bytes()).unwrap_or_default();
        assert_eq!(&bytes[..], b"\x03\0\0\0abc\0\0\0\0\x02\0\0\0de");
    }

    #[test]
    fn if_none_match_lists_are_understood() {
        let tag = HeaderValue::from_static("\"k-c0-f1\"");
        assert!(IfNoneMatch(Some(HeaderValue::from_static("\"x\", \"k-c0-f1\""))).matches(&tag));
        assert!(!IfNoneMatch(Some(HeaderValue::from_static("\"k-c0-f2\""))).matches(&tag));
        assert!(!IfNoneMatch(None).matches(&tag));
    }
}
