//! Video encoding for `observation.images.<camera>`: Debian's `ffmpeg` in a child process
//! that is fed the stored JPEGs on stdin (`-f mjpeg`), so Rust decodes nothing. Limits as for
//! the HDF5 parser child (`ingest/child.rs`): address space, CPU seconds and output file size
//! are set on the child with `prlimit(2)` before it is given its first byte, and a watchdog
//! kills it when an episode takes longer than the wall-clock limit.
//!
//! Output is H.264 (libx264: torchcodec and PyAV decode it), yuv420p, GOP 2 and CRF 30 as
//! lerobot encodes, no B-frames (frame k is presented at exactly k / fps), one thread and
//! bit-exact flags so the same frames give the same bytes. ALOHA cameras stored
//! `color_order: "bgr"` get their planes swapped in the filter graph: videos are RGB.

use super::super::writer::ExportError;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// How videos are encoded, and the encoder's limits.
#[derive(Clone, Debug)]
pub struct EncoderConfig {
    /// The ffmpeg binary.
    pub ffmpeg: PathBuf,
    /// Constant rate factor (lerobot: 30).
    pub crf: u32,
    /// Address-space limit, bytes.
    pub memory_bytes: u64,
    /// CPU-time limit over the whole file, seconds.
    pub cpu_secs: u64,
    /// Output file-size limit, bytes.
    pub file_bytes: u64,
    /// Wall-clock limit per episode, seconds.
    pub wall_secs_per_episode: u64,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        EncoderConfig {
            ffmpeg: PathBuf::from("/usr/bin/ffmpeg"),
            crf: 30,
            memory_bytes: 2 << 30,
            cpu_secs: 3600,
            file_bytes: 4 << 30,
            wall_secs_per_episode: 600,
        }
    }
}

/// The codec name written into `meta/info.json` (`video.codec`).
pub const CODEC: &str = "h264";

/// One running encoder writing one MP4 file.
pub struct VideoEncoder {
    child: Child,
    stdin: Option<ChildStdin>,
    started: Instant,
    deadline_ms: Arc<AtomicU64>,
    done: Arc<AtomicBool>,
    killed: Arc<AtomicBool>,
    watchdog: Option<std::thread::JoinHandle<()>>,
    stderr: Option<std::thread::JoinHandle<String>>,
    wall_secs: u64,
}

fn encoder_err(what: &str, message: impl Into<String>) -> ExportError {
    ExportError::Encoder { what: what.to_owned(), message: message.into() }
}

impl VideoEncoder {
    /// Starts ffmpeg writing `path` at `fps`; `bgr` swaps red and blue. `what` names the first
    /// episode and the camera for errors.
    pub fn start(
        cfg: &EncoderConfig,
        path: &Path,
        fps: u32,
        bgr: bool,
        what: &str,
    ) -> Result<VideoEncoder, ExportError> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|source| ExportError::Io { path: dir.to_path_buf(), source })?;
        }
        let swap = if bgr { "format=gbrp,shuffleplanes=0:2:1," } else { "" };
        let mut child = Command::new(&cfg.ffmpeg)
            .args(["-hide_banner", "-nostdin", "-loglevel", "error", "-y", "-threads", "1"])
            .args(["-f", "mjpeg", "-framerate", &fps.to_string(), "-i", "pipe:0"])
            .args(["-vf", &format!("{swap}format=yuv420p")])
            .args(["-c:v", "libx264", "-preset", "medium", "-crf", &cfg.crf.to_string(), "-g", "2", "-bf", "0"])
            .args(["-pix_fmt", "yuv420p", "-threads", "1", "-x264-params", "threads=1:lookahead-threads=1"])
            .args(["-fflags", "+bitexact", "-flags:v", "+bitexact", "-map_metadata", "-1"])
            .args(["-movflags", "+faststart", "-f", "mp4"])
            .arg(path)
            .env_clear()
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| encoder_err(what, format!("cannot start {}: {e}", cfg.ffmpeg.display())))?;
        let pid = child.id();
        // ffmpeg blocks on its empty stdin until the first frame, so these limits are in place
        // before it reads any input.
        for (res, v) in [
            (rlimit::Resource::AS, cfg.memory_bytes),
            (rlimit::Resource::CPU, cfg.cpu_secs),
            (rlimit::Resource::FSIZE, cfg.file_bytes),
        ] {
            if let Err(e) = rlimit::prlimit(i32::try_from(pid).unwrap_or(0), res, Some((v, v)), None) {
                let _ = child.kill();
                let _ = child.wait();
                return Err(encoder_err(what, format!("cannot limit the encoder process: {e}")));
            }
        }
        let stdin = child.stdin.take();
        let stderr = child.stderr.take().map(|e| std::thread::spawn(move || crate::ingest::child::stderr_tail(e)));
        let started = Instant::now();
        let deadline_ms = Arc::new(AtomicU64::new(cfg.wall_secs_per_episode * 1000));
        let (done, killed) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicBool::new(false)));
        let watchdog = {
            let (deadline_ms, done, killed) = (deadline_ms.clone(), done.clone(), killed.clone());
            std::thread::spawn(move || {
                while !done.load(Ordering::Relaxed) {
                    if started.elapsed().as_millis() > u128::from(deadline_ms.load(Ordering::Relaxed)) {
                        killed.store(true, Ordering::Relaxed);
                        let _ = Command::new("kill").args(["-KILL", &pid.to_string()]).status();
                        return;
                    }
                    std::thread::sleep(Duration::from_millis(50));
                }
            })
        };
        Ok(VideoEncoder {
            child,
            stdin,
            started,
            deadline_ms,
            done,
            killed,
            watchdog: Some(watchdog),
            stderr,
            wall_secs: cfg.wall_secs_per_episode,
        })
    }

    /// Gives the next episode its own wall-clock allowance.
    pub fn start_episode(&self) {
        let now = u64::try_from(self.started.elapsed().as_millis()).unwrap_or(u64::MAX);
        self.deadline_ms.store(now.saturating_add(self.wall_secs * 1000), Ordering::Relaxed);
    }

    /// Feeds the next frame (one stored JPEG). On a dead encoder, reports why it died.
    pub fn push(&mut self, jpeg: &[u8], what: &str) -> Result<(), ExportError> {
        let ok = self.stdin.as_mut().is_some_and(|s| s.write_all(jpeg).is_ok());
        if ok { Ok(()) } else { Err(self.failure(what)) }
    }

    fn failure(&mut self, what: &str) -> ExportError {
        self.stdin = None;
        let status = self.child.wait();
        let message = self.stop(status.ok());
        encoder_err(what, message.unwrap_or_else(|| "the encoder stopped reading its input".into()))
    }

    /// Stops the watchdog and the stderr reader; the reason the child failed, if it did.
    fn stop(&mut self, status: Option<std::process::ExitStatus>) -> Option<String> {
        use std::os::unix::process::ExitStatusExt;
        self.done.store(true, Ordering::Relaxed);
        if let Some(w) = self.watchdog.take() {
            let _ = w.join();
        }
        let tail = self.stderr.take().and_then(|t| t.join().ok()).unwrap_or_default();
        let detail = tail.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").to_owned();
        if self.killed.load(Ordering::Relaxed) {
            return Some(format!("the encoder took longer than {} s for one episode and was stopped", self.wall_secs));
        }
        let s = status?;
        if s.success() {
            return None;
        }
        let why = match s.signal() {
            Some(9) => "the encoder was killed (signal 9: CPU or memory limit, or stopped from outside)".to_owned(),
            Some(24) => "the encoder exceeded its CPU limit".to_owned(),
            Some(25) => "the encoder exceeded its output file-size limit".to_owned(),
            Some(sig) => format!("the encoder died (signal {sig})"),
            None => format!("the encoder failed ({s})"),
        };
        Some(if detail.is_empty() { why } else { format!("{why}: {detail}") })
    }

    /// Closes the input and waits for the file to be complete.
    pub fn finish(mut self, what: &str) -> Result<(), ExportError> {
        self.stdin = None;
        let status = self.child.wait().map_err(|e| encoder_err(what, format!("waiting for the encoder: {e}")))?;
        match self.stop(Some(status)) {
            None => Ok(()),
            Some(m) => Err(encoder_err(what, m)),
        }
    }
}

impl Drop for VideoEncoder {
    fn drop(&mut self) {
        // An encoder abandoned on an error path must not outlive the export.
        if self.watchdog.is_some() {
            self.stdin = None;
            let _ = self.child.kill();
            let _ = self.child.wait();
            self.done.store(true, Ordering::Relaxed);
        }
    }
}
