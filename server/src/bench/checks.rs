//! `cairn bench checks --fixtures DIR`: the episode checks' accuracy against injected truth,
//! and their cost. Every `*.hdf5` of the folder with a `<name>.expected.json` in the schema of
//! `tests/fixtures/make_checks.py` (its `--bench DIR` mode writes a randomized set) is ingested
//! and checked with the protocol defaults, except a clock slop of 25 ms so that offsets from
//! 30 ms on are flagged with their estimate; each finding is matched against the truth. The
//! time is the whole check of an episode (frame and thumbnail reads, decoding, every check),
//! on one thread, as thread CPU time and wall time, per minute of episode; then the built-in
//! detectors (contact, phases, success: `workflow::detect::run`, what the background worker
//! runs after the checks) on the same opened media, timed the same way, so the two together
//! can be read against the target of under 1 s per minute of episode per core.

use crate::clock::system_ms;
use crate::config::Config;
use crate::domain::TaskType;
use crate::domain::checks::{CheckThresholds, Flag};
use crate::ingest::pipeline::{Outcome, Request};
use crate::state::AppState;
use serde_json::Value;
use std::path::Path;
use std::time::Instant;

/// Found / present, and findings that match nothing.
#[derive(Default)]
struct Score {
    found: usize,
    total: usize,
    false_flags: usize,
}

impl Score {
    fn line(&self, what: &str) {
        println!(
            "{what:<40} {:>3} of {:>3} found ({:>5.1}%)   unmatched findings {}",
            self.found,
            self.total,
            if self.total > 0 { 100.0 * self.found as f64 / self.total as f64 } else { f64::NAN },
            self.false_flags
        );
    }
}

/// This thread's CPU time, s (from `/proc/thread-self/stat`, clock ticks of 10 ms).
fn thread_cpu_secs() -> f64 {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap_or_default();
    let fields: Vec<&str> = stat.rsplit(')').next().unwrap_or("").split_whitespace().collect();
    let tick = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn frames(v: &Value) -> (i64, i64) {
    let g = |k: &str| v[k].as_i64().or_else(|| v["frame"].as_i64()).unwrap_or(-1);
    (g("start_frame"), g("end_frame"))
}

fn overlaps(f: &Flag, (a, b): (i64, i64), slack: i64) -> bool {
    f.start_frame <= b + slack && a - slack <= f.end_frame
}

/// Runs the benchmark on the episodes of `fixtures`.
pub async fn run(work: &Path, fixtures: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(work)?;
    let data = tempfile::Builder::new().prefix("cairn-bench-checks-").tempdir_in(work)?;
    let mut config =
        Config::for_database(data.path().to_path_buf(), format!("sqlite://{}", data.path().join("cairn.db").display()));
    // Ingest is not what is measured: a loaded machine (or a debug build) must not time it out.
    config.ingest_limits.min_wall_secs = config.ingest_limits.min_wall_secs.max(600);
    config.ingest_limits.wall_secs = config.ingest_limits.wall_secs.max(900);
    let store = crate::serve::open_store(&config).await?;
    let state = AppState::new(store.clone(), config)?;
    let project = store.create_project("bench-checks", TaskType::PickPlace, None, system_ms()).await?;
    println!("machine: {}", super::machine());
    println!("build: {}", if cfg!(debug_assertions) { "debug (numbers are not representative)" } else { "release" });
    let mut files: Vec<_> = std::fs::read_dir(fixtures)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "hdf5") && p.with_extension("expected.json").exists())
        .collect();
    files.sort();
    let t = CheckThresholds { clock_slop_ms: 25.0, ..CheckThresholds::default() };
    let setup = std::sync::Arc::new(crate::workflow::detect::setup(&state, &project).await?);
    let (mut detect_cpu, mut detect_wall) = (0.0, 0.0);
    let mut scores: std::collections::BTreeMap<&str, Score> = Default::default();
    let (mut episodes, mut clean, mut clean_flagged, mut clean_flagged_50) = (0, 0, 0, 0);
    let (mut offset_err, mut minutes, mut cpu, mut wall) = (Vec::new(), 0.0, 0.0, 0.0);
    for file in &files {
        let truth: Value = serde_json::from_str(&std::fs::read_to_string(file.with_extension("expected.json"))?)?;
        if truth.get("clock_offset").is_none() {
            continue;
        }
        let request = Request {
            project_id: project.id,
            batch: "bench".into(),
            source_name: file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            path: file.clone(),
            created_by: None,
            options: Default::default(),
        };
        let episode_id = match state.ingestor.ingest(request, |_| {}).await? {
            Outcome::Ingested { episode_id, .. } => episode_id,
            other => anyhow::bail!("{}: not ingested: {other:?}", file.display()),
        };
        let detail = state.episode(episode_id).await?;
        let media = state.episodes.media(&detail).await?;
        let setup = std::sync::Arc::clone(&setup);
        let (checked, c, w, detected, dc, dw) = tokio::task::spawn_blocking(move || {
            let (c0, w0) = (thread_cpu_secs(), Instant::now());
            let r = crate::workflow::checks::run(&media, &t);
            let (c1, w1) = (thread_cpu_secs(), Instant::now());
            let d = crate::workflow::detect::run(&media, &setup);
            (r, c1 - c0, (w1 - w0).as_secs_f64(), d, thread_cpu_secs() - c1, w1.elapsed().as_secs_f64())
        })
        .await?;
        let flags = checked?.flags;
        let detection = detected?;
        detect_cpu += dc;
        detect_wall += dw;
        episodes += 1;
        let ref_frames = truth["frames"].as_f64().unwrap_or(0.0);
        minutes += ref_frames / 30.0 / 60.0;
        cpu += c;
        wall += w;
        if truth["clean"].as_bool() == Some(true) {
            clean += 1;
            clean_flagged += usize::from(!flags.is_empty());
            let real = |f: &&Flag| f.code != "clock_offset" || f.value.abs() > 50.0;
            clean_flagged_50 += usize::from(flags.iter().any(|f| real(&f)));
        }
        score(&truth, &flags, &mut scores, &mut offset_err);
        println!(
            "{}: {} findings, {c:.2} s CPU, {w:.2} s wall; detectors: {} events, {dc:.2} s CPU",
            file.display(),
            flags.len(),
            detection.events.len()
        );
    }
    println!("\n== episode checks: {episodes} episodes ({clean} clean), {minutes:.1} min of episode ==");
    for (k, s) in &scores {
        s.line(k);
    }
    offset_err.sort_by(f64::total_cmp);
    if let (Some(max), false) = (offset_err.last(), offset_err.is_empty()) {
        println!(
            "clock offset error (found ones)          median {:.1} ms, max {max:.1} ms (one frame: 33.3 ms)",
            offset_err[offset_err.len() / 2]
        );
    }
    println!(
        "clean episodes with any finding          {clean_flagged} of {clean} at a 25 ms slop; {clean_flagged_50} of {clean} at the default 50 ms"
    );
    println!(
        "time: {:.3} s CPU, {:.3} s wall per minute of episode (one thread; {cpu:.1} s CPU over {minutes:.1} min)",
        cpu / minutes.max(1e-9),
        wall / minutes.max(1e-9)
    );
    println!(
        "detectors: {:.3} s CPU, {:.3} s wall per minute of episode (one thread)",
        detect_cpu / minutes.max(1e-9),
        detect_wall / minutes.max(1e-9)
    );
    println!(
        "checks + detectors: {:.3} s CPU per minute of episode (target < 1 s per core)",
        (cpu + detect_cpu) / minutes.max(1e-9)
    );
    Ok(())
}

/// Matches one episode's findings against its truth.
fn score(truth: &Value, flags: &[Flag], scores: &mut std::collections::BTreeMap<&str, Score>, err: &mut Vec<f64>) {
    let list = |k: &str| truth[k].as_array().cloned().unwrap_or_default();
    let mut used = vec![false; flags.len()];
    let mut take = |code: &str, ok: &dyn Fn(&Flag) -> bool| -> bool {
        match flags.iter().enumerate().find(|(i, f)| !used[*i] && f.code == code && ok(f)) {
            Some((i, _)) => {
                used[i] = true;
                true
            }
            None => false,
        }
    };
    let mut tally = |name: &'static str, hit: bool| {
        let s = scores.entry(name).or_default();
        s.total += 1;
        s.found += usize::from(hit);
    };
    for d in list("dropped_frames") {
        let cam = d["camera"].as_str().unwrap_or("");
        let missing = d["missing"].as_f64().unwrap_or(0.0);
        let hit = take("dropped_frames", &|f| {
            f.camera.as_deref() == Some(cam) && f.value == missing && (f.start_frame, f.end_frame) == frames(&d)
        });
        tally("dropped_frames (counted exactly)", hit);
    }
    for o in list("clock_offset") {
        let cam = o["camera"].as_str().unwrap_or("");
        let want = o["offset_ms"].as_f64().unwrap_or(0.0);
        if want.abs() < 30.0 {
            continue;
        }
        let mut got = None;
        let hit =
            take("clock_offset", &|f| f.camera.as_deref() == Some(cam) && (f.value - want).abs() <= 1000.0 / 30.0);
        if hit {
            got = flags.iter().find(|f| f.code == "clock_offset" && f.camera.as_deref() == Some(cam)).map(|f| f.value);
        }
        if let Some(v) = got {
            err.push((v - want).abs());
        }
        tally("clock_offset >= 30 ms (within 1 frame)", hit);
    }
    let cases: [(&str, &str, &'static str, i64); 7] = [
        ("blur", "blur", "blur (run overlapped)", 1),
        ("black", "frozen_frames", "black frames (run overlapped)", 1),
        ("joint_limit", "joint_limit", "joint_limit (within margin)", 1),
        ("gripper_mismatch", "gripper_mismatch", "gripper_mismatch", 2),
        ("gripper_chatter", "gripper_chatter", "gripper_chatter", 2),
        ("ft_drift", "ft_drift", "ft_drift", 0),
        ("ft_jump", "ft_jump", "ft_jump (within 1 frame)", 1),
    ];
    for (key, code, name, slack) in cases {
        for item in list(key) {
            let cam = item["camera"].as_str();
            let span = frames(&item);
            let hit = take(code, &|f| {
                (cam.is_none() || f.camera.as_deref() == cam) && (span.0 < 0 || overlaps(f, span, slack))
            });
            tally(name, hit);
        }
    }
    for (i, f) in flags.iter().enumerate() {
        if !used[i] {
            let name = match f.code.as_str() {
                "dropped_frames" => "dropped_frames (counted exactly)",
                "clock_offset" => "clock_offset >= 30 ms (within 1 frame)",
                "blur" => "blur (run overlapped)",
                "frozen_frames" => "black frames (run overlapped)",
                "joint_limit" => "joint_limit (within margin)",
                "ft_jump" => "ft_jump (within 1 frame)",
                "gripper_mismatch" => "gripper_mismatch",
                "gripper_chatter" => "gripper_chatter",
                "ft_drift" => "ft_drift",
                _ => "other codes",
            };
            scores.entry(name).or_default().false_flags += 1;
        }
    }
}
