//! What one robomimic demo holds, worked out and checked without reading a frame: its
//! cameras (uint8 `(N, H, W, 3)` observations), its streams (`actions`, `rewards`, `dones`
//! and every low-dimensional `obs/<key>`, read in full and checked), and what is skipped.
//! [`super::robomimic`] runs it for every demo before storing any, then again per demo.

use super::IngestError;
use super::h5::{self, dataset, fmt_shape, has_dataset, has_group, read_matrix};
use super::source::StreamData;
use hdf5::File;
use hdf5::types::{IntSize, TypeDescriptor};

/// One demo, ready to read.
pub struct Demo {
    /// Camera name (the observation key) and dataset path, alphabetically.
    pub cameras: Vec<(String, String)>,
    /// Every stream, values read and checked.
    pub streams: Vec<StreamData>,
    /// Observations not read, each with why (`robot0_depth: float32 (N, H, W, 1) …`).
    pub skipped: Vec<String>,
    /// Row k's time, ns: k / control_freq.
    pub timeline: Vec<i64>,
}

/// Channel names of robosuite's `OSC_POSE` controller, the one robomimic's datasets use:
/// a position delta, an axis-angle rotation delta, the gripper.
const OSC_POSE: [&str; 7] = ["dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper"];

/// Stream kind and channel names of an observation, from robosuite's key names.
fn obs_channels(key: &str, cols: usize) -> (&'static str, Vec<String>) {
    let numbered = |prefix: &str| (0..cols).map(|i| format!("{prefix}{i}")).collect::<Vec<_>>();
    let fixed = |names: &[&str]| {
        if names.len() == cols { names.iter().map(|s| (*s).to_owned()).collect() } else { numbered("c") }
    };
    if key.ends_with("_joint_pos") {
        ("joint_position", numbered("j"))
    } else if key.ends_with("_joint_vel") {
        ("joint_velocity", numbered("j"))
    } else if key.ends_with("_gripper_qpos") {
        ("gripper", numbered("finger"))
    } else if key.ends_with("_eef_pos") {
        ("ee_pose", fixed(&["x", "y", "z"]))
    } else if key.ends_with("_eef_quat") {
        // robosuite's quaternions are (x, y, z, w).
        ("ee_pose", fixed(&["qx", "qy", "qz", "qw"]))
    } else if cols == 1 {
        ("other", vec![key.to_owned()])
    } else {
        ("other", numbered("c"))
    }
}

/// Reads a numeric dataset of `rows` rows as a stream on `timeline`.
fn stream(
    file: &File,
    path: &str,
    name: &str,
    kind: &str,
    channels: impl FnOnce(usize) -> Vec<String>,
    timeline: &[i64],
    rows_of: &str,
) -> Result<StreamData, IngestError> {
    let (values, is_f64) = read_matrix(&dataset(file, path)?, path, "(N, C) or (N,)")?;
    let n = values.first().map_or(0, Vec::len);
    if n != timeline.len() {
        return Err(IngestError::invalid(format!(
            "{path} has {n} rows, expected {} (the rows of {rows_of})",
            timeline.len()
        )));
    }
    Ok(StreamData {
        name: name.to_owned(),
        kind: kind.to_owned(),
        channel_names: channels(values.len()),
        timestamps: timeline.to_vec(),
        values,
        f64: is_f64,
        lower: None,
        upper: None,
    })
}

/// Works out and checks demo `demo` of a file whose rows are `dt_ns` apart.
pub fn plan(file: &File, demo: &str, dt_ns: i64, env: Option<&serde_json::Value>) -> Result<Demo, IngestError> {
    let base = format!("/data/{}", h5::clip(demo, 60));
    let obs = format!("{base}/obs");
    if !has_group(file, &obs) {
        return Err(IngestError::invalid(format!(
            "{obs} is missing: a raw robosuite demo file (states and actions only) has no observations; render them with robomimic's dataset_states_to_obs.py"
        )));
    }
    let actions = format!("{base}/actions");
    let rows = match dataset(file, &actions)?.shape().as_slice() {
        [n] | [n, _] => *n,
        other => {
            return Err(IngestError::invalid(format!("{actions} has shape {}, expected (N, A)", fmt_shape(other))));
        }
    };
    let group = file.group(&base).map_err(|e| IngestError::invalid(format!("{base}: {e}")))?;
    if let Some(n) = group.attr("num_samples").ok().and_then(|a| a.read_scalar::<i64>().ok())
        && usize::try_from(n).ok() != Some(rows)
    {
        return Err(IngestError::invalid(format!(
            "{base} attribute num_samples is {n}, but {actions} has {rows} rows"
        )));
    }
    let timeline: Vec<i64> = (0..rows as i64).map(|k| k.saturating_mul(dt_ns)).collect();
    let osc =
        env.and_then(|e| e.pointer("/env_kwargs/controller_configs/type")).and_then(|t| t.as_str()) == Some("OSC_POSE");
    let action_names = move |cols: usize| {
        if osc && cols == 7 {
            OSC_POSE.map(String::from).to_vec()
        } else {
            (0..cols).map(|i| format!("a{i}")).collect()
        }
    };
    let mut streams = vec![stream(file, &actions, "actions", "action", action_names, &timeline, &actions)?];
    let named = |n: &'static str| {
        move |cols: usize| if cols == 1 { vec![n.to_owned()] } else { (0..cols).map(|i| format!("{n}{i}")).collect() }
    };
    for (name, kind, channels) in
        [("actions_abs", "action", None), ("rewards", "other", Some("reward")), ("dones", "other", Some("done"))]
    {
        let path = format!("{base}/{name}");
        if has_dataset(file, &path) {
            let ch = channels.unwrap_or("a");
            streams.push(stream(file, &path, name, kind, named(ch), &timeline, &actions)?);
        }
    }
    let mut keys =
        file.group(&obs).and_then(|g| g.member_names()).map_err(|e| IngestError::invalid(format!("{obs}: {e}")))?;
    keys.sort();
    let (mut cameras, mut skipped) = (Vec::new(), Vec::new());
    for key in keys {
        let path = format!("{obs}/{key}");
        if !has_dataset(file, &path) {
            skipped.push(format!("{key}: not a dataset"));
            continue;
        }
        let ds = dataset(file, &path)?;
        let desc =
            ds.dtype().and_then(|t| t.to_descriptor()).map_err(|e| IngestError::invalid(format!("{path}: {e}")))?;
        let shape = ds.shape();
        match (&desc, shape.as_slice()) {
            (TypeDescriptor::Unsigned(IntSize::U1), [n, h, w, 3]) => {
                if *n != rows || *h == 0 || *w == 0 {
                    return Err(IngestError::invalid(format!(
                        "{path} has shape {}, expected ({rows}, H, W, 3) (the rows of {actions})",
                        fmt_shape(&shape)
                    )));
                }
                cameras.push((key, path));
            }
            (_, [_] | [_, _]) => {
                let (kind, names) = obs_channels(&key, shape.get(1).copied().unwrap_or(1));
                streams.push(stream(file, &path, &key, kind, |_| names, &timeline, &actions)?);
            }
            _ => skipped.push(format!("{key}: {desc} {}, neither an RGB image nor low-dimensional", fmt_shape(&shape))),
        }
    }
    if cameras.is_empty() {
        return Err(IngestError::invalid(format!(
            "{obs} holds no image observation (uint8 (N, H, W, 3)); Cairn needs at least one camera (robomimic's dataset_states_to_obs.py renders them with --camera_names)"
        )));
    }
    Ok(Demo { cameras, streams, skipped, timeline })
}

/// The filter keys (`mask/<key>`: demo names as fixed-length byte strings) that list `demo`.
/// Best effort: a mask that cannot be read as names is left out, since nothing depends on it.
pub fn filter_keys(file: &File, demo: &str) -> Vec<String> {
    if !has_group(file, "/mask") {
        return Vec::new();
    }
    let Ok(mut keys) = file.group("mask").and_then(|g| g.member_names()) else { return Vec::new() };
    keys.sort();
    keys.into_iter()
        .filter(|key| {
            let Ok(ds) = file.dataset(&format!("mask/{key}")) else { return false };
            let Ok(TypeDescriptor::FixedAscii(n) | TypeDescriptor::FixedUnicode(n)) =
                ds.dtype().and_then(|t| t.to_descriptor())
            else {
                return false;
            };
            // A mask lists names of a few bytes per demo; one larger than 1 MB is not read.
            if ds.size().saturating_mul(n) > 1 << 20 {
                return false;
            }
            // libhdf5 converts fixed-length strings to a longer fixed length (padding them);
            // names longer than that are not demo names robomimic writes.
            let names = ds.read_raw::<hdf5::types::FixedAscii<255>>().unwrap_or_default();
            names.iter().any(|name| name.as_str() == demo)
        })
        .collect()
}
