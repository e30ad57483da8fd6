//! Flat synchronized HDF5, the common recorder output: one root `timestamp` dataset (float
//! seconds or int64 ns) shared by every camera and signal.

use super::IngestError;
use super::frames::send_camera;
use super::h5::{self, dataset, has_dataset, has_group, read_matrix, read_timestamps};
use super::source::{EpisodeFacts, EpisodeSink, EpisodeSource, Input, ReadOptions, StreamData};

/// The flat-layout reader.
pub struct Flat;

/// Known signals: dataset name, stream kind, channel-name prefix or list.
const SIGNALS: [(&str, &str); 4] = [
    ("joint_positions", "joint_position"),
    ("joint_velocities", "joint_velocity"),
    ("wrench", "wrench"),
    ("gripper", "gripper"),
];

fn channel_names(name: &str, cols: usize) -> Vec<String> {
    match name {
        "wrench" if cols == 6 => ["fx", "fy", "fz", "tx", "ty", "tz"].map(String::from).to_vec(),
        "gripper" if cols == 1 => vec!["gripper".into()],
        _ => (0..cols).map(|i| format!("j{i}")).collect(),
    }
}

impl EpisodeSource for Flat {
    fn format(&self) -> &'static str {
        "flat"
    }

    fn label(&self) -> &'static str {
        "flat"
    }

    fn looks_for(&self) -> &'static str {
        "a root /timestamp dataset"
    }

    fn accepts(&self, input: &Input<'_>) -> bool {
        let Input::Hdf5 { file, .. } = input else { return false };
        has_dataset(file, "/timestamp")
    }

    fn read(
        &self,
        input: &Input<'_>,
        _opts: &ReadOptions,
        sink: &mut dyn EpisodeSink,
    ) -> Result<EpisodeFacts, IngestError> {
        let Input::Hdf5 { file, .. } = input else { return Err(super::h5::not_hdf5()) };
        let timeline = read_timestamps(&dataset(file, "/timestamp")?, "/timestamp")?;
        let rows = timeline.len();
        let mut cameras = Vec::new();
        if has_dataset(file, "/image") {
            cameras.push(("image".to_owned(), "/image".to_owned()));
        }
        if has_group(file, "/images") {
            let mut names = file
                .group("images")
                .and_then(|g| g.member_names())
                .map_err(|e| IngestError::invalid(format!("/images: {e}")))?;
            names.sort();
            cameras.extend(names.into_iter().map(|n| (n.clone(), format!("/images/{n}"))));
        }
        if cameras.is_empty() {
            return Err(IngestError::invalid("no camera: expected /image or /images/<camera>"));
        }
        for (name, path) in &cameras {
            let ds = dataset(file, path)?;
            let n = ds.shape().first().copied().unwrap_or(0);
            if n != rows {
                return Err(IngestError::invalid(format!(
                    "{path} has {n} frames, expected {rows} (the length of /timestamp)"
                )));
            }
            send_camera(&ds, path, name, timeline.clone(), false, sink)?;
        }
        for (name, kind) in SIGNALS {
            let path = format!("/{name}");
            if !has_dataset(file, &path) {
                continue;
            }
            let (values, is_f64) = read_matrix(&dataset(file, &path)?, &path, "(T, C) or (T,)")?;
            let n = values.first().map_or(0, Vec::len);
            if n != rows {
                return Err(IngestError::invalid(format!(
                    "{path} has {n} rows, expected {rows} (the length of /timestamp)"
                )));
            }
            sink.stream(StreamData {
                name: name.to_owned(),
                kind: kind.to_owned(),
                channel_names: channel_names(name, values.len()),
                timestamps: timeline.clone(),
                values,
                f64: is_f64,
                lower: None,
                upper: None,
            })?;
        }
        Ok(EpisodeFacts {
            format: self.format().into(),
            task: h5::str_attr(file, "task"),
            robot: h5::str_attr(file, "robot"),
            operator: h5::str_attr(file, "operator"),
            attrs: h5::scalar_attrs(file),
            reference_camera: cameras[0].0.clone(),
        })
    }
}
