//! Every read the ALOHA writer makes of an episode's media, in one place: the export's rows
//! (the reference camera's frames), the camera frame and stream sample aligned to each row,
//! and frames decoded to RGB. When the media layer's fields become private behind methods
//! (`frame`, `values_at`, `alignment`, …), this file is the only one that changes.

use crate::domain::{Camera, Stream};
use crate::export::episode::ExportEpisode;
use crate::export::writer::ExportError;
use crate::ingest::imaging;

/// The media of one exported episode, seen row by row.
pub struct Rows<'a> {
    ep: &'a ExportEpisode,
    reference: usize,
    rows: usize,
}

impl<'a> Rows<'a> {
    /// Opens the row view: finds the reference camera and checks that every alignment has
    /// one entry per reference frame.
    pub fn new(ep: &'a ExportEpisode) -> Result<Self, ExportError> {
        let d = &ep.detail;
        let bad = |message: String| ExportError::Media { episode: d.episode.id, message };
        let reference = d.cameras.iter().find(|c| c.name == d.episode.reference_camera).ok_or_else(|| {
            bad(format!("reference camera {:?} is not among its cameras", d.episode.reference_camera))
        })?;
        let reference = index(reference.index);
        let m = &ep.media;
        let rows = m.camera_align.get(reference).map_or(0, Vec::len);
        if rows == 0 {
            return Err(bad("the reference camera has no frames".into()));
        }
        for c in &d.cameras {
            let n = m.camera_align.get(index(c.index)).map(Vec::len);
            if n != Some(rows) || m.frames.get(index(c.index)).is_none() {
                return Err(bad(format!("camera {}: alignment has {n:?} entries, expected {rows}", c.name)));
            }
        }
        for s in &d.streams {
            let n = m.stream_align.get(index(s.index)).map(Vec::len);
            if n != Some(rows) || m.streams.get(index(s.index)).is_none() {
                return Err(bad(format!("stream {}: alignment has {n:?} entries, expected {rows}", s.name)));
            }
            let channels = m.streams[index(s.index)].channels();
            if channels != s.channel_names.len() {
                return Err(bad(format!(
                    "stream {}: the file has {channels} channels, the episode names {}",
                    s.name,
                    s.channel_names.len()
                )));
            }
        }
        Ok(Rows { ep, reference, rows })
    }

    /// The episode's id (for error messages).
    pub fn episode_id(&self) -> i64 {
        self.ep.detail.episode.id
    }

    /// Number of rows (reference-camera frames).
    pub fn len(&self) -> usize {
        self.rows
    }

    /// Recorded capture time of each row's reference frame, ns (the file's clock).
    pub fn times_ns(&self) -> &[i64] {
        &self.ep.media.frame_times[self.reference]
    }

    /// The camera frame shown at row `k`.
    pub fn camera_frame(&self, cam: &Camera, k: usize) -> usize {
        self.ep.media.camera_align[index(cam.index)][k] as usize
    }

    /// Camera frame `j` decoded to RGB (`height × width × 3`), with OpenCV's red/blue swap
    /// undone for `color_order: "bgr"` cameras, so every exported frame is in true colours.
    pub fn rgb(&self, cam: &Camera, j: usize) -> Result<Vec<u8>, ExportError> {
        let bad = |message: String| ExportError::Media { episode: self.ep.detail.episode.id, message };
        let jpeg = self.ep.media.frames[index(cam.index)]
            .read(j)
            .map_err(|e| bad(format!("camera {} frame {j}: {e}", cam.name)))?
            .ok_or_else(|| bad(format!("camera {} has no frame {j}", cam.name)))?;
        let mut d = imaging::decode(&jpeg).map_err(|e| bad(format!("camera {} frame {j}: {e}", cam.name)))?;
        if (d.width as i64, d.height as i64) != (cam.width, cam.height) {
            return Err(bad(format!(
                "camera {} frame {j} is {}×{}, the episode says {}×{}",
                cam.name, d.width, d.height, cam.width, cam.height
            )));
        }
        if cam.color_order == "bgr" {
            imaging::swap_rb(&mut d.rgb);
        }
        Ok(d.rgb)
    }

    /// Rows `start..end` of a stream, row-major (`(end - start) × channels`): each row's
    /// aligned sample. Reads only the sample range those rows span, so memory stays
    /// proportional to the block.
    pub fn stream_block(&self, s: &Stream, start: usize, end: usize) -> Result<Vec<f64>, ExportError> {
        let bad = |message: String| ExportError::Media { episode: self.ep.detail.episode.id, message };
        let align = &self.ep.media.stream_align[index(s.index)][start..end];
        let file = &self.ep.media.streams[index(s.index)];
        let (Some(&lo), Some(&hi)) = (align.iter().min(), align.iter().max()) else {
            return Ok(Vec::new());
        };
        let (lo, n) = (u64::from(lo), u64::from(hi - lo) + 1);
        if lo + n > file.samples() {
            return Err(bad(format!(
                "stream {}: aligned sample {} past its {} samples",
                s.name,
                lo + n - 1,
                file.samples()
            )));
        }
        let channels: Vec<Vec<f64>> = (0..file.channels())
            .map(|c| file.channel(c, lo, n))
            .collect::<Result<_, _>>()
            .map_err(|e| bad(format!("stream {}: {e}", s.name)))?;
        let mut out = Vec::with_capacity(align.len() * channels.len());
        for &i in align {
            let i = (u64::from(i) - lo) as usize;
            out.extend(channels.iter().map(|ch| ch[i]));
        }
        Ok(out)
    }
}

/// A media index from the database's `i64`.
fn index(i: i64) -> usize {
    usize::try_from(i).unwrap_or(usize::MAX)
}
