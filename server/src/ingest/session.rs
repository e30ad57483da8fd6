//! A parser child that parses many files, one after another: `cairn internal parse-episodes`.
//! Starting the child (exec, dynamic linking, libhdf5's start-up) costs as much as parsing a
//! small file, so a batch (`cairn ingest DIR`) keeps one per worker instead of one per file.
//!
//! Every file still gets the limits of [`super::child`]: the address-space and output-size
//! limits hold for the process; before each file the child moves its soft CPU limit to what
//! it has used plus `ingest_cpu_secs` (the hard limit, which it cannot raise, bounds the
//! [`MAX_JOBS`] files of one child); the parent watches each file's wall-clock time and
//! kills the child when it runs over or dies. A child that was killed, crashed or finished
//! [`MAX_JOBS`] files is replaced by a fresh one for the next file, so one bad file costs its
//! own ingest only. A session serves the files of one command or one request, never files
//! of different users.
//!
//! Protocol: one JSON [`JobLine`] per file on the child's stdin; the child answers with the
//! lines of [`super::child`] ending in a manifest, the parts or an error, then waits for the
//! next job. End of stdin ends the child.

use super::IngestError;
use super::child::{Job, Limits, Line, Parsed, REPORTING, parse, say, take_line};
use super::source::ReadOptions;
use super::staging::Progress;
use super::watch::{Budget, Stop, death_message, watch};
use serde::{Deserialize, Serialize};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Files one child parses before it is replaced (bounds what leaks or fragments in it, and
/// the total of its CPU limits).
pub const MAX_JOBS: u64 = 64;

/// One file for the child.
#[derive(Serialize, Deserialize)]
pub struct JobLine {
    input: PathBuf,
    part: Option<String>,
    output: PathBuf,
    options: ReadOptions,
}

/// A running child and its pipes.
struct Live {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    stderr: Arc<Mutex<String>>,
    stderr_thread: Option<std::thread::JoinHandle<()>>,
    jobs: u64,
}

impl Live {
    /// Closes stdin (the child ends) and reaps it; the exit status, if it could be had.
    fn end(mut self) -> Option<std::process::ExitStatus> {
        drop(self.stdin);
        let status = self.child.wait().ok();
        if let Some(t) = self.stderr_thread.take() {
            let _ = t.join();
        }
        status
    }
}

/// The parent's side: a child started on first use and replaced when it dies.
pub struct Session {
    exe: PathBuf,
    limits: Limits,
    live: Option<Live>,
}

impl Session {
    /// A session running `exe` with `limits` for every file.
    pub fn new(exe: &Path, limits: &Limits) -> Session {
        Session { exe: exe.to_path_buf(), limits: limits.clone(), live: None }
    }

    fn start(&self) -> Result<Live, IngestError> {
        let mut for_child = self.limits.clone();
        for_child.parent_pid = i32::try_from(std::process::id()).ok();
        let limits_json = serde_json::to_string(&for_child).map_err(|e| IngestError::Io(e.to_string()))?;
        let mut child = Command::new(&self.exe)
            .args(["internal", "parse-episodes", "--limits", &limits_json])
            .env("HDF5_PLUGIN_PRELOAD", "::")
            .env("HDF5_PLUGIN_PATH", "/nonexistent")
            .env("RUST_LOG", "error")
            .env("RUST_BACKTRACE", "0")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| IngestError::Io(format!("cannot start the parser process {}: {e}", self.exe.display())))?;
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            return Err(IngestError::Io("the parser process has no pipes".into()));
        };
        let stderr = Arc::new(Mutex::new(String::new()));
        let (tail, pipe) = (stderr.clone(), child.stderr.take());
        let stderr_thread = std::thread::spawn(move || {
            let Some(pipe) = pipe else { return };
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                if let Ok(mut t) = tail.lock() {
                    t.push_str(&line);
                    t.push('\n');
                    if t.len() > 4096 {
                        let cut = t.len() - 2048;
                        t.drain(..cut);
                    }
                }
            }
        });
        Ok(Live { child, stdin, stdout: BufReader::new(stdout), stderr, stderr_thread: Some(stderr_thread), jobs: 0 })
    }

    /// Parses `job` in the session's child (blocking), as [`super::child::parse_in_child`]
    /// does in a child of its own: the same limits, messages and cancellation.
    pub fn parse(
        &mut self,
        job: &Job<'_>,
        opts: &ReadOptions,
        cancel: &AtomicBool,
        mut on_progress: impl FnMut(Progress),
    ) -> Result<Parsed, IngestError> {
        let line = JobLine {
            input: job.input.to_path_buf(),
            part: job.part.map(str::to_owned),
            output: job.output.to_path_buf(),
            options: opts.clone(),
        };
        let Ok(mut json) = serde_json::to_string(&line) else {
            // A path JSON cannot carry (not UTF-8): a child of its own takes it as arguments.
            return super::child::parse_in_child(&self.exe, job, opts, &self.limits, cancel, on_progress);
        };
        json.push('\n');
        if self.live.as_ref().is_some_and(|l| l.jobs >= MAX_JOBS)
            && let Some(old) = self.live.take()
        {
            old.end();
        }
        let mut live = match self.live.take() {
            Some(l) => l,
            None => self.start()?,
        };
        live.jobs += 1;
        if let Ok(mut t) = live.stderr.lock() {
            t.clear();
        }
        let bytes = super::identity::input_bytes(job.input);
        let wall = self.limits.wall_for(bytes);
        let budget =
            Budget { wall: Duration::from_secs(wall), structure: Duration::from_secs(self.limits.min_wall_secs) };
        let phase = Mutex::new((String::from("starting (file-level)"), Instant::now()));
        let (done, pid, limits) = (AtomicBool::new(false), live.child.id(), &self.limits);
        let (outcome, stop) = std::thread::scope(|scope| {
            let watchdog = scope.spawn(|| watch(pid, &done, cancel, &phase, budget));
            let mut outcome: Option<Result<Parsed, IngestError>> = None;
            if live.stdin.write_all(json.as_bytes()).and_then(|()| live.stdin.flush()).is_ok() {
                let mut text = String::new();
                while outcome.is_none() {
                    text.clear();
                    match live.stdout.read_line(&mut text) {
                        Ok(0) | Err(_) => break,
                        Ok(_) => {}
                    }
                    outcome = take_line(&text, &phase, limits, &mut on_progress);
                }
            }
            done.store(true, Ordering::Relaxed);
            watchdog.thread().unpark();
            (outcome, watchdog.join().unwrap_or(Stop::Running))
        });
        let during = phase.lock().map(|p| p.0.clone()).unwrap_or_default();
        match (stop, outcome) {
            (Stop::Running, Some(result)) => {
                self.live = Some(live);
                result
            }
            (Stop::Running, None) => {
                // The child ended without an answer: it crashed or hit a kernel limit.
                let tail = live.stderr.clone();
                let status = live.end();
                let tail = tail.lock().map(|t| t.clone()).unwrap_or_default();
                Err(match status {
                    Some(s) => IngestError::Limit(death_message(s, limits, &during, &tail)),
                    None => IngestError::Io("waiting for the parser failed".into()),
                })
            }
            (stop, _) => {
                live.end();
                Err(super::child::stopped(stop, limits, wall, bytes, &during))
            }
        }
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        if let Some(l) = self.live.take() {
            l.end();
        }
    }
}

/// Entry point of `cairn internal parse-episodes`: applies the limits, then parses the jobs
/// of stdin one by one until it ends.
pub fn session_main(limits: &Limits) -> std::process::ExitCode {
    let mut whole = limits.clone();
    whole.cpu_secs = limits.cpu_secs.saturating_mul(MAX_JOBS + 1);
    whole.apply_to_this_process();
    REPORTING.store(true, Ordering::Relaxed);
    for line in std::io::stdin().lock().lines() {
        let Ok(line) = line else { break };
        let Ok(job) = serde_json::from_str::<JobLine>(&line) else {
            say(&Line::Error("file-level: the parser received a malformed job".into()));
            continue;
        };
        // This file's CPU time: what the child has used so far plus the per-file limit.
        let used = cpu_used_secs();
        let _ = rlimit::Resource::CPU.set(used.saturating_add(limits.cpu_secs).min(whole.cpu_secs), whole.cpu_secs);
        let mut last = Instant::now();
        let result = parse(&job.input, &job.output, job.part.as_deref(), &job.options, limits, |p| {
            if last.elapsed() > Duration::from_millis(200) {
                last = Instant::now();
                say(&Line::Progress(p));
            }
        });
        match result {
            Ok(Parsed::Episode(m)) => say(&Line::Manifest(m)),
            Ok(Parsed::Parts(p)) => say(&Line::Parts(p)),
            Err(e) => say(&Line::Error(e.to_string())),
        }
    }
    std::process::ExitCode::SUCCESS
}

/// CPU seconds this process has used, rounded up.
fn cpu_used_secs() -> u64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ProcessCPUTime);
    u64::try_from(t.tv_sec).unwrap_or(0) + 1
}
