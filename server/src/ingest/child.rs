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
use super::source::{Input, ReadOptions, sources};
use super::staging::{Progress, Staging};
use super::{IngestError, h5};
use serde::{Deserialize, Serialize};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Resource limits for one parse.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Limits {
    /// Address-space limit, bytes.
    pub memory_bytes: u64,
    /// CPU-time limit, seconds.
    pub cpu_secs: u64,
    /// Wall-clock limit, seconds.
    pub wall_secs: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { memory_bytes: 4 << 30, cpu_secs: 1200, wall_secs: 900 }
    }
}

#[derive(Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Line {
    Progress(Progress),
    Manifest(Box<Manifest>),
    Error(String),
}

/// The HDF5 file signature (at offset 0 for files written by h5py and the C library).
const HDF5_MAGIC: &[u8; 8] = b"\x89HDF\r\n\x1a\n";

/// Parses `input` into `output` (the child's work). Public for the parse benchmark and tests.
pub fn parse(
    input: &Path,
    output: &Path,
    opts: &ReadOptions,
    on_progress: impl FnMut(Progress),
) -> Result<Manifest, IngestError> {
    let mut head = [0u8; 8];
    let n = std::fs::File::open(input).and_then(|mut f| std::io::Read::read(&mut f, &mut head))?;
    if n < 8 || &head != HDF5_MAGIC {
        return Err(IngestError::invalid("is not an HDF5 file (no HDF5 signature at its start)"));
    }
    let file = hdf5::File::open(input)
        .map_err(|e| IngestError::invalid(format!("cannot be opened as HDF5 (truncated or corrupt file): {e}")))?;
    h5::audit(&file, opts.max_dataset_bytes)?;
    let src = Input::Hdf5 { path: input, file: &file };
    let source = sources()
        .into_iter()
        .find(|s| s.accepts(&src))
        .ok_or_else(|| IngestError::invalid("matches no known layout: expected ALOHA (/observations), cairn.episode.v1 (format attribute) or flat (/timestamp)"))?;
    let mut sink = Staging::new(output, on_progress);
    let facts = source.read(&src, opts, &mut sink)?;
    sink.finish(facts)
}

/// Entry point of `cairn internal parse-episode`: applies the limits, parses, reports.
pub fn child_main(input: &Path, output: &Path, opts: &ReadOptions, limits: &Limits) -> std::process::ExitCode {
    use rlimit::Resource;
    let _ = Resource::AS.set(limits.memory_bytes, limits.memory_bytes);
    let _ = Resource::CPU.set(limits.cpu_secs, limits.cpu_secs);
    let _ = Resource::FSIZE.set(64 << 30, 64 << 30);
    let stdout = Mutex::new(std::io::stdout());
    let say = |line: &Line| {
        if let (Ok(mut out), Ok(json)) = (stdout.lock(), serde_json::to_string(line)) {
            let _ = writeln!(out, "{json}");
            let _ = out.flush();
        }
    };
    let mut last = Instant::now();
    let result = parse(input, output, opts, |p| {
        if last.elapsed() > Duration::from_millis(200) {
            last = Instant::now();
            say(&Line::Progress(p));
        }
    });
    match result {
        Ok(m) => {
            say(&Line::Manifest(Box::new(m)));
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            say(&Line::Error(e.to_string()));
            std::process::ExitCode::from(2)
        }
    }
}

/// Runs the parser in a child process (blocking) and returns its manifest. `exe` is the
/// `cairn` binary.
pub fn parse_in_child(
    exe: &Path,
    input: &Path,
    output: &Path,
    opts: &ReadOptions,
    limits: &Limits,
    mut on_progress: impl FnMut(Progress),
) -> Result<Manifest, IngestError> {
    let opts_json = serde_json::to_string(opts).map_err(|e| IngestError::Io(e.to_string()))?;
    let limits_json = serde_json::to_string(limits).map_err(|e| IngestError::Io(e.to_string()))?;
    let mut child = Command::new(exe)
        .args(["internal", "parse-episode", "--input"])
        .arg(input)
        .arg("--output")
        .arg(output)
        .args(["--options", &opts_json, "--limits", &limits_json])
        .env("HDF5_PLUGIN_PRELOAD", "::")
        .env("HDF5_PLUGIN_PATH", "/nonexistent")
        .env("RUST_LOG", "error")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| IngestError::Io(format!("cannot start the parser process {}: {e}", exe.display())))?;
    let pid = child.id();
    let done = Arc::new(AtomicBool::new(false));
    let killed = Arc::new(AtomicBool::new(false));
    let watchdog = {
        let (done, killed) = (done.clone(), killed.clone());
        let deadline = Instant::now() + Duration::from_secs(limits.wall_secs);
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                if Instant::now() > deadline {
                    killed.store(true, Ordering::Relaxed);
                    let _ = Command::new("kill").args(["-KILL", &pid.to_string()]).status();
                    return;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        })
    };
    let stderr = child.stderr.take();
    let stderr_thread = std::thread::spawn(move || stderr.map(stderr_tail).unwrap_or_default());
    let mut outcome: Option<Result<Manifest, IngestError>> = None;
    if let Some(out) = child.stdout.take() {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            match serde_json::from_str::<Line>(&line) {
                Ok(Line::Progress(p)) => on_progress(p),
                Ok(Line::Manifest(m)) => outcome = Some(Ok(*m)),
                Ok(Line::Error(e)) => outcome = Some(Err(IngestError::Invalid(e))),
                Err(_) => {}
            }
        }
    }
    let status = child.wait();
    done.store(true, Ordering::Relaxed);
    let _ = watchdog.join();
    let stderr_tail = stderr_thread.join().unwrap_or_default();
    if killed.load(Ordering::Relaxed) {
        return Err(IngestError::Limit(format!("parsing took longer than {} s and was stopped", limits.wall_secs)));
    }
    match (outcome, status) {
        (Some(Ok(m)), Ok(s)) if s.success() => Ok(m),
        (Some(Err(e)), _) => Err(e),
        (_, Ok(s)) => {
            use std::os::unix::process::ExitStatusExt;
            let why = match s.signal() {
                Some(9) => format!(
                    "the parser was killed (CPU limit of {} s or memory limit of {} MiB)",
                    limits.cpu_secs,
                    limits.memory_bytes >> 20
                ),
                Some(24) => format!("the parser exceeded its CPU limit of {} s", limits.cpu_secs),
                Some(sig) => format!("the parser crashed (signal {sig})"),
                None => format!("the parser failed ({s})"),
            };
            let detail = stderr_tail.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").to_owned();
            if detail.contains("memory allocation") || detail.contains("out of memory") {
                return Err(IngestError::Limit(format!(
                    "the parser ran out of its memory limit of {} MiB",
                    limits.memory_bytes >> 20
                )));
            }
            Err(IngestError::Limit(if detail.is_empty() { why } else { format!("{why}: {detail}") }))
        }
        (_, Err(e)) => Err(IngestError::Io(format!("waiting for the parser: {e}"))),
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
