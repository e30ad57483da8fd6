//! One episode's rows of its data file: the frame times, every numeric feature as a stream
//! (channel names from `info.json`), the bytes of `image` features, checked against the
//! episode index (row count, `frame_index` order, increasing timestamps).

use super::super::IngestError;
use super::super::source::StreamData;
use super::layout::{DEFAULT_COLUMNS, Episode, Info};
use super::parquet::{Column, ParquetFile};
use std::path::Path;

/// One episode's rows.
pub struct Rows {
    /// `timestamp` of each row, s (float32 in the file).
    pub times_s: Vec<f64>,
    /// The same, ns.
    pub times_ns: Vec<i64>,
    /// Numeric features.
    pub streams: Vec<StreamData>,
    /// `image` features: key and each row's encoded image.
    pub images: Vec<(String, Vec<Vec<u8>>)>,
    /// `task_index` of the first row.
    pub task_index: Option<i64>,
    /// Features not read, each with why.
    pub skipped: Vec<String>,
}

const NUMERIC: [&str; 12] =
    ["float16", "float32", "float64", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64", "bool"];

/// Cairn's stream kind of a feature, from lerobot's conventional keys.
fn kind(key: &str) -> &'static str {
    let k = key.to_ascii_lowercase();
    if k == "action" || k.starts_with("action.") {
        "action"
    } else if k == "observation.state" || k.ends_with("joint_pos") || k.ends_with(".qpos") {
        "joint_position"
    } else if k.contains("velocity") || k.ends_with(".qvel") {
        "joint_velocity"
    } else if k.contains("wrench") || k.contains("force") {
        "wrench"
    } else if k.contains("gripper") {
        "gripper"
    } else if k.contains("eef") || k.contains("ee_pose") {
        "ee_pose"
    } else {
        "other"
    }
}

/// The `episode_index` column of each data file read so far: a v3.0 file holds many
/// episodes, and checking all of them reads it once, not once per episode.
pub type EpisodeColumns = std::collections::BTreeMap<String, Vec<i64>>;

/// Reads and checks the rows of `ep`.
pub fn read(root: &Path, info: &Info, ep: &Episode, seen: &mut EpisodeColumns) -> Result<Rows, IngestError> {
    let rel = ep.data_file.as_str();
    let pf = ParquetFile::open(root, rel)?;
    let bad = |what: String| IngestError::invalid(format!("dataset file {rel}: {what}"));
    if !seen.contains_key(rel) {
        seen.insert(rel.to_owned(), pf.read("episode_index", None)?.ints(rel, "episode_index")?);
    }
    let keep: Vec<bool> = seen[rel].iter().map(|e| *e == ep.index).collect();
    let n = keep.iter().filter(|k| **k).count();
    if u64::try_from(n).ok() != Some(ep.length) {
        return Err(bad(format!(
            "column episode_index has {n} rows of episode {}, but the episode index says its length is {}",
            ep.index, ep.length
        )));
    }
    if n == 0 {
        return Err(bad(format!("episode {} has no rows", ep.index)));
    }
    let keep = Some(keep.as_slice());
    let frames = pf.read("frame_index", keep)?.ints(rel, "frame_index")?;
    if let Some((k, f)) = frames.iter().enumerate().find(|(k, f)| usize::try_from(**f).ok() != Some(*k)) {
        return Err(bad(format!(
            "column frame_index: episode {}'s row {k} has frame_index {f}, expected {k} (rows in frame order)",
            ep.index
        )));
    }
    if let (Some((from, _)), true) = (ep.rows, pf.has("index")) {
        let index = pf.read("index", keep)?.ints(rel, "index")?;
        if index.first() != Some(&from) {
            return Err(bad(format!(
                "column index: episode {} starts at index {:?}, but meta/episodes says dataset_from_index {from}",
                ep.index,
                index.first()
            )));
        }
    }
    let times_s = pf.read("timestamp", keep)?.floats(rel, "timestamp")?;
    let mut times_ns = Vec::with_capacity(n);
    for (k, t) in times_s.iter().enumerate() {
        #[expect(clippy::cast_possible_truncation, reason = "checked finite and below a year")]
        let ns = (t * 1e9).round() as i64;
        if !t.is_finite() || *t < 0.0 || *t > 3.2e7 || times_ns.last().is_some_and(|p| *p >= ns) {
            return Err(bad(format!(
                "column timestamp, episode {} row {k}: {t} s is not after the row before (timestamps must increase)",
                ep.index
            )));
        }
        times_ns.push(ns);
    }
    let task_index = if pf.has("task_index") {
        pf.read("task_index", keep)?.ints(rel, "task_index")?.first().copied()
    } else {
        None
    };
    let (mut streams, mut images, mut skipped) = (Vec::new(), Vec::new(), Vec::new());
    for f in &info.features {
        if DEFAULT_COLUMNS.contains(&f.key.as_str()) || f.dtype == "video" {
            continue;
        }
        if f.dtype == "image" {
            match pf.read(&f.key, keep)? {
                Column::Bytes(b) => images.push((f.key.clone(), b)),
                _ => return Err(bad(format!("column {}: an image feature without image bytes", f.key))),
            }
            continue;
        }
        if !NUMERIC.contains(&f.dtype.as_str()) {
            skipped.push(format!("{}: dtype {}", f.key, f.dtype));
            continue;
        }
        let (width, values, wide) = match pf.read(&f.key, keep)? {
            #[expect(clippy::cast_precision_loss, reason = "integer features are exact below 2^53")]
            Column::Ints(v) => (1, v.into_iter().map(|i| i as f64).collect::<Vec<_>>(), f.dtype.contains("int")),
            Column::Num { width, values, f64 } => (width, values, f64),
            _ => {
                return Err(bad(format!(
                    "column {}: dtype {} in info.json, but the column is not numeric",
                    f.key, f.dtype
                )));
            }
        };
        let declared: usize = f.shape.iter().product();
        if width != declared {
            return Err(bad(format!(
                "column {} holds {width} values per row, but meta/info.json gives it shape {:?}",
                f.key, f.shape
            )));
        }
        let channel_names = match &f.names {
            Some(names) if names.len() == width => names.clone(),
            _ if width == 1 => vec![f.key.clone()],
            _ => (0..width).map(|i| format!("c{i}")).collect(),
        };
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(bad(format!(
                "column {}, episode {} row {}: value {} is not finite",
                f.key,
                ep.index,
                i / width,
                values[i]
            )));
        }
        let values = (0..width).map(|c| values.iter().skip(c).step_by(width).copied().collect()).collect();
        streams.push(StreamData {
            name: f.key.clone(),
            kind: kind(&f.key).into(),
            channel_names,
            timestamps: times_ns.clone(),
            values,
            f64: wide || f.dtype == "float64",
            lower: None,
            upper: None,
        });
    }
    Ok(Rows { times_s, times_ns, streams, images, task_index, skipped })
}
