//! Cairn's native multi-rate layout, `cairn.episode.v1` (documented in `docs/formats.md` as the
//! format recorders should write): every camera and stream keeps its own int64 ns timestamps.

use super::IngestError;
use super::frames::send_camera;
use super::h5::{self, dataset, has_dataset, has_group, read_matrix, read_timestamps};
use super::manifest::STREAM_KINDS;
use super::source::{EpisodeFacts, EpisodeSink, EpisodeSource, Input, ReadOptions, StreamData};

/// The native-format reader.
pub struct Native;

/// The format attribute this version reads.
pub const FORMAT: &str = "cairn.episode.v1";

impl EpisodeSource for Native {
    fn format(&self) -> &'static str {
        FORMAT
    }

    fn label(&self) -> &'static str {
        "native"
    }

    fn looks_for(&self) -> &'static str {
        "a root attribute format = \"cairn.episode.v1\""
    }

    fn accepts(&self, input: &Input<'_>) -> bool {
        let Input::Hdf5 { file, .. } = input else { return false };
        h5::str_attr(file, "format").is_some_and(|f| f.starts_with("cairn.episode"))
    }

    fn read(
        &self,
        input: &Input<'_>,
        _opts: &ReadOptions,
        sink: &mut dyn EpisodeSink,
    ) -> Result<EpisodeFacts, IngestError> {
        let Input::Hdf5 { file, .. } = input else { return Err(super::h5::not_hdf5()) };
        let format = h5::str_attr(file, "format").unwrap_or_default();
        if format != FORMAT {
            return Err(IngestError::invalid(format!(
                "the root attribute format is {format:?}; this Cairn reads {FORMAT:?}"
            )));
        }
        if !has_group(file, "/cameras") {
            return Err(IngestError::invalid(format!(
                "/cameras is missing: a {FORMAT} file needs at least one camera"
            )));
        }
        let cams = file
            .group("cameras")
            .and_then(|g| g.member_names())
            .map_err(|e| IngestError::invalid(format!("/cameras: {e}")))?;
        if cams.is_empty() {
            return Err(IngestError::invalid("/cameras holds no camera"));
        }
        let mut sorted = cams.clone();
        sorted.sort();
        let mut counts = Vec::new();
        for cam in &sorted {
            let base = format!("/cameras/{cam}");
            let ts_path = format!("{base}/timestamps");
            let timestamps = read_timestamps(&dataset(file, &ts_path)?, &ts_path)?;
            counts.push((timestamps.len(), cam.clone()));
            let (path, bgr) = if has_dataset(file, &format!("{base}/rgb")) {
                (format!("{base}/rgb"), false)
            } else if has_dataset(file, &format!("{base}/jpeg")) {
                (format!("{base}/jpeg"), false)
            } else {
                return Err(IngestError::invalid(format!("{base} has neither an rgb nor a jpeg dataset")));
            };
            let ds = dataset(file, &path)?;
            send_camera(&ds, &path, cam, timestamps, bgr, sink)?;
        }
        // The reference camera has the most frames; ties go to the alphabetically first name.
        let reference =
            counts.iter().max_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1))).map(|c| c.1.clone()).unwrap_or_default();

        if has_group(file, "/streams") {
            let mut names = file
                .group("streams")
                .and_then(|g| g.member_names())
                .map_err(|e| IngestError::invalid(format!("/streams: {e}")))?;
            names.sort();
            for name in names {
                sink.stream(read_stream(file, &name)?)?;
            }
        }
        let mut attrs = h5::scalar_attrs(file);
        for k in ["format", "task", "robot", "operator"] {
            attrs.remove(k);
        }
        Ok(EpisodeFacts {
            format: FORMAT.into(),
            task: h5::str_attr(file, "task"),
            robot: h5::str_attr(file, "robot"),
            operator: h5::str_attr(file, "operator"),
            attrs,
            reference_camera: reference,
        })
    }
}

fn read_stream(file: &hdf5::File, name: &str) -> Result<StreamData, IngestError> {
    let base = format!("/streams/{name}");
    let group = file.group(&base).map_err(|e| IngestError::invalid(format!("{base} is not a group: {e}")))?;
    let ts_path = format!("{base}/timestamps");
    let timestamps = read_timestamps(&dataset(file, &ts_path)?, &ts_path)?;
    let values_path = format!("{base}/values");
    let values_ds = dataset(file, &values_path)?;
    let (values, is_f64) = read_matrix(&values_ds, &values_path, "(M, C)")?;
    let rows = values.first().map_or(0, Vec::len);
    if rows != timestamps.len() {
        return Err(IngestError::invalid(format!(
            "{values_path} has {rows} rows but {ts_path} has {} timestamps",
            timestamps.len()
        )));
    }
    let kind = h5::str_attr(&group, "kind").unwrap_or_else(|| "other".into());
    if !STREAM_KINDS.contains(&kind.as_str()) {
        return Err(IngestError::invalid(format!(
            "{base} has kind {kind:?}; expected one of {}",
            STREAM_KINDS.join(", ")
        )));
    }
    let channel_names = h5::str_list_attr(&group, "channel_names")
        .or_else(|| h5::str_list_attr(&values_ds, "channel_names"))
        .unwrap_or_else(|| (0..values.len()).map(|i| format!("c{i}")).collect());
    if channel_names.len() != values.len() {
        return Err(IngestError::invalid(format!(
            "{base} names {} channels in channel_names but {values_path} has {} columns",
            channel_names.len(),
            values.len()
        )));
    }
    let limit = |attr: &str| -> Result<Option<Vec<f64>>, IngestError> {
        match h5::f64_list_attr(&group, attr) {
            Some(v) if v.len() != values.len() => Err(IngestError::invalid(format!(
                "{base} attribute {attr} has {} values for {} channels",
                v.len(),
                values.len()
            ))),
            other => Ok(other),
        }
    };
    Ok(StreamData {
        name: name.to_owned(),
        kind,
        channel_names,
        timestamps,
        lower: limit("lower")?,
        upper: limit("upper")?,
        values,
        f64: is_f64,
    })
}
