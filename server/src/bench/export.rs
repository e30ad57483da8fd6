//! `cairn bench export`: the export pipeline's figures (`docs/benchmarks.md`, "Export").
//!
//! - JSONL of a project of 10 000 and of 100 000 accepted annotations (media-less episodes,
//!   two annotators each, batches of 1 000): the whole job (readiness, final labels, writing,
//!   hashing, manifest), and the process's resident memory sampled every 5 ms during it
//!   against the idle figure just before, so "flat whatever the project's size" is measured.
//! - LeRobot v3.0 (videos) of an ingested 400-step, 4-camera 480×640 ALOHA episode, frames/s
//!   next to the ingest speed of the same file.

use crate::clock::system_ms;
use crate::domain::{Role, TaskType};
use crate::export::job::{self, Quiet};
use crate::ingest::pipeline::{Outcome, Request};
use crate::state::AppState;
use crate::workflow::export::{self as plan, ExportRequest};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

/// CPU time of the whole process (every thread), seconds: on a machine shared with other work
/// the wall time of a run says little, its CPU time still compares.
pub(super) fn cpu_s() -> f64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ProcessCPUTime);
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

pub(super) fn rss_kib() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Samples the resident set every 5 ms until dropped; `peak()` is the largest seen.
pub(super) struct Sampler {
    stop: Arc<AtomicBool>,
    peak: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Sampler {
    pub(super) fn start() -> Sampler {
        let (stop, peak) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicU64::new(rss_kib())));
        let (s, p) = (stop.clone(), peak.clone());
        let thread = std::thread::spawn(move || {
            while !s.load(Ordering::Relaxed) {
                p.fetch_max(rss_kib(), Ordering::Relaxed);
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
        });
        Sampler { stop, peak, thread: Some(thread) }
    }

    pub(super) fn peak(mut self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.peak.load(Ordering::Relaxed)
    }
}

/// A seeded annotation's record (pick-and-place, scores 60–100).
pub(super) fn record(i: usize) -> String {
    serde_json::json!({"success": true, "score": 60 + (i % 41) as i64, "confidence": 0.9, "difficulty": 0.3,
        "instruction": format!("pick up the red cube number {i} and place it on the tray"),
        "segments": [{"phase": "reach", "start_frame": 0, "end_frame": 80}, {"phase": "grasp", "start_frame": 80, "end_frame": 150},
                     {"phase": "transport", "start_frame": 150, "end_frame": 230}, {"phase": "place", "start_frame": 230, "end_frame": 300}],
        "events": [{"type": "first_contact", "frame": 85}, {"type": "release", "frame": 240}], "metadata": {}})
    .to_string()
}

/// One export's figures.
struct Exported {
    /// Wall time, plan and job.
    secs: f64,
    /// CPU time of the whole process meanwhile (every thread).
    cpu: f64,
    episodes: usize,
    bytes: u64,
}

async fn export(
    state: &AppState,
    project: &crate::domain::Project,
    format: &str,
    out: &Path,
) -> anyhow::Result<Exported> {
    let req = ExportRequest { format: format.into(), include_unready: Some(true), ..Default::default() };
    let (t, cpu) = (Instant::now(), cpu_s());
    let p = plan::plan(state, project, req.check()?).await?;
    let (planned, plan_cpu) = (t.elapsed().as_secs_f64(), cpu_s() - cpu);
    let m = job::run_into(state, &p, out, 0, "bench", &mut Quiet).await.map_err(|e| anyhow::anyhow!(e))?;
    let (secs, job_cpu) = (t.elapsed().as_secs_f64(), cpu_s() - cpu - plan_cpu);
    println!(
        "         plan (readiness of every batch) {planned:.3} s (CPU {plan_cpu:.3} s), \
         job (labels, writing, hashes, manifest) {:.3} s (CPU {job_cpu:.3} s)",
        secs - planned
    );
    Ok(Exported {
        secs,
        cpu: plan_cpu + job_cpu,
        episodes: m.episodes.len(),
        bytes: m.files.iter().map(|f| f.bytes).sum(),
    })
}

/// Runs the export figures on `state` (a fresh store), scratch files under `work`; the
/// LeRobot figure only when `lerobot`.
pub async fn run(state: &AppState, work: &Path, lerobot: bool) -> anyhow::Result<()> {
    let store = &state.store;
    let hash = crate::auth::password::hash("bench password!".into()).await?;
    let a = store.create_user("export-a", &hash, Role::Annotator, system_ms()).await?;
    let b = store.create_user("export-b", &hash, Role::Annotator, system_ms()).await?;
    for annotations in [10_000usize, 100_000] {
        let project =
            store.create_project(&format!("export {annotations}"), TaskType::PickPlace, None, system_ms()).await?;
        let t = Instant::now();
        let batches = annotations / 2000;
        for k in 0..batches {
            store.seed_annotated_batch(project.id, &format!("b{k:03}"), 1000, 300, &[a.id, b.id], record).await?;
        }
        // A project being exported has been checked and detected long ago; without this the
        // server's two workers would claim the 50 000 fresh media-less episodes during the run
        // and compete with the export for the cores and the write lock.
        store.seed_automation_done(project.id).await?;
        let seeded = t.elapsed().as_secs_f64();
        // First with every batch measured (the seed bypasses the submits, whose re-measure
        // would have left each batch's agreement remembered), then as a project that took
        // its annotations through submits exports: agreement remembered, nothing changed.
        // The remembered case is repeated: on the 2-core VM one run of the same work took
        // 0.9–1.6 s, so one figure says little; the median of five says more.
        let repeats = if annotations >= 100_000 { 5 } else { 1 };
        let (mut remembered, mut remembered_cpu) = (Vec::new(), Vec::new());
        for run in 1..=1 + repeats {
            let what = if run == 1 { "every batch's agreement measured" } else { "agreement remembered" };
            let idle = rss_kib();
            let sampler = Sampler::start();
            let out = work.join(format!("jsonl-{annotations}-{run}"));
            let Exported { secs, cpu, episodes, bytes } = export(state, &project, "jsonl", &out).await?;
            let peak = sampler.peak();
            if run > 1 {
                remembered.push(secs);
                remembered_cpu.push(cpu);
            }
            println!(
                "jsonl  {annotations:>7} annotations ({episodes} episodes, {:.1} MB), {what}:  {secs:>6.3} s  \
                 RSS idle {:.1} MiB, peak {:.1} MiB (+{:.1} MiB)   [seeded in {seeded:.1} s]",
                bytes as f64 / 1e6,
                idle as f64 / 1024.0,
                peak as f64 / 1024.0,
                peak.saturating_sub(idle) as f64 / 1024.0
            );
            let _ = std::fs::remove_dir_all(&out);
        }
        if remembered.len() > 1 {
            remembered.sort_by(f64::total_cmp);
            remembered_cpu.sort_by(f64::total_cmp);
            // The CPU time too: it tells a change in the work done from a change in how well
            // the two cores overlap, which the wall time alone mixes.
            println!(
                "jsonl  {annotations:>7} annotations, agreement remembered, {} runs: median {:.3} s (min {:.3}, max {:.3}); \
                 CPU median {:.3} s",
                remembered.len(),
                remembered[remembered.len() / 2],
                remembered[0],
                remembered[remembered.len() - 1],
                remembered_cpu[remembered_cpu.len() / 2]
            );
        }
    }

    if !lerobot {
        return Ok(());
    }
    // LeRobot from a real ingested episode, next to its ingest speed.
    let project = store.create_project("export lerobot", TaskType::PickPlace, None, system_ms()).await?;
    for u in [a.id, b.id] {
        store.add_member(project.id, u, system_ms()).await?;
    }
    let file = work.join("export_aloha_raw.hdf5");
    let f2 = file.clone();
    tokio::task::spawn_blocking(move || super::fixtures::aloha(&f2, 400, 4, 480, 640, false)).await??;
    let t = Instant::now();
    let req = Request {
        project_id: project.id,
        batch: "b".into(),
        source_name: "aloha_raw.hdf5".into(),
        path: file,
        created_by: None,
        options: Default::default(),
    };
    let out = state.ingestor.ingest(req, |_| {}).await?;
    let ingest_secs = t.elapsed().as_secs_f64();
    let Outcome::Ingested { frames, .. } = out else { anyhow::bail!("ingest failed: {out:?}") };
    let r = serde_json::json!({"success": true, "score": 90, "confidence": 0.9, "difficulty": 0.3,
        "instruction": "pick up the red cube and place it on the tray",
        "segments": [{"phase": "reach", "start_frame": 0, "end_frame": 100}, {"phase": "grasp", "start_frame": 100, "end_frame": 200},
                     {"phase": "transport", "start_frame": 200, "end_frame": 300}, {"phase": "place", "start_frame": 300, "end_frame": 400}],
        "events": [], "metadata": {}})
    .to_string();
    for u in [a.id, b.id] {
        let asg = store
            .next_assignment_with(project.id, u, 2, system_ms())
            .await?
            .ok_or_else(|| anyhow::anyhow!("no work"))?;
        store.submit(&asg, &r, true, "[]", 1, system_ms()).await?;
    }
    let idle = rss_kib();
    let sampler = Sampler::start();
    let Exported { secs, bytes, .. } = export(state, &project, "lerobot", &work.join("lerobot")).await?;
    let peak = sampler.peak();
    println!(
        "lerobot 1 episode, 400 steps × 4 cameras 480×640 = {frames} camera frames (videos, {:.1} MB)  {secs:.2} s = {:.0} frames/s  \
         (ingest of the same file: {ingest_secs:.2} s = {:.0} frames/s)  RSS +{:.1} MiB (ffmpeg runs in its own process)",
        bytes as f64 / 1e6,
        frames as f64 / secs,
        frames as f64 / ingest_secs,
        peak.saturating_sub(idle) as f64 / 1024.0
    );
    Ok(())
}
