//! ALOHA / ACT / Mobile ALOHA episodes: one HDF5 file per episode, an implicit timeline of
//! row × DT, images raw or as zero-padded JPEG rows. See `docs/formats.md` for the traps:
//! float32 on disk, alphabetical camera order vs `compress_len`, OpenCV's red/blue swap.

use super::IngestError;
use super::frames::send_camera;
use super::h5::{self, dataset, has_dataset, has_group, read_matrix};
use super::source::{EpisodeFacts, EpisodeSink, EpisodeSource, Input, ReadOptions, StreamData};

/// The ALOHA reader.
pub struct Aloha;

const JOINTS: [&str; 7] = ["waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate", "gripper"];

/// Channel names for ALOHA's 14-column layout (left arm then right arm), else `j0…`.
fn joint_names(cols: usize) -> Vec<String> {
    if cols == 14 {
        ["left", "right"].iter().flat_map(|arm| JOINTS.iter().map(move |j| format!("{arm}_{j}"))).collect()
    } else {
        (0..cols).map(|i| format!("j{i}")).collect()
    }
}

impl EpisodeSource for Aloha {
    fn format(&self) -> &'static str {
        "aloha"
    }

    fn label(&self) -> &'static str {
        "ALOHA"
    }

    fn looks_for(&self) -> &'static str {
        "an /observations group (and no root attribute format)"
    }

    fn accepts(&self, input: &Input<'_>) -> bool {
        let Input::Hdf5 { file, .. } = input else { return false };
        has_group(file, "/observations") && h5::str_attr(file, "format").is_none()
    }

    fn media_options(&self, opts: &ReadOptions) -> Vec<(&'static str, String)> {
        // The row interval is every frame's time; the colour order is every thumbnail's.
        vec![("dt_secs", opts.dt_secs.to_string()), ("aloha_jpeg_bgr", opts.aloha_jpeg_bgr.to_string())]
    }

    fn read(
        &self,
        input: &Input<'_>,
        opts: &ReadOptions,
        sink: &mut dyn EpisodeSink,
    ) -> Result<EpisodeFacts, IngestError> {
        let Input::Hdf5 { file, .. } = input else { return Err(super::h5::not_hdf5()) };
        let qpos_path = "/observations/qpos";
        let qpos = dataset(file, qpos_path)?;
        let shape = qpos.shape();
        let rows = match shape.as_slice() {
            [t, _] => *t,
            _ => {
                return Err(IngestError::invalid(format!(
                    "{qpos_path} has shape {}, expected (T, J)",
                    h5::fmt_shape(&shape)
                )));
            }
        };
        if rows == 0 {
            return Err(IngestError::invalid(format!("{qpos_path} is empty (shape {})", h5::fmt_shape(&shape))));
        }
        if !(opts.dt_secs.is_finite() && opts.dt_secs > 0.0) {
            return Err(IngestError::invalid(format!("the row interval DT must be positive, got {}", opts.dt_secs)));
        }
        #[expect(clippy::cast_possible_truncation, reason = "a positive DT in seconds fits i64 ns")]
        let dt_ns = (opts.dt_secs * 1e9).round() as i64;
        let timeline: Vec<i64> = (0..rows as i64).map(|i| i * dt_ns).collect();

        let streams = [
            ("qpos", "/observations/qpos", "joint_position"),
            ("qvel", "/observations/qvel", "joint_velocity"),
            ("effort", "/observations/effort", "other"),
            ("action", "/action", "action"),
            ("base_action", "/base_action", "action"),
        ];
        for (name, path, kind) in streams {
            if !has_dataset(file, path) {
                continue; // only qpos is required (opened above); the rest are optional
            }
            let ds = dataset(file, path)?;
            let (values, is_f64) = read_matrix(&ds, path, "(T, J)")?;
            let n = values.first().map_or(0, Vec::len);
            if n != rows {
                return Err(IngestError::invalid(format!(
                    "{path} has {n} rows, expected {rows} (the rows of {qpos_path})"
                )));
            }
            let channel_names = if name == "base_action" && values.len() == 2 {
                vec!["linear".to_owned(), "angular".to_owned()]
            } else {
                joint_names(values.len())
            };
            sink.stream(StreamData {
                name: name.to_owned(),
                kind: kind.to_owned(),
                channel_names,
                timestamps: timeline.clone(),
                values,
                f64: is_f64,
                lower: None,
                upper: None,
            })?;
        }

        let images = "/observations/images";
        if !has_group(file, images) {
            return Err(IngestError::invalid(format!(
                "{images} is missing: an ALOHA episode needs at least one camera"
            )));
        }
        let group = file.group(images).map_err(|e| IngestError::invalid(format!("{images}: {e}")))?;
        // Alphabetical, as h5py lists them; /compress_len's rows follow the recorder's own
        // camera list instead, which is why frames are cut from the padded rows themselves.
        let mut cameras = group.member_names().map_err(|e| IngestError::invalid(format!("{images}: {e}")))?;
        cameras.sort();
        cameras.retain(|c| !c.ends_with("_depth"));
        if cameras.is_empty() {
            return Err(IngestError::invalid(format!("{images} holds no camera")));
        }
        for cam in &cameras {
            let path = format!("{images}/{cam}");
            let ds = dataset(file, &path)?;
            let n = ds.shape().first().copied().unwrap_or(0);
            if n != rows {
                return Err(IngestError::invalid(format!(
                    "{path} has {n} frames, expected {rows} (the rows of {qpos_path})"
                )));
            }
            send_camera(&ds, &path, cam, timeline.clone(), opts.aloha_jpeg_bgr, sink)?;
        }

        let mut attrs = h5::scalar_attrs(file);
        attrs.insert("dt_secs".into(), opts.dt_secs.to_string());
        Ok(EpisodeFacts {
            format: self.format().into(),
            task: h5::str_attr(file, "task"),
            robot: Some(if h5::bool_attr(file, "sim") == Some(true) { "aloha (sim)".into() } else { "aloha".into() }),
            operator: None,
            attrs,
            reference_camera: cameras[0].clone(),
        })
    }
}
