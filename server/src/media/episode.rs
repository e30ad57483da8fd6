//! One episode's media, opened: the surface every reader goes through (the API's frame and
//! stream routes, the exporters). An object store can implement the same methods.
//!
//! Indices: a camera's **own frame** `j` numbers that camera's frames; a **reference frame**
//! `k` numbers the reference camera's frames, the unit annotators mark. The alignment maps each
//! reference frame to every camera's and every stream's nearest frame or sample (computed at
//! ingest). Times passed in and returned by the plain accessors are on the **file's clock**
//! (ns, as recorded); the views ([`FrameValues`], [`Alignment`], [`StreamWindow`]) are in
//! **episode time** (ns since the episode's `start_ns`).
//!
//! **Applied clock offsets** (a lead's choice, `EpisodeDetail`'s `clock_offset_ns` per camera
//! and stream: how late its stamps are) are applied here, once, when the media are opened, so
//! every reader (the frame and stream routes, the annotate page, the exporters) sees the same
//! corrected alignment. The reference camera's frame times stay as recorded (they are the
//! timeline annotators mark); every other camera and stream is placed on it shifted by its
//! offset minus the reference camera's ([`EpisodeMedia::shift_ns`]), which is the same alignment
//! as shifting every series by its own offset. A series whose shift is 0 keeps the alignment
//! computed at ingest; the others are realigned from their stamps.

use super::Source;
use super::framepack::FramePack;
use super::streamfile::{StreamFile, Window};
use super::timing::nearest;
use super::views::{Alignment, Columns, FrameValues, SampleAt, StreamWindow};
use crate::domain::EpisodeDetail;
use bytes::Bytes;
use std::io;
use std::path::Path;
use std::sync::Arc;

/// Opened media of one episode: file handles and indexes (not frame data), so hot paths do no
/// `open` or index parsing.
#[derive(Debug)]
pub struct EpisodeMedia {
    detail: Arc<EpisodeDetail>,
    reference: Option<usize>,
    frames: Vec<FramePack>,
    thumbs: Vec<FramePack>,
    camera_align: Vec<Vec<u32>>,
    frame_times: Vec<Vec<i64>>,
    streams: Vec<StreamFile>,
    stream_align: Vec<Vec<u32>>,
    /// Per stream, ns to subtract from its stamps to place them on the reference timeline.
    stream_shift: Vec<i64>,
}

fn out_of_range(what: &str, index: usize, len: usize) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, format!("{what} {index} is out of range (there are {len})"))
}

impl EpisodeMedia {
    /// Opens the media folder `dir` of `detail` (its cameras and streams, in index order).
    pub fn open(dir: &Path, detail: Arc<EpisodeDetail>) -> io::Result<EpisodeMedia> {
        Self::open_in(&Source::Folder(dir), detail)
    }

    /// Opens the media of `detail` from `src`, a folder or the episode's key in the bucket.
    pub fn open_in(src: &Source<'_>, detail: Arc<EpisodeDetail>) -> io::Result<EpisodeMedia> {
        let reference = detail.cameras.iter().position(|c| c.name == detail.episode.reference_camera);
        let mut m = EpisodeMedia {
            detail,
            reference,
            frames: Vec::new(),
            thumbs: Vec::new(),
            camera_align: Vec::new(),
            frame_times: Vec::new(),
            streams: Vec::new(),
            stream_align: Vec::new(),
            stream_shift: Vec::new(),
        };
        for i in 0..m.detail.cameras.len() {
            m.frames.push(FramePack::open_in(src, &format!("cam{i}"))?);
            m.thumbs.push(FramePack::open_in(src, &format!("cam{i}.thumb"))?);
            m.frame_times.push(src.read_i64s(&format!("cam{i}.ts"))?);
        }
        let reference_times = m.reference.map(|r| m.frame_times[r].clone()).unwrap_or_default();
        for i in 0..m.detail.cameras.len() {
            let shift = m.shift_ns(m.detail.cameras[i].clock_offset_ns);
            let stored = src.read_u32s(&format!("cam{i}.align"))?;
            m.camera_align.push(realign(stored, &reference_times, &m.frame_times[i], shift));
        }
        for i in 0..m.detail.streams.len() {
            let stream = StreamFile::open_in(src, &format!("stream{i}.bin"))?;
            let shift = m.shift_ns(m.detail.streams[i].clock_offset_ns);
            let stored = src.read_u32s(&format!("stream{i}.align"))?;
            let align = if shift == 0 {
                stored
            } else {
                realign(stored, &reference_times, &stream.timestamps(0, stream.samples())?, shift)
            };
            m.streams.push(stream);
            m.stream_align.push(align);
            m.stream_shift.push(shift);
        }
        Ok(m)
    }

    /// What a series with applied offset `offset_ns` is shifted by on the reference timeline:
    /// its offset minus the reference camera's (ns to subtract from its stamps).
    pub fn shift_ns(&self, offset_ns: i64) -> i64 {
        let reference = self.reference.map_or(0, |r| self.detail.cameras[r].clock_offset_ns);
        offset_ns.saturating_sub(reference)
    }

    /// Stream `s`'s shift on the reference timeline, ns (0 for no such stream).
    pub fn stream_shift_ns(&self, s: usize) -> i64 {
        self.stream_shift.get(s).copied().unwrap_or(0)
    }

    /// The episode these media belong to.
    pub fn detail(&self) -> &Arc<EpisodeDetail> {
        &self.detail
    }

    /// The episode's `start_ns` (file clock): episode time 0.
    pub fn start_ns(&self) -> i64 {
        self.detail.episode.start_ns
    }

    /// Frames of camera `c`.
    pub fn frame_count(&self, c: usize) -> usize {
        self.frames.get(c).map_or(0, FramePack::len)
    }

    /// The JPEG of camera `c`'s own frame `j`, or `None` past its end (or for no such camera).
    pub fn frame(&self, c: usize, j: usize) -> io::Result<Option<Bytes>> {
        self.frames.get(c).map_or(Ok(None), |p| p.read(j))
    }

    /// Camera `c`'s frames `start..start+count`, clipped to the camera, with one read.
    pub fn frames(&self, c: usize, start: usize, count: usize) -> io::Result<Vec<Bytes>> {
        self.frames.get(c).map_or(Ok(Vec::new()), |p| p.read_range(start, count))
    }

    /// Camera `c`'s thumbnails of frames `start`, `start + step`, … (`count` of them, fewer at
    /// the end of the camera); `step` 1 is one contiguous read.
    pub fn thumbnails(&self, c: usize, start: usize, count: usize, step: usize) -> io::Result<Vec<Bytes>> {
        let Some(pack) = self.thumbs.get(c) else { return Ok(Vec::new()) };
        if step <= 1 {
            return pack.read_range(start, count);
        }
        (0..count)
            .map(|i| start.saturating_add(i.saturating_mul(step)))
            .take_while(|k| *k < pack.len())
            .map(|k| pack.read(k).map(Option::unwrap_or_default))
            .collect()
    }

    /// Times of camera `c`'s frames, file clock ns (empty for no such camera).
    pub fn frame_times(&self, c: usize) -> &[i64] {
        self.frame_times.get(c).map_or(&[], Vec::as_slice)
    }

    /// Reference frame → camera `c`'s nearest own frame, for every reference frame.
    pub fn camera_alignment(&self, c: usize) -> &[u32] {
        self.camera_align.get(c).map_or(&[], Vec::as_slice)
    }

    /// Camera `c`'s own frame nearest to reference frame `k`.
    pub fn camera_frame_at(&self, c: usize, k: usize) -> Option<u32> {
        self.camera_alignment(c).get(k).copied()
    }

    /// Reference frame → stream `s`'s nearest sample, for every reference frame.
    pub fn stream_alignment(&self, s: usize) -> &[u32] {
        self.stream_align.get(s).map_or(&[], Vec::as_slice)
    }

    /// Stream `s`'s sample nearest to reference frame `k`.
    pub fn stream_sample_at(&self, s: usize, k: usize) -> Option<u32> {
        self.stream_alignment(s).get(k).copied()
    }

    fn stream(&self, s: usize) -> io::Result<&StreamFile> {
        self.streams.get(s).ok_or_else(|| out_of_range("stream", s, self.streams.len()))
    }

    /// Channels of stream `s` (0 for no such stream).
    pub fn channels(&self, s: usize) -> usize {
        self.streams.get(s).map_or(0, StreamFile::channels)
    }

    /// Samples of stream `s`.
    pub fn sample_count(&self, s: usize) -> u64 {
        self.streams.get(s).map_or(0, StreamFile::samples)
    }

    /// Times of stream `s`'s samples `start..start+n`, file clock ns.
    pub fn sample_times(&self, s: usize, start: u64, n: u64) -> io::Result<Vec<i64>> {
        self.stream(s)?.timestamps(start, n)
    }

    /// Every channel of stream `s` at sample `i`.
    pub fn sample_values(&self, s: usize, i: u64) -> io::Result<Vec<f64>> {
        self.stream(s)?.values_at(i)
    }

    /// Channel `ch` of stream `s`, samples `start..start+n` (bulk reads for exporters).
    pub fn channel(&self, s: usize, ch: usize, start: u64, n: u64) -> io::Result<Vec<f64>> {
        self.stream(s)?.channel(ch, start, n)
    }

    /// Every camera's frame and every stream's sample (with its values) at reference frame `k`.
    pub fn values_at(&self, k: usize) -> io::Result<FrameValues> {
        let frames = self.reference.map_or(0, |r| self.frame_times[r].len());
        let reference = self.reference.filter(|_| k < frames).ok_or_else(|| out_of_range("frame", k, frames))?;
        let t0 = self.start_ns();
        let mut streams = std::collections::BTreeMap::new();
        for (i, s) in self.detail.streams.iter().enumerate() {
            let si = self.stream_sample_at(i, k).ok_or_else(|| out_of_range("frame", k, self.stream_align[i].len()))?;
            let t = self.streams[i].timestamps(u64::from(si), 1)?[0] - self.stream_shift[i];
            streams.insert(
                s.name.clone(),
                SampleAt {
                    sample_index: si,
                    t_ns: t - t0,
                    channel_names: s.channel_names.clone(),
                    values: self.streams[i].values_at(u64::from(si))?,
                },
            );
        }
        let cameras = self
            .detail
            .cameras
            .iter()
            .enumerate()
            .map(|(i, c)| Ok((c.name.clone(), self.camera_frame_at(i, k).ok_or_else(|| out_of_range("frame", k, 0))?)))
            .collect::<io::Result<_>>()?;
        Ok(FrameValues { frame: k as u64, t_ns: self.frame_times[reference][k] - t0, cameras, streams })
    }

    /// The whole episode's timeline: reference-frame times and every alignment.
    pub fn alignment(&self) -> Alignment {
        let t0 = self.start_ns();
        let d = &self.detail;
        Alignment {
            reference_camera: d.episode.reference_camera.clone(),
            frame_t_ns: self
                .reference
                .map(|r| self.frame_times[r].iter().map(|t| t - t0).collect())
                .unwrap_or_default(),
            cameras: d
                .cameras
                .iter()
                .enumerate()
                .map(|(i, c)| (c.name.clone(), self.camera_align[i].clone()))
                .collect(),
            streams: d
                .streams
                .iter()
                .enumerate()
                .map(|(i, s)| (s.name.clone(), self.stream_align[i].clone()))
                .collect(),
        }
    }

    /// Stream `s`'s samples with `start <= t <= end` (reference-camera clock ns: the file's
    /// clock, with the stream's applied offset taken off): all of them when there are at most
    /// `max_points`, else at most `max_points` min/max buckets.
    pub fn stream_window(&self, s: usize, start: i64, end: i64, max_points: u64) -> io::Result<StreamWindow> {
        let shift = self.stream_shift_ns(s);
        let w = self.stream(s)?.window(start.saturating_add(shift), end.saturating_add(shift), max_points)?;
        let meta = &self.detail.streams[s];
        let (channel_names, f32) = (meta.channel_names.clone(), meta.value_type == "f32");
        let t0 = self.start_ns().saturating_add(shift);
        let rel = |t: Vec<i64>| t.into_iter().map(|x| x - t0).collect();
        Ok(match w {
            Window::Exact { first_index, t, values } => StreamWindow {
                stream: meta.name.clone(),
                channel_names,
                mode: "exact",
                t_ns: rel(t),
                first_index: Some(first_index),
                values: Some(Columns::of(values, f32)),
                bucket_samples: None,
                min: None,
                max: None,
            },
            Window::MinMax { bucket_samples, t, min, max } => StreamWindow {
                stream: meta.name.clone(),
                channel_names,
                mode: "minmax",
                t_ns: rel(t),
                first_index: None,
                values: None,
                bucket_samples: Some(bucket_samples),
                min: Some(Columns::of(min, f32)),
                max: Some(Columns::of(max, f32)),
            },
        })
    }
}

/// The alignment of a series with stamps `times` shifted by `shift` ns onto the reference
/// frames `reference`: the one stored at ingest when the shift is 0 (or nothing is there to
/// align), else each reference frame's nearest shifted stamp.
fn realign(stored: Vec<u32>, reference: &[i64], times: &[i64], shift: i64) -> Vec<u32> {
    if shift == 0 || times.is_empty() || reference.is_empty() {
        return stored;
    }
    let shifted: Vec<i64> = times.iter().map(|t| t.saturating_sub(shift)).collect();
    nearest(reference, &shifted)
}

#[cfg(test)]
#[path = "episode_tests.rs"]
pub(crate) mod tests;
