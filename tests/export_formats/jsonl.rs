//! JSONL and CSV: parsed back with serde_json (here) and Python's `csv` module
//! (`tests/python/check_jsonl.py`) and compared with the episodes that went in.

use crate::support::{self, SOURCES, context};
use cairn::domain::annotation::Record;
use cairn::export::episode::ExportEpisode;
use cairn::export::jsonl::{CSV, CSV_COLUMNS, JSONL, JsonlWriter};
use cairn::export::writer::FormatWriter;
use serde_json::{Value, json};
use std::sync::Arc;

/// Three episodes over one ingested fixture, with names, batches and labels that need
/// quoting (commas, quotes, line breaks, non-ASCII).
async fn episodes() -> Vec<ExportEpisode> {
    let (app, project) = super::app().await;
    let base = support::episode(&app, project, 0, &SOURCES[0], false).await;
    (0..3)
        .map(|i| {
            let mut detail = (*base.detail).clone();
            detail.episode.id += i as i64 * 100;
            detail.episode.source_name = format!("run {i}, \"take\" ünïcode.hdf5");
            let mut ep = base.clone();
            ep.detail = Arc::new(detail);
            ep.index = i;
            ep.label = support::label(24, i as i64, false);
            ep.weight = [1.0, 0.4, 0.0][i];
            ep.batch = format!("batch, {i}");
            ep
        })
        .collect()
}

/// The CSV row each episode must give, from the inputs, as Python's `csv` module reads it.
fn csv_row(ep: &ExportEpisode) -> Vec<String> {
    let (e, l) = (&ep.detail.episode, &ep.label);
    let r = &l.record;
    let tier = json!(l.tier).as_str().expect("tier").to_owned();
    vec![
        ep.index.to_string(),
        e.id.to_string(),
        ep.batch.clone(),
        e.source_name.clone(),
        e.content_hash.clone(),
        tier,
        ep.weight.to_string(),
        r.success.to_string(),
        r.score.to_string(),
        r.failure_cause.clone().unwrap_or_default(),
        r.borderline.to_string(),
        r.confidence.to_string(),
        r.difficulty.to_string(),
        r.instruction.clone(),
        r.segments.len().to_string(),
        r.events.len().to_string(),
        l.annotators.join(";"),
        l.annotation_ms.to_string(),
        l.protocol_version.to_string(),
    ]
}

#[tokio::test]
async fn jsonl_and_csv_parse_back_to_the_inputs() {
    let eps = episodes().await;
    let out = tempfile::tempdir().expect("tmp");
    let ctx = context(false);
    let mut w: Box<dyn FormatWriter> = Box::new(JsonlWriter::create(out.path()).expect("writer"));
    for ep in &eps {
        w.episode(&ctx, ep).expect("episode");
    }
    let files = w.finish(&ctx).expect("finish");
    let paths: Vec<std::path::PathBuf> = files.iter().map(|f| f.path.clone()).collect();
    assert_eq!(paths, [std::path::PathBuf::from(CSV), JSONL.into()]);
    for f in &files {
        // The writer hashes as it writes; the size it reports is the file's.
        let (size, sha) = f.hashed.clone().expect("hashed while written");
        assert_eq!(size, std::fs::metadata(out.path().join(&f.path)).expect("stat").len());
        assert_eq!(sha.len(), 64);
    }

    let text = std::fs::read_to_string(out.path().join(JSONL)).expect("jsonl");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), eps.len(), "one line per episode");
    for (line, ep) in lines.iter().zip(&eps) {
        let v: Value = serde_json::from_str(line).expect("a JSON object per line");
        let (e, l) = (&ep.detail.episode, &ep.label);
        let record: Record = serde_json::from_value(v["record"].clone()).expect("the record's own schema");
        assert_eq!(record, l.record);
        let want = json!({
            "index": ep.index, "episode_id": e.id, "project_id": e.project_id, "batch_id": e.batch_id,
            "batch": ep.batch, "source_name": e.source_name, "source_sha256": e.content_hash,
            "source_format": e.format, "reference_camera": e.reference_camera, "frame_count": e.frame_count,
            "record": l.record, "instructions": l.instructions, "weight": ep.weight, "tier": l.tier,
            "annotators": l.annotators, "annotation_ms": l.annotation_ms,
            "protocol_version": l.protocol_version, "agreement": ep.agreement,
        });
        assert_eq!(v, want);
    }

    let expect = out.path().join("expect.json");
    let rows: Vec<Vec<String>> = eps.iter().map(csv_row).collect();
    std::fs::write(&expect, json!({"columns": CSV_COLUMNS, "rows": rows}).to_string()).expect("write");
    if let Some(py) = support::python() {
        let csv = out.path().join(CSV);
        eprintln!("{}", support::run_checker(&py, "check_jsonl.py", &[&csv, &expect]));
    }

    // Determinism: the same episodes give the same bytes.
    let again = tempfile::tempdir().expect("tmp");
    let mut w = Box::new(JsonlWriter::create(again.path()).expect("writer"));
    for ep in &eps {
        w.episode(&ctx, ep).expect("episode");
    }
    w.finish(&ctx).expect("finish");
    for f in [CSV, JSONL] {
        assert_eq!(std::fs::read(out.path().join(f)).ok(), std::fs::read(again.path().join(f)).ok(), "{f}");
    }
}
