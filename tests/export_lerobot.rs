//! The LeRobot v3.0 writer against the real `lerobot` package: real fixtures are ingested
//! into a test application, exported with hand-made final labels (video and inline images),
//! and `tests/python/check_lerobot.py` loads each dataset with lerobot 0.4.4 and compares it
//! with expectations written here from the INPUT (the labels and the fixtures), never from
//! the output. Plus determinism, bad paths, and a speed figure.

mod common;

use cairn::domain::annotation::{Event, Record, Segment};
use cairn::export::episode::{ExportContext, ExportEpisode, FinalLabel, Tier, TypeAgreementSummary};
use cairn::export::lerobot::{EncoderConfig, Images, LeRobotOptions, LeRobotWriter};
use cairn::export::writer::{ExportError, FormatWriter};
use common::{TestApp, fixtures, ingest_fixture};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The checker's Python, or None (skip) outside CI.
fn python() -> Option<String> {
    match std::env::var("CAIRN_TEST_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ => {
            assert!(
                std::env::var("CI").map(|v| v != "true").unwrap_or(true),
                "CI=true but CAIRN_TEST_PYTHON is not set: source scripts/pyenv.sh and run ensure_pyenv"
            );
            eprintln!("CAIRN_TEST_PYTHON is not set: skipping the lerobot checks (scripts/pyenv.sh sets it)");
            None
        }
    }
}

const PHASES: [&str; 4] = ["reach", "grasp", "transport", "place"];

fn ctx(bimanual: bool) -> ExportContext {
    ExportContext {
        phase_names: PHASES.iter().map(|s| s.to_string()).collect(),
        arms: if bimanual { vec!["left".into(), "right".into()] } else { vec![] },
    }
}

fn seg(phase: &str, a: i64, b: i64, arm: Option<&str>) -> Segment {
    Segment { phase: phase.into(), start_frame: a, end_frame: b, arm: arm.map(Into::into) }
}

/// A hand-made final label; `n` varies it between episodes.
fn label(n: usize, bimanual: bool) -> FinalLabel {
    let arm = |a: &'static str| if bimanual { Some(a) } else { None };
    let mut segments = vec![seg("reach", 0, 5 + n as i64, arm("left")), seg("grasp", 5 + n as i64, 11, arm("left"))];
    segments.push(seg("transport", 13, 18, arm("left")));
    if bimanual {
        segments.push(seg("reach", 2, 9, Some("right")));
        segments.push(seg("place", 15, 20, Some("right")));
    } else {
        segments.push(seg("place", 18, 23, None));
    }
    let failed = n % 2 == 1;
    let instruction = format!("pick up the small red plastic cube number {n} and place it on the white tray");
    FinalLabel {
        record: Record {
            success: !failed,
            score: if failed { 55 } else { 92 },
            failure_cause: failed.then(|| "grasp".into()),
            borderline: failed,
            confidence: 0.75 + 0.1 * n as f64,
            difficulty: 0.25,
            instruction: instruction.clone(),
            segments,
            events: vec![Event { kind: "first_contact".into(), frame: 6, arm: arm("left").map(Into::into) }],
            metadata: serde_json::Map::from_iter([("lighting".to_string(), json!("good"))]),
        },
        tier: if failed { Tier::Reconciled } else { Tier::Consensus },
        annotators: vec!["ann-a".into(), format!("ann-{n}")],
        annotation_ms: 61_000 + n as i64,
        instructions: vec![instruction, "grab the red cube and put it on the tray".into()],
        protocol_version: 3,
    }
}

/// The per-frame phase index of one lane, computed here from the segments.
fn phases(l: &FinalLabel, arm: Option<&str>, frames: usize) -> Vec<i64> {
    (0..frames as i64)
        .map(|k| {
            let s = l.record.segments.iter().find(|s| s.arm.as_deref() == arm && s.start_frame <= k && k < s.end_frame);
            s.map_or(-1, |s| PHASES.iter().position(|p| *p == s.phase).map_or(-2, |i| i as i64))
        })
        .collect()
}

/// Ingests `file` once per project (the same media, distinct episodes) and builds the
/// export episodes.
async fn episodes(app: &TestApp, file: &str, count: usize, bimanual: bool) -> Vec<ExportEpisode> {
    let mut out = Vec::new();
    for n in 0..count {
        let p = app
            .state
            .store
            .create_project(&format!("P{file}{n}"), cairn::domain::TaskType::PickPlace, None, 0)
            .await
            .expect("p");
        let id = ingest_fixture(app, p.id, &format!("batch-{n}"), file).await;
        let detail = app.state.episode(id).await.expect("episode");
        let media = app.state.episodes.media(&detail).await.expect("media");
        out.push(ExportEpisode {
            index: n,
            detail,
            media,
            label: label(n, bimanual),
            weight: if n % 2 == 1 { 0.4 } else { 1.0 },
            batch: format!("batch-{n}"),
            agreement: vec![TypeAgreementSummary {
                kind: "success".into(),
                statistic: "cohen_kappa".into(),
                value: Some(0.91),
                status: "ship".into(),
            }]
            .into(),
        });
    }
    out
}

fn write(
    root: &Path,
    eps: &[ExportEpisode],
    ctx: &ExportContext,
    opts: LeRobotOptions,
) -> Result<Vec<PathBuf>, ExportError> {
    write_to(LeRobotWriter::new(root, opts), eps, ctx)
}

fn write_to(w: LeRobotWriter, eps: &[ExportEpisode], ctx: &ExportContext) -> Result<Vec<PathBuf>, ExportError> {
    let mut w: Box<dyn FormatWriter> = Box::new(w);
    for e in eps {
        w.episode(ctx, e)?;
    }
    Ok(w.finish(ctx)?.into_iter().map(|f| f.path).collect())
}

fn opts(images: Images) -> LeRobotOptions {
    LeRobotOptions { images, encoder: EncoderConfig::default() }
}

/// What the checker must find, from the input only.
fn expectations(
    root: &Path,
    mode: &str,
    fixture: &str,
    eps: &[ExportEpisode],
    ctx: &ExportContext,
    features: Value,
) -> Value {
    let frames = eps[0].detail.episode.frame_count as usize;
    let lanes: Vec<Option<&str>> =
        if ctx.arms.is_empty() { vec![None] } else { ctx.arms.iter().map(|a| Some(a.as_str())).collect() };
    json!({
        "root": root, "mode": mode, "fps": eps[0].detail.cameras[0].fps.round(),
        "fixture": fixtures().join(format!("{fixture}.hdf5")),
        "fixture_expected": fixtures().join(format!("{fixture}.expected.json")),
        "features": features, "phase_names": ctx.phase_names,
        "episodes": eps.iter().map(|e| {
            let r = &e.label.record;
            json!({
                "frames": frames,
                "task": r.instruction,
                "phase": lanes.iter().map(|a| (a.map_or("annotation.phase".to_string(), |a| format!("annotation.phase.{a}")),
                    json!(phases(&e.label, *a, frames)))).collect::<serde_json::Map<_, _>>(),
                "meta": {
                    "cairn/episode_id": e.detail.episode.id, "annotation/success": r.success, "annotation/score": r.score,
                    "annotation/weight": e.weight, "annotation/failure_cause": r.failure_cause,
                    "annotation/confidence": r.confidence, "annotation/difficulty": r.difficulty,
                    "annotation/borderline": r.borderline, "annotation/instructions": e.label.instructions,
                    "annotation/segments": r.segments, "annotation/events": r.events,
                    "annotation/tier": e.label.tier, "annotation/annotators": e.label.annotators,
                    "annotation/annotation_ms": e.label.annotation_ms, "annotation/protocol_version": e.label.protocol_version,
                    "batch/name": e.batch, "batch/agreement": e.agreement,
                    "source/file_name": format!("{fixture}.hdf5"), "source/sha256": e.detail.episode.content_hash,
                }
            })
        }).collect::<Vec<_>>(),
    })
}

/// Vector features and where their values are in the fixture (HDF5 dataset, and the key of
/// the fixture's `nearest` table; ALOHA streams are at the frame rate, so row k is sample k).
fn aloha_features() -> Value {
    json!({
        "observation.state": [["/observations/qpos", null]], "action": [["/action", null]],
        "observation.qvel": [["/observations/qvel", null]], "observation.effort": [["/observations/effort", null]],
        "observation.base_action": [["/base_action", null]],
    })
}

fn native_features() -> Value {
    json!({
        "observation.state": [["/streams/joints/values", "joints"], ["/streams/gripper/values", "gripper"]],
        "observation.wrench": [["/streams/wrench/values", "wrench"]],
    })
}

/// Runs the checker; returns whether it passed and what it said.
fn run_checker(python: &str, spec: &[Value]) -> (bool, String) {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("expect.json");
    std::fs::write(&path, serde_json::to_vec_pretty(&json!(spec)).expect("json")).expect("write");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/python/check_lerobot.py");
    let out = std::process::Command::new(python)
        .arg(&script)
        .arg(&path)
        .env("HF_HUB_OFFLINE", "1")
        .env("HF_HOME", dir.path().join("hf"))
        .output()
        .expect("run the checker");
    let text = format!("{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    (out.status.success(), text)
}

fn check(python: &str, spec: &[Value]) {
    let (ok, text) = run_checker(python, spec);
    assert!(ok, "check_lerobot.py failed:\n{text}");
    eprintln!("{text}");
}

#[tokio::test]
async fn lerobot_loads_every_export_and_finds_the_input() {
    let app = TestApp::new(common::sqlite()).await;
    let tmp = tempfile::tempdir().expect("tmp");
    let aloha = episodes(&app, "aloha_jpeg.hdf5", 2, true).await;
    let native = episodes(&app, "native.hdf5", 3, false).await;
    let mut spec = Vec::new();
    for (name, eps, bimanual, features) in
        [("aloha_jpeg", &aloha, true, aloha_features()), ("native", &native, false, native_features())]
    {
        // Split: every episode in its own data and video files (file-size limits of 0 MB).
        let variants = [
            ("video", Images::Video, false),
            ("inline", Images::Inline, false),
            ("video", Images::Video, true),
            ("inline", Images::Inline, true),
        ];
        for (mode, images, split) in variants.into_iter().filter(|v| !v.2 || name == "native") {
            let root = tmp.path().join(format!("{name}-{mode}{}", if split { "-split" } else { "" }));
            let started = Instant::now();
            let writer = LeRobotWriter::new(&root, opts(images));
            let writer = if split { writer.with_file_sizes_mb(0, 0) } else { writer };
            let files = write_to(writer, eps, &ctx(bimanual)).expect("export");
            if split {
                let data = files.iter().filter(|f| f.starts_with("data")).count();
                assert_eq!(data, eps.len(), "{files:?}");
            }
            let frames: i64 = eps.iter().map(|e| e.detail.episode.frame_count).sum();
            eprintln!(
                "{name} {mode}: {frames} frames in {:?}, {:.0} frames/s",
                started.elapsed(),
                frames as f64 / started.elapsed().as_secs_f64()
            );
            assert!(
                files.contains(&PathBuf::from("meta/info.json"))
                    && files.contains(&PathBuf::from("data/chunk-000/file-000.parquet"))
            );
            for f in &files {
                assert!(root.join(f).is_file(), "{f:?} is listed but missing");
            }
            spec.push(expectations(&root, mode, name, eps, &ctx(bimanual), features.clone()));
        }
    }
    if let Some(py) = python() {
        check(&py, &spec);
        // The checker can fail: wrong expectations for the native inline dataset are caught.
        let mut wrong = spec[3].clone(); // native, inline, one file
        wrong["episodes"][0]["task"] = json!("another task");
        wrong["episodes"][1]["phase"]["annotation.phase"][3] = json!(3);
        wrong["episodes"][2]["meta"]["annotation/score"] = json!(1);
        wrong["features"]["observation.state"] =
            json!([["/streams/gripper/values", "gripper"], ["/streams/joints/values", "joints"]]);
        let (ok, text) = run_checker(&py, &[wrong]);
        assert!(!ok, "the checker accepted wrong expectations:\n{text}");
        for needle in ["tasks", "frame 3: annotation.phase", "annotation/score", "observation.state: values differ"] {
            assert!(text.contains(needle), "the checker did not report {needle:?}:\n{text}");
        }
    }
}

#[tokio::test]
async fn the_same_input_gives_the_same_bytes() {
    let app = TestApp::new(common::sqlite()).await;
    let eps = episodes(&app, "native.hdf5", 2, false).await;
    let tmp = tempfile::tempdir().expect("tmp");
    for images in [Images::Video, Images::Inline] {
        let (a, b) = (tmp.path().join(format!("a{images:?}")), tmp.path().join(format!("b{images:?}")));
        let fa = write(&a, &eps, &ctx(false), opts(images)).expect("a");
        let fb = write(&b, &eps, &ctx(false), opts(images)).expect("b");
        assert_eq!(fa, fb);
        for f in &fa {
            let (x, y) = (std::fs::read(a.join(f)).expect("read"), std::fs::read(b.join(f)).expect("read"));
            assert!(x == y, "{images:?}: {f:?} differs between two writes of the same input");
        }
    }
}

#[tokio::test]
async fn a_missing_or_killed_encoder_names_the_episode_and_camera() {
    let app = TestApp::new(common::sqlite()).await;
    let eps = episodes(&app, "aloha_jpeg.hdf5", 1, true).await;
    let tmp = tempfile::tempdir().expect("tmp");
    // Stand-ins for an ffmpeg that the kernel kills (as the OOM killer or a CPU limit would)
    // and for one that hangs, so each path is taken every time, whatever the machine's speed.
    let script = |name: &str, body: &str| {
        use std::os::unix::fs::PermissionsExt;
        let p = tmp.path().join(name);
        std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).expect("script");
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).expect("chmod");
        p
    };
    let missing = EncoderConfig { ffmpeg: "/nonexistent/ffmpeg".into(), ..EncoderConfig::default() };
    let killed = EncoderConfig { ffmpeg: script("killed.sh", "kill -9 $$"), ..EncoderConfig::default() };
    let hung = EncoderConfig {
        ffmpeg: script("hung.sh", "exec /bin/sleep 30"),
        wall_secs_per_episode: 0,
        ..EncoderConfig::default()
    };
    for (name, encoder, needle) in [
        ("missing", missing, "cannot start /nonexistent/ffmpeg"),
        ("killed", killed, "killed (signal 9"),
        ("hung", hung, "took longer than 0 s"),
    ] {
        let root = tmp.path().join(name);
        let err = write(&root, &eps, &ctx(true), LeRobotOptions { images: Images::Video, encoder }).expect_err(name);
        let ExportError::Encoder { what, message } = &err else { panic!("{name}: {err:?}") };
        // Every camera's encoder fails; the error names the one that was noticed first.
        let camera = ["cam_high", "cam_left_wrist", "cam_low"].iter().any(|c| what.ends_with(&format!("camera {c}")));
        assert!(what.contains("episode 0") && camera, "{name}: {what}");
        assert!(what.contains("aloha_jpeg.hdf5"), "{name}: {what}");
        assert!(message.contains(needle), "{name}: {message}");
        // The data written before the failure is left for the caller to remove.
        assert!(root.join("data/chunk-000/file-000.parquet").exists(), "{name}: partial files are left in place");
    }
}

#[tokio::test]
async fn episodes_that_do_not_share_a_layout_are_refused_by_name() {
    let app = TestApp::new(common::sqlite()).await;
    let mut eps = episodes(&app, "native.hdf5", 1, false).await;
    let mut other = episodes(&app, "flat.hdf5", 1, false).await;
    other[0].index = 1;
    let id = other[0].detail.episode.id;
    eps.append(&mut other);
    let tmp = tempfile::tempdir().expect("tmp");
    let err = write(tmp.path(), &eps, &ctx(false), opts(Images::Inline)).expect_err("mixed layouts");
    assert!(matches!(&err, ExportError::Media { episode, .. } if *episode == id), "{err:?}");
    assert!(err.to_string().contains("fps") || err.to_string().contains("cameras"), "{err}");
    let empty: Vec<ExportEpisode> = Vec::new();
    assert!(write(&tmp.path().join("none"), &empty, &ctx(false), opts(Images::Inline)).is_err(), "no empty dataset");
}

/// The speed figure of the report: one 20 s demo episode (three 480×360 / 240×180 JPEG
/// cameras at 30 fps, four streams), exported both ways. `cargo test --test export_lerobot --
/// --ignored --nocapture`.
#[tokio::test]
#[ignore = "a measurement, not a check"]
async fn speed_on_a_demo_episode() {
    let app = TestApp::new(common::sqlite()).await;
    let tmp = tempfile::tempdir().expect("tmp");
    let plan = cairn::demo::Plan {
        seed: 7,
        seconds: 20.0,
        outcome: cairn::demo::Outcome::Success,
        colour: ("red", [210, 40, 40]),
        start: (0.3, 0.4),
        target: (0.7, 0.6),
        phases: [0.25, 0.45, 0.75],
    };
    let file = tmp.path().join("demo.hdf5");
    let written = tmp.path().join("demo.written.hdf5");
    cairn::demo::write_episode(&written, &plan, 480, 360, 3).expect("demo episode");
    // A copy is a new inode: HDF5's file lock on the written one (this process's library may
    // still hold it) does not stop the parser child.
    std::fs::copy(&written, &file).expect("copy");
    let p = app.state.store.create_project("P", cairn::domain::TaskType::PickPlace, None, 0).await.expect("p");
    let req = cairn::ingest::pipeline::Request {
        project_id: p.id,
        batch: "b".into(),
        path: file.clone(),
        source_name: "demo.hdf5".into(),
        created_by: None,
        options: Default::default(),
    };
    let started = Instant::now();
    let id = match app.state.ingestor.ingest(req, |_| {}).await.expect("ingest") {
        cairn::ingest::pipeline::Outcome::Ingested { episode_id, .. } => episode_id,
        other => panic!("{other:?}"),
    };
    let ingest = started.elapsed();
    let detail = app.state.episode(id).await.expect("episode");
    let media = app.state.episodes.media(&detail).await.expect("media");
    let frames = detail.episode.frame_count;
    let ep = ExportEpisode {
        index: 0,
        detail,
        media,
        label: label(0, false),
        weight: 1.0,
        batch: "b".into(),
        agreement: Vec::new().into(),
    };
    eprintln!("ingest: {frames} frames in {ingest:?}, {:.0} frames/s", frames as f64 / ingest.as_secs_f64());
    for (mode, images) in [("video", Images::Video), ("inline", Images::Inline)] {
        let started = Instant::now();
        write(&tmp.path().join(mode), std::slice::from_ref(&ep), &ctx(false), opts(images)).expect("export");
        let t = started.elapsed();
        eprintln!("lerobot {mode}: {frames} frames in {t:?}, {:.0} frames/s", frames as f64 / t.as_secs_f64());
    }
}
