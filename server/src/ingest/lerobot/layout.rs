//! A LeRobot dataset's metadata: `meta/info.json` (version, rate, features, path templates)
//! and the episode index — v2.1 `meta/episodes.jsonl` + `meta/tasks.jsonl` (one data file and
//! one video per episode), v3.0 `meta/episodes/chunk-*/file-*.parquet` (a row range of a
//! shared data file, a time range of a shared video) + `meta/tasks.parquet`.
//!
//! Every path comes from the dataset's own templates, so each is checked to stay inside the
//! dataset folder (no absolute path, no `..`) before anything is opened.

use super::super::IngestError;
use super::parquet::{Column, ParquetFile};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Component, Path};

/// The two layouts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Version {
    /// One parquet file and one MP4 per camera per episode.
    V21,
    /// Many episodes per file, offsets in `meta/episodes`.
    V30,
}

/// One feature of `info.json`.
#[derive(Clone, Debug)]
pub struct Feature {
    /// Its key (`observation.state`).
    pub key: String,
    /// `float32`, `int64`, `video`, `image`, …
    pub dtype: String,
    /// Its shape (`[6]`; cameras `[H, W, 3]`).
    pub shape: Vec<usize>,
    /// One name per value, when `names` gives them (a list, or a dict of one list).
    pub names: Option<Vec<String>>,
    /// `info` of a video or image feature (`video.codec`, `image.color_order`, …).
    pub info: Value,
}

/// `meta/info.json`, the parts that are read.
#[derive(Clone, Debug)]
pub struct Info {
    /// `codebase_version`.
    pub version: Version,
    /// The version as written (`v2.1`).
    pub version_text: String,
    /// `fps`.
    pub fps: f64,
    /// `robot_type`.
    pub robot_type: Option<String>,
    /// Features in file order.
    pub features: Vec<Feature>,
    /// `data_path` template.
    pub data_path: String,
    /// `video_path` template (null without video features).
    pub video_path: Option<String>,
    /// `chunks_size`.
    pub chunks_size: u64,
}

/// The five columns every LeRobot frame table has; not streams.
pub const DEFAULT_COLUMNS: [&str; 5] = ["timestamp", "frame_index", "episode_index", "index", "task_index"];

/// Where one camera's frames of one episode are.
#[derive(Clone, Debug)]
pub struct VideoRef {
    /// The MP4, relative to the dataset.
    pub file: String,
    /// Where the episode starts in it, s (v3.0; 0 in v2.1).
    pub from_s: f64,
    /// Where it ends, s (v3.0), if given.
    pub to_s: Option<f64>,
}

/// One episode of the index.
#[derive(Clone, Debug)]
pub struct Episode {
    /// `episode_index`.
    pub index: i64,
    /// `length` (frames).
    pub length: u64,
    /// Its task strings.
    pub tasks: Vec<String>,
    /// Its data file, relative to the dataset.
    pub data_file: String,
    /// v3.0: its global `index` range `[from, to)` in the data file.
    pub rows: Option<(i64, i64)>,
    /// Per video feature key.
    pub videos: BTreeMap<String, VideoRef>,
}

pub(super) fn bad(file: &str, what: impl std::fmt::Display) -> IngestError {
    IngestError::invalid(format!("dataset file {file}: {what}"))
}

/// Whether `dir` is a LeRobot dataset (a folder holding `meta/info.json`).
pub fn is_dataset(dir: &Path) -> bool {
    std::fs::symlink_metadata(dir).is_ok_and(|m| m.is_dir())
        && std::fs::symlink_metadata(dir.join("meta/info.json")).is_ok_and(|m| m.is_file())
}

/// Checks that `rel` (from the dataset's own metadata) names a file inside the dataset.
pub fn inside(rel: &str, from: &str) -> Result<(), IngestError> {
    let p = Path::new(rel);
    if rel.is_empty() || p.components().any(|c| !matches!(c, Component::Normal(_))) {
        return Err(bad(from, format!("path {rel:?} leaves the dataset folder (absolute or with ..)")));
    }
    Ok(())
}

/// Fills `{name}` and `{name:0Nd}` placeholders of a lerobot path template.
pub fn fill(template: &str, values: &[(&str, &str)], from: &str) -> Result<String, IngestError> {
    let mut out = String::new();
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let close =
            rest[open..].find('}').map(|c| open + c).ok_or_else(|| bad(from, "unclosed { in a path template"))?;
        let spec = &rest[open + 1..close];
        let (name, fmt) = spec.split_once(':').unwrap_or((spec, ""));
        let value = values
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| *v)
            .ok_or_else(|| bad(from, format!("path template {template:?} uses an unknown field {{{name}}}")))?;
        let width: usize =
            fmt.strip_prefix('0').and_then(|f| f.strip_suffix('d')).and_then(|w| w.parse().ok()).unwrap_or(0);
        out.push_str(&format!("{value:0>width$}"));
        rest = &rest[close + 1..];
    }
    out.push_str(rest);
    inside(&out, from)?;
    Ok(out)
}

fn names_of(v: &Value) -> Option<Vec<String>> {
    let list = |l: &Vec<Value>| l.iter().map(|x| x.as_str().map(str::to_owned)).collect::<Option<Vec<_>>>();
    match v {
        Value::Array(l) => list(l),
        // Older and ported datasets: `{"motors": [...]}`; one list of names is taken.
        Value::Object(m) if m.len() == 1 => m.values().next().and_then(Value::as_array).and_then(list),
        _ => None,
    }
}

/// Reads and checks `meta/info.json`.
pub fn read_info(root: &Path) -> Result<Info, IngestError> {
    const F: &str = "meta/info.json";
    let text = std::fs::read_to_string(root.join(F)).map_err(|e| bad(F, format!("cannot be read: {e}")))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| bad(F, format!("is not JSON: {e}")))?;
    let version_text = v["codebase_version"].as_str().unwrap_or_default().to_owned();
    let version = match version_text.as_str() {
        "v2.1" | "v2.0" => Version::V21,
        "v3.0" => Version::V30,
        other => {
            return Err(bad(
                F,
                format!("field codebase_version is {other:?}; Cairn reads LeRobot v2.1 and v3.0 datasets"),
            ));
        }
    };
    let fps = v["fps"]
        .as_f64()
        .filter(|f| f.is_finite() && *f > 0.0 && *f <= 10_000.0)
        .ok_or_else(|| bad(F, format!("field fps is {}, expected a frame rate above 0 and at most 10000", v["fps"])))?;
    let data_path = v["data_path"].as_str().ok_or_else(|| bad(F, "field data_path is missing"))?.to_owned();
    let video_path = v["video_path"].as_str().map(str::to_owned);
    let chunks_size = v["chunks_size"].as_u64().filter(|c| *c > 0).unwrap_or(1000);
    let Some(map) = v["features"].as_object() else {
        return Err(bad(F, "field features is missing or not an object"));
    };
    let mut features = Vec::new();
    for (key, f) in map {
        let dtype = f["dtype"].as_str().ok_or_else(|| bad(F, format!("features.{key}.dtype is missing")))?;
        let shape = f["shape"]
            .as_array()
            .and_then(|s| {
                s.iter().map(|d| d.as_u64().and_then(|d| usize::try_from(d).ok())).collect::<Option<Vec<_>>>()
            })
            .ok_or_else(|| bad(F, format!("features.{key}.shape is {}, expected a list of sizes", f["shape"])))?;
        if key.contains('/') {
            return Err(bad(F, format!("feature {key:?} has a / in its name, which lerobot forbids")));
        }
        features.push(Feature {
            key: key.clone(),
            dtype: dtype.to_owned(),
            shape,
            names: names_of(&f["names"]),
            info: f["info"].clone(),
        });
    }
    if features.iter().any(|f| f.dtype == "video") && video_path.is_none() {
        return Err(bad(F, "has video features but no video_path"));
    }
    Ok(Info {
        version,
        version_text,
        fps,
        robot_type: v["robot_type"].as_str().map(str::to_owned),
        features,
        data_path,
        video_path,
        chunks_size,
    })
}

/// The episode index, sorted by `episode_index`.
pub fn episodes(root: &Path, info: &Info) -> Result<Vec<Episode>, IngestError> {
    let mut eps = match info.version {
        Version::V21 => episodes_v21(root, info)?,
        Version::V30 => super::episodes_v30::episodes(root, info)?,
    };
    eps.sort_by_key(|e| e.index);
    if let Some(w) = eps.windows(2).find(|w| w[0].index == w[1].index) {
        return Err(IngestError::invalid(format!(
            "dataset: episode_index {} appears twice in its metadata",
            w[0].index
        )));
    }
    if eps.is_empty() {
        return Err(IngestError::invalid("dataset: its metadata lists no episode"));
    }
    Ok(eps)
}

pub(super) fn video_keys(info: &Info) -> Vec<&str> {
    info.features.iter().filter(|f| f.dtype == "video").map(|f| f.key.as_str()).collect()
}

fn jsonl(root: &Path, rel: &str) -> Result<Vec<Value>, IngestError> {
    let text = std::fs::read_to_string(root.join(rel)).map_err(|e| bad(rel, format!("cannot be read: {e}")))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| serde_json::from_str(l).map_err(|e| bad(rel, format!("line {} is not JSON: {e}", i + 1))))
        .collect()
}

fn episodes_v21(root: &Path, info: &Info) -> Result<Vec<Episode>, IngestError> {
    const E: &str = "meta/episodes.jsonl";
    let mut out = Vec::new();
    for (line, v) in jsonl(root, E)?.into_iter().enumerate() {
        let at = |field: &str| format!("line {} field {field}", line + 1);
        let index = v["episode_index"]
            .as_i64()
            .filter(|i| *i >= 0)
            .ok_or_else(|| bad(E, format!("{} is missing", at("episode_index"))))?;
        let length = v["length"].as_u64().ok_or_else(|| bad(E, format!("{} is missing", at("length"))))?;
        let tasks = v["tasks"]
            .as_array()
            .map(|t| t.iter().filter_map(|s| s.as_str().map(str::to_owned)).collect())
            .unwrap_or_default();
        let (idx, chunk) = (format!("{index}"), format!("{}", index.unsigned_abs() / info.chunks_size));
        let values = [("episode_chunk", chunk.as_str()), ("episode_index", idx.as_str())];
        let data_file = fill(&info.data_path, &values, "meta/info.json")?;
        let mut videos = BTreeMap::new();
        for key in video_keys(info) {
            let t = info.video_path.as_deref().unwrap_or_default();
            let file = fill(t, &[values[0], values[1], ("video_key", key)], "meta/info.json")?;
            videos.insert(key.to_owned(), VideoRef { file, from_s: 0.0, to_s: None });
        }
        out.push(Episode { index, length, tasks, data_file, rows: None, videos });
    }
    Ok(out)
}

/// The task strings by `task_index`: v2.1 `meta/tasks.jsonl`, v3.0 `meta/tasks.parquet`
/// (the task is the pandas index: the column the `pandas` metadata names, else `task` or
/// `__index_level_0__`). Missing files give an empty table (the episodes carry their tasks).
pub fn tasks(root: &Path, info: &Info) -> Result<BTreeMap<i64, String>, IngestError> {
    let mut out = BTreeMap::new();
    match info.version {
        Version::V21 => {
            if !root.join("meta/tasks.jsonl").is_file() {
                return Ok(out);
            }
            for v in jsonl(root, "meta/tasks.jsonl")? {
                if let (Some(i), Some(t)) = (v["task_index"].as_i64(), v["task"].as_str()) {
                    out.insert(i, t.to_owned());
                }
            }
        }
        Version::V30 => {
            const T: &str = "meta/tasks.parquet";
            if !root.join(T).is_file() {
                return Ok(out);
            }
            let pf = ParquetFile::open(root, T)?;
            let index = pf.pandas_index().into_iter().chain(["task".to_owned(), "__index_level_0__".to_owned()]);
            let Some(col) = index.into_iter().find(|c| pf.has(c)) else {
                return Err(bad(T, "has no task column (neither the pandas index, task nor __index_level_0__)"));
            };
            let names = match pf.read(&col, None)? {
                Column::Strings(s) => s.into_iter().map(|v| v.join("")).collect::<Vec<_>>(),
                _ => return Err(bad(T, format!("column {col} is not a string column"))),
            };
            let ids = pf.read("task_index", None)?.ints(T, "task_index")?;
            out.extend(ids.into_iter().zip(names));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn templates_fill_lerobot_fields_and_stay_inside_the_dataset() {
        let v21 = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet";
        let got = fill(v21, &[("episode_chunk", "1"), ("episode_index", "1042")], "x").expect("fill");
        assert_eq!(got, "data/chunk-001/episode_001042.parquet");
        let v30 = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4";
        let values = [("video_key", "observation.images.top"), ("chunk_index", "0"), ("file_index", "12")];
        assert_eq!(fill(v30, &values, "x").expect("fill"), "videos/observation.images.top/chunk-000/file-012.mp4");
        let err = fill("data/{nope}.parquet", &[], "meta/info.json").expect_err("unknown field");
        assert!(err.to_string().contains("unknown field {nope}"), "{err}");
        for escape in ["../x.parquet", "/etc/passwd", "data/../../x"] {
            let err = fill(escape, &[], "meta/info.json").expect_err(escape);
            assert!(err.to_string().contains("leaves the dataset folder"), "{err}");
        }
        let key = [("video_key", "../../etc")];
        assert!(fill("videos/{video_key}/f.mp4", &key, "x").is_err(), "a key from the file cannot escape either");
    }

    #[test]
    fn names_are_a_list_or_a_dict_of_one_list() {
        let j = |s: &str| serde_json::from_str::<Value>(s).expect("json");
        assert_eq!(names_of(&j(r#"["a","b"]"#)), Some(vec!["a".to_owned(), "b".to_owned()]));
        assert_eq!(names_of(&j(r#"{"motors":["a","b"]}"#)), Some(vec!["a".to_owned(), "b".to_owned()]));
        assert_eq!(names_of(&j(r#"{"a":["x"],"b":["y"]}"#)), None);
        assert_eq!(names_of(&j("null")), None);
    }
}
