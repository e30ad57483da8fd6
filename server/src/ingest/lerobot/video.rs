//! Camera frames out of a dataset's MP4s (AV1 or H.264), with Debian's `ffprobe` and
//! `ffmpeg` as child processes of the parser: they inherit its limits and get tighter ones
//! of their own (`prlimit`), run with an empty environment, and are killed after a wall-clock
//! limit. Rust decodes no video.
//!
//! Frame-accurate by the frame times, as lerobot looks frames up: the episode's frame k is
//! the video frame whose presentation time is nearest `from_timestamp + timestamp[k]`, and it
//! must lie within lerobot's `tolerance_s` (1e-4 s). `ffprobe` lists every frame's time from
//! the container without decoding; `ffmpeg` then seeks just before the first wanted frame
//! (half a frame early, so rounding cannot skip it), decodes exactly the frames wanted and
//! writes them as raw RGB.

use super::super::IngestError;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// lerobot's default `tolerance_s`: how far a frame may be from the time asked for.
pub const TOLERANCE_S: f64 = 1e-4;
/// Address space for ffmpeg, bytes.
const MEMORY_BYTES: u64 = 2 << 30;
/// CPU seconds for one ffmpeg run.
const CPU_SECS: u64 = 1200;
/// Wall-clock seconds for one ffmpeg run (the parser's own limit, enforced by its parent, is
/// usually shorter).
const WALL_SECS: u64 = 900;

/// What `ffprobe` says about a video file.
#[derive(Clone, Debug)]
pub struct Probe {
    /// `av1`, `h264`, …
    pub codec: String,
    /// Frame width.
    pub width: usize,
    /// Frame height.
    pub height: usize,
    /// Every frame's presentation time, s, ascending.
    pub times: Vec<f64>,
}

fn tool(name: &str) -> PathBuf {
    let dirs = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&dirs)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
        .unwrap_or_else(|| Path::new("/usr/bin").join(name))
}

fn bad(rel: &str, what: impl std::fmt::Display) -> IngestError {
    IngestError::invalid(format!("dataset file {rel}: {what}"))
}

/// Runs a tool on `file` with limits, feeding its standard output to `out` as it comes, and
/// returns its standard error's tail once it exited successfully.
fn run(
    name: &str,
    args: &[String],
    rel: &str,
    mut out: impl FnMut(&mut dyn Read) -> Result<(), IngestError>,
) -> Result<(), IngestError> {
    let exe = tool(name);
    let mut child = Command::new(&exe)
        .args(args)
        .env_clear()
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| IngestError::Io(format!("cannot start {}: {e} (Debian package ffmpeg)", exe.display())))?;
    let pid = i32::try_from(child.id()).unwrap_or(0);
    for (res, v) in [(rlimit::Resource::AS, MEMORY_BYTES), (rlimit::Resource::CPU, CPU_SECS)] {
        // Already bounded by the parser's own limits, which it inherited; this narrows them.
        let _ = rlimit::prlimit(pid, res, Some((v, v)), None);
    }
    let done = Arc::new(AtomicBool::new(false));
    let killed = Arc::new(AtomicBool::new(false));
    let watchdog = {
        let (done, killed) = (done.clone(), killed.clone());
        std::thread::spawn(move || {
            let started = Instant::now();
            while !done.load(Ordering::Relaxed) {
                if started.elapsed() > Duration::from_secs(WALL_SECS) {
                    killed.store(true, Ordering::Relaxed);
                    if let Some(p) = rustix::process::Pid::from_raw(pid) {
                        let _ = rustix::process::kill_process(p, rustix::process::Signal::KILL);
                    }
                    return;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        })
    };
    let stderr = child.stderr.take().map(|e| std::thread::spawn(move || crate::ingest::child::stderr_tail(e)));
    let fed = match child.stdout.take() {
        Some(mut s) => out(&mut s),
        None => Ok(()),
    };
    if fed.is_err() {
        let _ = child.kill();
    }
    let status = child.wait();
    done.store(true, Ordering::Relaxed);
    let _ = watchdog.join();
    let tail = stderr.and_then(|t| t.join().ok()).unwrap_or_default();
    let detail = tail.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").trim().to_owned();
    fed?;
    if killed.load(Ordering::Relaxed) {
        return Err(IngestError::Limit(format!("dataset file {rel}: {name} took longer than {WALL_SECS} s")));
    }
    match status {
        Ok(s) if s.success() => Ok(()),
        Ok(s) => Err(bad(rel, format!("{name} cannot read it as a video ({s}): {detail}"))),
        Err(e) => Err(IngestError::Io(format!("waiting for {name}: {e}"))),
    }
}

fn rational(text: &str) -> Option<f64> {
    let (n, d) = text.split_once('/')?;
    let (n, d): (f64, f64) = (n.parse().ok()?, d.parse().ok()?);
    (d > 0.0 && n > 0.0).then_some(n / d)
}

/// Lists the frames of `rel`'s first video stream from its container (no decoding).
pub fn probe(root: &Path, rel: &str) -> Result<Probe, IngestError> {
    let path = root.join(rel);
    if !path.is_file() {
        return Err(bad(rel, "is missing (a video file the dataset's metadata names)"));
    }
    let args: Vec<String> = ["-v", "error", "-select_streams", "v:0", "-show_entries"]
        .into_iter()
        .map(str::to_owned)
        .chain(["stream=codec_name,width,height,time_base:packet=pts".to_owned(), "-of".into(), "json".into()])
        .chain([path.display().to_string()])
        .collect();
    let mut text = Vec::new();
    run("ffprobe", &args, rel, |s| s.read_to_end(&mut text).map(|_| ()).map_err(|e| bad(rel, e)))?;
    let v: serde_json::Value = serde_json::from_slice(&text).map_err(|e| bad(rel, format!("ffprobe output: {e}")))?;
    let s = &v["streams"][0];
    let codec = s["codec_name"].as_str().ok_or_else(|| bad(rel, "holds no video stream"))?.to_owned();
    let dim = |k: &str| s[k].as_u64().and_then(|d| usize::try_from(d).ok()).filter(|d| *d > 0 && *d <= 16384);
    let (Some(width), Some(height)) = (dim("width"), dim("height")) else {
        return Err(bad(rel, format!("video stream has no usable size ({}×{})", s["width"], s["height"])));
    };
    let tb = s["time_base"].as_str().and_then(rational).ok_or_else(|| bad(rel, "video stream has no time base"))?;
    let packets = v["packets"].as_array().map(Vec::as_slice).unwrap_or_default();
    #[expect(clippy::cast_precision_loss, reason = "presentation times in ticks, far below 2^53")]
    let mut times: Vec<f64> = packets.iter().filter_map(|p| p["pts"].as_i64()).map(|t| t as f64 * tb).collect();
    if times.len() != packets.len() {
        return Err(bad(rel, "has video frames without a presentation time"));
    }
    times.sort_by(f64::total_cmp);
    Ok(Probe { codec, width, height, times })
}

/// The frames of an episode: the index of the first in the file. Each of the episode's
/// times (`from_s + t`) must have its own frame within [`TOLERANCE_S`], the frames must be
/// consecutive, and the episode's stretch of the file must hold exactly that many frames.
pub fn select(
    p: &Probe,
    rel: &str,
    what: &str,
    (from_s, to_s): (f64, Option<f64>),
    ts: &[f64],
    fps: f64,
) -> Result<usize, IngestError> {
    // The episode's stretch is [from, to) moved half a frame early, so that a frame time
    // rounded either way stays on its side of the boundary.
    let half = 0.5 / fps;
    let (lo, hi) = (from_s - half, to_s.map_or(f64::INFINITY, |t| t - half));
    let held = p.times.iter().filter(|t| **t >= lo && **t < hi).count();
    if held != ts.len() {
        let range = to_s.map_or_else(String::new, |t| format!(" between {from_s} s and {t} s"));
        return Err(bad(
            rel,
            format!(
                "holds {held} frames for {what}{range}, but the episode's data has {} rows; the frame count must match",
                ts.len()
            ),
        ));
    }
    let mut first = None;
    for (k, t) in ts.iter().enumerate() {
        let q = from_s + t;
        let j = p.times.partition_point(|x| *x < q);
        let near = [j.checked_sub(1), Some(j)]
            .into_iter()
            .flatten()
            .filter(|&i| i < p.times.len())
            .min_by(|&a, &b| (p.times[a] - q).abs().total_cmp(&(p.times[b] - q).abs()));
        let Some(i) = near.filter(|&i| (p.times[i] - q).abs() < TOLERANCE_S) else {
            return Err(bad(
                rel,
                format!(
                    "{what} frame {k} (timestamp {t} s, video time {q} s) has no video frame within {TOLERANCE_S} s"
                ),
            ));
        };
        let f = *first.get_or_insert(i);
        if i != f + k {
            return Err(bad(
                rel,
                format!(
                    "{what} frame {k} (timestamp {t} s) is not the video frame after frame {}",
                    k.saturating_sub(1)
                ),
            ));
        }
    }
    Ok(first.unwrap_or(0))
}

/// Decodes `count` frames starting at frame `first` of `rel` to raw RGB, `width × height × 3`
/// bytes each, handing each to `each` in order.
pub fn decode(
    root: &Path,
    rel: &str,
    p: &Probe,
    first: usize,
    count: usize,
    mut each: impl FnMut(Vec<u8>) -> Result<(), IngestError>,
) -> Result<(), IngestError> {
    if count == 0 {
        return Ok(());
    }
    let start = p.times.get(first).copied().unwrap_or(0.0);
    let period = p.times.get(first + 1).map_or(0.02, |t| t - start).max(1e-6);
    let mut args: Vec<String> =
        ["-hide_banner", "-nostdin", "-loglevel", "error", "-threads", "1"].map(str::to_owned).to_vec();
    if first > 0 {
        args.extend(["-ss".to_owned(), format!("{:.6}", (start - period / 2.0).max(0.0))]);
    }
    args.extend(["-i".to_owned(), root.join(rel).display().to_string()]);
    args.extend(["-map", "0:v:0", "-frames:v"].map(str::to_owned));
    args.push(count.to_string());
    args.extend(["-fps_mode", "passthrough", "-f", "rawvideo", "-pix_fmt", "rgb24", "pipe:1"].map(str::to_owned));
    let size = p.width * p.height * 3;
    let mut got = 0usize;
    run("ffmpeg", &args, rel, |out| {
        loop {
            let mut buf = vec![0u8; size];
            match read_full(out, &mut buf) {
                Ok(0) => return Ok(()),
                Ok(n) if n == size => {
                    got += 1;
                    each(buf)?;
                }
                Ok(n) => {
                    return Err(bad(
                        rel,
                        format!("ffmpeg stopped in the middle of frame {} ({n} of {size} bytes)", first + got),
                    ));
                }
                Err(e) => return Err(bad(rel, format!("reading ffmpeg's output: {e}"))),
            }
        }
    })?;
    if got != count {
        return Err(bad(
            rel,
            format!(
                "decoded {got} frames from frame {first} on, but the episode has {count}; the frame count must match"
            ),
        ));
    }
    Ok(())
}

/// Reads until `buf` is full or the stream ends; how many bytes were read.
fn read_full(r: &mut dyn Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}
