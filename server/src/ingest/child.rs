//! The parser process. Untrusted episode files are opened only here, in a child process that
//! is the same binary (`cairn internal parse-episode`), so a crash, a hang or a memory blow-up
//! in the HDF5 library costs one ingest, never the server.
//!
//! Limits: address space (`RLIMIT_AS`), CPU seconds (`RLIMIT_CPU`), output file size
//! (`RLIMIT_FSIZE`), set by the child on itself before it opens anything; wall-clock time,
//! enforced by the parent, which kills the child. HDF5 plugin loading is disabled through
//! `HDF5_PLUGIN_PRELOAD=::` in the child's environment.
//!
//! Protocol: the child writes media into the staging folder and JSON lines on stdout:
//! `{"progress": {...}}` while it works, then `{"manifest": {...}}` or `{"error": "..."}`.

use super::manifest::Manifest;
use super::source::{EpisodeSource, Input, ReadOptions, sources};
use super::staging::{Progress, Staging};
use super::watch::{Budget, Stop, death_message, refusal_or_limit, watch};
use super::{IngestError, h5};
use serde::{Deserialize, Serialize};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use std::time::{Duration, Instant};

pub use super::limits::Limits;

#[derive(Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(super) enum Line {
    Progress(Progress),
    /// What the child starts doing (`reading /observations/qpos`), for the parent's messages
    /// when the child is stopped or dies.
    Phase(String),
    Manifest(Box<Manifest>),
    /// The file holds several episodes, by part name; each is parsed by a run of its own.
    Parts(Vec<String>),
    Error(String),
}

/// What a parse produced: one episode's media and manifest, or (for a file of several
/// episodes read without a part) the names of its parts, with nothing written.
#[derive(Debug)]
pub enum Parsed {
    /// The episode's manifest; its media is in the output folder.
    Episode(Box<Manifest>),
    /// The parts of a file of several episodes.
    Parts(Vec<String>),
}

/// The HDF5 file signature (at offset 0 for files written by h5py and the C library).
const HDF5_MAGIC: &[u8; 8] = b"\x89HDF\r\n\x1a\n";

/// The MCAP file signature (a ROS 2 bag's storage).
/// The first 8 bytes of every MCAP file.
pub(crate) const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Whether this process is a parser child that reports its phases on stdout.
pub(super) static REPORTING: AtomicBool = AtomicBool::new(false);

/// Writes one protocol line on stdout (whole lines, under the stdout lock).
pub(super) fn say(line: &Line) {
    if let Ok(json) = serde_json::to_string(line) {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{json}");
        let _ = out.flush();
    }
}

/// Tells the parent what the child starts doing (`reading /observations/qpos`), so that a
/// child killed or crashed in the middle of it is reported with the dataset at fault. A no-op
/// outside a parser child.
pub fn phase(what: &str) {
    if REPORTING.load(Ordering::Relaxed) {
        say(&Line::Phase(what.to_owned()));
    }
}

/// Parses `input` (its episode `part`, for a file of several) into `output` (the child's
/// work). Public for the parse benchmark and tests.
pub fn parse(
    input: &Path,
    output: &Path,
    part: Option<&str>,
    opts: &ReadOptions,
    limits: &Limits,
    on_progress: impl FnMut(Progress),
) -> Result<Parsed, IngestError> {
    if super::lerobot::layout::is_dataset(input) {
        phase("reading the dataset's metadata (file-level)");
        let src = Input::LeRobot { dir: input, part };
        return run_source(&super::lerobot::LeRobot, &src, part, output, opts, on_progress);
    }
    if super::ros_files::is_bag_folder(input) {
        // A rosbag2 folder split into several `.mcap` files: one bag (ros_files, ros_merge).
        let src = Input::Mcap { path: input, part, topics: opts.topics.as_ref() };
        return run_source(&super::mcap::Mcap, &src, part, output, opts, on_progress);
    }
    phase("opening the file (file-level)");
    let mut head = [0u8; 8];
    let n = std::fs::File::open(input).and_then(|mut f| std::io::Read::read(&mut f, &mut head))?;
    if n == 8 && &head == MCAP_MAGIC {
        let src = Input::Mcap { path: input, part, topics: opts.topics.as_ref() };
        return run_source(&super::mcap::Mcap, &src, part, output, opts, on_progress);
    }
    if n < 8 || &head != HDF5_MAGIC {
        return Err(IngestError::invalid(format!(
            "file-level: is not a format Cairn reads: {}; it is not an HDF5 file or an MCAP file (no HDF5 or MCAP signature at its start)",
            super::source::readable_formats()
        )));
    }
    let file = hdf5::File::open(input).map_err(|e| {
        IngestError::invalid(format!("file-level: cannot be opened as HDF5 (truncated or corrupt file): {e}"))
    })?;
    phase("auditing the file's structure (file-level)");
    let bounds = super::audit::AuditBounds {
        max_bytes: opts.max_dataset_bytes,
        max_objects: limits.max_objects,
        max_links: limits.max_links,
    };
    super::audit::audit(&file, bounds)?;
    phase("detecting the layout (file-level)");
    let src = Input::Hdf5 { path: input, file: &file, part };
    let source = sources().into_iter().find(|s| s.accepts(&src)).ok_or_else(|| unknown_layout(&file))?;
    run_source(source, &src, part, output, opts, on_progress)
}

/// Reads `src` with `source`: its parts, for a file of several read without a part, else
/// the episode into `output`.
fn run_source(
    source: &dyn EpisodeSource,
    src: &Input<'_>,
    part: Option<&str>,
    output: &Path,
    opts: &ReadOptions,
    on_progress: impl FnMut(Progress),
) -> Result<Parsed, IngestError> {
    if part.is_none() {
        phase("listing the file's episodes (file-level)");
        if let Some(parts) = source.parts(src)? {
            return Ok(Parsed::Parts(parts));
        }
    }
    let mut sink = Staging::new(output, on_progress);
    let facts = source.read(src, opts, &mut sink)?;
    phase("writing the alignments and the manifest (file-level)");
    sink.finish(facts).map(|m| Parsed::Episode(Box::new(m)))
}

/// The refusal of an HDF5 file no source accepts: the layouts Cairn reads, what each is
/// recognised by, and what the file has at its root instead (names quoted, at most 12 of
/// each, since they come from the file).
fn unknown_layout(file: &hdf5::File) -> IngestError {
    let list = |names: Vec<String>| {
        let mut shown: Vec<String> = names.iter().take(12).map(|n| format!("{:?}", h5::clip(n, 60))).collect();
        if names.len() > 12 {
            shown.push(format!("and {} more", names.len() - 12));
        }
        if shown.is_empty() { "none".to_owned() } else { shown.join(", ") }
    };
    let mut members = file.member_names().unwrap_or_default();
    members.sort();
    let mut attrs = file.attr_names().unwrap_or_default();
    attrs.sort();
    IngestError::invalid(format!(
        "file-level: is an HDF5 file of no layout Cairn reads ({}); looked for {}; the file's root has members {} and attributes {}",
        super::source::readable_formats(),
        super::source::hdf5_signatures(),
        list(members),
        list(attrs)
    ))
}

/// Entry point of `cairn internal parse-episode`: applies the limits, parses, reports.
pub fn child_main(
    input: &Path,
    output: &Path,
    part: Option<&str>,
    opts: &ReadOptions,
    limits: &Limits,
) -> std::process::ExitCode {
    limits.apply_to_this_process();
    REPORTING.store(true, Ordering::Relaxed);
    let mut last = Instant::now();
    let result = parse(input, output, part, opts, limits, |p| {
        if last.elapsed() > Duration::from_millis(200) {
            last = Instant::now();
            say(&Line::Progress(p));
        }
    });
    match result {
        Ok(Parsed::Episode(m)) => {
            say(&Line::Manifest(m));
            std::process::ExitCode::SUCCESS
        }
        Ok(Parsed::Parts(p)) => {
            say(&Line::Parts(p));
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            say(&Line::Error(e.to_string()));
            std::process::ExitCode::from(2)
        }
    }
}

/// What one child parses: a file (its episode `part`, for a file of several) into a folder.
#[derive(Clone, Copy, Debug)]
pub struct Job<'a> {
    /// The episode file.
    pub input: &'a Path,
    /// The part to read, or `None` for the file (which lists the parts of a file of several).
    pub part: Option<&'a str>,
    /// The staging folder to write.
    pub output: &'a Path,
}

/// Runs the parser in a child process (blocking) on `job` and returns what it produced. `exe` is the
/// `cairn` binary. The child is killed when `cancel` is set (the request was dropped), when
/// the time limit for the file's size runs out ([`Limits::wall_for`]), and by the kernel when
/// the calling thread or process dies.
pub fn parse_in_child(
    exe: &Path,
    job: &Job<'_>,
    opts: &ReadOptions,
    limits: &Limits,
    cancel: &AtomicBool,
    mut on_progress: impl FnMut(Progress),
) -> Result<Parsed, IngestError> {
    let Job { input, part, output } = *job;
    // A dataset folder is as large as the files in it.
    let bytes = super::identity::input_bytes(input);
    let wall = limits.wall_for(bytes);
    let mut for_child = limits.clone();
    for_child.parent_pid = i32::try_from(std::process::id()).ok();
    let opts_json = serde_json::to_string(opts).map_err(|e| IngestError::Io(e.to_string()))?;
    let limits_json = serde_json::to_string(&for_child).map_err(|e| IngestError::Io(e.to_string()))?;
    let mut command = Command::new(exe);
    command.args(["internal", "parse-episode", "--input"]).arg(input).arg("--output").arg(output);
    if let Some(p) = part {
        command.arg("--part").arg(p);
    }
    let mut child = command
        .args(["--options", &opts_json, "--limits", &limits_json])
        .env("HDF5_PLUGIN_PRELOAD", "::")
        .env("HDF5_PLUGIN_PATH", "/nonexistent")
        .env("RUST_LOG", "error")
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| IngestError::Io(format!("cannot start the parser process {}: {e}", exe.display())))?;
    let pid = child.id();
    let done = AtomicBool::new(false);
    let phase = Mutex::new((String::from("starting (file-level)"), Instant::now()));
    let budget = Budget { wall: Duration::from_secs(wall), structure: Duration::from_secs(limits.min_wall_secs) };
    let (outcome, status, stop, stderr_tail) = std::thread::scope(|scope| {
        let watchdog = scope.spawn(|| watch(pid, &done, cancel, &phase, budget));
        let stderr = child.stderr.take();
        let stderr_thread = scope.spawn(move || stderr.map(stderr_tail).unwrap_or_default());
        let mut outcome: Option<Result<Parsed, IngestError>> = None;
        if let Some(out) = child.stdout.take() {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if let Some(result) = take_line(&line, &phase, limits, &mut on_progress) {
                    outcome = Some(result);
                }
            }
        }
        let status = child.wait();
        done.store(true, Ordering::Relaxed);
        watchdog.thread().unpark();
        let stop = watchdog.join().unwrap_or(Stop::Running);
        (outcome, status, stop, stderr_thread.join().unwrap_or_default())
    });
    let during = phase.lock().map(|p| p.0.clone()).unwrap_or_default();
    if stop != Stop::Running {
        return Err(stopped(stop, limits, wall, bytes, &during));
    }
    match (outcome, status) {
        (Some(Ok(m)), Ok(s)) if s.success() => Ok(m),
        (Some(Err(e)), _) => Err(e),
        (_, Ok(s)) => Err(IngestError::Limit(death_message(s, limits, &during, &stderr_tail))),
        (_, Err(e)) => Err(IngestError::Io(format!("waiting for the parser: {e}"))),
    }
}

/// The error of a child the watchdog stopped (`stop` is not [`Stop::Running`]) while it was
/// `during` a phase, on a file of `bytes` with `wall` seconds.
/// Takes one line of a parser child's output: a progress report goes to `on_progress`, a
/// phase into `phase` (what the watchdog names if the child is stopped), and the result (a
/// manifest, parts or an error) is returned. Lines that are not protocol lines (a library
/// printing on stdout) are ignored.
pub(super) fn take_line(
    line: &str,
    phase: &Mutex<(String, Instant)>,
    limits: &Limits,
    on_progress: &mut impl FnMut(Progress),
) -> Option<Result<Parsed, IngestError>> {
    match serde_json::from_str::<Line>(line.trim_end()) {
        Ok(Line::Progress(p)) => on_progress(p),
        Ok(Line::Phase(p)) => {
            if let Ok(mut cur) = phase.lock() {
                *cur = (p, Instant::now());
            }
        }
        Ok(Line::Manifest(m)) => return Some(Ok(Parsed::Episode(m))),
        Ok(Line::Parts(p)) => return Some(Ok(Parsed::Parts(p))),
        Ok(Line::Error(e)) => return Some(Err(refusal_or_limit(e, limits))),
        Err(_) => {}
    }
    None
}

pub(super) fn stopped(stop: Stop, limits: &Limits, wall: u64, bytes: u64, during: &str) -> IngestError {
    match stop {
        Stop::Running | Stop::Cancelled => IngestError::Io("the ingest was cancelled (the client went away)".into()),
        Stop::Wall => IngestError::Limit(format!(
            "parsing took longer than {wall} s and was stopped while {during} ({})",
            limits.explain_wall(bytes)
        )),
        Stop::Structure => IngestError::Limit(format!(
            "file-level: opening and auditing the file's structure took longer than {} s (ingest_min_timeout_secs) and was stopped while {during}; honest files take milliseconds",
            limits.min_wall_secs
        )),
    }
}

/// Where the `cairn` binary is, for spawning the parser: the configured path, else this
/// process's own executable.
pub fn exe_path(configured: Option<&PathBuf>) -> PathBuf {
    configured.cloned().or_else(|| std::env::current_exe().ok()).unwrap_or_else(|| PathBuf::from("cairn"))
}

/// The last 2–4 kB of a child's standard error, read to its end (what a failure report
/// quotes; a chatty child cannot grow it without bound).
pub fn stderr_tail(e: impl std::io::Read) -> String {
    let mut tail = String::new();
    for line in BufReader::new(e).lines().map_while(Result::ok) {
        tail.push_str(&line);
        tail.push('\n');
        if tail.len() > 4096 {
            tail.drain(..tail.len() - 2048);
        }
    }
    tail
}
