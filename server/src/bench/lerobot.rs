//! `cairn bench ingest`, LeRobot case: a v3.0 dataset written by Cairn's own LeRobot writer
//! from a 200-step, 2-camera 240×320 ALOHA episode (H.264 videos, as the exporter writes
//! them; the source file's own ingest is timed too) is ingested back, frames/s next to a Python floor: lerobot 0.4.4 loading the same
//! folder offline (`LeRobotDataset(..., video_backend="pyav")`) and reading every item, all
//! four cameras decoded. The floor runs when `CAIRN_BENCH_PYTHON` (or `CAIRN_TEST_PYTHON`)
//! names a Python with lerobot installed.

use crate::domain::annotation::{Record, Segment};
use crate::export::episode::{ExportContext, ExportEpisode, FinalLabel, Tier};
use crate::export::lerobot::{EncoderConfig, Images, LeRobotOptions, LeRobotWriter};
use crate::export::writer::FormatWriter;
use crate::ingest::pipeline::{Outcome, Request};
use crate::state::AppState;
use std::path::Path;
use std::time::Instant;

/// What the Python floor runs: load the dataset, read every item.
const FLOOR: &str = r#"
import json, sys, time
t = time.perf_counter()
from lerobot.datasets.lerobot_dataset import LeRobotDataset
ds = LeRobotDataset("local/bench", root=sys.argv[1], video_backend="pyav")
opened = time.perf_counter() - t
frames = 0
for i in range(len(ds)):
    item = ds[i]
    frames += sum(1 for k in ds.meta.video_keys if k in item)
print(json.dumps({"secs": time.perf_counter() - t, "open_secs": opened, "frames": frames}))
"#;

fn label(frames: i64) -> FinalLabel {
    FinalLabel {
        record: Record {
            success: true,
            score: 90,
            failure_cause: None,
            borderline: false,
            confidence: 0.9,
            difficulty: 0.3,
            instruction: "pick up the red cube and place it on the tray".into(),
            segments: vec![Segment { phase: "reach".into(), start_frame: 0, end_frame: frames - 1, arm: None }],
            events: vec![],
            metadata: serde_json::Map::new(),
        },
        tier: Tier::Consensus,
        annotators: vec!["bench".into()],
        annotation_ms: 1000,
        instructions: vec!["pick up the red cube and place it on the tray".into()],
        protocol_version: 1,
    }
}

/// Ingests an ALOHA file into `project`, writes it as a dataset, ingests that, and prints
/// the figures.
pub async fn run(state: &AppState, project: i64, work: &Path) -> anyhow::Result<()> {
    let file = work.join("lerobot_source.hdf5");
    let f2 = file.clone();
    tokio::task::spawn_blocking(move || super::fixtures::aloha(&f2, 200, 2, 240, 320, false)).await??;
    let t = Instant::now();
    let req = Request {
        project_id: project,
        batch: "lerobot-source".into(),
        source_name: "lerobot_source.hdf5".into(),
        path: file,
        created_by: None,
        options: Default::default(),
    };
    let out = state.ingestor.ingest(req, |_| {}).await?;
    let secs = t.elapsed().as_secs_f64();
    let Outcome::Ingested { episode_id: episode, frames, .. } = out else { anyhow::bail!("ingest failed: {out:?}") };
    println!("ALOHA raw HDF5 source  {secs:>6.2} s  {:>6.0} frames/s", frames as f64 / secs);
    let detail = state.episode(episode).await?;
    let media = state.episodes.media(&detail).await?;
    let root = work.join("lerobot_dataset");
    let _ = std::fs::remove_dir_all(&root);
    let (r, frames) = (root.clone(), detail.episode.frame_count);
    let t = Instant::now();
    tokio::task::spawn_blocking(move || {
        let ctx = ExportContext { phase_names: vec!["reach".into()], arms: vec![] };
        let opts = LeRobotOptions { images: Images::Video, encoder: EncoderConfig::default() };
        let mut w: Box<dyn FormatWriter> = Box::new(LeRobotWriter::new(&r, opts));
        let ep = ExportEpisode {
            index: 0,
            detail,
            media,
            label: label(frames),
            weight: 1.0,
            batch: "bench".into(),
            agreement: Vec::new().into(),
        };
        w.episode(&ctx, &ep)?;
        w.finish(&ctx).map(|_| ())
    })
    .await?
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    let bytes = crate::ingest::identity::input_bytes(&root) as f64;
    println!(
        "(dataset written by Cairn's LeRobot exporter in {:.1} s, {:.1} MB)",
        t.elapsed().as_secs_f64(),
        bytes / 1e6
    );
    let cpu0 = super::children_cpu_secs();
    let t = Instant::now();
    let req = Request {
        project_id: project,
        batch: "lerobot".into(),
        source_name: "lerobot_dataset".into(),
        path: root.clone(),
        created_by: None,
        options: Default::default(),
    };
    let out = state.ingestor.ingest(req, |_| {}).await?;
    let secs = t.elapsed().as_secs_f64();
    let cpu = super::children_cpu_secs() - cpu0;
    let Outcome::Ingested { frames, .. } = out else { anyhow::bail!("ingest failed: {out:?}") };
    println!(
        "lerobot v3.0 (H.264)  {:>6.1} MB  {secs:>6.2} s  {:>6.0} frames/s  parser + ffmpeg CPU {cpu:.2} s = {:.2} cores busy",
        bytes / 1e6,
        frames as f64 / secs,
        cpu / secs
    );
    let python = std::env::var("CAIRN_BENCH_PYTHON").or_else(|_| std::env::var("CAIRN_TEST_PYTHON")).ok();
    let Some(python) = python.filter(|p| !p.is_empty()) else {
        println!("python floor: skipped (set CAIRN_BENCH_PYTHON to a Python with lerobot 0.4.4)");
        return Ok(());
    };
    let out = tokio::process::Command::new(&python)
        .args(["-c", FLOOR])
        .arg(&root)
        .env("HF_HUB_OFFLINE", "1")
        .env("HF_HOME", work.join("hf"))
        .output()
        .await?;
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_default();
    match (v["secs"].as_f64(), v["frames"].as_f64()) {
        (Some(s), Some(n)) => println!(
            "python floor: lerobot 0.4.4, LeRobotDataset(video_backend=\"pyav\") reading every item: {s:>6.2} s  {:>6.0} frames/s  (open {:.2} s)",
            n / s,
            v["open_secs"].as_f64().unwrap_or(f64::NAN)
        ),
        _ => println!("python floor failed: {}", String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("")),
    }
    Ok(())
}
