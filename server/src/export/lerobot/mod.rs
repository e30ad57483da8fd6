//! LeRobot v3.0 dataset writer (`docs/export-lerobot.md`): a directory that lerobot 0.4.4's
//! `LeRobotDataset(repo_id, root=DIR)` loads offline, unmodified.
//!
//! ```text
//! meta/info.json  meta/stats.json  meta/tasks.parquet  meta/episodes/chunk-000/file-000.parquet
//! data/chunk-000/file-000.parquet                      one row group per episode
//! videos/observation.images.<camera>/chunk-000/file-000.mp4   episodes back to back
//! ```
//! Rows are the reference camera's frames; every stream contributes the sample Cairn aligned
//! to that frame at ingest. A data or video file is closed and the next one started once it
//! passes lerobot's size limits (100 / 200 MB), with `chunks_size` files per chunk folder.
//! On an error the files written so far stay where they are: the caller removes the folder.

mod cameras;
mod episodes;
mod frames;
mod info;
mod parquet;
mod source;
mod stats;
mod video;

pub use video::EncoderConfig;

use super::episode::{ExportContext, ExportEpisode};
use super::writer::{ExportError, FormatWriter, WrittenFile};
use episodes::{Annotation, EpisodeRow};
use info::{InfoOptions, Layout};
use parquet::{Column, TableWriter};
use stats::FeatureStats;
use std::path::{Path, PathBuf};
use video::VideoEncoder;

/// Files per chunk folder (lerobot's `chunks_size`).
pub const CHUNKS_SIZE: i64 = 1000;
/// A data file is closed once it passes this size, MB (lerobot's `data_files_size_in_mb`).
pub const DATA_FILE_MB: u64 = 100;
/// A video file is closed once it passes this size, MB.
pub const VIDEO_FILE_MB: u64 = 200;
/// `data_path` template.
pub const DATA_PATH: &str = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet";
/// `video_path` template.
pub const VIDEO_PATH: &str = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4";

/// How camera frames are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Images {
    /// MP4 videos per camera (the LeRobot default).
    Video,
    /// `image` features holding the stored JPEG bytes unchanged.
    Inline,
}

/// Options of a LeRobot export.
#[derive(Clone, Debug)]
pub struct LeRobotOptions {
    /// Videos or inline images.
    pub images: Images,
    /// The video encoder and its limits.
    pub encoder: EncoderConfig,
}

/// An open file and where it is in lerobot's chunk/file numbering.
struct Open<T> {
    inner: T,
    chunk: i64,
    file: i64,
    frames: usize,
    /// Input bytes given to it (videos: the JPEGs fed; decides when a file is full, and
    /// unlike the encoder's progress it does not depend on timing).
    fed: u64,
    /// The episode and camera it was last given (named in errors).
    what: String,
}

fn next_file(chunk: i64, file: i64) -> (i64, i64) {
    if file + 1 >= CHUNKS_SIZE { (chunk + 1, 0) } else { (chunk, file + 1) }
}

fn rel_path(template: &str, key: &str, chunk: i64, file: i64) -> PathBuf {
    PathBuf::from(
        template
            .replace("{video_key}", key)
            .replace("{chunk_index:03d}", &format!("{chunk:03}"))
            .replace("{file_index:03d}", &format!("{file:03}")),
    )
}

/// Writes one LeRobot v3.0 dataset directory.
pub struct LeRobotWriter {
    root: PathBuf,
    opts: LeRobotOptions,
    layout: Option<Layout>,
    robot_type: Option<String>,
    data: Option<Open<TableWriter>>,
    videos: Vec<Option<Open<VideoEncoder>>>,
    rows: Vec<EpisodeRow>,
    tasks: Vec<String>,
    total_frames: usize,
    files: Vec<PathBuf>,
    /// Data and video file size limits, MB.
    file_mb: (u64, u64),
}

impl LeRobotWriter {
    /// A writer into `root` (created if missing; expected empty).
    pub fn new(root: &Path, opts: LeRobotOptions) -> LeRobotWriter {
        LeRobotWriter {
            root: root.to_path_buf(),
            opts,
            layout: None,
            robot_type: None,
            data: None,
            videos: Vec::new(),
            rows: Vec::new(),
            tasks: Vec::new(),
            total_frames: 0,
            files: Vec::new(),
            file_mb: (DATA_FILE_MB, VIDEO_FILE_MB),
        }
    }

    /// Other file-size limits than lerobot's 100 / 200 MB (0: every episode starts new files).
    pub fn with_file_sizes_mb(mut self, data_mb: u64, video_mb: u64) -> LeRobotWriter {
        self.file_mb = (data_mb, video_mb);
        self
    }

    fn task_index(&mut self, task: &str) -> i64 {
        let i = self.tasks.iter().position(|t| t == task).unwrap_or_else(|| {
            self.tasks.push(task.to_owned());
            self.tasks.len() - 1
        });
        i64::try_from(i).unwrap_or(i64::MAX)
    }

    /// Appends the episode's rows to the current data file, starting a new one past the limit.
    fn write_data(&mut self, columns: &[Column], rows: usize) -> Result<(i64, i64), ExportError> {
        if let Some(d) = &self.data
            && d.inner.bytes_written() as u64 > self.file_mb.0 * 1024 * 1024
            && let Some(full) = self.data.take()
        {
            full.inner.close()?;
            let (chunk, file) = next_file(full.chunk, full.file);
            self.data = Some(self.open_data(columns, chunk, file)?);
        }
        if self.data.is_none() {
            self.data = Some(self.open_data(columns, 0, 0)?);
        }
        let d = self.data.as_mut().ok_or_else(|| ExportError::Other("no data file".into()))?;
        d.inner.write(columns)?;
        d.frames += rows;
        Ok((d.chunk, d.file))
    }

    fn open_data(&mut self, columns: &[Column], chunk: i64, file: i64) -> Result<Open<TableWriter>, ExportError> {
        let rel = rel_path(DATA_PATH, "", chunk, file);
        let inner = TableWriter::create(&self.root.join(&rel), columns, Vec::new())?;
        self.files.push(rel);
        Ok(Open { inner, chunk, file, frames: 0, fed: 0, what: String::new() })
    }
}

impl FormatWriter for LeRobotWriter {
    fn episode(&mut self, ctx: &ExportContext, ep: &ExportEpisode) -> Result<(), ExportError> {
        let layout = match &self.layout {
            Some(l) => {
                l.check(ctx, ep)?;
                l.clone()
            }
            None => {
                let l = Layout::of(ctx, ep)?;
                self.videos = (0..l.cameras.len()).map(|_| None).collect();
                self.robot_type = ep.detail.episode.robot.clone();
                self.layout = Some(l.clone());
                l
            }
        };
        let rows = source::rows(ep);
        if rows == 0 {
            return Err(ExportError::Media { episode: ep.detail.episode.id, message: "has no frames".into() });
        }
        // The instruction is the task; an episode without one keeps the file's task text.
        let r = &ep.label.record;
        let task = if r.instruction.trim().is_empty() {
            ep.detail.episode.task.clone().unwrap_or_default()
        } else {
            r.instruction.clone()
        };
        let pos = frames::Position {
            episode_index: i64::try_from(self.rows.len()).unwrap_or(i64::MAX),
            first_index: i64::try_from(self.total_frames).unwrap_or(i64::MAX),
            task_index: self.task_index(&task),
        };
        let f = frames::frames(ctx, &layout, ep, &pos)?;
        let inline = self.opts.images == Images::Inline;
        let mut columns = f.head;
        let mut stats: Vec<(String, FeatureStats)> = f.stats[..layout.vectors.len()].to_vec();
        for cam in &layout.cameras {
            let (col, s) = cameras::camera_column(ep, cam, inline)?;
            columns.extend(col);
            stats.push((cam.key.clone(), s));
        }
        stats.extend(f.stats[layout.vectors.len()..].iter().cloned());
        columns.extend(f.tail);
        let data_file = self.write_data(&columns, rows)?;
        let mut videos = Vec::new();
        if !inline {
            for c in 0..layout.cameras.len() {
                videos.push((layout.cameras[c].key.clone(), self.write_video(ep, c, &layout)?));
            }
        }
        self.rows.push(EpisodeRow {
            index: pos.episode_index,
            task,
            length: i64::try_from(rows).unwrap_or(i64::MAX),
            data_file,
            from_index: pos.first_index,
            videos,
            stats,
            annotation: Annotation::of(ep),
        });
        self.total_frames += rows;
        Ok(())
    }

    fn finish(mut self: Box<Self>, ctx: &ExportContext) -> Result<Vec<WrittenFile>, ExportError> {
        let Some(layout) = self.layout.clone() else {
            return Err(ExportError::Other("a LeRobot dataset needs at least one episode".into()));
        };
        if let Some(d) = self.data.take() {
            d.inner.close()?;
        }
        for v in std::mem::take(&mut self.videos).into_iter().flatten() {
            v.inner.finish(&v.what)?;
        }
        let meta = |p: &str| (PathBuf::from(p), self.root.join(p));
        let (rel, abs) = meta("meta/tasks.parquet");
        episodes::write_tasks(&abs, &self.tasks)?;
        self.files.push(rel);
        let (rel, abs) = meta("meta/episodes/chunk-000/file-000.parquet");
        episodes::write_episodes(&abs, &self.rows)?;
        self.files.push(rel);
        let mut aggregated = Vec::new();
        for (f, (key, _)) in self.rows[0].stats.iter().enumerate() {
            let parts: Vec<FeatureStats> = self.rows.iter().map(|r| r.stats[f].1.clone()).collect();
            if let Some(s) = FeatureStats::aggregate(&parts) {
                let entries: Vec<(String, serde_json::Value)> =
                    s.entries().into_iter().map(|(k, v)| (k.to_owned(), v)).collect();
                aggregated.push((key.clone(), serde_json::Value::String(info::ordered_json(&entries))));
            }
        }
        // Nested ordered objects: splice the already-rendered JSON texts.
        let body: Vec<String> = aggregated
            .iter()
            .map(|(k, v)| {
                format!(
                    "    {}: {}",
                    serde_json::Value::String(k.clone()),
                    v.as_str().unwrap_or("{}").trim_end().replace('\n', "\n    ")
                )
            })
            .collect();
        let (rel, abs) = meta("meta/stats.json");
        write_file(&abs, format!("{{\n{}\n}}\n", body.join(",\n")).as_bytes())?;
        self.files.push(rel);
        let opts = InfoOptions {
            videos: self.opts.images == Images::Video,
            robot_type: self.robot_type.as_deref(),
            total_frames: self.total_frames,
            total_episodes: self.rows.len(),
            total_tasks: self.tasks.len(),
            file_mb: self.file_mb,
        };
        let (rel, abs) = meta("meta/info.json");
        write_file(&abs, info::info_json(&layout, ctx, &opts).as_bytes())?;
        self.files.push(rel);
        self.files.sort();
        Ok(self.files.into_iter().map(WrittenFile::from).collect())
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    let io = |source| ExportError::Io { path: path.to_path_buf(), source };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    std::fs::write(path, bytes).map_err(|source| ExportError::Io { path: path.to_path_buf(), source })
}
