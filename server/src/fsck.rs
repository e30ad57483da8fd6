//! `cairn fsck`: committed media against the database, in the local media folder or in the
//! bucket (`media_store = "s3"`, through the same [`Source`] the server reads). Every episode's media is checked the
//! way ingest checked it before committing (the parser's manifest against the files: frame
//! packs and their indexes, thumbnails, alignment tables, stream files) and against the
//! episode's description in the database; the deep form also reads every frame and checks it
//! is a whole JPEG, and that the media's own manifest describes what the database does (rates,
//! colour order: see [`description_differs`]). Folders (or bucket keys) no episode refers to
//! are reported, and removed by `--repair` (through the ingest sweep, which removes only what
//! is provably abandoned).
//!
//! The cheap form, [`missing`], runs at every server start: one `stat` per episode.

use crate::domain::EpisodeDetail;
use crate::ingest::manifest::Manifest;
use crate::media::Source;
use crate::media::framepack::FramePack;
use std::path::Path;

/// Frames read at once by the deep check: one read (one ranged GET from a bucket) per run.
const DEEP_RUN: usize = 64;

/// One problem found, said in full (the episode or folder it concerns, what to do about it).
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    pub message: String,
    /// Whether `--repair` fixes it.
    pub repairable: bool,
}

/// The episodes of `refs` (id, media folder) whose media folder or its manifest is missing.
pub fn missing<'a>(root: &Path, refs: impl IntoIterator<Item = (i64, &'a str)>) -> Vec<i64> {
    refs.into_iter().filter(|(_, key)| !root.join(key).join("manifest.json").is_file()).map(|(id, _)| id).collect()
}

/// Checks one episode's media (its folder, or its key in the bucket) against its description
/// `e`; `deep` also reads every frame. Each problem names the file and, for a camera or
/// stream, its name. Blocking.
pub fn check_episode(source: &Source<'_>, e: &EpisodeDetail, deep: bool) -> Vec<String> {
    if let Source::Folder(dir) = source
        && !dir.is_dir()
    {
        return vec![format!("media folder {} is missing", dir.display())];
    }
    let path = source.display("manifest.json");
    let m: Manifest = match source
        .read_whole("manifest.json")
        .map_err(|e| e.to_string())
        .and_then(|b| serde_json::from_slice(&b).map_err(|e| e.to_string()))
    {
        Ok(m) => m,
        Err(err) => return vec![format!("{path}: {err}")],
    };
    let mut out = Vec::new();
    if let Err(err) = crate::ingest::manifest::verify_in(source, &m) {
        out.push(format!("{}: {err}", source.display("")));
    }
    let described: Vec<(&str, u64)> =
        e.cameras.iter().map(|c| (c.name.as_str(), u64::try_from(c.frame_count).unwrap_or(0))).collect();
    let on_disk: Vec<(&str, u64)> = m.cameras.iter().map(|c| (c.name.as_str(), c.frame_count)).collect();
    if described != on_disk {
        out.push(format!("{path}: cameras {on_disk:?} on disk, {described:?} in the database"));
    }
    let described: Vec<(&str, u64)> =
        e.streams.iter().map(|s| (s.name.as_str(), u64::try_from(s.sample_count).unwrap_or(0))).collect();
    let on_disk: Vec<(&str, u64)> = m.streams.iter().map(|s| (s.name.as_str(), s.sample_count)).collect();
    if described != on_disk {
        out.push(format!("{path}: streams {on_disk:?} on disk, {described:?} in the database"));
    }
    out.extend(description_differs(&path, e, &m));
    if deep && out.is_empty() {
        for (i, c) in m.cameras.iter().enumerate() {
            if let Some(problem) = bad_frame(source, &format!("cam{i}"), &c.name) {
                out.push(problem);
            }
        }
    }
    out
}

/// Where the media's own manifest describes it otherwise than the database does: format,
/// each camera's rate and colour order, each stream's rate. Before media keys carried the
/// read options, re-ingesting a file with another `--dt` or `--aloha-rgb` into another
/// project kept the first ingest's media under a description of the second; this finds such
/// episodes (re-ingest them to repair).
fn description_differs(path: &str, e: &EpisodeDetail, m: &Manifest) -> Vec<String> {
    // The rates are both the median of the same timestamps; a looser check would only hide
    // a real difference, a tighter one trip on float printing.
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(b.abs()).max(1.0);
    let mut out = Vec::new();
    if m.format != e.episode.format {
        out.push(format!("{path}: format {:?} on disk, {:?} in the database", m.format, e.episode.format));
    }
    for (c, d) in m.cameras.iter().zip(&e.cameras) {
        if !close(c.timing.rate_hz, d.fps) {
            out.push(format!(
                "{path}: camera {} runs at {} fps on disk, {} fps in the database",
                c.name, c.timing.rate_hz, d.fps
            ));
        }
        if c.color_order != d.color_order {
            out.push(format!(
                "{path}: camera {} is {} on disk, {} in the database",
                c.name, c.color_order, d.color_order
            ));
        }
    }
    for (s, d) in m.streams.iter().zip(&e.streams) {
        if !close(s.timing.rate_hz, d.rate_hz) {
            out.push(format!(
                "{path}: stream {} runs at {} Hz on disk, {} Hz in the database",
                s.name, s.timing.rate_hz, d.rate_hz
            ));
        }
    }
    out
}

/// The first frame of pack `name` (camera `camera`) that is not a whole JPEG (SOI at the
/// start, EOI at the end), or that cannot be read. Frames are read in runs of [`DEEP_RUN`].
fn bad_frame(source: &Source<'_>, name: &str, camera: &str) -> Option<String> {
    let pack = match FramePack::open_in(source, name) {
        Ok(p) => p,
        Err(e) => return Some(format!("camera {camera}: {e}")),
    };
    for start in (0..pack.len()).step_by(DEEP_RUN) {
        let run = match pack.read_range(start, DEEP_RUN) {
            Ok(run) => run,
            Err(e) => return Some(format!("camera {camera}: frames {start}..: {e}")),
        };
        for (i, b) in run.iter().enumerate() {
            if !(b.starts_with(&[0xFF, 0xD8]) && b.ends_with(&[0xFF, 0xD9])) {
                let data = source.display(&format!("{name}.jpg"));
                return Some(format!("camera {camera}: frame {} in {data} is not a whole JPEG", start + i));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_folders_are_found_by_their_manifest() {
        let dir = tempfile::tempdir().expect("tmp");
        std::fs::create_dir_all(dir.path().join("a")).expect("mkdir");
        std::fs::write(dir.path().join("a/manifest.json"), "{}").expect("write");
        std::fs::create_dir_all(dir.path().join("b")).expect("mkdir (no manifest)");
        assert_eq!(missing(dir.path(), [(1, "a"), (2, "b"), (3, "c")]), vec![2, 3]);
    }
}
