//! `meta/episodes/chunk-000/file-000.parquet` (one row per episode: lerobot's index and file
//! columns, the flattened `stats/<feature>/<stat>` columns, then Cairn's annotation columns)
//! and `meta/tasks.parquet` (the task string as the pandas index, `task_index` the column).

use super::super::episode::ExportEpisode;
use super::super::writer::ExportError;
use super::parquet::{Column, Values, write_table};
use super::stats::FeatureStats;
use serde_json::json;
use std::path::Path;

/// Where one episode's video frames are in its camera's MP4.
#[derive(Clone, Debug)]
pub struct VideoSpan {
    /// Chunk of the file.
    pub chunk: i64,
    /// File within the chunk.
    pub file: i64,
    /// Seconds into the file of the episode's first frame.
    pub from_ts: f64,
    /// Seconds into the file just after its last frame.
    pub to_ts: f64,
}

/// Cairn's per-episode annotation columns, from the final label and its provenance.
#[derive(Clone, Debug)]
pub struct Annotation {
    episode_id: i64,
    success: bool,
    score: i64,
    weight: f64,
    failure_cause: Option<String>,
    confidence: f64,
    difficulty: f64,
    borderline: bool,
    instruction: String,
    instructions: Vec<String>,
    segments: String,
    events: String,
    metadata: String,
    tier: String,
    annotators: Vec<String>,
    annotation_ms: i64,
    protocol_version: i64,
    batch: String,
    agreement: String,
    source_name: String,
    source_sha256: String,
    source_start_ns: i64,
}

impl Annotation {
    /// The columns' values for one episode.
    pub fn of(ep: &ExportEpisode) -> Annotation {
        let l = &ep.label;
        let r = &l.record;
        let text = |v: serde_json::Value| serde_json::to_string(&v).unwrap_or_default();
        Annotation {
            episode_id: ep.detail.episode.id,
            success: r.success,
            score: r.score,
            weight: ep.weight,
            failure_cause: r.failure_cause.clone(),
            confidence: r.confidence,
            difficulty: r.difficulty,
            borderline: r.borderline,
            instruction: r.instruction.clone(),
            instructions: l.instructions.clone(),
            segments: text(json!(r.segments)),
            events: text(json!(r.events)),
            metadata: text(json!(r.metadata)),
            tier: serde_json::to_value(l.tier).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default(),
            annotators: l.annotators.clone(),
            annotation_ms: l.annotation_ms,
            protocol_version: l.protocol_version,
            batch: ep.batch.clone(),
            agreement: text(json!(ep.agreement)),
            source_name: ep.detail.episode.source_name.clone(),
            source_sha256: crate::ingest::identity::file_sha256(&ep.detail.episode.content_hash).to_owned(),
            source_start_ns: ep.detail.episode.start_ns,
        }
    }
}

/// One row of the episodes table.
#[derive(Clone, Debug)]
pub struct EpisodeRow {
    /// `episode_index`.
    pub index: i64,
    /// The episode's task (its instruction).
    pub task: String,
    /// Frames.
    pub length: i64,
    /// `data/chunk_index`, `data/file_index`.
    pub data_file: (i64, i64),
    /// `dataset_from_index`.
    pub from_index: i64,
    /// One span per camera, in the layout's order (empty for inline images).
    pub videos: Vec<(String, VideoSpan)>,
    /// Statistics per feature, in feature order.
    pub stats: Vec<(String, FeatureStats)>,
    /// Cairn's columns.
    pub annotation: Annotation,
}

fn col(rows: &[EpisodeRow], name: &str, f: impl Fn(&EpisodeRow) -> Values) -> Column {
    // Concatenate one-row values column-wise.
    let mut it = rows.iter().map(f);
    let mut acc = it.next().unwrap_or(Values::I64(Vec::new()));
    for v in it {
        match (&mut acc, v) {
            (Values::I64(a), Values::I64(b)) => a.extend(b),
            (Values::F64(a), Values::F64(b)) => a.extend(b),
            (Values::Bool(a), Values::Bool(b)) => a.extend(b),
            (Values::Str(a), Values::Str(b)) => a.extend(b),
            (Values::StrList(a), Values::StrList(b)) => a.extend(b),
            (Values::F64Tensor(_, a), Values::F64Tensor(_, b)) => a.extend(b),
            (Values::I64Tensor(_, a), Values::I64Tensor(_, b)) => a.extend(b),
            _ => {}
        }
    }
    Column::new(name, acc)
}

/// Writes the episodes table. Every row has the same features and cameras (the layout).
pub fn write_episodes(path: &Path, rows: &[EpisodeRow]) -> Result<(), ExportError> {
    let Some(first) = rows.first() else { return Err(ExportError::Other("no episode to write".into())) };
    let i64s = |f: fn(&EpisodeRow) -> i64| move |r: &EpisodeRow| Values::I64(vec![f(r)]);
    let mut cols = vec![
        col(rows, "episode_index", i64s(|r| r.index)),
        col(rows, "tasks", |r| Values::StrList(vec![vec![r.task.clone()]])),
        col(rows, "length", i64s(|r| r.length)),
        col(rows, "data/chunk_index", i64s(|r| r.data_file.0)),
        col(rows, "data/file_index", i64s(|r| r.data_file.1)),
        col(rows, "dataset_from_index", i64s(|r| r.from_index)),
        col(rows, "dataset_to_index", i64s(|r| r.from_index + r.length)),
    ];
    for (c, (key, _)) in first.videos.iter().enumerate() {
        let span = move |r: &EpisodeRow| r.videos[c].1.clone();
        cols.push(col(rows, &format!("videos/{key}/chunk_index"), move |r| Values::I64(vec![span(r).chunk])));
        cols.push(col(rows, &format!("videos/{key}/file_index"), move |r| Values::I64(vec![span(r).file])));
        cols.push(col(rows, &format!("videos/{key}/from_timestamp"), move |r| Values::F64(vec![span(r).from_ts])));
        cols.push(col(rows, &format!("videos/{key}/to_timestamp"), move |r| Values::F64(vec![span(r).to_ts])));
    }
    for (f, (key, s)) in first.stats.iter().enumerate() {
        let shape = if s.image { vec![s.min.len(), 1, 1] } else { vec![s.min.len()] };
        for (k, (name, _)) in s.entries().into_iter().enumerate() {
            let shape = shape.clone();
            cols.push(col(rows, &format!("stats/{key}/{name}"), move |r| {
                let st = &r.stats[f].1;
                match k {
                    4 => Values::I64Tensor(vec![1], vec![i64::try_from(st.count).unwrap_or(i64::MAX)]),
                    0 => Values::F64Tensor(shape.clone(), st.min.clone()),
                    1 => Values::F64Tensor(shape.clone(), st.max.clone()),
                    2 => Values::F64Tensor(shape.clone(), st.mean.clone()),
                    3 => Values::F64Tensor(shape.clone(), st.std.clone()),
                    q => Values::F64Tensor(shape.clone(), st.q[q - 5].clone()),
                }
            }));
        }
    }
    let a = |r: &EpisodeRow| r.annotation.clone();
    let s = |v: String| Values::Str(vec![Some(v)]);
    cols.extend([
        col(rows, "cairn/episode_id", move |r| Values::I64(vec![a(r).episode_id])),
        col(rows, "annotation/success", move |r| Values::Bool(vec![a(r).success])),
        col(rows, "annotation/score", move |r| Values::I64(vec![a(r).score])),
        col(rows, "annotation/weight", move |r| Values::F64(vec![a(r).weight])),
        col(rows, "annotation/failure_cause", move |r| Values::Str(vec![a(r).failure_cause])),
        col(rows, "annotation/confidence", move |r| Values::F64(vec![a(r).confidence])),
        col(rows, "annotation/difficulty", move |r| Values::F64(vec![a(r).difficulty])),
        col(rows, "annotation/borderline", move |r| Values::Bool(vec![a(r).borderline])),
        col(rows, "annotation/instruction", move |r| s(a(r).instruction)),
        col(rows, "annotation/instructions", move |r| Values::StrList(vec![a(r).instructions])),
        col(rows, "annotation/segments", move |r| s(a(r).segments)),
        col(rows, "annotation/events", move |r| s(a(r).events)),
        col(rows, "annotation/metadata", move |r| s(a(r).metadata)),
        col(rows, "annotation/tier", move |r| s(a(r).tier)),
        col(rows, "annotation/annotators", move |r| Values::StrList(vec![a(r).annotators])),
        col(rows, "annotation/annotation_ms", move |r| Values::I64(vec![a(r).annotation_ms])),
        col(rows, "annotation/protocol_version", move |r| Values::I64(vec![a(r).protocol_version])),
        col(rows, "batch/name", move |r| s(a(r).batch)),
        col(rows, "batch/agreement", move |r| s(a(r).agreement)),
        col(rows, "source/file_name", move |r| s(a(r).source_name)),
        col(rows, "source/sha256", move |r| s(a(r).source_sha256)),
        col(rows, "source/start_ns", move |r| Values::I64(vec![a(r).source_start_ns])),
        col(rows, "meta/episodes/chunk_index", |_| Values::I64(vec![0])),
        col(rows, "meta/episodes/file_index", |_| Values::I64(vec![0])),
    ]);
    write_table(path, &cols, Vec::new())
}

/// Writes `meta/tasks.parquet` as pandas writes a DataFrame indexed by the task string, so
/// lerobot's `pd.read_parquet` gets the strings back as the index.
pub fn write_tasks(path: &Path, tasks: &[String]) -> Result<(), ExportError> {
    let cols = vec![
        Column::new(
            "task_index",
            Values::I64((0..tasks.len()).map(|i| i64::try_from(i).unwrap_or(i64::MAX)).collect()),
        ),
        Column::new("__index_level_0__", Values::Str(tasks.iter().cloned().map(Some).collect())),
    ];
    let pandas = json!({
        "index_columns": ["__index_level_0__"],
        "column_indexes": [{"name": null, "field_name": null, "pandas_type": "unicode", "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": null},
            {"name": null, "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object", "metadata": null}
        ],
        "attributes": {},
        "creator": {"library": "cairn", "version": env!("CARGO_PKG_VERSION")},
        "pandas_version": "2.2.0"
    });
    write_table(path, &cols, vec![("pandas".into(), pandas.to_string())])
}
