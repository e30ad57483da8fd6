//! Every read the ALOHA writer makes of an episode's media, in one place: the export's rows
//! (the reference camera's frames), the camera frame and stream sample aligned to each row,
//! and frames decoded to RGB. It reads only through `EpisodeMedia`'s methods.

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
        let rows = m.camera_alignment(reference).len();
        if rows == 0 {
            return Err(bad("the reference camera has no frames".into()));
        }
        for c in &d.cameras {
            let n = Some(m.camera_alignment(index(c.index)).len()).filter(|n| *n > 0);
            if n != Some(rows) || m.frame_count(index(c.index)) == 0 {
                return Err(bad(format!("camera {}: alignment has {n:?} entries, expected {rows}", c.name)));
            }
        }
        for s in &d.streams {
            let n = Some(m.stream_alignment(index(s.index)).len()).filter(|n| *n > 0);
            if n != Some(rows) || m.sample_count(index(s.index)) == 0 {
                return Err(bad(format!("stream {}: alignment has {n:?} entries, expected {rows}", s.name)));
            }
            let channels = m.channels(index(s.index));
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
        self.ep.media.frame_times(self.reference)
    }

    /// The camera frame shown at row `k`.
    pub fn camera_frame(&self, cam: &Camera, k: usize) -> usize {
        self.ep.media.camera_alignment(index(cam.index))[k] as usize
    }

    /// Camera frame `j` decoded to RGB (`height × width × 3`), with OpenCV's red/blue swap
    /// undone for `color_order: "bgr"` cameras, so every exported frame is in true colours.
    pub fn rgb(&self, cam: &Camera, j: usize) -> Result<Vec<u8>, ExportError> {
        let bad = |message: String| ExportError::Media { episode: self.ep.detail.episode.id, message };
        let jpeg = self
            .ep
            .media
            .frame(index(cam.index), j)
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
        let m = &self.ep.media;
        let si = index(s.index);
        let align = &m.stream_alignment(si)[start..end];
        let (Some(&lo), Some(&hi)) = (align.iter().min(), align.iter().max()) else {
            return Ok(Vec::new());
        };
        let (lo, n) = (u64::from(lo), u64::from(hi - lo) + 1);
        if lo + n > m.sample_count(si) {
            return Err(bad(format!(
                "stream {}: aligned sample {} past its {} samples",
                s.name,
                lo + n - 1,
                m.sample_count(si)
            )));
        }
        let channels: Vec<Vec<f64>> = (0..m.channels(si))
            .map(|c| m.channel(si, c, lo, n))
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
