//! Camera features: frames fed to each camera's video encoder (episodes back to back in one
//! MP4 until it passes the size limit), or the inline JPEG column; and each camera's
//! statistics over the frames lerobot would sample.

use super::super::episode::ExportEpisode;
use super::super::writer::ExportError;
use super::episodes::VideoSpan;
use super::info::{CameraFeature, Layout};
use super::parquet::{Column, Values};
use super::stats::{self, FeatureStats};
use super::video::VideoEncoder;
use super::{LeRobotWriter, Open, VIDEO_PATH, next_file, rel_path, source};

impl LeRobotWriter {
    /// Feeds the episode's aligned frames of camera `c` to its encoder.
    pub(super) fn write_video(
        &mut self,
        ep: &ExportEpisode,
        c: usize,
        layout: &Layout,
    ) -> Result<VideoSpan, ExportError> {
        let cam = &layout.cameras[c];
        let what = format!(
            "episode {} (id {}, {}), camera {}",
            self.rows.len(),
            ep.detail.episode.id,
            ep.detail.episode.source_name,
            cam.camera
        );
        let limit = self.file_mb.1 * 1024 * 1024;
        let (chunk, file) = match self.videos[c].take() {
            Some(v) if v.fed > limit => {
                v.inner.finish(&what)?;
                next_file(v.chunk, v.file)
            }
            Some(v) => {
                self.videos[c] = Some(v);
                (0, 0)
            }
            None if self.rows.is_empty() => (0, 0),
            None => return Err(ExportError::Other(format!("{what}: the encoder of this camera is gone"))),
        };
        if cam.width % 2 != 0 || cam.height % 2 != 0 {
            // yuv420p (what lerobot's decoders expect) halves both dimensions for chroma.
            return Err(ExportError::Media {
                episode: ep.detail.episode.id,
                message: format!(
                    "camera {} is {}x{}: H.264 yuv420p video needs even dimensions (export with inline images instead)",
                    cam.camera, cam.width, cam.height
                ),
            });
        }
        if self.videos[c].is_none() {
            let rel = rel_path(VIDEO_PATH, &cam.key, chunk, file);
            let inner = VideoEncoder::start(
                &self.opts.encoder,
                &self.root.join(&rel),
                layout.fps,
                cam.color_order == "bgr",
                &what,
            )?;
            self.files.push(rel);
            self.videos[c] = Some(Open { inner, chunk, file, frames: 0, fed: 0, what: what.clone() });
        }
        let v = self.videos[c].as_mut().ok_or_else(|| ExportError::Other("no encoder".into()))?;
        v.inner.start_episode();
        v.what.clone_from(&what);
        let camera = ep.detail.cameras.iter().find(|x| x.name == cam.camera).ok_or_else(|| ExportError::Media {
            episode: ep.detail.episode.id,
            message: format!("no camera {}", cam.camera),
        })?;
        let rows = source::rows(ep);
        let fps = f64::from(layout.fps);
        let from_ts = v.frames as f64 / fps;
        for start in (0..rows).step_by(64) {
            for jpeg in source::camera_jpegs(ep, camera, start, 64)? {
                v.inner.push(&jpeg, &what)?;
                v.fed += jpeg.len() as u64;
            }
        }
        v.frames += rows;
        Ok(VideoSpan { chunk: v.chunk, file: v.file, from_ts, to_ts: v.frames as f64 / fps })
    }
}

/// Inline image column and the camera's statistics over lerobot's sampled frames.
pub(super) fn camera_column(
    ep: &ExportEpisode,
    cam: &CameraFeature,
    inline: bool,
) -> Result<(Option<Column>, FeatureStats), ExportError> {
    let camera = ep.detail.cameras.iter().find(|x| x.name == cam.camera).ok_or_else(|| ExportError::Media {
        episode: ep.detail.episode.id,
        message: format!("no camera {}", cam.camera),
    })?;
    let rows = source::rows(ep);
    let column = if inline {
        let mut v = Vec::with_capacity(rows);
        for start in (0..rows).step_by(64) {
            for jpeg in source::camera_jpegs(ep, camera, start, 64)? {
                v.push((jpeg, format!("frame-{:06}.jpg", v.len())));
            }
        }
        Some(Column::new(cam.key.clone(), Values::Image(v)))
    } else {
        None
    };
    // Statistics describe what a loader gets: true colours from a video, the stored bytes'
    // colours from an inline image.
    let samples = stats::sample_indices(rows);
    let mut channels: [Vec<f64>; 3] = Default::default();
    for &k in &samples {
        let jpeg = source::camera_jpegs(ep, camera, k, 1)?.pop().unwrap_or_default();
        let img = source::decode_rgb(ep, camera, &jpeg, inline)?;
        let stride = stats::downsample_stride(img.width, img.height);
        for y in (0..img.height).step_by(stride) {
            for x in (0..img.width).step_by(stride) {
                let p = (y * img.width + x) * 3;
                for (c, ch) in channels.iter_mut().enumerate() {
                    ch.push(f64::from(img.rgb[p + c]));
                }
            }
        }
    }
    Ok((column, FeatureStats::of_columns(&channels, samples.len() as u64, true)))
}
