//! Test support for the ALOHA HDF5 and JSONL exports: fixtures ingested into a `TestApp`,
//! hand-made final labels, the `ExportEpisode`s built from them, and the expectations the
//! Python checker compares the export with, computed from the INPUTS (the fixture files, the
//! numpy-computed `*.expected.json`, the labels), never from the exported files.

use crate::common::{self, TestApp};
use cairn::domain::annotation::{Event, Record, Segment};
use cairn::export::episode::{ExportContext, ExportEpisode, FinalLabel, Tier, TypeAgreementSummary};
use serde_json::{Value, json};
use sha2::{Digest, Sha256};

/// The phases of the hand-made labels.
pub const PHASES: [&str; 4] = ["reach", "grasp", "transport", "place"];

/// How each fixture's cameras and streams sit in its source file, and where the streams go
/// in the export (`server/src/export/hdf5/layout.rs` rules, restated here by hand).
pub struct Source {
    /// Fixture file name.
    pub file: &'static str,
    /// Camera → (source dataset, coding, bgr).
    pub cameras: &'static [(&'static str, &'static str, &'static str, bool)],
    /// Stream → (source dataset, export dataset).
    pub streams: &'static [(&'static str, &'static str, &'static str)],
    /// Export datasets that must not exist.
    pub absent: &'static [&'static str],
    /// The source's `sim` attribute (tests/fixtures/README.md).
    pub sim: bool,
}

/// The fixtures exported in the tests.
pub const SOURCES: [Source; 4] = [
    Source {
        file: "aloha_raw.hdf5",
        cameras: &[
            ("cam_high", "/observations/images/cam_high", "raw", false),
            ("cam_left_wrist", "/observations/images/cam_left_wrist", "raw", false),
        ],
        streams: &[
            ("qpos", "/observations/qpos", "/observations/qpos"),
            ("qvel", "/observations/qvel", "/observations/qvel"),
            ("effort", "/observations/effort", "/observations/effort"),
            ("action", "/action", "/action"),
        ],
        absent: &["/base_action"],
        sim: true,
    },
    Source {
        file: "aloha_jpeg.hdf5",
        cameras: &[
            ("cam_high", "/observations/images/cam_high", "padded_jpeg", true),
            ("cam_left_wrist", "/observations/images/cam_left_wrist", "padded_jpeg", true),
            ("cam_low", "/observations/images/cam_low", "padded_jpeg", true),
        ],
        streams: &[
            ("qpos", "/observations/qpos", "/observations/qpos"),
            ("qvel", "/observations/qvel", "/observations/qvel"),
            ("effort", "/observations/effort", "/observations/effort"),
            ("action", "/action", "/action"),
            ("base_action", "/base_action", "/base_action"),
        ],
        absent: &[],
        sim: false,
    },
    Source {
        file: "native.hdf5",
        cameras: &[("front", "/cameras/front/rgb", "raw", false), ("wrist", "/cameras/wrist/jpeg", "vlen_jpeg", false)],
        streams: &[
            ("joints", "/streams/joints/values", "/observations/qpos"),
            ("wrench", "/streams/wrench/values", "/observations/wrench"),
            ("gripper", "/streams/gripper/values", "/observations/gripper"),
        ],
        absent: &["/observations/qvel", "/observations/effort", "/action"],
        sim: false,
    },
    Source {
        file: "flat.hdf5",
        cameras: &[("left", "/images/left", "raw", false), ("right", "/images/right", "raw", false)],
        streams: &[
            ("joint_positions", "/joint_positions", "/observations/qpos"),
            ("joint_velocities", "/joint_velocities", "/observations/qvel"),
            ("wrench", "/wrench", "/observations/wrench"),
            ("gripper", "/gripper", "/observations/gripper"),
        ],
        absent: &["/action"],
        sim: false,
    },
];

/// The fixture's numpy-computed expectations.
pub fn expected(file: &str) -> Value {
    let name = file.trim_end_matches(".hdf5");
    let text = std::fs::read_to_string(common::fixtures().join(format!("{name}.expected.json"))).expect("expected");
    serde_json::from_str(&text).expect("json")
}

/// For each reference time, the index of the nearest sample (ties to the earlier), by brute
/// force: an independent restatement of the alignment rule.
pub fn nearest(frames: &[i64], samples: &[i64]) -> Vec<usize> {
    frames
        .iter()
        .map(|f| samples.iter().enumerate().min_by_key(|(i, s)| ((*s - f).abs(), *i)).map(|(i, _)| i).unwrap_or(0))
        .collect()
}

fn ints(v: &Value) -> Vec<i64> {
    v.as_array().expect("array").iter().map(|x| x.as_i64().expect("int")).collect()
}

/// A final label over `rows` frames: four phases with a gap, two events, an instruction with
/// commas, quotes and a line break; bimanual labels get one lane per arm.
pub fn label(rows: i64, seed: i64, bimanual: bool) -> FinalLabel {
    let q = rows / 4;
    let lane = |arm: Option<&str>, shift: i64| {
        let arm = arm.map(str::to_owned);
        vec![
            Segment { phase: "reach".into(), start_frame: 0, end_frame: q + shift, arm: arm.clone() },
            Segment { phase: "grasp".into(), start_frame: q + shift, end_frame: 2 * q, arm: arm.clone() },
            Segment { phase: "transport".into(), start_frame: 2 * q + 1, end_frame: 3 * q, arm: arm.clone() },
            Segment { phase: "place".into(), start_frame: 3 * q, end_frame: rows - 1, arm },
        ]
    };
    let (segments, events) = if bimanual {
        let mut s = lane(Some("left"), 0);
        s.extend(lane(Some("right"), 1));
        let e = vec![Event { kind: "first_contact".into(), frame: q, arm: Some("right".into()) }];
        (s, e)
    } else {
        let e = vec![
            Event { kind: "first_contact".into(), frame: q, arm: None },
            Event { kind: "release".into(), frame: 3 * q, arm: None },
        ];
        (lane(None, 0), e)
    };
    let success = seed % 2 == 0;
    let record = Record {
        success,
        score: if success { 90 } else { 45 },
        failure_cause: if success { None } else { Some("grasp".into()) },
        borderline: seed % 3 == 0,
        confidence: 0.75,
        difficulty: 0.125 * seed as f64,
        instruction: format!("pick up the tall red cup, \"the plastic one\", from the left\nepisode {seed}"),
        segments,
        events,
        metadata: serde_json::from_value(json!({"lighting": "dim", "seed": seed})).expect("map"),
    };
    FinalLabel {
        instructions: vec![record.instruction.clone(), "grab the red cup".into()],
        record,
        tier: [Tier::Consensus, Tier::Reconciled, Tier::Tier1][(seed % 3) as usize],
        annotators: vec!["ann,one".into(), format!("ann{seed}")],
        annotation_ms: 61_000 + seed,
        protocol_version: 2,
    }
}

/// The context of the exports (one lane, or two arms).
pub fn context(bimanual: bool) -> ExportContext {
    ExportContext {
        phase_names: PHASES.map(String::from).to_vec(),
        arms: if bimanual { vec!["left".into(), "right".into()] } else { vec![] },
    }
}

/// Ingests `source` and builds its export episode at position `index`.
pub async fn episode(app: &TestApp, project: i64, index: usize, source: &Source, bimanual: bool) -> ExportEpisode {
    let id = common::ingest_fixture(app, project, "b1", source.file).await;
    episode_of(app, id, index, bimanual).await
}

/// The export episode of an ingested episode, at position `index`, with a hand-made label.
pub async fn episode_of(app: &TestApp, id: i64, index: usize, bimanual: bool) -> ExportEpisode {
    let detail = app.state.episode(id).await.expect("episode");
    let media = app.state.episodes.media(&detail).await.expect("media");
    let rows = detail.episode.frame_count;
    ExportEpisode {
        index,
        detail,
        media,
        label: label(rows, index as i64, bimanual),
        weight: 0.7,
        batch: "b1".into(),
        agreement: vec![TypeAgreementSummary {
            kind: "success".into(),
            statistic: "cohen_kappa".into(),
            value: Some(0.85),
            status: "ship".into(),
        }]
        .into(),
    }
}

/// What the Python checker expects of one exported file, from the inputs.
pub fn expectation(file: &std::path::Path, source: &Source, ep: &ExportEpisode) -> Value {
    let exp = expected(source.file);
    let src_path = common::fixtures().join(source.file);
    let reference = exp["reference_camera"].as_str().expect("ref");
    let ref_ts = ints(&exp["cameras"][reference]["timestamps_ns"]);
    let rows = ref_ts.len();
    let mut cameras = serde_json::Map::new();
    for (name, path, coding, bgr) in source.cameras {
        let c = &exp["cameras"][name];
        let frames = nearest(&ref_ts, &ints(&c["timestamps_ns"]));
        cameras.insert(
            (*name).into(),
            json!({"source": path, "coding": coding, "bgr": bgr, "frames": frames,
                   "frame_codes": c["frame_codes"], "mean_rgb": c["mean_rgb"],
                   "width": c["width"], "height": c["height"], "mean_abs_tolerance": 2.0}),
        );
    }
    let mut streams = serde_json::Map::new();
    for (name, src, dst) in source.streams {
        streams.insert(
            (*dst).into(),
            json!({"source": src, "samples": exp["nearest"][name],
                   "channel_names": exp["streams"][name]["channel_names"]}),
        );
    }
    let sha = hex::encode(Sha256::digest(std::fs::read(&src_path).expect("fixture")));
    let label = &ep.label;
    json!({
        "file": file, "source_file": src_path, "rows": rows, "sim": source.sim,
        "cameras": cameras, "streams": streams, "absent": source.absent,
        "frame_time_ns": ref_ts,
        "root": {"task": label.record.instruction, "source_name": source.file, "source_sha256": sha,
                 "reference_camera": reference, "episode_index": ep.index, "cairn_episode_id": ep.detail.episode.id},
        "record": label.record,
        "label": {"tier": label.tier, "annotators": label.annotators, "instructions": label.instructions,
                  "annotation_ms": label.annotation_ms, "protocol_version": label.protocol_version},
        "weight": ep.weight, "batch": ep.batch, "agreement": ep.agreement,
    })
}

/// The checker's Python, or None (with a message) when `CAIRN_TEST_PYTHON` is unset outside
/// CI; in CI its absence is a failure.
pub fn python() -> Option<String> {
    match std::env::var("CAIRN_TEST_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ => {
            assert!(
                std::env::var("CI").map(|v| v != "true").unwrap_or(true),
                "CI=true but CAIRN_TEST_PYTHON is not set (source scripts/pyenv.sh; ensure_pyenv)"
            );
            eprintln!("CAIRN_TEST_PYTHON is not set: skipping the Python checks");
            None
        }
    }
}

/// Runs a checker script from tests/python with `args`; panics with its output on failure.
pub fn run_checker(python: &str, script: &str, args: &[&std::path::Path]) -> String {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/python").join(script);
    let out = std::process::Command::new(python).arg(&script).args(args).output().expect("run python");
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{} failed:\n{text}", script.display());
    text
}
