//! Leftovers and concurrent processes: a sweep (another process's start-up) leaves an ingest
//! in flight alone, a client that goes away mid-upload or mid-parse leaves no files, and a
//! parser child dies with the process that started it.

mod common;
#[path = "support/crafted.rs"]
mod crafted;

use axum::body::{Body, Bytes};
use axum::http::Request as HttpRequest;
use cairn::domain::Role;
use cairn::ingest::pipeline::{Outcome, Request};
use common::{Auth, TestApp, TestDb};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tower::ServiceExt;

/// Waits (polling) until `cond` holds, at most `secs`.
async fn until(secs: u64, what: &str, mut cond: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(secs);
    while !cond() {
        assert!(Instant::now() < deadline, "timed out waiting for: {what}");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

fn entries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|d| d.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default()
}

/// Folders in `.staging` that hold a frame pack being written.
fn staging_in_use(media: &Path) -> bool {
    std::fs::read_dir(media.join(".staging"))
        .map(|d| d.flatten().any(|e| e.path().join("cam0.jpg").exists()))
        .unwrap_or(false)
}

/// Processes whose parent is `parent` and whose command line holds `parse-episode` and
/// `under` (other tests in this binary run parsers of their own meanwhile), or that are a
/// batch's parser (`parse-episodes`, fed its files on stdin, so no path is on its command
/// line; `cairn ingest` runs one per worker).
fn parser_children(parent: u32, under: &Path) -> Vec<u32> {
    let under = under.display().to_string();
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").expect("proc").flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
        // pid (comm) state ppid ...
        let ppid = stat.rsplit_once(") ").and_then(|(_, rest)| rest.split(' ').nth(1)).and_then(|p| p.parse().ok());
        let cmd = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
        let cmd = String::from_utf8_lossy(&cmd);
        if ppid == Some(parent)
            && cmd.contains("parse-episode")
            && (cmd.contains(&under) || cmd.contains("parse-episodes"))
        {
            out.push(pid);
        }
    }
    out
}

/// Whether `pid` is gone (or a zombie nobody reaped yet: dead all the same).
fn dead(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        Ok(stat) => stat.rsplit_once(") ").is_some_and(|(_, rest)| rest.starts_with('Z')),
    }
}

fn request(project: i64, path: PathBuf) -> Request {
    common::ingest_request(project, path)
}

#[tokio::test]
async fn another_processs_sweep_leaves_an_ingest_in_flight_alone() {
    for db in common::backends().await {
        let dir = tempfile::tempdir().expect("tmp");
        let slow = dir.path().join("slow.hdf5");
        crafted::slow_aloha(&slow, 60);
        // Two processes on one data folder: the ingesting one, and one that starts up.
        let config = db.config();
        let ingesting = TestApp::with_config(db, config.clone()).await;
        let starting = cairn::state::AppState::new(ingesting.db.store().await, config).expect("state");
        let p = ingesting.state.store.create_project("P", cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
        let media = ingesting.db.dir.path().join("media");
        // A crash's leftover, which the sweep must still remove.
        std::fs::create_dir_all(media.join(".staging/deadbeef")).expect("mkdir");
        let ingestor = ingesting.state.ingestor.clone();
        let task = tokio::spawn(async move { ingestor.ingest(request(p.id, slow), |_| {}).await });
        until(60, "the parser writes its staging folder", || staging_in_use(&media)).await;
        assert_eq!(starting.ingestor.sweep().await.expect("sweep"), 1, "only the leftover");
        assert!(staging_in_use(&media), "the folder in use is still there");
        // And a real second process: `cairn ingest` sweeps at start-up, then ingests (while
        // the parse above usually still runs; its success below does not depend on that).
        let cli = std::process::Command::new(env!("CARGO_BIN_EXE_cairn"))
            .arg("--data-dir")
            .arg(ingesting.db.dir.path())
            .arg("--database-url")
            .arg(&ingesting.db.url)
            .args(["ingest", "--project", "P"])
            .arg(common::fixtures().join("flat.hdf5"))
            .env("RUST_LOG", "warn")
            .output()
            .expect("cairn ingest");
        assert!(cli.status.success(), "{}", String::from_utf8_lossy(&cli.stderr));
        let out = task.await.expect("join").expect("store");
        assert!(matches!(out, Outcome::Ingested { .. }), "{out:?}");
        assert_eq!(entries(&media.join(".staging")), Vec::<String>::new(), "and nothing is left after it");
    }
}

async fn lead(db: TestDb) -> (TestApp, Auth, i64) {
    let app = TestApp::new(db).await;
    app.user("lee", Role::Lead).await;
    let auth = app.login("lee").await;
    let p = app.post("/api/v1/projects", &auth, serde_json::json!({"name": "P", "task_type": "bimanual"})).await.json()
        ["id"]
        .as_i64()
        .expect("id");
    (app, auth, p)
}

/// A request body: `parts`, then (with `stall`) nothing ever again: a client that went
/// quiet and then away.
struct Stalling {
    parts: std::collections::VecDeque<Bytes>,
    stall: bool,
}

impl http_body::Body for Stalling {
    type Data = Bytes;
    type Error = std::io::Error;

    fn poll_frame(
        mut self: std::pin::Pin<&mut Self>,
        _cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<Option<Result<http_body::Frame<Bytes>, std::io::Error>>> {
        match self.parts.pop_front() {
            Some(b) => std::task::Poll::Ready(Some(Ok(http_body::Frame::data(b)))),
            None if self.stall => std::task::Poll::Pending,
            None => std::task::Poll::Ready(None),
        }
    }
}

/// An upload of `file`; unless `complete`, the body stops after half of it and never ends.
fn upload(auth: &Auth, project: i64, file: &[u8], complete: bool) -> HttpRequest<Body> {
    let boundary = "cairnboundary";
    let head = format!(
        "--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"ep.hdf5\"\r\nContent-Type: application/octet-stream\r\n\r\n"
    );
    let cut = if complete { file.len() } else { file.len() / 2 };
    let mut parts = std::collections::VecDeque::from([Bytes::from(head), Bytes::copy_from_slice(&file[..cut])]);
    if complete {
        parts.push_back(Bytes::from(format!("\r\n--{boundary}--\r\n")));
    }
    let Auth::Cookie(cookie) = auth else { panic!("cookie auth") };
    HttpRequest::post(format!("/api/v1/projects/{project}/episodes"))
        .header("content-type", format!("multipart/form-data; boundary={boundary}"))
        .header("cookie", cookie.as_str())
        .header("origin", common::ORIGIN)
        .header("host", "cairn.test")
        .body(Body::new(Stalling { parts, stall: !complete }))
        .expect("request")
}

#[tokio::test]
async fn a_client_gone_mid_upload_or_mid_parse_leaves_no_files() {
    for db in common::backends().await {
        let dir = tempfile::tempdir().expect("tmp");
        let slow = dir.path().join("slow.hdf5");
        crafted::slow_aloha(&slow, 60);
        let file = std::fs::read(&slow).expect("read");
        let (app, auth, p) = lead(db).await;
        let uploads = app.db.dir.path().join("uploads");
        let media = app.db.dir.path().join("media");

        // Gone mid-upload: the body stalls after half the file; the client disconnects.
        let router = app.router.clone();
        let req = upload(&auth, p, &file, false);
        let task = tokio::spawn(async move { router.oneshot(req).await });
        until(30, "the upload is being spooled", || !entries(&uploads).is_empty()).await;
        task.abort();
        let _ = task.await;
        until(10, "the spooled file is removed", || entries(&uploads).is_empty()).await;

        // Gone mid-parse: the whole file arrived and the parser runs.
        let router = app.router.clone();
        let req = upload(&auth, p, &file, true);
        let task = tokio::spawn(async move { router.oneshot(req).await });
        until(60, "the parser writes its staging folder", || staging_in_use(&media)).await;
        let children = parser_children(std::process::id(), app.db.dir.path());
        assert_eq!(children.len(), 1, "one parser runs");
        task.abort();
        let _ = task.await;
        until(20, "the parser is stopped", || children.iter().all(|c| dead(*c))).await;
        until(20, "staging and spool are empty", || {
            entries(&media.join(".staging")).is_empty() && entries(&uploads).is_empty()
        })
        .await;
        assert_eq!(app.state.store.list_episodes(p, None, 10, 0).await.expect("list").total, 0);
    }
}

#[tokio::test]
async fn a_parser_dies_with_the_process_that_started_it() {
    let db = common::sqlite();
    let dir = tempfile::tempdir().expect("tmp");
    let slow = dir.path().join("slow.hdf5");
    crafted::slow_aloha(&slow, 120);
    let store = db.store().await;
    store.create_project("P", cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
    let mut cli = std::process::Command::new(env!("CARGO_BIN_EXE_cairn"))
        .arg("--data-dir")
        .arg(db.dir.path())
        .arg("--database-url")
        .arg(&db.url)
        .args(["ingest", "--project", "P"])
        .arg(&slow)
        .env("RUST_LOG", "warn")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn cairn ingest");
    let parent = cli.id();
    let mut children = Vec::new();
    until(60, "cairn ingest starts its parser", || {
        children = parser_children(parent, db.dir.path());
        !children.is_empty()
    })
    .await;
    cli.kill().expect("kill -9");
    let _ = cli.wait();
    until(10, "the orphaned parser is killed", || children.iter().all(|c| dead(*c))).await;
}
