//! `cairn bench`: the performance figures of `docs/benchmarks.md`, measured end to end on
//! this machine (real parser child, real HTTP over loopback). Not a test: it prints numbers.
//!
//! - `ingest`: a 400-step, 4-camera 480×640 ALOHA episode, raw and JPEG variants; a ROS 2
//!   bag (MCAP) of the same size next to `rosbags` reading it ([`ros2`]); a LeRobot v3.0
//!   dataset next to lerobot's own loading ([`lerobot`]; alone: `ingest-lerobot`); 24 small
//!   ALOHA sim files next to a Python pipeline doing the same work ([`small`]; alone:
//!   `ingest-small`).
//! - `frames`: single-frame fetches at 1, 8 and 32 concurrent keep-alive clients; with
//!   `--against-nginx`, against nginx serving the same bytes, both driven by `wrk` ([`nginx`]).
//! - `streams`: random windows of a 1 h, 1 kHz, 12-channel stream at `max_points=2000`.
//! - `workflow`: `next`, heartbeat and submit by 1 and 8 concurrent annotators on 2,000 episodes
//!   (in process, or over loopback TCP with `--http`).
//! - `export`: JSONL of 10 000 and 100 000 annotations (time, memory), LeRobot frames/s.
//! - `checks`: the episode checks against injected truth, and their time ([`checks`]).
//! - `frames --store s3`, `streams --store s3`: the same figures from a bucket, with and
//!   without the read cache, next to the local folder ([`s3`]).

pub mod checks;
mod client;
mod export;
mod fixtures;
mod large;
mod lerobot;
mod nginx;
mod ros2;
pub mod s3;
mod small;
mod workflow;

use crate::auth::secret;
use crate::clock::system_ms;
use crate::config::Config;
use crate::domain::{Role, TaskType};
use crate::ingest::pipeline::{Outcome, Request};
use crate::state::AppState;
use clap::ValueEnum;
use std::path::Path;
use std::time::{Duration, Instant};

/// Which benchmark to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Which {
    /// All of them.
    All,
    /// Ingest throughput.
    Ingest,
    /// The LeRobot case of `ingest` alone, next to lerobot's own loading.
    IngestLerobot,
    /// The many-small-files case of `ingest` alone, next to a Python pipeline doing the
    /// same work ([`small`]).
    IngestSmall,
    /// Frame fetch latency.
    Frames,
    /// Stream window latency.
    Streams,
    /// The annotation loop: next, heartbeat, submit.
    Workflow,
    /// Export: JSONL at 10 000 and 100 000 annotations (time, memory), LeRobot frames/s.
    Export,
    /// The JSONL half of `export` alone (for profiling it).
    ExportJsonl,
    /// A project of 100 000 episodes and 200 000 annotations: the dashboard, the agreement
    /// report and the episode list, `next` and submit, memory (not part of `all`).
    Large,
    /// The episode checks' accuracy on episodes with injected faults, and their cost
    /// (`--fixtures DIR`; not part of `all`).
    Checks,
}

/// Percentile of sorted data.
fn pct(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// CPU seconds used by this process's finished children (from /proc/self/stat).
fn children_cpu_secs() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return f64::NAN };
    let after = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let fields: Vec<&str> = after.split_whitespace().collect();
    // After the command name: state is field 3; cutime and cstime are fields 16 and 17.
    let tick = 100.0;
    let get = |i: usize| fields.get(i - 3).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (get(16) + get(17)) / tick
}

pub(crate) fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines().find(|l| l.starts_with("model name")).map(|l| l.split(':').nth(1).unwrap_or("").trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cpu}, {cores} cores")
}

pub use nginx::Options as NginxOptions;

/// `cairn bench frames --against-nginx` (see [`nginx`]).
pub async fn frames_against_nginx(work: &Path, opts: NginxOptions) -> anyhow::Result<()> {
    nginx::run(work, opts).await
}

/// Runs the chosen benchmarks in a scratch data folder under `work`.
pub async fn run(work: &Path, which: Which, requests: usize, annotators: &[usize], http: bool) -> anyhow::Result<()> {
    std::fs::create_dir_all(work)?;
    let mut data = tempfile::Builder::new().prefix("cairn-bench-").tempdir_in(work)?;
    // `CAIRN_BENCH_KEEP=1` keeps the data folder, so its database can be examined afterwards
    // (query plans, timings with the `sqlite3` shell); its path is printed.
    if std::env::var_os("CAIRN_BENCH_KEEP").is_some() {
        data.disable_cleanup(true);
        println!("data folder kept: {}", data.path().display());
    }
    let mut config =
        Config::for_database(data.path().to_path_buf(), format!("sqlite://{}", data.path().join("cairn.db").display()));
    if let Ok(n) = std::env::var("CAIRN_BENCH_POOL") {
        config.db_max_connections = n.parse()?;
    }
    let store = crate::serve::open_store(&config).await?;
    let state = AppState::new(store.clone(), config)?;
    let user = store
        .create_user("bench", &crate::auth::password::hash("bench password!".into()).await?, Role::Admin, system_ms())
        .await?;
    let token = secret::new_api_token();
    store.create_token(user.id, &secret::storage_hash(&token), "bench", system_ms()).await?;
    let project = store.create_project("bench", TaskType::Bimanual, Some(user.id), system_ms()).await?;
    println!("machine: {}", machine());
    println!("build: {}", if cfg!(debug_assertions) { "debug (numbers are not representative)" } else { "release" });

    let ingest = |file: std::path::PathBuf, batch: &str| Request {
        project_id: project.id,
        batch: batch.into(),
        source_name: file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        path: file,
        created_by: None,
        options: Default::default(),
    };

    let mut aloha_episode = None;
    if matches!(which, Which::All | Which::Ingest | Which::Frames) {
        println!("\n== ingest: ALOHA, 400 steps, 4 cameras 480×640 ==");
        for jpeg in [false, true] {
            let file = data.path().join(if jpeg { "aloha_jpeg.hdf5" } else { "aloha_raw.hdf5" });
            let f2 = file.clone();
            tokio::task::spawn_blocking(move || fixtures::aloha(&f2, 400, 4, 480, 640, jpeg)).await??;
            let bytes = std::fs::metadata(&file)?.len() as f64;
            let cpu0 = children_cpu_secs();
            let t = Instant::now();
            let out = state.ingestor.ingest(ingest(file, "ingest"), |_| {}).await?;
            let secs = t.elapsed().as_secs_f64();
            let cpu = children_cpu_secs() - cpu0;
            let Outcome::Ingested { episode_id, frames, .. } = out else { anyhow::bail!("ingest failed: {out:?}") };
            println!(
                "{:<5} file {:>7.1} MB  {:>6.2} s  {:>7.1} MB/s  {:>6.0} frames/s  parser CPU {:.2} s = {:.2} cores busy",
                if jpeg { "jpeg" } else { "raw" },
                bytes / 1e6,
                secs,
                bytes / 1e6 / secs,
                frames as f64 / secs,
                cpu,
                cpu / secs
            );
            if !jpeg {
                aloha_episode = Some(episode_id);
            }
        }
        println!(
            "\n== ingest: ROS 2 bag (MCAP), 400 frames × 4 cameras 480×640 (2 rgb8, 2 JPEG), JointState 100 Hz, wrench 500 Hz =="
        );
        let file = data.path().join("bag.mcap");
        let f2 = file.clone();
        tokio::task::spawn_blocking(move || ros2::bag(&f2, 400, 4, 480, 640)).await??;
        let bytes = std::fs::metadata(&file)?.len() as f64;
        let cpu0 = children_cpu_secs();
        let t = Instant::now();
        let out = state.ingestor.ingest(ingest(file.clone(), "ingest"), |_| {}).await?;
        let secs = t.elapsed().as_secs_f64();
        let cpu = children_cpu_secs() - cpu0;
        let Outcome::Ingested { frames, .. } = out else { anyhow::bail!("ingest failed: {out:?}") };
        println!(
            "mcap  file {:>7.1} MB  {:>6.2} s  {:>7.1} MB/s  {:>6.0} frames/s  parser CPU {:.2} s = {:.2} cores busy",
            bytes / 1e6,
            secs,
            bytes / 1e6 / secs,
            frames as f64 / secs,
            cpu,
            cpu / secs
        );
        match tokio::task::spawn_blocking(move || ros2::python_floor(&file)).await? {
            Ok((n, s)) => println!(
                "floor rosbags reading and deserialising the same bag: {n} messages in {s:.2} s ({:.1} MB/s; no JPEG encoding, no thumbnails, nothing stored)",
                bytes / 1e6 / s
            ),
            Err(why) => println!("floor rosbags: not run ({why}; set CAIRN_BENCH_PYTHON to a Python with rosbags)"),
        }
    }

    if matches!(which, Which::All | Which::Ingest | Which::IngestLerobot) {
        println!("\n== ingest: LeRobot v3.0 dataset (200 steps, 2 cameras 240×320, as Cairn's exporter writes it) ==");
        lerobot::run(&state, project.id, data.path()).await?;
    }

    if matches!(which, Which::All | Which::Ingest | Which::IngestSmall) {
        println!(
            "\n== ingest: {} small ALOHA sim files ({} steps, {} cameras {}×{} JPEG), as `cairn ingest DIR` ==",
            small::FILES,
            small::STEPS,
            small::CAMS,
            small::HEIGHT,
            small::WIDTH
        );
        small::run(&state, project.id, data.path()).await?;
    }

    let server = client::Server::start(state.clone()).await?;
    if matches!(which, Which::All | Which::Frames) {
        let id = match aloha_episode {
            Some(id) => id,
            None => unreachable!("ingest ran"),
        };
        println!("\n== frame fetch: GET /api/v1/episodes/{{id}}/cameras/{{cam}}/frames/{{k}}, 480×640 JPEG, warm ==");
        let paths: Vec<String> =
            (0..1600).map(|i| format!("/api/v1/episodes/{id}/cameras/cam{}/frames/{}", i % 4, (i * 7) % 400)).collect();
        // Warm the page cache and the episode caches.
        client::load(&server, &token, &paths, 4, paths.len()).await?;
        for conc in [1, 8, 32] {
            let r = client::load(&server, &token, &paths, conc, requests).await?;
            r.print(&format!("{conc:>2} clients"));
        }
    }
    if matches!(which, Which::All | Which::Streams) {
        println!("\n== stream window: 1 h at 1 kHz, 12 channels, random windows, max_points=2000 ==");
        let file = data.path().join("long_stream.hdf5");
        let f2 = file.clone();
        let t = Instant::now();
        tokio::task::spawn_blocking(move || fixtures::long_stream(&f2, 3600, 1000, 12)).await??;
        let write_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let out = state.ingestor.ingest(ingest(file, "streams"), |_| {}).await?;
        let Outcome::Ingested { episode_id, .. } = out else { anyhow::bail!("ingest failed: {out:?}") };
        println!("(written in {write_s:.1} s, ingested in {:.1} s)", t.elapsed().as_secs_f64());
        let mut rng = crate::demo::Rng::new(7);
        let hour_ns = 3_600_000_000_000f64;
        let paths: Vec<String> = (0..2000)
            .map(|_| {
                // Window lengths from 1 s to the whole hour, log-uniform.
                let len = (1e9 * (3600f64).powf(rng.unit())).min(hour_ns);
                let start = rng.unit() * (hour_ns - len);
                format!(
                    "/api/v1/episodes/{episode_id}/streams/force?start_ns={}&end_ns={}&max_points=2000",
                    start as i64,
                    (start + len) as i64
                )
            })
            .collect();
        client::load(&server, &token, &paths[..200], 4, 200).await?;
        for conc in [1, 8] {
            let r = client::load(&server, &token, &paths, conc, requests.min(2000)).await?;
            r.print(&format!("{conc:>2} clients"));
        }
    }
    if matches!(which, Which::All | Which::Workflow) {
        println!("\n== annotation loop: next, heartbeat, submit (gates, agreement re-measured) ==");
        let over = if http { workflow::Over::Http(server.addr) } else { workflow::Over::Router };
        workflow::run(&state, requests.min(4000), annotators, over).await?;
    }
    if which == Which::Large {
        println!("\n== a large project: 100 000 episodes, 200 000 annotations ==");
        large::run(&state).await?;
    }
    if matches!(which, Which::All | Which::Export | Which::ExportJsonl) {
        println!("\n== export: JSONL at two project sizes, LeRobot frames/s ==");
        export::run(&state, data.path(), !matches!(which, Which::ExportJsonl)).await?;
    }
    // Stopping the server closes the store's pool: last.
    server.stop().await;
    tokio::time::sleep(Duration::from_millis(50)).await;
    Ok(())
}
