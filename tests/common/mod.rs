//! Shared test harness: a fresh database per test on each backend, and an in-process client
//! for the router.
//!
//! SQLite runs always (a file in a temp dir, with the production settings). PostgreSQL runs
//! when `TEST_POSTGRES_URL` is set: each test gets its own schema, via `search_path` in the
//! URL. With `CI=true` and no PostgreSQL, the tests fail instead of skipping.

#![allow(dead_code, missing_docs)]

pub mod flows;

use axum::Router;
use axum::body::Body;
use axum::http::{HeaderMap, Method, Request, StatusCode, header};
use cairn::config::Config;
use cairn::db::Store;
use cairn::domain::{Role, User};
use cairn::state::AppState;
use http_body_util::BodyExt;
use serde_json::Value;
use std::sync::OnceLock;
use tower::ServiceExt;

/// One test database.
pub struct TestDb {
    /// `sqlite:` or `postgres://` URL of it.
    pub url: String,
    /// "sqlite" or "postgres".
    pub backend: &'static str,
    /// Keeps the SQLite folder (or the media folder) alive for the test.
    pub dir: tempfile::TempDir,
}

fn pg_base() -> Option<String> {
    match std::env::var("TEST_POSTGRES_URL") {
        Ok(url) if !url.is_empty() => Some(url),
        _ => {
            assert!(
                std::env::var("CI").map(|v| v != "true").unwrap_or(true),
                "CI=true but TEST_POSTGRES_URL is not set: the PostgreSQL tests must run in CI"
            );
            None
        }
    }
}

/// A fresh SQLite database.
pub fn sqlite() -> TestDb {
    let dir = tempfile::tempdir().expect("tempdir");
    let url = format!("sqlite://{}", dir.path().join("cairn.db").display());
    TestDb { url, backend: "sqlite", dir }
}

/// A fresh PostgreSQL schema, or None when PostgreSQL is not configured (outside CI).
pub async fn postgres() -> Option<TestDb> {
    let base = pg_base()?;
    let schema = format!("cairn_test_{}", hex_id());
    let admin = sqlx::PgPool::connect(&base).await.expect("connect to TEST_POSTGRES_URL");
    sqlx::query(&format!("create schema {schema}")).execute(&admin).await.expect("create schema");
    admin.close().await;
    let sep = if base.contains('?') { '&' } else { '?' };
    let url = format!("{base}{sep}options=-c%20search_path%3D{schema}");
    Some(TestDb { url, backend: "postgres", dir: tempfile::tempdir().expect("tempdir") })
}

/// Every backend available: SQLite, and PostgreSQL when configured.
pub async fn backends() -> Vec<TestDb> {
    let mut v = vec![sqlite()];
    v.extend(postgres().await);
    v
}

fn hex_id() -> String {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    format!("{}_{}_{}", std::process::id(), nanos % 1_000_000_000, N.fetch_add(1, Ordering::Relaxed))
}

impl TestDb {
    /// A migrated store on this database.
    pub async fn store(&self) -> Store {
        let store = Store::connect(&self.url, 8).await.expect("connect");
        store.migrate().await.expect("migrate");
        store
    }

    /// The configuration a server on this database would run with.
    pub fn config(&self) -> Config {
        let mut c = Config::for_database(self.dir.path().to_path_buf(), self.url.clone());
        // Integration tests run in their own binaries; the parser child is the real `cairn`.
        c.ingest_exe = Some(env!("CARGO_BIN_EXE_cairn").into());
        c
    }
}

/// The password every test user has.
pub const PASSWORD: &str = "correct horse battery staple";

/// Argon2id of [`PASSWORD`], computed once per test binary (hashing is deliberately slow).
pub fn password_hash() -> &'static str {
    static HASH: OnceLock<String> = OnceLock::new();
    HASH.get_or_init(|| cairn::auth::password::hash_blocking(PASSWORD).expect("hash"))
}

/// A user with [`PASSWORD`].
pub async fn user(store: &Store, name: &str, role: Role) -> User {
    store.create_user(name, password_hash(), role, cairn::clock::system_ms()).await.expect("create user")
}

/// An application under test: state plus router, driven in-process.
pub struct TestApp {
    pub state: AppState,
    pub router: Router,
    pub db: TestDb,
}

/// The origin the in-process client claims (`Host: cairn.test`).
pub const ORIGIN: &str = "http://cairn.test";

/// A response, read whole.
pub struct Resp {
    pub status: StatusCode,
    pub headers: HeaderMap,
    pub body: Vec<u8>,
}

impl Resp {
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.text()))
    }
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.get(name).and_then(|v| v.to_str().ok())
    }
    /// The `code` of an error body.
    pub fn code(&self) -> String {
        self.json()["error"]["code"].as_str().unwrap_or_default().to_owned()
    }
    /// The session cookie set by this response (`name=value`).
    pub fn session_cookie(&self) -> Option<String> {
        self.headers
            .get_all(header::SET_COOKIE)
            .iter()
            .filter_map(|v| v.to_str().ok())
            .find(|v| v.contains("cairn_session=") && !v.contains("Max-Age=0"))
            .and_then(|v| v.split(';').next())
            .map(str::to_owned)
    }
}

/// Credentials for a request.
#[derive(Clone, Debug, Default)]
pub enum Auth {
    #[default]
    None,
    /// `Cookie: name=value`, sent with a matching `Origin`.
    Cookie(String),
    /// `Cookie: name=value` without an `Origin` header.
    CookieNoOrigin(String),
    /// `Authorization: Bearer …`.
    Bearer(String),
}

impl TestApp {
    /// An app over `db` with default configuration.
    pub async fn new(db: TestDb) -> TestApp {
        let config = db.config();
        Self::with_config(db, config).await
    }

    /// An app over `db` with a given configuration.
    pub async fn with_config(db: TestDb, config: Config) -> TestApp {
        let store = db.store().await;
        let state = AppState::new(store, config).expect("state");
        let router = cairn::http::router(state.clone());
        TestApp { state, router, db }
    }

    /// Sends a request; `body` is JSON when given.
    pub async fn call(&self, method: Method, path: &str, auth: &Auth, body: Option<Value>) -> Resp {
        let bytes = body.map(|b| b.to_string().into_bytes());
        self.raw(method, path, auth, bytes, "application/json").await
    }

    /// Sends a request with a raw body of the given content type.
    pub async fn raw(
        &self,
        method: Method,
        path: &str,
        auth: &Auth,
        body: Option<Vec<u8>>,
        content_type: &str,
    ) -> Resp {
        let mut req = Request::builder().method(method).uri(path).header(header::HOST, "cairn.test");
        match auth {
            Auth::None => req = req.header(header::ORIGIN, ORIGIN),
            Auth::Cookie(c) => req = req.header(header::COOKIE, c).header(header::ORIGIN, ORIGIN),
            Auth::CookieNoOrigin(c) => req = req.header(header::COOKIE, c),
            Auth::Bearer(t) => req = req.header(header::AUTHORIZATION, format!("Bearer {t}")),
        }
        let body = match body {
            Some(b) => {
                req = req.header(header::CONTENT_TYPE, content_type).header(header::CONTENT_LENGTH, b.len());
                Body::from(b)
            }
            None => Body::empty(),
        };
        let resp = self.router.clone().oneshot(req.body(body).expect("request")).await.expect("infallible");
        let status = resp.status();
        let headers = resp.headers().clone();
        let body = resp.into_body().collect().await.expect("body").to_bytes().to_vec();
        Resp { status, headers, body }
    }

    pub async fn get(&self, path: &str, auth: &Auth) -> Resp {
        self.call(Method::GET, path, auth, None).await
    }

    pub async fn post(&self, path: &str, auth: &Auth, body: Value) -> Resp {
        self.call(Method::POST, path, auth, Some(body)).await
    }

    /// Logs in through the API and returns the cookie credentials.
    pub async fn login(&self, username: &str) -> Auth {
        let r = self
            .post("/api/v1/session", &Auth::None, serde_json::json!({"username": username, "password": PASSWORD}))
            .await;
        assert_eq!(r.status, StatusCode::OK, "login {username}: {}", r.text());
        Auth::Cookie(r.session_cookie().expect("session cookie"))
    }

    /// A user with [`PASSWORD`] in this app's store.
    pub async fn user(&self, name: &str, role: Role) -> User {
        user(&self.state.store, name, role).await
    }
}

/// A `multipart/form-data` body: text fields, then one file field named `file`.
pub fn multipart(fields: &[(&str, &str)], file_name: &str, file: &[u8]) -> (Vec<u8>, String) {
    let boundary = "cairn-test-boundary-7MA4YWxkTrZu0gW";
    let mut body = Vec::new();
    for (k, v) in fields {
        body.extend_from_slice(
            format!("--{boundary}\r\nContent-Disposition: form-data; name=\"{k}\"\r\n\r\n{v}\r\n").as_bytes(),
        );
    }
    body.extend_from_slice(
        format!("--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"{file_name}\"\r\nContent-Type: application/x-hdf5\r\n\r\n").as_bytes(),
    );
    body.extend_from_slice(file);
    body.extend_from_slice(format!("\r\n--{boundary}--\r\n").as_bytes());
    (body, format!("multipart/form-data; boundary={boundary}"))
}

/// A `multipart/form-data` body of text fields and several `file` parts, each named by its
/// path (what a browser sends for a folder picker); returns the body and the content type.
pub fn multipart_files(fields: &[(&str, &str)], files: &[(&str, &[u8])]) -> (Vec<u8>, String) {
    let boundary = "cairn-test-boundary-7MA4YWxkTrZu0gW";
    let mut body = Vec::new();
    for (k, v) in fields {
        body.extend_from_slice(
            format!("--{boundary}\r\nContent-Disposition: form-data; name=\"{k}\"\r\n\r\n{v}\r\n").as_bytes(),
        );
    }
    for (name, data) in files {
        body.extend_from_slice(
            format!("--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"{name}\"\r\nContent-Type: application/octet-stream\r\n\r\n").as_bytes(),
        );
        body.extend_from_slice(data);
        body.extend_from_slice(b"\r\n");
    }
    body.extend_from_slice(format!("--{boundary}--\r\n").as_bytes());
    (body, format!("multipart/form-data; boundary={boundary}"))
}

/// Every regular file below `dir` as (`<prefix>/<relative path>`, content), sorted.
pub fn tree_parts(dir: &std::path::Path, prefix: &str) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("dir").flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).expect("below").display().to_string();
                out.push((format!("{prefix}/{rel}"), std::fs::read(&p).expect("read")));
            }
        }
    }
    out.sort();
    out
}

/// The committed fixtures folder, as an absolute path without `..` (import refuses `..`).
pub fn fixtures() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures").canonicalize().expect("fixtures folder")
}

/// A manifest of one 30 fps camera (`front`) with `frames` frames and no streams.
pub fn manifest(frames: u64) -> cairn::ingest::manifest::Manifest {
    cairn::ingest::manifest::Manifest::synthetic(frames)
}

/// Inserts one media-less episode of `frames` frames whose hash, media key and source name
/// are `key`; returns its id.
pub async fn insert_episode(store: &Store, project: i64, batch: &str, key: &str, frames: u64) -> i64 {
    let m = manifest(frames);
    let e = cairn::db::NewEpisode {
        project_id: project,
        batch,
        content_hash: key,
        media_key: key,
        source_name: key,
        source_bytes: 1,
        created_by: None,
        manifest: &m,
        now_ms: 0,
    };
    store.insert_episode(&e).await.expect("episode")
}

/// Inserts `n` media-less episodes of `frames` frames into a batch; returns their ids. Their
/// source names are `{batch}-{i}`.
pub async fn insert_episodes(store: &Store, project: i64, batch: &str, n: usize, frames: u64) -> Vec<i64> {
    let mut ids = Vec::new();
    for i in 0..n {
        ids.push(insert_episode(store, project, batch, &format!("{batch}-{i}"), frames).await);
    }
    ids
}

/// Ingests a committed fixture into a batch through the real pipeline (parser child included);
/// returns the episode id, panicking on any other outcome.
pub async fn ingest_fixture(app: &TestApp, project: i64, batch: &str, file: &str) -> i64 {
    let req =
        cairn::ingest::pipeline::Request { batch: batch.into(), ..ingest_request(project, fixtures().join(file)) };
    match app.state.ingestor.ingest(req, |_| {}).await.expect("ingest") {
        cairn::ingest::pipeline::Outcome::Ingested { episode_id, .. } => episode_id,
        other => panic!("{file}: {other:?}"),
    }
}

/// An ingest request for `path` into batch `b` of `project`, named after the file, default
/// options.
pub fn ingest_request(project: i64, path: std::path::PathBuf) -> cairn::ingest::pipeline::Request {
    cairn::ingest::pipeline::Request {
        project_id: project,
        batch: "b".into(),
        source_name: path.file_name().expect("file name").to_string_lossy().into_owned(),
        path,
        created_by: None,
        options: Default::default(),
    }
}

/// A real `cairn serve` process on the test database, listening on a free loopback port, with
/// its log read up to the "listening" line.
pub struct Served {
    pub child: std::process::Child,
    /// `127.0.0.1:<port>`.
    pub addr: String,
    /// The log read so far.
    pub log: String,
    stderr: std::process::ChildStderr,
}

/// Starts `cairn serve` on `db` (`RUST_LOG=info`, no colours) and waits until it listens.
pub fn serve(db: &TestDb) -> Served {
    use std::io::Read;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_cairn"))
        .arg("--data-dir")
        .arg(db.dir.path())
        .arg("--database-url")
        .arg(&db.url)
        .args(["serve", "--listen", "127.0.0.1:0"])
        .env("RUST_LOG", "info")
        .env("NO_COLOR", "1")
        .stdin(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn serve");
    let mut stderr = child.stderr.take().expect("stderr");
    let (mut log, mut buf) = (String::new(), [0u8; 4096]);
    let addr = loop {
        let n = stderr.read(&mut buf).expect("read log");
        assert!(n > 0, "server exited early: {log}");
        log.push_str(&String::from_utf8_lossy(&buf[..n]));
        if let Some(rest) = log.split("listening on http://").nth(1)
            && let Some(addr) = rest.split_whitespace().next()
        {
            break addr.to_owned();
        }
    };
    Served { child, addr, log, stderr }
}

impl Served {
    /// Reads more of the log until it holds one of `markers` or the server exits; returns
    /// the whole log.
    pub fn read_until(&mut self, markers: &[&str]) -> &str {
        use std::io::Read;
        let mut buf = [0u8; 4096];
        while !markers.iter().any(|m| self.log.contains(m)) {
            match self.stderr.read(&mut buf) {
                Ok(n) if n > 0 => self.log.push_str(&String::from_utf8_lossy(&buf[..n])),
                _ => break,
            }
        }
        &self.log
    }

    /// Reads the rest of the log (after the process ended).
    pub fn rest(&mut self) -> String {
        use std::io::Read;
        let mut rest = String::new();
        let _ = self.stderr.read_to_string(&mut rest);
        rest
    }

    /// Keeps draining the log on a thread (so the server never blocks on a full pipe) and
    /// hands back the process.
    pub fn drain(self) -> (std::process::Child, String) {
        use std::io::Read;
        let mut stderr = self.stderr;
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while stderr.read(&mut buf).is_ok_and(|n| n > 0) {}
        });
        (self.child, self.addr)
    }
}

/// splitmix64, deterministic per seed: the random projects of the equivalence tests.
pub struct Rng(pub u64);

impl Rng {
    /// The next 64 random bits.
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A number in `0..n`.
    pub fn below(&mut self, n: u64) -> i64 {
        (self.next() % n) as i64
    }

    /// One element of `xs` (not empty).
    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len() as u64) as usize]
    }
}
