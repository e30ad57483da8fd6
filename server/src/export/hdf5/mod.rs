//! ALOHA/ACT HDF5 export (`docs/export-hdf5-jsonl.md`): one `episode_<index>.hdf5` per
//! episode in the layout ACT's `EpisodicDataset` reads unmodified — `/observations/qpos`,
//! `qvel`, `effort`, `/observations/images/<camera>` as uint8 `(T, H, W, 3)` RGB, `/action`,
//! root attribute `sim` — with one row per reference-camera frame and every other camera
//! and stream at its aligned frame or sample, plus Cairn's `/annotations` group.
//!
//! Memory stays bounded: frames are decoded and written one at a time into datasets chunked
//! one frame per chunk (as ALOHA's recorders chunk them), streams in blocks of rows.
//! Modification times are off everywhere, so the same input gives byte-identical files.

mod annotations;
mod attrs;
pub mod layout;
mod media;

pub use annotations::{phase_per_frame, tier_name};

use super::episode::{ExportContext, ExportEpisode};
use super::writer::{ExportError, FormatWriter, WrittenFile};
use attrs::h5err;
use hdf5::File;
use media::Rows;
use ndarray::{Array1, ArrayView2, ArrayView3, s};
use std::path::{Path, PathBuf};

/// Stream rows read and written at once.
const BLOCK: usize = 256;

/// What the writer has written so far (for progress and speed figures).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Written {
    /// Episodes.
    pub episodes: u64,
    /// Camera frames (rows × cameras).
    pub frames: u64,
    /// Bytes of the files.
    pub bytes: u64,
}

/// Writes one ALOHA HDF5 file per episode into a folder.
pub struct AlohaWriter {
    dir: PathBuf,
    files: Vec<PathBuf>,
    written: Written,
}

impl AlohaWriter {
    /// A writer into `dir` (created if missing).
    pub fn create(dir: &Path) -> Result<Self, ExportError> {
        std::fs::create_dir_all(dir).map_err(|source| ExportError::Io { path: dir.to_path_buf(), source })?;
        Ok(AlohaWriter { dir: dir.to_path_buf(), files: Vec::new(), written: Written::default() })
    }

    /// The file name of the episode at export position `index`, as ALOHA's recorders name
    /// them (no zero padding).
    pub fn file_name(index: usize) -> String {
        format!("episode_{index}.hdf5")
    }

    /// Totals so far.
    pub fn written(&self) -> Written {
        self.written
    }
}

impl FormatWriter for AlohaWriter {
    fn episode(&mut self, ctx: &ExportContext, ep: &ExportEpisode) -> Result<(), ExportError> {
        let name = PathBuf::from(Self::file_name(ep.index));
        let path = self.dir.join(&name);
        match write_episode(&path, ctx, ep) {
            Ok(frames) => {
                let bytes =
                    std::fs::metadata(&path).map_err(|source| ExportError::Io { path: path.clone(), source })?;
                self.written.episodes += 1;
                self.written.frames += frames;
                self.written.bytes += bytes.len();
                self.files.push(name);
                Ok(())
            }
            Err(e) => {
                // Nothing half-written stays behind.
                let _ = std::fs::remove_file(&path);
                Err(e)
            }
        }
    }

    fn finish(self: Box<Self>, _ctx: &ExportContext) -> Result<Vec<WrittenFile>, ExportError> {
        let mut files = self.files;
        files.sort_by_key(|f| {
            f.to_string_lossy().trim_start_matches("episode_").trim_end_matches(".hdf5").parse::<u64>().ok()
        });
        Ok(files.into_iter().map(WrittenFile::from).collect())
    }
}

/// Writes one episode's file; returns the number of camera frames written.
fn write_episode(path: &Path, ctx: &ExportContext, ep: &ExportEpisode) -> Result<u64, ExportError> {
    let rows = Rows::new(ep)?;
    // No HDF5 file lock while writing: the lock belongs to the open file descriptor, which
    // HDF5 opens without close-on-exec, so any child the server spawns meanwhile (a parser
    // child of a concurrent ingest, an ffmpeg encoder) would inherit the descriptor and keep
    // the file locked after we close it, and a reader of the finished export (Cairn's own
    // ingest, training code) would be refused. The file is written once, by this function,
    // under a staging folder nobody else reads. Strong close degree: closing the file closes
    // every object still open in it.
    let file = File::with_options()
        .with_fapl(|p| p.fclose_degree(hdf5::file::FileCloseDegree::Strong).file_locking(false))
        .with_fcpl(|p| p.obj_track_times(false))
        .create(path)
        .map_err(|e| h5err(path, "create", e))?;
    // Every group and dataset handle is dropped inside `contents`, so the close below really
    // closes the file (HDF5 keeps a file open while any of its objects is).
    let frames = contents(&file, path, ctx, ep, &rows)?;
    file.close().map_err(|e| h5err(path, "close", e))?;
    Ok(frames)
}

/// Everything inside the file.
fn contents(
    file: &File,
    path: &Path,
    ctx: &ExportContext,
    ep: &ExportEpisode,
    rows: &Rows<'_>,
) -> Result<u64, ExportError> {
    let t = rows.len();
    root_attrs(file, path, ep)?;
    let obs = attrs::group(path, file, "observations")?;
    for placed in layout::place(&ep.detail.streams) {
        write_stream(file, path, rows, &placed)?;
    }
    let images = attrs::group(path, &obs, "images")?;
    let mut frames = 0;
    for cam in &ep.detail.cameras {
        let (h, w) = (usize::try_from(cam.height).unwrap_or(0), usize::try_from(cam.width).unwrap_or(0));
        let what = format!("/observations/images/{}", cam.name);
        let ds = images
            .new_dataset::<u8>()
            .shape((t, h, w, 3))
            .chunk((1, h, w, 3))
            .create(cam.name.as_str())
            .map_err(|e| h5err(path, &what, e))?;
        let mut last: Option<(usize, Vec<u8>)> = None;
        for k in 0..t {
            let j = rows.camera_frame(cam, k);
            if last.as_ref().is_none_or(|(lj, _)| *lj != j) {
                last = Some((j, rows.rgb(cam, j)?));
            }
            let rgb = last.as_ref().map(|(_, f)| f.as_slice()).unwrap_or_default();
            let view = ArrayView3::from_shape((h, w, 3), rgb).map_err(|e| h5err(path, &what, e))?;
            ds.write_slice(&view, s![k, .., .., ..]).map_err(|e| h5err(path, &format!("{what} row {k}"), e))?;
            frames += 1;
        }
    }
    file.new_dataset_builder()
        .with_data(&Array1::from(rows.times_ns().to_vec()))
        .create("frame_time_ns")
        .map_err(|e| h5err(path, "/frame_time_ns", e))?;
    annotations::write(file, path, ctx, ep, t)?;
    Ok(frames)
}

/// ALOHA's root attributes (`sim`, `compress`) and the episode's identity.
fn root_attrs(file: &File, path: &Path, ep: &ExportEpisode) -> Result<(), ExportError> {
    let d = &ep.detail;
    let e = &d.episode;
    // Cairn's ALOHA reader keeps the source's scalar attributes as text ("true"/"false").
    let sim = d.attrs.get("sim").and_then(|v| v.as_str()).is_some_and(|v| v == "true");
    attrs::scalar(path, file, "sim", sim)?;
    attrs::scalar(path, file, "compress", false)?;
    let task = if ep.label.record.instruction.is_empty() {
        e.task.as_deref().unwrap_or("")
    } else {
        &ep.label.record.instruction
    };
    attrs::string(path, file, "task", task)?;
    attrs::scalar(path, file, "episode_index", i64::try_from(ep.index).unwrap_or(i64::MAX))?;
    attrs::scalar(path, file, "cairn_episode_id", e.id)?;
    attrs::string(path, file, "source_name", &e.source_name)?;
    attrs::string(path, file, "source_sha256", crate::ingest::identity::file_sha256(&e.content_hash))?;
    attrs::string(path, file, "source_format", &e.format)?;
    attrs::string(path, file, "reference_camera", &e.reference_camera)?;
    let names: Vec<&str> = d.cameras.iter().map(|c| c.name.as_str()).collect();
    attrs::strings(path, file, "camera_names", &names)?;
    let reference = d.cameras.iter().find(|c| c.name == e.reference_camera);
    attrs::scalar(path, file, "fps", reference.map_or(0.0, |c| c.fps))?;
    let dt = reference.map_or(0.0, |c| c.timing.median_interval_ns as f64 / 1e9);
    attrs::scalar(path, file, "dt_secs", dt)
}

/// One stream as a `(T, channels)` dataset at its source width, row k = the sample aligned
/// to reference frame k.
fn write_stream(file: &File, path: &Path, rows: &Rows<'_>, placed: &layout::Placed<'_>) -> Result<(), ExportError> {
    let s = placed.stream;
    let (t, c) = (rows.len(), s.channel_names.len());
    let what = placed.path.as_str();
    let err = |e: hdf5::Error| h5err(path, what, e);
    let f64 = s.value_type == "f64";
    let builder = file.new_dataset_builder();
    let ds =
        if f64 { builder.empty::<f64>() } else { builder.empty::<f32>() }.shape((t, c)).create(what).map_err(err)?;
    for start in (0..t).step_by(BLOCK) {
        let end = (start + BLOCK).min(t);
        let block = rows.stream_block(s, start, end)?;
        if block.len() != (end - start) * c {
            return Err(ExportError::Media {
                episode: rows.episode_id(),
                message: format!("stream {}: {} values for {} rows of {c} channels", s.name, block.len(), end - start),
            });
        }
        if f64 {
            let v = ArrayView2::from_shape((end - start, c), &block).map_err(|e| h5err(path, what, e))?;
            ds.write_slice(&v, s![start..end, ..]).map_err(err)?;
        } else {
            #[expect(clippy::cast_possible_truncation, reason = "the source stored float32; the widening was exact")]
            let narrow: Vec<f32> = block.iter().map(|v| *v as f32).collect();
            let v = ArrayView2::from_shape((end - start, c), &narrow).map_err(|e| h5err(path, what, e))?;
            ds.write_slice(&v, s![start..end, ..]).map_err(err)?;
        }
    }
    let loc: &hdf5::Location = &ds;
    attrs::strings(path, loc, "channel_names", &s.channel_names)?;
    attrs::string(path, loc, "kind", &s.kind)?;
    attrs::string(path, loc, "stream", &s.name)
}
