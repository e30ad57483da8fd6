//! `cairn bench frames --against-nginx`: Cairn's frame route against Debian's nginx serving
//! the same JPEG bytes as plain files, both driven by the same client, `wrk`, with one Lua
//! script (the same paths in the same order, the same `Authorization` header) at 1, 8 and 32
//! keep-alive connections.
//!
//! A scratch data folder gets a 4-camera 480×640 ALOHA episode with JPEG frames (quality 50,
//! ≈42 kB, stored as they come); every frame is then written as a file at its API path under
//! a web root, so both servers answer the same URLs with the same bytes. nginx runs as a child with a config
//! of its own in the scratch folder (no root, no system paths) on a free loopback port;
//! `cairn serve` runs as a child too (`--server-bin` picks another build, for before/after
//! figures). Both are stopped at the end, whatever happens.

use super::fixtures;
use crate::auth::secret;
use crate::clock::system_ms;
use crate::config::Config;
use crate::domain::{Role, TaskType};
use crate::ingest::pipeline::{Outcome, Request};
use crate::state::AppState;
use anyhow::Context as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// Settings of the comparison.
pub struct Options {
    /// Seconds per measured run.
    pub seconds: u64,
    /// The `cairn` binary to run `serve` with (default: this one).
    pub server_bin: Option<PathBuf>,
}

/// Frames per camera of the generated episode.
const STEPS: usize = 100;
const CAMERAS: usize = 4;

/// A child server, stopped (SIGTERM, then SIGKILL after 5 s) when dropped.
struct Running(Child, &'static str);

impl Drop for Running {
    fn drop(&mut self) {
        if let Some(pid) = rustix::process::Pid::from_raw(self.0.id() as i32) {
            let _ = rustix::process::kill_process(pid, rustix::process::Signal::TERM);
        }
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if matches!(self.0.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        eprintln!("{} did not stop on SIGTERM; killing it", self.1);
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

fn tool(name: &str, fallback: &str) -> anyhow::Result<PathBuf> {
    let found = std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).map(|d| d.join(name)).find(|f| f.is_file()))
        .unwrap_or_default()
        .or_else(|| Path::new(fallback).is_file().then(|| PathBuf::from(fallback)));
    found.with_context(|| {
        format!("{name} not found: install it with `bash -c 'source scripts/lib.sh; ensure_apt nginx wrk'`")
    })
}

/// One GET with `Connection: close`: (status, body).
async fn fetch(port: u16, path: &str, token: &str) -> anyhow::Result<(u16, Vec<u8>)> {
    let mut s = tokio::net::TcpStream::connect(("127.0.0.1", port)).await?;
    let req =
        format!("GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {token}\r\nConnection: close\r\n\r\n");
    s.write_all(req.as_bytes()).await?;
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).await?;
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n").context("no end of headers")?;
    let head = String::from_utf8_lossy(&raw[..split]);
    let status = head.split_whitespace().nth(1).and_then(|v| v.parse().ok()).context("no status")?;
    Ok((status, raw[split + 4..].to_vec()))
}

async fn wait_ready(port: u16, path: &str, token: &str, what: &str) -> anyhow::Result<()> {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        match fetch(port, path, token).await {
            Ok((200, _)) => return Ok(()),
            _ if Instant::now() > deadline => anyhow::bail!("{what} did not answer {path} within 30 s"),
            _ => tokio::time::sleep(Duration::from_millis(100)).await,
        }
    }
}

fn nginx_config(dir: &Path, www: &Path, port: u16) -> String {
    let d = dir.display();
    format!(
        "worker_processes auto;\ndaemon off;\nmaster_process on;\npid {d}/nginx.pid;\nerror_log {d}/error.log warn;\n\
         events {{ worker_connections 1024; }}\n\
         http {{\n  access_log off;\n  sendfile on;\n  tcp_nopush on;\n  tcp_nodelay on;\n\
         \x20 keepalive_requests 100000000;\n  keepalive_timeout 65;\n  default_type image/jpeg;\n\
         \x20 client_body_temp_path {d}/body;\n  proxy_temp_path {d}/proxy;\n  fastcgi_temp_path {d}/fastcgi;\n\
         \x20 uwsgi_temp_path {d}/uwsgi;\n  scgi_temp_path {d}/scgi;\n\
         \x20 server {{\n    listen 127.0.0.1:{port};\n    root {};\n\
         \x20   add_header Cache-Control \"private, max-age=31536000, immutable\";\n  }}\n}}\n",
        www.display()
    )
}

/// The wrk script: every request prepared once in `init`, then sent in turn; `done` prints
/// one machine-readable line.
fn wrk_script(paths: &[String], token: &str) -> String {
    let list: Vec<String> = paths.iter().map(|p| format!("  \"{p}\",")).collect();
    format!(
        "local paths = {{\n{}\n}}\nlocal reqs = {{}}\nlocal i = 0\n\
         init = function(args)\n  for j, p in ipairs(paths) do\n    reqs[j] = wrk.format(\"GET\", p, {{ [\"Authorization\"] = \"Bearer {token}\" }})\n  end\nend\n\
         request = function()\n  i = i % #reqs + 1\n  return reqs[i]\nend\n\
         done = function(s, latency, requests)\n  local e = s.errors\n\
         \x20 io.write(string.format(\"CAIRN-BENCH %d %d %d %d %d %d %d\\n\", s.requests, s.duration, latency:percentile(50), latency:percentile(99), e.status, e.connect + e.read + e.write + e.timeout, s.bytes))\nend\n",
        list.join("\n")
    )
}

/// One wrk run's figures.
struct Run {
    rps: f64,
    p50_ms: f64,
    p99_ms: f64,
    mb_s: f64,
    errors: u64,
}

fn wrk(wrk: &Path, script: &Path, port: u16, conns: usize, seconds: u64) -> anyhow::Result<Run> {
    let threads = conns.min(2);
    let out = Command::new(wrk)
        .args(["-t", &threads.to_string(), "-c", &conns.to_string(), "-d", &format!("{seconds}s"), "--latency", "-s"])
        .arg(script)
        .arg(format!("http://127.0.0.1:{port}/"))
        .output()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line =
        text.lines().find_map(|l| l.strip_prefix("CAIRN-BENCH ")).with_context(|| format!("wrk said: {text}"))?;
    let v: Vec<f64> = line.split_whitespace().filter_map(|x| x.parse().ok()).collect();
    anyhow::ensure!(v.len() == 7, "unexpected wrk line {line:?}");
    let secs = v[1] / 1e6;
    Ok(Run {
        rps: v[0] / secs,
        p50_ms: v[2] / 1e3,
        p99_ms: v[3] / 1e3,
        mb_s: v[6] / 1e6 / secs,
        errors: (v[4] + v[5]) as u64,
    })
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

/// Runs the comparison in a scratch folder under `work`.
pub async fn run(work: &Path, opts: Options) -> anyhow::Result<()> {
    let (nginx, wrk_bin) = (tool("nginx", "/usr/sbin/nginx")?, tool("wrk", "/usr/bin/wrk")?);
    let server_bin = match opts.server_bin {
        Some(b) => b,
        None => std::env::current_exe()?,
    };
    std::fs::create_dir_all(work)?;
    let scratch = tempfile::Builder::new().prefix("cairn-bench-nginx-").tempdir_in(work)?;
    let data = scratch.path().join("data");
    let url = format!("sqlite://{}", data.join("cairn.db").display());
    let config = Config::for_database(data.clone(), url.clone());
    let store = crate::serve::open_store(&config).await?;
    let state = AppState::new(store.clone(), config)?;
    let hash = crate::auth::password::hash("bench password!".into()).await?;
    let user = store.create_user("bench", &hash, Role::Annotator, system_ms()).await?;
    let token = secret::new_api_token();
    store.create_token(user.id, &secret::storage_hash(&token), "bench", system_ms()).await?;
    let project = store.create_project("bench", TaskType::Bimanual, Some(user.id), system_ms()).await?;

    let file = scratch.path().join("aloha_jpeg.hdf5");
    let f2 = file.clone();
    tokio::task::spawn_blocking(move || fixtures::aloha(&f2, STEPS, CAMERAS, 480, 640, true)).await??;
    let req = Request {
        project_id: project.id,
        batch: "frames".into(),
        source_name: "aloha_jpeg.hdf5".into(),
        path: file.clone(),
        created_by: None,
        options: Default::default(),
    };
    let Outcome::Ingested { episode_id: id, .. } = state.ingestor.ingest(req, |_| {}).await? else {
        anyhow::bail!("the bench episode did not ingest")
    };
    std::fs::remove_file(&file)?;

    // The same bytes as files, at the same paths.
    let www = scratch.path().join("www");
    let (_, media) = state.episodes.open(id).await?;
    let mut total = 0usize;
    for c in 0..CAMERAS {
        let dir = www.join(format!("api/v1/episodes/{id}/cameras/cam{c}/frames"));
        std::fs::create_dir_all(&dir)?;
        for k in 0..STEPS {
            let bytes = media.frame(c, k)?.context("a frame of the bench episode is missing")?;
            total += bytes.len();
            std::fs::write(dir.join(k.to_string()), &bytes)?;
        }
    }
    let paths: Vec<String> =
        (0..1600).map(|i| format!("/api/v1/episodes/{id}/cameras/cam{}/frames/{}", i % 4, (i * 7) % STEPS)).collect();
    let script = scratch.path().join("frames.lua");
    std::fs::write(&script, wrk_script(&paths, &token))?;
    store.close().await;

    let nginx_dir = scratch.path().join("nginx");
    std::fs::create_dir_all(&nginx_dir)?;
    let (nginx_port, cairn_port) = (free_port()?, free_port()?);
    let conf = nginx_dir.join("nginx.conf");
    std::fs::write(&conf, nginx_config(&nginx_dir, &www, nginx_port))?;
    let _nginx = Running(
        Command::new(&nginx)
            .arg("-p")
            .arg(&nginx_dir)
            .arg("-e")
            .arg(nginx_dir.join("error.log"))
            .arg("-c")
            .arg(&conf)
            .stdin(Stdio::null())
            .spawn()
            .context("starting nginx")?,
        "nginx",
    );
    let _cairn = Running(
        Command::new(&server_bin)
            .args(["serve", "--listen", &format!("127.0.0.1:{cairn_port}")])
            .env("CAIRN_DATA_DIR", &data)
            .env("CAIRN_DATABASE_URL", &url)
            .env_remove("CAIRN_CONFIG")
            .stdin(Stdio::null())
            .stderr(std::fs::File::create(scratch.path().join("serve.log"))?)
            .spawn()
            .with_context(|| format!("starting {} serve", server_bin.display()))?,
        "cairn serve",
    );
    wait_ready(nginx_port, &paths[0], &token, "nginx").await?;
    wait_ready(cairn_port, &paths[0], &token, "cairn serve").await?;
    for p in &paths[..8] {
        let (a, b) = (fetch(nginx_port, p, &token).await?, fetch(cairn_port, p, &token).await?);
        anyhow::ensure!(a.0 == 200 && b.0 == 200 && a.1 == b.1, "nginx and cairn answer {p} differently");
    }

    println!("machine: {}; load average before: {}", super::machine(), loadavg());
    println!(
        "cairn: {} ({})",
        server_bin.display(),
        if cfg!(debug_assertions) { "this is a debug build" } else { "release" }
    );
    println!(
        "{} frames of {} cameras, mean {:.1} kB; {} s per run, wrk with the same script for both",
        STEPS * CAMERAS,
        CAMERAS,
        total as f64 / (STEPS * CAMERAS) as f64 / 1e3,
        opts.seconds
    );
    for port in [nginx_port, cairn_port] {
        wrk(&wrk_bin, &script, port, 8, 1)?; // warm up caches and connections
    }
    println!("conns |    nginx req/s   p50 ms   p99 ms |    cairn req/s   p50 ms   p99 ms | cairn/nginx");
    for conns in [1, 8, 32] {
        let n = wrk(&wrk_bin, &script, nginx_port, conns, opts.seconds)?;
        let c = wrk(&wrk_bin, &script, cairn_port, conns, opts.seconds)?;
        println!(
            "{conns:>5} | {:>14.0} {:>8.2} {:>8.2} | {:>14.0} {:>8.2} {:>8.2} | {:>8.2}×   ({:.0} / {:.0} MB/s)",
            n.rps,
            n.p50_ms,
            n.p99_ms,
            c.rps,
            c.p50_ms,
            c.p99_ms,
            c.rps / n.rps,
            n.mb_s,
            c.mb_s
        );
        if n.errors + c.errors > 0 {
            println!("      errors or non-2xx answers: nginx {}, cairn {} (figures not valid)", n.errors, c.errors);
        }
    }
    println!("load average after: {}", loadavg());
    Ok(())
}
