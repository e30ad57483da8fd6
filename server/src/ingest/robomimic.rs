//! robomimic HDF5 (`data/demo_<N>/{obs/<key>, actions, rewards, dones}`, `data` attribute
//! `env_args`): one file of many demos, each an episode of its own (part `demo_<N>`). Image
//! observations become cameras, the low-dimensional ones streams, all on the implicit
//! timeline row × 1 / `control_freq`. See `docs/formats.md` for what is read and the traps:
//! the rate hides in a JSON attribute, demos sort by number, images are shown as stored.

use super::IngestError;
use super::frames::send_camera;
use super::h5::{self, dataset, has_group};
use super::robomimic_plan::{Demo, plan};
use super::source::{EpisodeFacts, EpisodeSink, EpisodeSource, Input, ReadOptions};
use hdf5::File;

/// The robomimic reader.
pub struct Robomimic;

/// The rate of a file whose `env_args` names none: robosuite's default `control_freq`, at
/// which robomimic's published datasets were recorded.
pub const DEFAULT_CONTROL_FREQ: f64 = 20.0;

/// The highest `control_freq` taken at its word (robot control loops run at up to a few kHz).
const MAX_CONTROL_FREQ: f64 = 100_000.0;

/// The demos of `/data`, in robomimic's order (by the number after `demo_`).
fn demo_names(file: &File) -> Result<Vec<String>, IngestError> {
    let names =
        file.group("data").and_then(|g| g.member_names()).map_err(|e| IngestError::invalid(format!("/data: {e}")))?;
    let mut demos = Vec::with_capacity(names.len());
    for name in names {
        // robomimic itself sorts by `int(name[5:])` and fails on anything else in `data`.
        match name.strip_prefix("demo_").and_then(|n| n.parse::<u64>().ok()) {
            Some(n) => demos.push((n, name)),
            None => {
                return Err(IngestError::invalid(format!(
                    "/data/{} is not a demo_<N> group (robomimic files hold only demos under /data)",
                    h5::clip(&name, 60)
                )));
            }
        }
    }
    if demos.is_empty() {
        return Err(IngestError::invalid("/data holds no demo_<N> group"));
    }
    demos.sort();
    Ok(demos.into_iter().map(|(_, name)| name).collect())
}

/// The file's `env_args` (JSON), when present and readable.
fn env_args(file: &File) -> Result<Option<serde_json::Value>, IngestError> {
    let data = file.group("data").map_err(|e| IngestError::invalid(format!("/data: {e}")))?;
    let Some(text) = h5::str_attr(&data, "env_args") else { return Ok(None) };
    serde_json::from_str(&text).map(Some).map_err(|e| {
        IngestError::invalid(format!("/data attribute env_args is not JSON ({e}): {:?}", h5::clip(&text, 80)))
    })
}

/// The control rate, Hz, and where it came from.
pub(crate) fn control_freq(env: Option<&serde_json::Value>) -> Result<(f64, String), IngestError> {
    let Some(value) = env.and_then(|e| e.pointer("/env_kwargs/control_freq")) else {
        let why = if env.is_some() { "env_args has no env_kwargs.control_freq" } else { "the file has no env_args" };
        return Ok((DEFAULT_CONTROL_FREQ, format!("default ({why}; robosuite's default is 20 Hz)")));
    };
    match value.as_f64() {
        Some(f) if f.is_finite() && f > 0.0 && f <= MAX_CONTROL_FREQ => Ok((f, "env_args".into())),
        _ => Err(IngestError::invalid(format!(
            "/data attribute env_args: env_kwargs.control_freq is {value}, expected a rate in Hz above 0 and at most {MAX_CONTROL_FREQ}"
        ))),
    }
}

/// Everything needed to read any demo: the rate and the file-level facts.
struct FileFacts {
    dt_ns: i64,
    env: Option<serde_json::Value>,
    attrs: std::collections::BTreeMap<String, String>,
}

fn file_facts(file: &File) -> Result<FileFacts, IngestError> {
    let env = env_args(file)?;
    let (freq, source) = control_freq(env.as_ref())?;
    #[expect(clippy::cast_possible_truncation, reason = "a rate of at most 100 kHz gives a period that fits i64 ns")]
    let dt_ns = (1e9 / freq).round() as i64;
    let mut attrs = std::collections::BTreeMap::new();
    attrs.insert("control_freq".into(), freq.to_string());
    attrs.insert("control_freq_source".into(), source);
    for (key, pointer) in [("env_name", "/env_name"), ("env_version", "/env_version"), ("env_type", "/type")] {
        if let Some(v) = env.as_ref().and_then(|e| e.pointer(pointer)) {
            attrs.insert(key.into(), v.as_str().map_or_else(|| v.to_string(), str::to_owned));
        }
    }
    // Orientation is not guessed: the rows are shown as the file stores them.
    attrs.insert(
        "image_rows".into(),
        "as stored, row 0 at the top (robomimic's own scripts store upright images; files written straight from robosuite's OpenGL renders are upside down)".into(),
    );
    Ok(FileFacts { dt_ns, env, attrs })
}

impl EpisodeSource for Robomimic {
    fn format(&self) -> &'static str {
        "robomimic"
    }

    fn label(&self) -> &'static str {
        "robomimic"
    }

    fn looks_for(&self) -> &'static str {
        "a /data group of demo_<N> groups"
    }

    fn accepts(&self, input: &Input<'_>) -> bool {
        let Input::Hdf5 { file, .. } = input else { return false };
        has_group(file, "/data") && !has_group(file, "/observations") && h5::str_attr(file, "format").is_none()
    }

    fn parts(&self, input: &Input<'_>) -> Result<Option<Vec<String>>, IngestError> {
        let Input::Hdf5 { file, .. } = input else { return Ok(None) };
        let facts = file_facts(file)?;
        let demos = demo_names(file)?;
        // Every demo is checked now (shapes, row counts, finite values), before any is
        // stored: a file with one bad demo is refused whole, with that demo named.
        for demo in &demos {
            plan(file, demo, facts.dt_ns, facts.env.as_ref())?;
        }
        Ok(Some(demos))
    }

    fn read(
        &self,
        input: &Input<'_>,
        _opts: &ReadOptions,
        sink: &mut dyn EpisodeSink,
    ) -> Result<EpisodeFacts, IngestError> {
        let Input::Hdf5 { file, part, .. } = input else { return Err(super::h5::not_hdf5()) };
        let Some(demo) = part else {
            return Err(IngestError::invalid("file-level: a robomimic file is read one demo at a time"));
        };
        let facts = file_facts(file)?;
        if !has_group(file, &format!("/data/{demo}")) {
            return Err(IngestError::invalid(format!("/data/{} is missing", h5::clip(demo, 60))));
        }
        let Demo { cameras, streams, skipped, timeline } = plan(file, demo, facts.dt_ns, facts.env.as_ref())?;
        for (name, path) in &cameras {
            send_camera(&dataset(file, path)?, path, name, timeline.clone(), false, sink)?;
        }
        for s in streams {
            sink.stream(s)?;
        }
        let mut attrs = facts.attrs;
        attrs.insert("demo".into(), (*demo).to_owned());
        attrs.insert("num_samples".into(), timeline.len().to_string());
        if !skipped.is_empty() {
            attrs.insert("skipped_obs".into(), skipped.join("; "));
        }
        let masks = super::robomimic_plan::filter_keys(file, demo);
        if !masks.is_empty() {
            attrs.insert("filter_keys".into(), masks.join(", "));
        }
        let env = facts.env.as_ref();
        let robot = env.and_then(|e| e.pointer("/env_kwargs/robots")).and_then(|r| match r {
            serde_json::Value::Array(list) => {
                Some(list.iter().filter_map(serde_json::Value::as_str).collect::<Vec<_>>().join(", "))
            }
            serde_json::Value::String(s) => Some(s.clone()),
            _ => None,
        });
        let reference = cameras
            .iter()
            .find(|(n, _)| n == "agentview_image")
            .or(cameras.first())
            .map(|(n, _)| n.clone())
            .unwrap_or_default();
        Ok(EpisodeFacts {
            format: self.format().into(),
            task: env.and_then(|e| e.pointer("/env_name")).and_then(|v| v.as_str()).map(str::to_owned),
            robot: robot.filter(|r| !r.is_empty()),
            operator: None,
            attrs,
            reference_camera: reference,
        })
    }
}
