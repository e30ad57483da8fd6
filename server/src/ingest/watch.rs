//! Supervising a parser child: its deadlines (the whole parse, by the file's size; opening,
//! auditing and recognising the file, by the floor alone, since that reads only metadata),
//! cancellation when the request is dropped, and what to say when the child ends without an
//! answer: the limit it hit and what it was doing, never its last line of standard error.

use super::IngestError;
use super::child::Limits;
use std::process::Command;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The time a child may take.
#[derive(Clone, Copy, Debug)]
pub struct Budget {
    /// The whole parse ([`Limits::wall_for`]).
    pub wall: Duration,
    /// Opening the file and auditing its structure (`ingest_min_timeout_secs`).
    pub structure: Duration,
}

/// Why the watchdog stopped the child, if it did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// It did not: the child ended by itself.
    Running,
    /// The request was dropped.
    Cancelled,
    /// The whole-parse deadline passed.
    Wall,
    /// Opening or auditing took longer than the floor.
    Structure,
}

/// Watches child `pid` until `done`, killing it when `cancel` is set or a deadline passes.
/// `phase` is what the child last said it started, and when. Whoever sets `done` should
/// `unpark` this thread.
pub fn watch(
    pid: u32,
    done: &AtomicBool,
    cancel: &AtomicBool,
    phase: &Mutex<(String, Instant)>,
    budget: Budget,
) -> Stop {
    let started = Instant::now();
    while !done.load(Ordering::Relaxed) {
        let structural = phase.lock().is_ok_and(|p| {
            let metadata = ["starting", "opening", "auditing", "detecting"].iter().any(|s| p.0.starts_with(s));
            metadata && p.1.elapsed() > budget.structure
        });
        let stop = if cancel.load(Ordering::Relaxed) {
            Stop::Cancelled
        } else if started.elapsed() > budget.wall {
            Stop::Wall
        } else if structural {
            Stop::Structure
        } else {
            Stop::Running
        };
        if stop != Stop::Running {
            let _ = Command::new("kill").args(["-KILL", &pid.to_string()]).status();
            return stop;
        }
        // Woken early by the parent when the child has answered (`unpark`), so that a short
        // parse does not wait out the interval.
        std::thread::park_timeout(Duration::from_millis(20));
    }
    Stop::Running
}

/// The child's own error: a refusal of the file, unless libhdf5 or the reader could not get
/// memory, which is the memory limit speaking (the message names the dataset already).
pub fn refusal_or_limit(e: String, limits: &Limits) -> IngestError {
    let lower = e.to_lowercase();
    if ["memory allocation failed", "can't allocate", "out of memory", "memory allocation of"]
        .iter()
        .any(|n| lower.contains(n))
    {
        IngestError::Limit(format!(
            "{e} (over the parser's memory limit of {} MiB, ingest_memory_mb)",
            limits.memory_bytes >> 20
        ))
    } else {
        IngestError::Invalid(e)
    }
}

/// Why a child that ended without an answer ended, naming the limit and what it was doing.
/// The last line of its standard error is no explanation ("note: run with RUST_BACKTRACE");
/// only a recognised allocation failure is taken from it.
pub fn death_message(s: std::process::ExitStatus, limits: &Limits, during: &str, stderr: &str) -> String {
    use std::os::unix::process::ExitStatusExt;
    let mib = limits.memory_bytes >> 20;
    let out_of_memory = stderr.contains("memory allocation of") || stderr.contains("out of memory");
    if !stderr.trim().is_empty() {
        tracing::debug!(stderr = %stderr, "parser child standard error");
    }
    match s.signal() {
        _ if out_of_memory => {
            format!("the parser ran out of its memory limit of {mib} MiB (ingest_memory_mb) while {during}")
        }
        Some(6) => format!(
            "the parser aborted (signal 6) while {during}; with a corrupt file this is almost always the memory limit of {mib} MiB (ingest_memory_mb)"
        ),
        Some(9) => format!(
            "the parser was killed (signal 9) while {during}: the CPU limit of {} s (ingest_cpu_secs) or the memory limit of {mib} MiB (ingest_memory_mb)",
            limits.cpu_secs
        ),
        Some(24) => {
            format!("the parser exceeded its CPU limit of {} s (ingest_cpu_secs) while {during}", limits.cpu_secs)
        }
        // libhdf5 does not check every allocation: under a tight address-space limit it can
        // crash instead of failing, so a crash names both possible causes.
        Some(sig) => format!(
            "the parser crashed (signal {sig}) while {during}: the file is corrupt there, or the memory limit of {mib} MiB (ingest_memory_mb) was reached"
        ),
        None => format!("the parser failed ({s}) while {during}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::process::ExitStatusExt;

    #[test]
    fn a_dead_child_is_reported_with_the_limit_and_the_phase_not_its_last_stderr_line() {
        let limits = Limits { memory_bytes: 256 << 20, ..Limits::default() };
        let during = "reading /observations/images/cam_high";
        let noise = "memory allocation of 92160000 bytes failed\nnote: run with `RUST_BACKTRACE=1` for a backtrace\n";
        // A raw wait status holding only a signal number is that signal.
        let abort = death_message(std::process::ExitStatus::from_raw(6), &limits, during, noise);
        assert_eq!(
            abort,
            "the parser ran out of its memory limit of 256 MiB (ingest_memory_mb) while reading /observations/images/cam_high"
        );
        let quiet = death_message(std::process::ExitStatus::from_raw(6), &limits, during, "");
        assert!(quiet.contains("signal 6") && quiet.contains("256 MiB (ingest_memory_mb)") && quiet.contains(during));
        let killed = death_message(std::process::ExitStatus::from_raw(9), &limits, during, "x\n");
        assert!(killed.contains("ingest_cpu_secs") && killed.contains("ingest_memory_mb") && killed.contains(during));
        let segv =
            death_message(std::process::ExitStatus::from_raw(11), &limits, during, "note: run with RUST_BACKTRACE");
        assert!(segv.contains("signal 11") && segv.contains(during) && !segv.contains("RUST_BACKTRACE"));
        let e = refusal_or_limit(
            "/x: cannot read frame 0: memory allocation failed for deflate uncompression".to_owned(),
            &limits,
        );
        assert!(
            matches!(&e, IngestError::Limit(m) if m.ends_with("memory limit of 256 MiB, ingest_memory_mb)")),
            "{e:?}"
        );
        assert!(matches!(refusal_or_limit("/x is empty".into(), &limits), IngestError::Invalid(_)));
    }

    #[test]
    fn the_time_limit_grows_with_the_file_and_stops_at_the_maximum() {
        let l = Limits::default();
        assert_eq!(l.wall_for(97_000), 31);
        assert_eq!(l.wall_for(2_000_000_000), 150);
        assert_eq!(l.wall_for(100_000_000_000), 900);
        assert_eq!(Limits { wall_secs: 0, ..Limits::default() }.wall_for(1), 0);
    }

    fn watched(phase: &str, budget: Budget, cancel: bool) -> (Stop, Option<std::process::ExitStatus>) {
        let mut child = Command::new("sleep").arg("60").spawn().expect("sleep");
        let done = AtomicBool::new(false);
        let phase = Mutex::new((phase.to_owned(), Instant::now()));
        let stop = watch(child.id(), &done, &AtomicBool::new(cancel), &phase, budget);
        (stop, child.wait().ok())
    }

    #[test]
    fn the_watchdog_stops_a_child_stuck_in_the_structure_or_over_its_time_or_cancelled() {
        let long = Duration::from_secs(3600);
        let short = Duration::from_millis(200);
        let (stop, status) =
            watched("auditing the file's structure (file-level)", Budget { wall: long, structure: short }, false);
        assert_eq!(stop, Stop::Structure);
        assert!(status.is_some_and(|s| s.signal() == Some(9)), "killed");
        let (stop, _) =
            watched("reading /observations/qpos", Budget { wall: Duration::from_millis(300), structure: short }, false);
        assert_eq!(stop, Stop::Wall, "past the structure phase only the whole-parse limit applies");
        let (stop, _) = watched("reading /x", Budget { wall: long, structure: long }, true);
        assert_eq!(stop, Stop::Cancelled);
    }
}
