//! LeRobot datasets (huggingface/lerobot), v2.1 and v3.0 layout: a local dataset folder
//! (`meta/info.json`, parquet data, MP4 videos) is one input; each of its episodes becomes one
//! Cairn episode, the part `episode_<N>` (recorded as `<dataset>#episode_<N>`).
//!
//! - [`layout`]: `info.json`, the episode index (v2.1 JSONL; v3.0 parquet in
//!   [`episodes_v30`]), tasks.
//! - [`rows`]: an episode's rows: frame times, numeric features as streams, inline images.
//! - [`parquet`]: the column reader behind both.
//! - [`video`]: frames from the MP4s, by their times, through `ffprobe`/`ffmpeg` children.
//!
//! Every episode is checked before any is stored ([`EpisodeSource::parts`]): its metadata,
//! all its parquet columns, and for every camera that its video exists and holds one frame
//! per row at the row's time. See `docs/formats.md` for what is read and the traps.

pub mod episodes_v30;
pub mod layout;
pub mod parquet;
pub mod rows;
pub mod video;

use super::IngestError;
use super::source::{CameraHeader, EpisodeFacts, EpisodeSink, EpisodeSource, FrameCoding, Input, ReadOptions};
use layout::{Episode, Info};
use std::collections::BTreeMap;
use std::path::Path;

/// The LeRobot dataset reader.
pub struct LeRobot;

/// The camera name of a feature key: `observation.images.top` → `top`.
pub fn camera_name(key: &str) -> &str {
    key.strip_prefix("observation.images.").or_else(|| key.strip_prefix("observation.")).unwrap_or(key)
}

/// The part name of episode `index`.
fn part_name(index: i64) -> String {
    format!("episode_{index}")
}

/// A dataset's metadata, read and checked.
struct Dataset {
    info: Info,
    episodes: Vec<Episode>,
    tasks: BTreeMap<i64, String>,
}

fn open(root: &Path) -> Result<Dataset, IngestError> {
    let info = layout::read_info(root)?;
    if !info.features.iter().any(|f| f.dtype == "video" || f.dtype == "image") {
        return Err(IngestError::invalid(
            "dataset file meta/info.json: has no video or image feature; Cairn needs a camera",
        ));
    }
    let episodes = layout::episodes(root, &info)?;
    let tasks = layout::tasks(root, &info)?;
    Ok(Dataset { info, episodes, tasks })
}

/// A video camera of an episode: its feature key, its MP4, the episode's first frame in it.
struct CameraPlan {
    key: String,
    file: String,
    first: usize,
}

/// Checks one episode as far as it can be without decoding a frame: its rows, and for each
/// video camera the frames its times select. Returns the rows and, per video key, the probe
/// and the first frame.
fn plan(
    root: &Path,
    ds: &Dataset,
    ep: &Episode,
    probes: &mut BTreeMap<String, video::Probe>,
    seen: &mut rows::EpisodeColumns,
) -> Result<(rows::Rows, Vec<CameraPlan>), IngestError> {
    let rows = rows::read(root, &ds.info, ep, seen)?;
    let mut cams = Vec::new();
    for f in ds.info.features.iter().filter(|f| f.dtype == "video") {
        let v = ep.videos.get(&f.key).ok_or_else(|| {
            IngestError::invalid(format!("dataset: episode {} has no video entry for {}", ep.index, f.key))
        })?;
        if !probes.contains_key(&v.file) {
            probes.insert(v.file.clone(), video::probe(root, &v.file)?);
        }
        let p = &probes[&v.file];
        let what = format!("episode {} ({})", ep.index, f.key);
        let first = video::select(p, &v.file, &what, (v.from_s, v.to_s), &rows.times_s, ds.info.fps)?;
        cams.push(CameraPlan { key: f.key.clone(), file: v.file.clone(), first });
    }
    Ok((rows, cams))
}

/// An inline image as RGB: PNG (what lerobot embeds) or JPEG.
fn decode_image(bytes: &[u8]) -> Result<(Vec<u8>, usize, usize), String> {
    if bytes.starts_with(&[0xFF, 0xD8]) {
        let d = super::imaging::decode(bytes)?;
        return Ok((d.rgb, d.width, d.height));
    }
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info().map_err(|e| format!("neither JPEG nor a readable PNG: {e}"))?;
    let (w, h) = (reader.info().width as usize, reader.info().height as usize);
    if w * h > 64 << 20 {
        return Err(format!("PNG of {w}×{h} pixels is too large"));
    }
    let mut buf = vec![0u8; reader.output_buffer_size().ok_or("PNG too large")?];
    let out = reader.next_frame(&mut buf).map_err(|e| format!("PNG decoding failed: {e}"))?;
    let px = &buf[..out.buffer_size()];
    let rgb = match out.color_type {
        png::ColorType::Rgb => px.to_vec(),
        png::ColorType::Rgba => px.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect(),
        png::ColorType::Grayscale => px.iter().flat_map(|&g| [g, g, g]).collect(),
        png::ColorType::GrayscaleAlpha => px.chunks_exact(2).flat_map(|p| [p[0], p[0], p[0]]).collect(),
        png::ColorType::Indexed => return Err("indexed PNG was not expanded".into()),
    };
    Ok((rgb, w, h))
}

/// Sends an `image` feature's frames: JPEGs as they are, anything else decoded to RGB.
fn send_images(
    ds: &Dataset,
    key: &str,
    frames: Vec<Vec<u8>>,
    times: &[i64],
    sink: &mut dyn EpisodeSink,
) -> Result<(), IngestError> {
    let name = camera_name(key).to_owned();
    let feature = ds.info.features.iter().find(|f| f.key == key);
    let bgr = feature.is_some_and(|f| f.info["image.color_order"] == "bgr");
    if frames.iter().all(|f| f.starts_with(&[0xFF, 0xD8])) {
        sink.begin_camera(CameraHeader {
            name,
            timestamps: times.to_vec(),
            coding: FrameCoding::Jpeg,
            bgr,
            size: None,
        })?;
        for f in frames {
            sink.frame(f)?;
        }
        return sink.end_camera();
    }
    let mut size = None;
    for (k, f) in frames.into_iter().enumerate() {
        let (rgb, w, h) =
            decode_image(&f).map_err(|e| IngestError::invalid(format!("dataset: column {key}, row {k}: {e}")))?;
        if size.is_none() {
            sink.begin_camera(CameraHeader {
                name: name.clone(),
                timestamps: times.to_vec(),
                coding: FrameCoding::Raw,
                bgr: false,
                size: Some((w, h)),
            })?;
            size = Some((w, h));
        } else if size != Some((w, h)) {
            return Err(IngestError::invalid(format!(
                "dataset: column {key}, row {k}: image is {w}×{h}, row 0's is not"
            )));
        }
        sink.frame(rgb)?;
    }
    sink.end_camera()
}

impl EpisodeSource for LeRobot {
    fn format(&self) -> &'static str {
        "lerobot"
    }

    fn label(&self) -> &'static str {
        "LeRobot v2.1/v3.0 dataset"
    }

    fn looks_for(&self) -> &'static str {
        "a folder holding meta/info.json"
    }

    fn hdf5(&self) -> bool {
        false
    }

    fn accepts(&self, input: &Input<'_>) -> bool {
        matches!(input, Input::LeRobot { .. })
    }

    fn parts(&self, input: &Input<'_>) -> Result<Option<Vec<String>>, IngestError> {
        let Input::LeRobot { dir, .. } = input else { return Ok(None) };
        let ds = open(dir)?;
        let (mut probes, mut seen) = (BTreeMap::new(), BTreeMap::new());
        for ep in &ds.episodes {
            super::child::phase(&format!("checking episode {} (file-level)", ep.index));
            plan(dir, &ds, ep, &mut probes, &mut seen)?;
        }
        Ok(Some(ds.episodes.iter().map(|e| part_name(e.index)).collect()))
    }

    fn read(
        &self,
        input: &Input<'_>,
        _opts: &ReadOptions,
        sink: &mut dyn EpisodeSink,
    ) -> Result<EpisodeFacts, IngestError> {
        let Input::LeRobot { dir, part } = input else {
            return Err(IngestError::invalid("file-level: not a LeRobot dataset"));
        };
        let Some(part) = part else {
            return Err(IngestError::invalid("file-level: a LeRobot dataset is read one episode at a time"));
        };
        let ds = open(dir)?;
        let ep = ds
            .episodes
            .iter()
            .find(|e| part_name(e.index) == *part)
            .ok_or_else(|| IngestError::invalid(format!("dataset: has no {part}")))?;
        let mut probes = BTreeMap::new();
        let (rows, cams) = plan(dir, &ds, ep, &mut probes, &mut BTreeMap::new())?;
        let mut attrs = BTreeMap::new();
        for CameraPlan { key, file, first } in &cams {
            let p = &probes[file];
            super::child::phase(&format!("decoding {file} (file-level)"));
            sink.begin_camera(CameraHeader {
                name: camera_name(key).to_owned(),
                timestamps: rows.times_ns.clone(),
                coding: FrameCoding::Raw,
                bgr: false,
                size: Some((p.width, p.height)),
            })?;
            video::decode(dir, file, p, *first, rows.times_ns.len(), |rgb| sink.frame(rgb))?;
            sink.end_camera()?;
            attrs.insert(format!("video.{}", camera_name(key)), format!("{file} ({}, from frame {first})", p.codec));
        }
        let Rows { images, streams, skipped, task_index, times_ns, .. } = rows;
        for (key, frames) in images {
            send_images(&ds, &key, frames, &times_ns, sink)?;
        }
        for s in streams {
            sink.stream(s)?;
        }
        let tasks = if ep.tasks.is_empty() {
            task_index.and_then(|i| ds.tasks.get(&i).cloned()).into_iter().collect()
        } else {
            ep.tasks.clone()
        };
        attrs.insert("codebase_version".into(), ds.info.version_text.clone());
        attrs.insert("fps".into(), ds.info.fps.to_string());
        attrs.insert("episode_index".into(), ep.index.to_string());
        attrs.insert("data_file".into(), ep.data_file.clone());
        if tasks.len() > 1 {
            attrs.insert("tasks".into(), serde_json::to_string(&tasks).unwrap_or_default());
        }
        if !skipped.is_empty() {
            attrs.insert("skipped_features".into(), skipped.join("; "));
        }
        let reference = ds
            .info
            .features
            .iter()
            .find(|f| f.dtype == "video")
            .or_else(|| ds.info.features.iter().find(|f| f.dtype == "image"))
            .map(|f| camera_name(&f.key).to_owned())
            .unwrap_or_default();
        Ok(EpisodeFacts {
            format: self.format().into(),
            task: (!tasks.is_empty()).then(|| tasks.join("; ")),
            robot: ds.info.robot_type.clone(),
            operator: None,
            attrs,
            reference_camera: reference,
        })
    }
}

use rows::Rows;
