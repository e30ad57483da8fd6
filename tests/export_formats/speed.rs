//! Write speed of the ALOHA writer on a VGA demo episode and of the JSONL writer on 100 000
//! episodes: measurements, not checks, so they are `#[ignore]`d; run them with
//! `cargo test --test export_formats speed -- --ignored --nocapture`.

use crate::support::{self, context};
use cairn::demo::{Outcome, Plan, write_episode};
use cairn::export::hdf5::AlohaWriter;
use cairn::export::jsonl::JsonlWriter;
use cairn::export::writer::FormatWriter;
use cairn::ingest::pipeline::{Outcome as Ingested, Request};
use std::time::Instant;

#[tokio::test]
#[ignore = "a measurement: cargo test --test export_formats speed -- --ignored --nocapture"]
async fn speed_of_the_hdf5_and_jsonl_writers() {
    let (app, project) = super::app().await;
    let dir = tempfile::tempdir().expect("tmp");
    let file = dir.path().join("vga.hdf5");
    let plan = Plan {
        seed: 7,
        seconds: 20.0,
        outcome: Outcome::Success,
        colour: ("red", [200, 40, 40]),
        start: (0.3, 0.45),
        target: (0.72, 0.55),
        phases: [0.25, 0.42, 0.75],
    };
    // Two cameras: front 640×480 and wrist 320×240, 30 fps, 20 s.
    write_episode(&file, &plan, 640, 480, 2).expect("demo episode");
    let req = Request {
        project_id: project,
        batch: "b1".into(),
        source_name: "vga.hdf5".into(),
        path: file,
        created_by: None,
        options: Default::default(),
    };
    let id = match app.state.ingestor.ingest(req, |_| {}).await.expect("ingest") {
        Ingested::Ingested { episode_id, .. } => episode_id,
        other => panic!("{other:?}"),
    };
    let ep = support::episode_of(&app, id, 0, false).await;
    let ctx = context(false);
    let out = tempfile::tempdir().expect("tmp");
    let peak_before = peak_rss_mb();
    let started = Instant::now();
    let mut w = Box::new(AlohaWriter::create(out.path()).expect("writer"));
    w.episode(&ctx, &ep).expect("episode");
    let secs = started.elapsed().as_secs_f64();
    let n = w.written();
    eprintln!(
        "ALOHA HDF5, VGA episode: {} frames ({} rows × 2 cameras), {:.1} MB in {secs:.2} s = {:.0} frames/s, {:.1} MB/s",
        n.frames,
        ep.detail.episode.frame_count,
        n.bytes as f64 / 1e6,
        n.frames as f64 / secs,
        n.bytes as f64 / 1e6 / secs
    );
    w.finish(&ctx).expect("finish");
    // The episode is 691 MB of pixels; a writer that held it would raise the peak by that much.
    eprintln!("peak RSS of the test process: {peak_before:.0} MB before the write, {:.0} MB after", peak_rss_mb());

    let started = Instant::now();
    let mut j = Box::new(JsonlWriter::create(out.path()).expect("writer"));
    let mut e = ep.clone();
    for i in 0..100_000 {
        e.index = i;
        j.episode(&ctx, &e).expect("line");
    }
    j.finish(&ctx).expect("finish");
    let bytes = std::fs::metadata(out.path().join("episodes.jsonl")).map(|m| m.len()).unwrap_or(0);
    eprintln!(
        "JSONL + CSV, 100 000 episodes: {:.1} MB of JSONL in {:.2} s",
        bytes as f64 / 1e6,
        started.elapsed().as_secs_f64()
    );
}

/// The process's peak resident set (VmHWM), MB.
fn peak_rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}
