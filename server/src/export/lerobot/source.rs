//! Every media read of the LeRobot writer, in one place: an episode seen as rows of its
//! reference camera's frames. The media layer is being reshaped (accessor methods instead of
//! public fields); this file is the only one that has to follow.

use super::super::episode::ExportEpisode;
use super::super::writer::ExportError;
use crate::domain::{Camera, Stream};

fn media_err(ep: &ExportEpisode, what: impl std::fmt::Display) -> ExportError {
    ExportError::Media { episode: ep.detail.episode.id, message: what.to_string() }
}

/// Rows of the episode: the reference camera's frame count.
pub fn rows(ep: &ExportEpisode) -> usize {
    usize::try_from(ep.detail.episode.frame_count).unwrap_or(0)
}

/// The reference camera.
pub fn reference_camera(ep: &ExportEpisode) -> Result<&Camera, ExportError> {
    let name = &ep.detail.episode.reference_camera;
    ep.detail
        .cameras
        .iter()
        .find(|c| &c.name == name)
        .ok_or_else(|| media_err(ep, format!("no reference camera {name:?}")))
}

/// The recorded capture time (ns, the file's clock) of every reference frame.
pub fn capture_times(ep: &ExportEpisode) -> Result<Vec<i64>, ExportError> {
    let cam = reference_camera(ep)?;
    let idx = usize::try_from(cam.index).unwrap_or(usize::MAX);
    let times = ep.media.frame_times(idx);
    if times.is_empty() {
        return Err(media_err(ep, "reference camera has no frame times"));
    }
    if times.len() < rows(ep) {
        return Err(media_err(ep, format!("camera {}: {} frame times for {} frames", cam.name, times.len(), rows(ep))));
    }
    Ok(times[..rows(ep)].to_vec())
}

/// The stored JPEG of `camera` aligned to each reference frame in `start..start+count`
/// (the frame Cairn's alignment picked for that row; the reference camera maps to itself).
pub fn camera_jpegs(
    ep: &ExportEpisode,
    camera: &Camera,
    start: usize,
    count: usize,
) -> Result<Vec<Vec<u8>>, ExportError> {
    let c = usize::try_from(camera.index).unwrap_or(usize::MAX);
    let align = ep.media.camera_alignment(c);
    if align.is_empty() || ep.media.frame_count(c) == 0 {
        return Err(media_err(ep, format!("camera {}: no frames in the media folder", camera.name)));
    }
    let end = (start + count).min(rows(ep));
    let wanted: Vec<usize> = (start..end)
        .map(|k| {
            align
                .get(k)
                .map(|&f| f as usize)
                .ok_or_else(|| media_err(ep, format!("camera {}: no alignment for frame {k}", camera.name)))
        })
        .collect::<Result<_, _>>()?;
    let (Some(&lo), Some(&hi)) = (wanted.iter().min(), wanted.iter().max()) else { return Ok(Vec::new()) };
    // One contiguous read covers the run; alignment is monotone, so the span is short.
    let run = ep.media.frames(c, lo, hi - lo + 1).map_err(|e| media_err(ep, format!("camera {}: {e}", camera.name)))?;
    wanted
        .iter()
        .map(|&f| {
            run.get(f - lo)
                .map(|b| b.to_vec())
                .ok_or_else(|| media_err(ep, format!("camera {}: frame {f} is missing", camera.name)))
        })
        .collect()
}

/// The samples of `stream` aligned to each reference frame: `out[d][k]` is channel d at row
/// k, exactly as stored (float32 values widened).
pub fn aligned_channels(ep: &ExportEpisode, stream: &Stream) -> Result<Vec<Vec<f64>>, ExportError> {
    let s = usize::try_from(stream.index).unwrap_or(usize::MAX);
    let (m, align) = (&ep.media, ep.media.stream_alignment(s));
    if align.is_empty() || m.sample_count(s) == 0 {
        return Err(media_err(ep, format!("stream {}: no samples in the media folder", stream.name)));
    }
    let n = rows(ep);
    if align.len() < n {
        return Err(media_err(ep, format!("stream {}: alignment covers {} of {n} frames", stream.name, align.len())));
    }
    let read = |c: usize| {
        m.channel(s, c, 0, m.sample_count(s)).map_err(|e| media_err(ep, format!("stream {}: {e}", stream.name)))
    };
    (0..m.channels(s))
        .map(|c| {
            let all = read(c)?;
            align[..n]
                .iter()
                .map(|&i| {
                    all.get(i as usize)
                        .copied()
                        .ok_or_else(|| media_err(ep, format!("stream {}: sample {i} is missing", stream.name)))
                })
                .collect()
        })
        .collect()
}

/// Decodes a stored JPEG to RGB pixels in true colours (`color_order: "bgr"` swapped back) or
/// as the bytes decode (`as_stored`).
pub fn decode_rgb(
    ep: &ExportEpisode,
    camera: &Camera,
    jpeg: &[u8],
    as_stored: bool,
) -> Result<crate::ingest::imaging::Decoded, ExportError> {
    let mut d =
        crate::ingest::imaging::decode(jpeg).map_err(|e| media_err(ep, format!("camera {}: {e}", camera.name)))?;
    if !as_stored && camera.color_order == "bgr" {
        crate::ingest::imaging::swap_rb(&mut d.rgb);
    }
    Ok(d)
}
