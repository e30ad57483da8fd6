//! The ALOHA/ACT HDF5 and JSONL/CSV exports, checked against independent readers: h5py
//! reading the HDF5 files the way ACT's `EpisodicDataset` does (`tests/python/check_hdf5.py`),
//! serde_json and Python's `csv` module reading the JSONL and CSV
//! (`tests/python/check_jsonl.py`); Cairn's own ingest reading an exported file back (the
//! round trip); byte-identical output for the same input. Real fixtures go in through the
//! real ingest pipeline; the final labels are made by hand (`export_formats/support.rs`).

mod common;
#[path = "export_formats/support.rs"]
mod support;

use cairn::domain::{Role, TaskType};
use cairn::export::episode::ExportEpisode;
use cairn::export::hdf5::AlohaWriter;
use cairn::export::writer::FormatWriter;
use common::TestApp;
use std::path::{Path, PathBuf};
use support::{SOURCES, context};

async fn app() -> (TestApp, i64) {
    let app = TestApp::new(common::sqlite()).await;
    app.user("lee", Role::Lead).await;
    let p = app.state.store.create_project("P", TaskType::PickPlace, None, 0).await.expect("project");
    (app, p.id)
}

/// Writes `eps` with an [`AlohaWriter`] into `dir`; returns the files and the seconds taken.
fn write_hdf5(dir: &Path, eps: &[ExportEpisode], bimanual: bool) -> (Vec<PathBuf>, f64, cairn::export::hdf5::Written) {
    let ctx = context(bimanual);
    let started = std::time::Instant::now();
    let mut w = Box::new(AlohaWriter::create(dir).expect("writer"));
    for ep in eps {
        w.episode(&ctx, ep).expect("episode");
    }
    let written = w.written();
    let files = w.finish(&ctx).expect("finish").into_iter().map(|f| f.path).collect();
    (files, started.elapsed().as_secs_f64(), written)
}

#[tokio::test]
async fn aloha_hdf5_reads_in_acts_way_and_equals_the_sources() {
    let (app, project) = app().await;
    let mut eps = Vec::new();
    for (i, s) in SOURCES.iter().enumerate() {
        eps.push(support::episode(&app, project, i, s, false).await);
    }
    let out = tempfile::tempdir().expect("tmp");
    let (files, secs, written) = write_hdf5(out.path(), &eps, false);
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    assert_eq!(names, ["episode_0.hdf5", "episode_1.hdf5", "episode_2.hdf5", "episode_3.hdf5"]);
    eprintln!(
        "ALOHA HDF5 write: {} episodes, {} frames, {:.2} MB in {:.3} s = {:.0} frames/s, {:.1} MB/s",
        written.episodes,
        written.frames,
        written.bytes as f64 / 1e6,
        secs,
        written.frames as f64 / secs,
        written.bytes as f64 / 1e6 / secs
    );

    let episodes: Vec<serde_json::Value> = SOURCES
        .iter()
        .zip(&eps)
        .zip(&files)
        .map(|((s, ep), f)| support::expectation(&out.path().join(f), s, ep))
        .collect();
    let expect = out.path().join("expect.json");
    let ctx = context(false);
    let doc = serde_json::json!({"episodes": episodes, "phase_names": ctx.phase_names, "arms": ctx.arms});
    std::fs::write(&expect, serde_json::to_vec_pretty(&doc).expect("json")).expect("write");
    if let Some(py) = support::python() {
        eprintln!("{}", support::run_checker(&py, "check_hdf5.py", &[&expect]));
    }
}

#[tokio::test]
async fn bimanual_phases_are_one_dataset_per_arm() {
    let (app, project) = app().await;
    let eps = vec![support::episode(&app, project, 0, &SOURCES[0], true).await];
    let out = tempfile::tempdir().expect("tmp");
    let (files, _, _) = write_hdf5(out.path(), &eps, true);
    let ctx = context(true);
    let doc = serde_json::json!({
        "episodes": [support::expectation(&out.path().join(&files[0]), &SOURCES[0], &eps[0])],
        "phase_names": ctx.phase_names, "arms": ctx.arms,
    });
    let expect = out.path().join("expect.json");
    std::fs::write(&expect, serde_json::to_vec_pretty(&doc).expect("json")).expect("write");
    // Without Python, at least the lanes are there and the single-lane dataset is not.
    let f = hdf5::File::open(out.path().join(&files[0])).expect("open");
    assert!(f.dataset("annotations/phase_left").is_ok() && f.dataset("annotations/phase_right").is_ok());
    assert!(f.dataset("annotations/phase").is_err());
    if let Some(py) = support::python() {
        eprintln!("{}", support::run_checker(&py, "check_hdf5.py", &[&expect]));
    }
}

#[tokio::test]
async fn the_same_input_gives_byte_identical_files() {
    let (app, project) = app().await;
    let mut eps = Vec::new();
    for (i, s) in SOURCES.iter().enumerate() {
        eps.push(support::episode(&app, project, i, s, false).await);
    }
    let (a, b) = (tempfile::tempdir().expect("tmp"), tempfile::tempdir().expect("tmp"));
    let (fa, _, _) = write_hdf5(a.path(), &eps, false);
    // A second later, so any embedded clock would show.
    std::thread::sleep(std::time::Duration::from_millis(1100));
    let (fb, _, _) = write_hdf5(b.path(), &eps, false);
    assert_eq!(fa, fb);
    for f in &fa {
        let (x, y) = (std::fs::read(a.path().join(f)).expect("a"), std::fs::read(b.path().join(f)).expect("b"));
        assert!(x == y, "{}: the two exports differ", f.display());
    }
}

#[tokio::test]
async fn a_label_outside_the_protocol_fails_naming_it_and_leaves_no_file() {
    let (app, project) = app().await;
    let mut ep = support::episode(&app, project, 7, &SOURCES[0], false).await;
    ep.label.record.segments[1].phase = "dance".into();
    let out = tempfile::tempdir().expect("tmp");
    let mut w = AlohaWriter::create(out.path()).expect("writer");
    let err = w.episode(&context(false), &ep).expect_err("unknown phase").to_string();
    assert!(err.contains("segments[1].phase") && err.contains("\"dance\""), "{err}");
    assert!(!out.path().join("episode_7.hdf5").exists(), "no half-written file");
}

#[path = "export_formats/round_trip.rs"]
mod round_trip;

#[path = "export_formats/jsonl.rs"]
mod jsonl;

#[path = "export_formats/speed.rs"]
mod speed;
