//! Media in an S3-compatible bucket, against a real S3 server on loopback (`s3s-fs`, which
//! `scripts/test.sh` installs; `CAIRN_S3S_FS` names its binary): two `cairn serve` processes on
//! one PostgreSQL database and one bucket, the start-up sweep, a refused ingest, and start-up
//! errors for bad settings. Every instance is a real process, so its credentials come from its
//! environment as in production, and its whole log can be searched for them.
//!
//! Without the `s3s-fs` binary the tests say so and pass, except under `CI=true`, where they fail.

mod common;

use cairn::domain::Role;
use common::{fixtures, multipart};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

const KEY_ID: &str = "cairn-test-key-id-7f3e";
const SECRET: &str = "cairn-test-secret-b81c55d0e4";
const BUCKET: &str = "cairn-media";

/// The `s3s-fs` binary, or `None` (with a note) when it is not installed outside CI.
fn s3s_fs() -> Option<PathBuf> {
    let found = std::env::var_os("CAIRN_S3S_FS").map(PathBuf::from).or_else(|| {
        let mut v: Vec<PathBuf> = std::fs::read_dir("/var/cache/cairn").ok()?.flatten().map(|e| e.path()).collect();
        v.sort();
        v.into_iter().rev().map(|d| d.join("bin/s3s-fs")).find(|p| p.is_file())
    });
    if found.is_none() {
        assert!(std::env::var("CI").is_err(), "CI=true but s3s-fs is not installed (scripts/test.sh installs it)");
        eprintln!("s3s-fs not found (set CAIRN_S3S_FS or run scripts/test.sh once): skipping");
    }
    found
}

/// A running `s3s-fs` with one bucket, stopped when dropped.
struct S3 {
    child: Child,
    root: tempfile::TempDir,
    endpoint: String,
}

impl Drop for S3 {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl S3 {
    fn start() -> Option<S3> {
        let bin = s3s_fs()?;
        let root = tempfile::tempdir().expect("tmp");
        std::fs::create_dir(root.path().join(BUCKET)).expect("bucket folder");
        let mut child = Command::new(bin)
            .args(["--host", "127.0.0.1", "--port", "0", "--access-key", KEY_ID, "--secret-key", SECRET])
            .arg(root.path())
            .env("RUST_LOG", "info")
            .env("NO_COLOR", "1")
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn s3s-fs");
        let mut out = child.stdout.take().expect("stdout");
        let (mut log, mut buf) = (String::new(), [0u8; 1024]);
        let endpoint = loop {
            let n = out.read(&mut buf).expect("read s3s-fs log");
            assert!(n > 0, "s3s-fs exited: {log}");
            log.push_str(&String::from_utf8_lossy(&buf[..n]));
            if let Some(rest) = log.split("server is running at ").nth(1)
                && let Some(url) = rest.split_whitespace().next()
            {
                break url.to_owned();
            }
        };
        std::thread::spawn(move || while out.read(&mut buf).is_ok_and(|n| n > 0) {});
        Some(S3 { child, root, endpoint })
    }

    /// The files the bucket holds under the media prefix, relative to it, sorted.
    fn objects(&self) -> Vec<String> {
        fn walk(dir: &Path, base: &Path, out: &mut Vec<String>) {
            for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
                if e.path().is_dir() {
                    walk(&e.path(), base, out);
                } else if let Ok(rel) = e.path().strip_prefix(base) {
                    out.push(rel.display().to_string());
                }
            }
        }
        let base = self.root.path().join(BUCKET).join("media");
        let mut out = Vec::new();
        walk(&base, &base, &mut out);
        out.retain(|p| !p.contains(".s3s")); // s3s-fs's own bookkeeping files, if any
        out.sort();
        out
    }

    /// A config file (a new one each call) for an instance of this bucket, the sweep's grace
    /// period 0 unless `extra` sets it.
    fn config(&self, dir: &Path, extra: &str) -> PathBuf {
        static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let path = dir.join(format!("cairn-{}.toml", N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)));
        let grace = if extra.contains("s3_sweep_grace_secs") { "" } else { "s3_sweep_grace_secs = 0\n" };
        let text = format!(
            "media_store = \"s3\"\ns3_endpoint = \"{}\"\ns3_bucket = \"{BUCKET}\"\ns3_allow_http = true\n{grace}{extra}\n",
            self.endpoint
        );
        std::fs::write(&path, text).expect("config");
        path
    }
}

/// A `cairn serve` process; its log is collected on a thread.
struct Instance {
    child: Child,
    addr: String,
    log: std::sync::Arc<std::sync::Mutex<String>>,
}

impl Drop for Instance {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn cairn(data: &Path, url: &str, config: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cairn"));
    c.arg("--config").arg(config).arg("--data-dir").arg(data).arg("--database-url").arg(url);
    // Everything this crate and its HTTP client log, so that a credential in any of it shows.
    c.env("RUST_LOG", "debug").env("NO_COLOR", "1").env("AWS_ACCESS_KEY_ID", KEY_ID);
    c.env("AWS_SECRET_ACCESS_KEY", SECRET);
    c.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped());
    c
}

impl Instance {
    fn start(data: &Path, url: &str, config: &Path) -> Instance {
        let mut child = cairn(data, url, config).args(["serve", "--listen", "127.0.0.1:0"]).spawn().expect("serve");
        let mut err = child.stderr.take().expect("stderr");
        let log = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
        let (tx, rx) = std::sync::mpsc::channel();
        let sink = log.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = err.read(&mut buf) {
                if n == 0 {
                    break;
                }
                let mut l = sink.lock().expect("log");
                l.push_str(&String::from_utf8_lossy(&buf[..n]));
                if l.contains("database ready") && l.contains("media folders present") || l.contains("media missing") {
                    let _ = tx.send(());
                }
            }
            let _ = tx.send(());
        });
        // Ready once the start-up checks (sweep, media check) have run.
        rx.recv_timeout(std::time::Duration::from_secs(60)).expect("instance start");
        let text = log.lock().expect("log").clone();
        let addr = text.split("listening on http://").nth(1).and_then(|r| r.split_whitespace().next());
        let addr = addr.unwrap_or_else(|| panic!("no address in the log: {text}")).to_owned();
        Instance { child, addr, log }
    }

    fn log(&self) -> String {
        self.log.lock().expect("log").clone()
    }

    fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }
}

fn http() -> reqwest::Client {
    cairn::media::bucket::install_tls_provider();
    reqwest::Client::new()
}

/// An admin's API token on `store`.
async fn admin_token(store: &cairn::db::Store) -> (String, i64) {
    let admin = common::user(store, "root", Role::Admin).await;
    let t = cairn::auth::secret::new_api_token();
    let hash = cairn::auth::secret::storage_hash(&t);
    store.create_token(admin.id, &hash, "t", cairn::clock::system_ms()).await.expect("token");
    let p = store.create_project("s3", cairn::domain::TaskType::Bimanual, Some(admin.id), 0).await.expect("project");
    (t, p.id)
}

async fn upload(client: &reqwest::Client, at: &Instance, token: &str, project: i64, file: &str) -> reqwest::Response {
    let bytes = std::fs::read(fixtures().join(file)).expect("fixture");
    let name = Path::new(file).file_name().expect("name").to_string_lossy().into_owned();
    let (body, ct) = multipart(&[("batch", "b")], &name, &bytes);
    let url = at.url(&format!("/api/v1/projects/{project}/episodes"));
    client.post(url).bearer_auth(token).header("content-type", ct).body(body).send().await.expect("upload")
}

async fn get(client: &reqwest::Client, at: &Instance, token: &str, path: &str) -> (u16, bytes::Bytes) {
    let r = client.get(at.url(path)).bearer_auth(token).send().await.expect("get");
    (r.status().as_u16(), r.bytes().await.expect("body"))
}

#[path = "s3_cases.rs"]
mod cases;
