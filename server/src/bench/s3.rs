//! `cairn bench frames --store s3` and `cairn bench streams --store s3`: the frame and window
//! figures with media in a bucket, side by side with the local folder in the same run. The
//! bucket is a real S3 server on loopback (`s3s-fs`, as the tests use: `CAIRN_S3S_FS`, or the
//! copy `scripts/test.sh` caches under /var/cache/cairn), started here with throwaway
//! credentials. Three stores serve the same episode from one database: the local folder, the
//! bucket through the read cache (`media_cache_bytes` 256 MiB, warmed first), and the bucket
//! with no cache (every read a ranged GET).

use super::{client, fixtures};
use crate::auth::secret;
use crate::clock::system_ms;
use crate::config::{Config, S3Settings};
use crate::domain::{Role, TaskType};
use crate::ingest::pipeline::{Outcome, Request};
use crate::media::MediaStore;
use crate::media::bucket::Credentials;
use crate::state::AppState;
use anyhow::Context;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Which figures: frames, windows, or both.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// Single frames at 1, 8 and 32 clients.
    Frames,
    /// Stream windows at 1 and 8 clients.
    Streams,
    /// Both.
    Both,
}

/// A running `s3s-fs`, stopped when dropped.
struct S3Server {
    child: std::process::Child,
    endpoint: String,
}

impl Drop for S3Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn s3s_fs() -> anyhow::Result<PathBuf> {
    if let Some(p) = std::env::var_os("CAIRN_S3S_FS") {
        return Ok(p.into());
    }
    let mut found: Vec<PathBuf> = std::fs::read_dir("/var/cache/cairn")
        .map(|d| d.flatten().map(|e| e.path().join("bin/s3s-fs")).filter(|p| p.is_file()).collect())
        .unwrap_or_default();
    found.sort();
    found.pop().context("s3s-fs not found: set CAIRN_S3S_FS, or run scripts/test.sh once (it builds one)")
}

fn start_s3(root: &Path, bucket: &str, c: &Credentials) -> anyhow::Result<S3Server> {
    std::fs::create_dir_all(root.join(bucket))?;
    let mut child = std::process::Command::new(s3s_fs()?)
        .args(["--host", "127.0.0.1", "--port", "0", "--access-key", &c.key_id, "--secret-key", &c.secret])
        .arg(root)
        .env("RUST_LOG", "info")
        .env("NO_COLOR", "1")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .context("starting s3s-fs")?;
    let mut out = child.stdout.take().context("s3s-fs stdout")?;
    let (mut log, mut buf) = (String::new(), [0u8; 1024]);
    let endpoint = loop {
        let n = out.read(&mut buf)?;
        anyhow::ensure!(n > 0, "s3s-fs exited: {log}");
        log.push_str(&String::from_utf8_lossy(&buf[..n]));
        if let Some(url) = log.split("server is running at ").nth(1).and_then(|r| r.split_whitespace().next()) {
            break url.to_owned();
        }
    };
    std::thread::spawn(move || while out.read(&mut buf).is_ok_and(|n| n > 0) {});
    Ok(S3Server { child, endpoint })
}

/// Runs the figures of `part` in a scratch folder under `work`.
pub async fn run(work: &Path, part: Part, requests: usize) -> anyhow::Result<()> {
    std::fs::create_dir_all(work)?;
    let data = tempfile::Builder::new().prefix("cairn-bench-s3-").tempdir_in(work)?;
    let creds = Credentials { key_id: secret::new_api_token(), secret: secret::new_api_token(), token: None };
    let s3 = start_s3(&data.path().join("s3"), "bench", &creds)?;
    let mut local =
        Config::for_database(data.path().join("local"), format!("sqlite://{}", data.path().join("cairn.db").display()));
    // What is measured here is serving; a loaded machine must not time the ingests out.
    local.ingest_limits.min_wall_secs = 900;
    local.ingest_limits.wall_secs = 1800;
    let store = crate::serve::open_store(&local).await?;
    let bucket = |cache: u64| {
        let mut c = local.clone();
        c.data_dir = data.path().join(format!("s3-{cache}"));
        c.media_cache_bytes = cache;
        c.s3 = Some(S3Settings {
            endpoint: Some(s3.endpoint.clone()),
            bucket: "bench".into(),
            region: "us-east-1".into(),
            prefix: "media".into(),
            allow_http: true,
            sweep_grace: Duration::from_secs(3600),
        });
        let media = MediaStore::with_credentials(&c, Some(creds.clone()))?;
        Ok::<_, anyhow::Error>(AppState::with_media(store.clone(), c, media))
    };
    let stores = [
        ("local folder", AppState::new(store.clone(), local.clone())?),
        ("bucket, cache", bucket(256 << 20)?),
        ("bucket, no cache", bucket(0)?),
    ];
    stores[1].1.media.check().await?;
    let user = store.create_user("bench", "x", Role::Admin, system_ms()).await?;
    let token = secret::new_api_token();
    store.create_token(user.id, &secret::storage_hash(&token), "bench", system_ms()).await?;
    println!("machine: {}", super::machine());
    println!("build: {}", if cfg!(debug_assertions) { "debug (numbers are not representative)" } else { "release" });
    println!("bucket: s3s-fs on {} (loopback)", s3.endpoint);

    // One project per store, so each ingests (and the bucket ones upload) the same file.
    let mut projects = Vec::new();
    for (name, _) in &stores {
        projects.push(store.create_project(name, TaskType::Bimanual, Some(user.id), system_ms()).await?.id);
    }
    let ingest = |state: &AppState, project: i64, file: &Path| {
        let req = Request {
            project_id: project,
            batch: "bench".into(),
            source_name: file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            path: file.to_path_buf(),
            created_by: None,
            options: Default::default(),
        };
        let state = state.clone();
        async move {
            let t = Instant::now();
            match state.ingestor.ingest(req, |_| {}).await? {
                Outcome::Ingested { episode_id, .. } => Ok::<_, anyhow::Error>((episode_id, t.elapsed().as_secs_f64())),
                other => anyhow::bail!("ingest failed: {other:?}"),
            }
        }
    };
    // Serving stops by closing the shared pool, so every server runs to the end.
    let mut servers = Vec::new();
    for (_, state) in &stores {
        servers.push(client::Server::start(state.clone()).await?);
    }
    // The bucket stores share the objects: the second's ingest finds the key uploaded.
    if matches!(part, Part::Frames | Part::Both) {
        println!("\n== frame fetch from each store: 400 steps, 4 cameras 480×640 JPEG (stored as recorded) ==");
        let file = data.path().join("aloha.hdf5");
        let f2 = file.clone();
        tokio::task::spawn_blocking(move || fixtures::aloha(&f2, 400, 4, 480, 640, true)).await??;
        for (((name, state), project), server) in stores.iter().zip(&projects).zip(&servers) {
            let (id, secs) = ingest(state, *project, &file).await?;
            println!("{name}: ingested (and committed) in {secs:.2} s");
            let paths: Vec<String> = (0..1600)
                .map(|i| format!("/api/v1/episodes/{id}/cameras/cam{}/frames/{}", i % 4, (i * 7) % 400))
                .collect();
            // Warm: episodes opened, the cache (if any) filled with every frame.
            client::load(server, &token, &paths, 4, paths.len()).await?;
            for conc in [1, 8, 32] {
                let n = if state.media.bucket().is_some_and(|b| !b.cache().enabled()) {
                    requests.min(4000)
                } else {
                    requests
                };
                client::load(server, &token, &paths, conc, n).await?.print(&format!("{name:<17} {conc:>2} clients"));
            }
            if let Some(b) = state.media.bucket() {
                println!("{name}: cache holds {:.1} MiB", b.cache().held() as f64 / f64::from(1 << 20));
            }
        }
    }
    if matches!(part, Part::Streams | Part::Both) {
        println!(
            "\n== stream window from each store: 10 min at 1 kHz, 12 channels, random windows, max_points=2000 =="
        );
        let file = data.path().join("long_stream.hdf5");
        let f2 = file.clone();
        tokio::task::spawn_blocking(move || fixtures::long_stream(&f2, 600, 1000, 12)).await??;
        let mut rng = crate::demo::Rng::new(7);
        let span_ns = 600_000_000_000f64;
        let windows: Vec<(i64, i64)> = (0..2000)
            .map(|_| {
                let len = (1e9 * (600f64).powf(rng.unit())).min(span_ns);
                let start = rng.unit() * (span_ns - len);
                (start as i64, (start + len) as i64)
            })
            .collect();
        for (((name, state), project), server) in stores.iter().zip(&projects).zip(&servers) {
            let (id, secs) = ingest(state, *project, &file).await?;
            println!("{name}: ingested (and committed) in {secs:.2} s");
            let paths: Vec<String> = windows
                .iter()
                .map(|(a, b)| format!("/api/v1/episodes/{id}/streams/force?start_ns={a}&end_ns={b}&max_points=2000"))
                .collect();
            client::load(server, &token, &paths, 4, paths.len()).await?;
            for conc in [1, 8] {
                let r = client::load(server, &token, &paths, conc, requests.min(2000)).await?;
                r.print(&format!("{name:<17} {conc:>2} clients"));
            }
        }
    }
    for server in servers {
        server.stop().await;
    }
    drop(s3);
    Ok(())
}
