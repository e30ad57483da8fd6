//! The sink that turns a parsed episode into media files in a staging folder: frame packs
//! (source JPEGs as they are, raw frames encoded once using every core), thumbnails, frame
//! times, stream files with their pyramids, alignments to the reference camera, and the
//! manifest.

use super::IngestError;
use super::imaging;
use super::manifest::{CameraManifest, MANIFEST_VERSION, Manifest, StreamManifest};
use super::source::{CameraHeader, EpisodeFacts, EpisodeSink, FrameCoding, StreamData};
use crate::media::framepack::FramePackWriter;
use crate::media::streamfile::{self, Width};
use crate::media::timing::{nearest, timing};
use crate::media::{write_i64_file, write_u32_file};
use std::path::{Path, PathBuf};

/// Frames handed to the encoder threads at once.
const BATCH: usize = 24;

/// Progress so far, reported after every batch of frames.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Progress {
    /// Frames written.
    pub frames: u64,
    /// Frames announced so far (grows as cameras begin).
    pub frames_total: u64,
    /// Bytes of frame data read from the source.
    pub bytes: u64,
}

/// One processed frame: the JPEG to store (None = keep the source bytes), its thumbnail and
/// its size.
type Processed = (Option<Vec<u8>>, Vec<u8>, (usize, usize));

struct Current {
    index: usize,
    header: CameraHeader,
    pack: FramePackWriter,
    thumbs: FramePackWriter,
    batch: Vec<Vec<u8>>,
    pending: Option<Job>,
    size: Option<(usize, usize)>,
}

/// Writes an episode into a staging folder.
pub struct Staging<'p> {
    dir: PathBuf,
    threads: usize,
    current: Option<Current>,
    cameras: Vec<(CameraManifest, Vec<i64>)>,
    streams: Vec<(StreamManifest, Vec<i64>)>,
    progress: Progress,
    on_progress: Box<dyn FnMut(Progress) + 'p>,
}

impl<'p> Staging<'p> {
    /// A sink writing into `dir` (which must exist and be empty).
    pub fn new(dir: &Path, on_progress: impl FnMut(Progress) + 'p) -> Self {
        let threads = std::thread::available_parallelism().map_or(2, |n| n.get()).clamp(1, 16);
        Staging {
            dir: dir.to_path_buf(),
            threads,
            current: None,
            cameras: Vec::new(),
            streams: Vec::new(),
            progress: Progress::default(),
            on_progress: Box::new(on_progress),
        }
    }

    /// Hands the current batch to the encoder threads and writes out the batch before it, so
    /// that reading the source (this thread) overlaps with encoding (the others).
    fn flush(&mut self) -> Result<(), IngestError> {
        let threads = self.threads;
        let Some(cur) = self.current.as_mut() else {
            return Ok(());
        };
        let previous = cur.pending.take();
        if !cur.batch.is_empty() {
            let batch = std::mem::take(&mut cur.batch);
            let (coding, bgr, raw_size) = (cur.header.coding, cur.header.bgr, cur.header.size);
            cur.pending = Some(std::thread::spawn(move || encode_batch(batch, coding, bgr, raw_size, threads)));
        }
        if let Some(job) = previous {
            self.write_batch(job)?;
        }
        Ok(())
    }

    /// Waits for every batch in flight and writes it.
    fn drain(&mut self) -> Result<(), IngestError> {
        self.flush()?;
        if let Some(job) = self.current.as_mut().and_then(|c| c.pending.take()) {
            self.write_batch(job)?;
        }
        Ok(())
    }

    fn write_batch(&mut self, job: Job) -> Result<(), IngestError> {
        let Some(cur) = self.current.as_mut() else {
            return Ok(());
        };
        let results = job.join().map_err(|_| IngestError::Io("an encoder thread panicked".into()))?;
        let name = cur.header.name.clone();
        for (data, r) in results {
            let k = cur.pack.len();
            let (encoded, thumb, size) =
                r.map_err(|e| IngestError::invalid(format!("camera {name} frame {k}: {e}")))?;
            match cur.size {
                None => cur.size = Some(size),
                Some(s) if s != size => {
                    return Err(IngestError::invalid(format!(
                        "camera {name} frame {k} is {}×{} but frame 0 is {}×{}",
                        size.0, size.1, s.0, s.1
                    )));
                }
                Some(_) => {}
            }
            cur.pack.push(encoded.as_deref().unwrap_or(&data))?;
            cur.thumbs.push(&thumb)?;
            self.progress.frames += 1;
            self.progress.bytes += data.len() as u64;
        }
        (self.on_progress)(self.progress);
        Ok(())
    }

    /// Completes the staging folder: alignments and the manifest. Returns the manifest.
    pub fn finish(mut self, facts: EpisodeFacts) -> Result<Manifest, IngestError> {
        if self.current.is_some() {
            return Err(IngestError::Io("a camera was left open".into()));
        }
        let reference = self
            .cameras
            .iter()
            .position(|(c, _)| c.name == facts.reference_camera)
            .ok_or_else(|| IngestError::invalid("the episode has no camera"))?;
        let ref_ts = self.cameras[reference].1.clone();
        for (i, (_, ts)) in self.cameras.iter().enumerate() {
            write_u32_file(&self.dir.join(format!("cam{i}.align")), &nearest(&ref_ts, ts))?;
        }
        for (i, (_, ts)) in self.streams.iter().enumerate() {
            write_u32_file(&self.dir.join(format!("stream{i}.align")), &nearest(&ref_ts, ts))?;
        }
        let firsts = self.cameras.iter().map(|c| &c.1).chain(self.streams.iter().map(|s| &s.1));
        let (mut start, mut end) = (i64::MAX, i64::MIN);
        for ts in firsts {
            if let (Some(a), Some(b)) = (ts.first(), ts.last()) {
                start = start.min(*a);
                end = end.max(*b);
            }
        }
        let manifest = Manifest {
            version: MANIFEST_VERSION,
            format: facts.format,
            task: facts.task,
            robot: facts.robot,
            operator: facts.operator,
            attrs: facts.attrs,
            start_ns: start,
            duration_ns: end - start,
            reference_camera: reference,
            cameras: std::mem::take(&mut self.cameras).into_iter().map(|c| c.0).collect(),
            streams: std::mem::take(&mut self.streams).into_iter().map(|s| s.0).collect(),
        };
        let json = serde_json::to_vec_pretty(&manifest).map_err(|e| IngestError::Io(e.to_string()))?;
        std::fs::write(self.dir.join("manifest.json"), json)?;
        // One sync for the whole folder, not one per file written (see `sync_folder`).
        crate::media::sync_folder(&self.dir)?;
        Ok(manifest)
    }
}

/// A batch being encoded: each frame's source bytes with its result, in order.
type Job = std::thread::JoinHandle<Vec<(Vec<u8>, Result<Processed, String>)>>;

/// Encodes a batch on `threads` threads (each takes a contiguous slice, so order is kept).
fn encode_batch(
    batch: Vec<Vec<u8>>,
    coding: FrameCoding,
    bgr: bool,
    raw_size: Option<(usize, usize)>,
    threads: usize,
) -> Vec<(Vec<u8>, Result<Processed, String>)> {
    let per = batch.len().div_ceil(threads).max(1);
    let results: Vec<Result<Processed, String>> = std::thread::scope(|s| {
        let handles: Vec<_> = batch
            .chunks(per)
            .map(|chunk| {
                s.spawn(move || chunk.iter().map(|d| process_frame(d, coding, bgr, raw_size)).collect::<Vec<_>>())
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|_| vec![Err("encoder thread panicked".into())]))
            .collect()
    });
    batch.into_iter().zip(results).collect()
}

/// One frame: the JPEG to store (None = keep the source bytes), its thumbnail, its size.
fn process_frame(
    data: &[u8],
    coding: FrameCoding,
    bgr: bool,
    raw_size: Option<(usize, usize)>,
) -> Result<Processed, String> {
    match coding {
        FrameCoding::Raw => {
            let (w, h) = raw_size.ok_or("raw frames without a size")?;
            if data.len() != w * h * 3 {
                return Err(format!("has {} bytes, expected {w}×{h}×3", data.len()));
            }
            let jpeg = imaging::encode_rgb(data, w, h, imaging::FRAME_QUALITY)?;
            Ok((Some(jpeg), imaging::thumbnail(data, w, h)?, (w, h)))
        }
        FrameCoding::Jpeg => {
            // The thumbnail is all that is made of a source JPEG: a reduced-scale decode
            // serves it, and the frame's size comes from its header.
            let (mut d, (width, height)) = imaging::decode_for_thumbnail(data)?;
            if bgr {
                imaging::swap_rb(&mut d.rgb);
            }
            let (tw, th) = imaging::thumb_size(width, height);
            Ok((None, imaging::thumbnail_sized(&d.rgb, d.width, d.height, tw, th)?, (width, height)))
        }
    }
}

impl EpisodeSink for Staging<'_> {
    fn begin_camera(&mut self, header: CameraHeader) -> Result<(), IngestError> {
        if self.current.is_some() {
            return Err(IngestError::Io("begin_camera while a camera is open".into()));
        }
        if self.cameras.iter().any(|(c, _)| c.name == header.name) {
            return Err(IngestError::invalid(format!("camera {:?} appears twice", header.name)));
        }
        let index = self.cameras.len();
        self.progress.frames_total += header.timestamps.len() as u64;
        let pack = FramePackWriter::create(&self.dir, &format!("cam{index}"))?;
        let thumbs = FramePackWriter::create(&self.dir, &format!("cam{index}.thumb"))?;
        self.current =
            Some(Current { index, size: None, header, pack, thumbs, batch: Vec::with_capacity(BATCH), pending: None });
        Ok(())
    }

    fn frame(&mut self, data: Vec<u8>) -> Result<(), IngestError> {
        let cur = self.current.as_mut().ok_or_else(|| IngestError::Io("frame outside a camera".into()))?;
        cur.batch.push(data);
        if cur.batch.len() >= BATCH {
            self.flush()?;
        }
        Ok(())
    }

    fn end_camera(&mut self) -> Result<(), IngestError> {
        self.drain()?;
        let cur = self.current.take().ok_or_else(|| IngestError::Io("end_camera without a camera".into()))?;
        let n = cur.pack.len();
        if n != cur.header.timestamps.len() {
            return Err(IngestError::invalid(format!(
                "camera {} delivered {n} frames for {} timestamps",
                cur.header.name,
                cur.header.timestamps.len()
            )));
        }
        cur.pack.finish()?;
        cur.thumbs.finish()?;
        write_i64_file(&self.dir.join(format!("cam{}.ts", cur.index)), &cur.header.timestamps)?;
        let (width, height) = cur.size.unwrap_or((0, 0));
        let manifest = CameraManifest {
            name: cur.header.name,
            frame_count: n as u64,
            width: u32::try_from(width).unwrap_or(0),
            height: u32::try_from(height).unwrap_or(0),
            source: match cur.header.coding {
                FrameCoding::Raw => "raw".into(),
                FrameCoding::Jpeg => "jpeg".into(),
            },
            color_order: if cur.header.bgr { "bgr".into() } else { "rgb".into() },
            timing: timing(&cur.header.timestamps),
        };
        self.cameras.push((manifest, cur.header.timestamps));
        Ok(())
    }

    fn stream(&mut self, s: StreamData) -> Result<(), IngestError> {
        if self.streams.iter().any(|(m, _)| m.name == s.name) {
            return Err(IngestError::invalid(format!("stream {:?} appears twice", s.name)));
        }
        if s.channel_names.len() != s.values.len() || s.values.iter().any(|c| c.len() != s.timestamps.len()) {
            return Err(IngestError::invalid(format!("stream {}: channels and samples do not line up", s.name)));
        }
        let index = self.streams.len();
        let width = if s.f64 { Width::F64 } else { Width::F32 };
        streamfile::write(&self.dir.join(format!("stream{index}.bin")), width, &s.timestamps, &s.values)?;
        let manifest = StreamManifest {
            name: s.name,
            kind: s.kind,
            channel_names: s.channel_names,
            sample_count: s.timestamps.len() as u64,
            value_type: if s.f64 { "f64".into() } else { "f32".into() },
            lower: s.lower,
            upper: s.upper,
            timing: timing(&s.timestamps),
        };
        self.streams.push((manifest, s.timestamps));
        Ok(())
    }
}
