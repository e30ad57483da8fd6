//! Reading an episode's media for the checks (`domain::checks` and its neighbours): frame
//! times and bytes (drops, frozen frames), each frame's thumbnail decoded to grayscale
//! (the reduced-scale decode that brightness, blur and motion energy are measured on), and
//! the streams' samples (joint limits, force/torque, grippers, the joint path that clock
//! offsets and the batch comparison read). Blocking: run it off the async runtime.

use crate::domain::check_clock::{self, JointPath};
use crate::domain::check_frames;
use crate::domain::check_gripper::{self, Channel};
use crate::domain::check_outliers::EpisodeMetrics;
use crate::domain::check_signals::Samples;
use crate::domain::checks::{self, CheckThresholds, Flag, FrameStats, ToFrame};
use crate::domain::robot_limits::{self, RobotLimits};
use crate::media::EpisodeMedia;
use std::io;

/// What checking one episode found and measured.
#[derive(Clone, Debug, PartialEq)]
pub struct Checked {
    /// The findings, by frame.
    pub flags: Vec<Flag>,
    /// What the batch comparison reads.
    pub metrics: EpisodeMetrics,
}

/// Frames read per pack read.
const RUN: usize = 64;

/// Every per-episode check on one episode's media, with no joint limits configured by the
/// project (the file's own are read).
pub fn run(media: &EpisodeMedia, t: &CheckThresholds) -> io::Result<Checked> {
    run_with(media, t, &[])
}

/// Every per-episode check on one episode's media; `robots` are the project's configured
/// joint limits (`domain::robot_limits`), read for joint streams whose file carries none.
pub fn run_with(media: &EpisodeMedia, t: &CheckThresholds, robots: &[RobotLimits]) -> io::Result<Checked> {
    let e = media.detail().clone();
    let configured = robot_limits::for_robot(robots, e.episode.robot.as_deref());
    let reference: Vec<i64> = e
        .cameras
        .iter()
        .position(|c| c.name == e.episode.reference_camera)
        .map(|c| media.frame_times(c).to_vec())
        .unwrap_or_default();
    let last_frame = (reference.len() as i64 - 1).max(0);
    let mut out = Vec::new();

    let mut samples: Vec<StreamSamples> = Vec::with_capacity(e.streams.len());
    for (s, stream) in e.streams.iter().enumerate() {
        let wanted = ["joint_position", "wrench", "gripper", "action"].iter().any(|k| stream.kind.starts_with(k));
        samples.push(if wanted { Some(read_stream(media, s)?) } else { None });
    }
    let joints = e.streams.iter().position(|s| s.kind.starts_with("joint_position"));
    let path = joints.and_then(|s| samples[s].as_ref()).map(|(t, v)| JointPath::of(t, v)).unwrap_or_default();

    for (c, cam) in e.cameras.iter().enumerate() {
        let times = media.frame_times(c);
        let ref_of: Vec<i64> = times.iter().map(|&x| reference.frame_at(x)).collect();
        out.extend(checks::dropped_frames(&cam.name, times, &reference, t));
        let stats = frame_stats(media, c)?;
        let black = checks::black_flags(&cam.name, &stats, &ref_of, t);
        let frozen = checks::frozen_frames(&cam.name, &same_as_previous(media, c)?, &ref_of, t);
        // A black run is reported once, as black, not again as identical frames.
        out.extend(
            frozen
                .into_iter()
                .filter(|f| !black.iter().any(|b| b.start_frame <= f.start_frame && f.end_frame <= b.end_frame)),
        );
        out.extend(black);
        out.extend(checks::blur_flags(&cam.name, &stats, &ref_of, t));
        if let Some(s) = joints {
            // The jump into or out of a black frame is no motion of the robot's.
            let dark = |j: usize| check_frames::is_black(&stats[j], t);
            let motion: Vec<f64> = (0..stats.len())
                .map(|j| if dark(j) || (j > 0 && dark(j - 1)) { f64::NAN } else { stats[j].motion })
                .collect();
            if let Some(o) = check_clock::estimate_offset(times, &motion, &path, t.clock_max_lag_ms) {
                out.extend(check_clock::clock_flag(&cam.name, &e.streams[s].name, &o, last_frame, t));
            }
        }
    }

    for (s, stream) in e.streams.iter().enumerate() {
        let Some((times, values)) = &samples[s] else { continue };
        let view = Samples { name: &stream.name, channels: &stream.channel_names, times, values };
        if stream.kind.starts_with("joint_position") {
            // The file's limits win: they are the recorded robot's own.
            if let (Some(lo), Some(hi)) = (&stream.lower, &stream.upper) {
                out.extend(checks::joint_limit_flags(&view, lo, hi, &reference, t));
            } else if let Some((r, (lo, hi))) =
                configured.and_then(|r| r.for_channels(&stream.channel_names).map(|l| (r, l)))
            {
                out.extend(checks::joint_limit_flags(&view, &lo, &hi, &reference, t).into_iter().map(|mut f| {
                    f.detail.push_str(&format!(" (limits the project configures for robot {:?})", r.robot));
                    f
                }));
            }
        }
        if stream.kind == "wrench" {
            out.extend(checks::ft_flags(&view, &reference, t));
        }
    }
    out.extend(gripper_flags(&e.streams, &samples, &reference, t));

    let duration_s = match (reference.first(), reference.last()) {
        (Some(a), Some(b)) => (b - a) as f64 / 1e9,
        _ => e.episode.duration_ns as f64 / 1e9,
    };
    out.sort_by_key(|f| (f.start_frame, f.end_frame));
    Ok(Checked { flags: out, metrics: EpisodeMetrics::measure(duration_s, &path, t) })
}

/// A stream's times and per-sample values, when a check reads it.
type StreamSamples = Option<(Vec<i64>, Vec<Vec<f64>>)>;

fn gripper_flags(
    streams: &[crate::domain::Stream],
    samples: &[StreamSamples],
    reference: &[i64],
    t: &CheckThresholds,
) -> Vec<Flag> {
    let described: Vec<(&str, &str, &[String])> =
        streams.iter().map(|s| (s.kind.as_str(), s.name.as_str(), s.channel_names.as_slice())).collect();
    let (measured, commanded, pairs) = check_gripper::gripper_channels(&described);
    let column = |(s, c): (usize, usize)| -> Option<(&[i64], Vec<f64>)> {
        let (times, values) = samples.get(s)?.as_ref()?;
        Some((times.as_slice(), values.iter().map(|r| r.get(c).copied().unwrap_or(f64::NAN)).collect()))
    };
    let mut out = Vec::new();
    for &(m, c) in &pairs {
        let (Some((mt, mv)), Some((ct, cv))) = (column(m), column(c)) else { continue };
        let measured =
            Channel { stream: &streams[m.0].name, channel: &streams[m.0].channel_names[m.1], times: mt, values: &mv };
        let commanded =
            Channel { stream: &streams[c.0].name, channel: &streams[c.0].channel_names[c.1], times: ct, values: &cv };
        out.extend(check_gripper::mismatch_flags(&commanded, &measured, reference, t));
    }
    for &(s, c) in measured.iter().chain(&commanded) {
        let Some((times, values)) = column((s, c)) else { continue };
        let ch = Channel { stream: &streams[s].name, channel: &streams[s].channel_names[c], times, values: &values };
        out.extend(check_gripper::chatter_flags(&ch, reference, t));
    }
    out
}

fn read_stream(media: &EpisodeMedia, s: usize) -> io::Result<(Vec<i64>, Vec<Vec<f64>>)> {
    let n = media.sample_count(s);
    let times = media.sample_times(s, 0, n)?;
    let columns: Vec<Vec<f64>> =
        (0..media.channels(s)).map(|c| media.channel(s, c, 0, n)).collect::<io::Result<_>>()?;
    let values =
        (0..times.len()).map(|i| columns.iter().map(|col| col.get(i).copied().unwrap_or(f64::NAN)).collect()).collect();
    Ok((times, values))
}

/// Per camera frame, whether it is byte-identical to the one before.
fn same_as_previous(media: &EpisodeMedia, c: usize) -> io::Result<Vec<bool>> {
    let n = media.frame_count(c);
    let mut out = Vec::with_capacity(n);
    let mut last: Option<bytes::Bytes> = None;
    let mut start = 0;
    while start < n {
        for f in media.frames(c, start, RUN.min(n - start))? {
            out.push(last.as_ref().is_some_and(|l| *l == f));
            last = Some(f);
        }
        start += RUN;
    }
    Ok(out)
}

/// Per camera frame, the statistics of its thumbnail in grayscale (an unreadable thumbnail
/// reads as NaN, which no check flags).
fn frame_stats(media: &EpisodeMedia, c: usize) -> io::Result<Vec<FrameStats>> {
    let n = media.frame_count(c);
    let mut out = Vec::with_capacity(n);
    let mut prev: Option<Vec<u8>> = None;
    let mut start = 0;
    while start < n {
        for jpeg in media.thumbnails(c, start, RUN.min(n - start), 1)? {
            match gray(&jpeg) {
                Some((px, w, h)) => {
                    out.push(checks::frame_stats(&px, w, h, prev.as_deref()));
                    prev = Some(px);
                }
                None => {
                    out.push(FrameStats { mean: f64::NAN, std: f64::NAN, sharpness: f64::NAN, motion: f64::NAN });
                    prev = None;
                }
            }
        }
        start += RUN;
    }
    Ok(out)
}

/// The width the frame checks measure at, at least: thumbnails (160 px wide) decode at half
/// scale, smaller ones at full scale.
pub const MEASURE_WIDTH: u16 = 80;

/// A JPEG decoded to luma (BT.601 weights): pixels, width, height. Decoded at reduced scale by
/// the decoder's DCT scaling: the smallest of 1/2, 1/4, 1/8 that keeps [`MEASURE_WIDTH`] (the
/// inverse DCT of 4×4 instead of 8×8 per block for a thumbnail, a quarter of the pixels to
/// upsample, convert and measure). The decoder's untransformed output (which would hand over
/// the Y plane without the conversion to RGB) is not used: it overruns its buffer, and panics,
/// when a component's rows are padded past the image width.
fn gray(jpeg: &[u8]) -> Option<(Vec<u8>, usize, usize)> {
    let mut d = jpeg_decoder::Decoder::new(jpeg);
    d.read_info().ok()?;
    let info = d.info()?;
    if usize::from(info.width) * usize::from(info.height) > 4 * 1024 * 1024 {
        return None;
    }
    let want_h = (u32::from(MEASURE_WIDTH) * u32::from(info.height) / u32::from(info.width.max(1))).max(1);
    let (w, h) = d.scale(MEASURE_WIDTH, u16::try_from(want_h).unwrap_or(u16::MAX)).ok()?;
    let (w, h) = (usize::from(w), usize::from(h));
    let px = d.decode().ok()?;
    let luma: Vec<u8> = match info.pixel_format {
        jpeg_decoder::PixelFormat::L8 => px,
        jpeg_decoder::PixelFormat::RGB24 => px
            .chunks_exact(3)
            .map(|p| ((77 * u32::from(p[0]) + 150 * u32::from(p[1]) + 29 * u32::from(p[2])) >> 8) as u8)
            .collect(),
        _ => return None,
    };
    (luma.len() == w * h).then_some((luma, w, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 160×120 thumbnail as ingest writes it (a dark left half and a light right half, in colour)
    /// decodes at half scale to 80×60 with its two halves' luma; a 64 px one at full scale.
    #[test]
    fn thumbnails_decode_at_half_scale_to_their_luma() {
        let (w, h) = (160, 120);
        let (dark, light) = ([40u8, 70, 40], [230u8, 190, 210]);
        let luma = |p: [u8; 3]| 0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]);
        let rgb: Vec<u8> = (0..w * h).flat_map(|i| if i % w < w / 2 { dark } else { light }).collect();
        let jpeg = crate::ingest::imaging::encode_rgb(&rgb, w, h, 90).expect("encode");
        let (px, gw, gh) = gray(&jpeg).expect("decoded");
        assert_eq!((gw, gh), (80, 60));
        let at = |x: usize, y: usize| f64::from(px[y * gw + x]);
        assert!((at(10, 30) - luma(dark)).abs() < 3.0, "{} against {}", at(10, 30), luma(dark));
        assert!((at(70, 30) - luma(light)).abs() < 3.0, "{} against {}", at(70, 30), luma(light));
        let small = crate::ingest::imaging::encode_rgb(&rgb[..64 * 48 * 3], 64, 48, 90).expect("encode");
        assert_eq!(gray(&small).map(|g| (g.1, g.2)), Some((64, 48)), "under 80 px: full scale");
    }
}
