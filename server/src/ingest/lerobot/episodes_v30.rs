//! The v3.0 episode index: `meta/episodes/chunk-*/file-*.parquet`, one row per episode with
//! its row range in a shared data file (`dataset_from_index` … `dataset_to_index`) and, per
//! video key, its file and time range (`from_timestamp` … `to_timestamp`) in a shared MP4.

use super::super::IngestError;
use super::layout::{Episode, Info, VideoRef, bad, fill, video_keys};
use super::parquet::{Column, ParquetFile};
use std::collections::BTreeMap;
use std::path::Path;

/// The `meta/episodes/chunk-*/file-*.parquet` files, sorted.
fn episode_files(root: &Path) -> Result<Vec<String>, IngestError> {
    let mut files = Vec::new();
    let dir = root.join("meta/episodes");
    let chunks = std::fs::read_dir(&dir).map_err(|e| bad("meta/episodes", format!("cannot be listed: {e}")))?;
    for chunk in chunks.flatten() {
        let name = chunk.file_name().to_string_lossy().into_owned();
        if !chunk.file_type().is_ok_and(|t| t.is_dir()) || !name.starts_with("chunk-") {
            continue;
        }
        for f in std::fs::read_dir(chunk.path()).map_err(|e| bad(&format!("meta/episodes/{name}"), e))?.flatten() {
            let file = f.file_name().to_string_lossy().into_owned();
            if file.ends_with(".parquet") && f.file_type().is_ok_and(|t| t.is_file()) {
                files.push(format!("meta/episodes/{name}/{file}"));
            }
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(bad("meta/episodes", "holds no chunk-*/file-*.parquet"));
    }
    Ok(files)
}

/// The `videos/<key>/…` columns of a v3.0 episodes file.
struct VideoColumns {
    key: String,
    chunk: Vec<i64>,
    file: Vec<i64>,
    from: Vec<f64>,
    to: Vec<f64>,
}

/// The episodes of a v3.0 dataset's `meta/episodes` files.
pub fn episodes(root: &Path, info: &Info) -> Result<Vec<Episode>, IngestError> {
    let mut out = Vec::new();
    for rel in episode_files(root)? {
        let pf = ParquetFile::open(root, &rel)?;
        let int = |name: &str| pf.read(name, None).and_then(|c| c.ints(&rel, name));
        let (index, length) = (int("episode_index")?, int("length")?);
        let (chunk, file) = (int("data/chunk_index")?, int("data/file_index")?);
        let (from, to) = (int("dataset_from_index")?, int("dataset_to_index")?);
        let tasks = match pf.read("tasks", None)? {
            Column::Strings(s) => s,
            _ => return Err(bad(&rel, "column tasks is not a list of strings")),
        };
        let mut videos: Vec<VideoColumns> = Vec::new();
        for key in video_keys(info) {
            let p = |f: &str| format!("videos/{key}/{f}");
            let floats = |name: &str| pf.read(name, None).and_then(|c| c.floats(&rel, name));
            videos.push(VideoColumns {
                key: key.to_owned(),
                chunk: int(&p("chunk_index"))?,
                file: int(&p("file_index"))?,
                from: floats(&p("from_timestamp"))?,
                to: floats(&p("to_timestamp"))?,
            });
        }
        for i in 0..index.len() {
            let at = |what: &str| bad(&rel, format!("row {i}: {what}"));
            let (idx, len) = (index[i], length[i]);
            if idx < 0 || len < 0 || to[i] - from[i] != len {
                return Err(at(&format!(
                    "episode_index {idx}, length {len}, dataset_from_index {}, dataset_to_index {} do not agree",
                    from[i], to[i]
                )));
            }
            let (c, f) = (chunk[i].to_string(), file[i].to_string());
            let data_file = fill(&info.data_path, &[("chunk_index", &c), ("file_index", &f)], "meta/info.json")?;
            let mut vref = BTreeMap::new();
            for VideoColumns { key, chunk: vc, file: vf, from: vfrom, to: vto } in &videos {
                let (c, f) = (vc[i].to_string(), vf[i].to_string());
                let t = info.video_path.as_deref().unwrap_or_default();
                let file = fill(t, &[("video_key", key), ("chunk_index", &c), ("file_index", &f)], "meta/info.json")?;
                if !(vfrom[i].is_finite() && vto[i].is_finite() && vfrom[i] >= 0.0 && vto[i] >= vfrom[i]) {
                    return Err(at(&format!(
                        "videos/{key}/from_timestamp {} and to_timestamp {} are not a time range",
                        vfrom[i], vto[i]
                    )));
                }
                vref.insert(key.clone(), VideoRef { file, from_s: vfrom[i], to_s: Some(vto[i]) });
            }
            out.push(Episode {
                index: idx,
                length: len.unsigned_abs(),
                tasks: tasks.get(i).cloned().unwrap_or_default(),
                data_file,
                rows: Some((from[i], to[i])),
                videos: vref,
            });
        }
    }
    Ok(out)
}
