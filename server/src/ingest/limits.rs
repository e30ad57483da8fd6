//! The parser's resource limits (`ingest_*` in the configuration): what the child sets on
//! itself (and its tie to the parent's life), and the wall-clock time its parent allows a
//! file of a given size.

use super::h5;
use serde::{Deserialize, Serialize};

/// Resource limits for one parse.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Limits {
    /// Address-space limit, bytes (`ingest_memory_mb`).
    pub memory_bytes: u64,
    /// CPU-time limit, seconds (`ingest_cpu_secs`).
    pub cpu_secs: u64,
    /// Wall-clock limit, seconds, however large the file (`ingest_timeout_secs`).
    pub wall_secs: u64,
    /// Wall-clock time every file gets, seconds (`ingest_min_timeout_secs`).
    #[serde(default = "default_min_wall")]
    pub min_wall_secs: u64,
    /// Wall-clock time per GB of file on top of the minimum (`ingest_timeout_secs_per_gb`).
    #[serde(default = "default_wall_per_gb")]
    pub wall_secs_per_gb: u64,
    /// Objects the structure audit may visit (`ingest_max_objects`).
    #[serde(default = "default_max_objects")]
    pub max_objects: u64,
    /// Links the structure audit may follow (`ingest_max_links`).
    #[serde(default = "default_max_links")]
    pub max_links: u64,
    /// Set by the parent for the child: the process the child must not outlive.
    #[serde(default)]
    pub parent_pid: Option<i32>,
}

fn default_min_wall() -> u64 {
    30
}
fn default_wall_per_gb() -> u64 {
    60
}
fn default_max_objects() -> u64 {
    10_000
}
fn default_max_links() -> u64 {
    100_000
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            memory_bytes: 4 << 30,
            cpu_secs: 1200,
            wall_secs: 900,
            min_wall_secs: default_min_wall(),
            wall_secs_per_gb: default_wall_per_gb(),
            max_objects: default_max_objects(),
            max_links: default_max_links(),
            parent_pid: None,
        }
    }
}

impl Limits {
    /// The wall-clock limit for a file of `bytes`: the minimum plus the per-GB allowance,
    /// at most [`Limits::wall_secs`]. A file that makes libhdf5 loop, or declares far more
    /// work than its size can hold, is stopped after about as long as an honest file of its
    /// size takes, not after the flat maximum.
    pub fn wall_for(&self, bytes: u64) -> u64 {
        let per_gb = self.wall_secs_per_gb.saturating_mul(bytes.div_ceil(1_000_000)).div_ceil(1000);
        self.min_wall_secs.saturating_add(per_gb).min(self.wall_secs)
    }

    /// Applies the limits to this process, the parser child, before it opens anything: tied
    /// to its parent's life, address space, CPU time and output size bounded.
    pub fn apply_to_this_process(&self) {
        use rlimit::Resource;
        tie_to_parent(self.parent_pid);
        let _ = Resource::AS.set(self.memory_bytes, self.memory_bytes);
        let _ = Resource::CPU.set(self.cpu_secs, self.cpu_secs);
        let _ = Resource::FSIZE.set(64 << 30, 64 << 30);
    }

    /// How [`Limits::wall_for`] came about, for messages.
    pub(crate) fn explain_wall(&self, bytes: u64) -> String {
        format!(
            "the time limit for a file of {}: ingest_min_timeout_secs = {} plus ingest_timeout_secs_per_gb = {} per GB, at most ingest_timeout_secs = {}",
            h5::human_bytes(bytes),
            self.min_wall_secs,
            self.wall_secs_per_gb,
            self.wall_secs
        )
    }
}

/// Ends this process if `parent` is gone, and asks the kernel to kill it when the parent
/// goes later (`PR_SET_PDEATHSIG`): a server killed with `kill -9` leaves no parser running
/// unwatched. Done first thing in the child, with no unsafe code: the check after the
/// `prctl` closes the window in which the parent died before it.
fn tie_to_parent(parent: Option<i32>) {
    let Some(parent) = parent else { return };
    let _ = rustix::process::set_parent_process_death_signal(Some(rustix::process::Signal::KILL));
    if rustix::process::getppid().map(rustix::process::Pid::as_raw_nonzero).map(|p| p.get()) != Some(parent) {
        std::process::exit(3);
    }
}
