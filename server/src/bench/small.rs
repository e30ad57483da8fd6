//! `cairn bench ingest-small`: many small files, the case where per-file costs dominate.
//!
//! [`FILES`] compressed ALOHA sim episodes of [`STEPS`] steps and [`CAMS`] cameras of
//! [`HEIGHT`]×[`WIDTH`] (JPEG quality 50, zero-padded rows, as act-plus-plus writes them;
//! about 2.6 MB each) are ingested as `cairn ingest DIR` ingests them
//! ([`crate::ingest::pipeline::Ingestor::ingest_files`]), then handed to the Python reference
//! (`ingest_small.py`: h5py, OpenCV decoding and thumbnailing on two threads, outputs written)
//! when `CAIRN_BENCH_PYTHON` (or `CAIRN_TEST_PYTHON`) names a Python with h5py and
//! opencv-python-headless; without them it says "not run" and why.

use crate::ingest::pipeline::{Outcome, Request};
use crate::state::AppState;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Files in the folder.
pub const FILES: usize = 24;
/// Rows of each episode.
pub const STEPS: usize = 300;
/// Cameras of each episode.
pub const CAMS: usize = 2;
/// Frame height.
pub const HEIGHT: usize = 240;
/// Frame width.
pub const WIDTH: usize = 320;

/// The reference pipeline (see its docstring).
const SCRIPT: &str = include_str!("ingest_small.py");

/// CPU seconds of this process and its reaped children (from /proc/self/stat).
fn cpu_secs() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return f64::NAN };
    let after = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let fields: Vec<&str> = after.split_whitespace().collect();
    // After the command name: utime, stime, cutime, cstime are fields 14 to 17.
    (14..=17).map(|i| fields.get(i - 3).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0)).sum::<f64>() / 100.0
}

/// Writes the folder of episode files under `work`; returns it.
fn write_files(work: &Path) -> anyhow::Result<PathBuf> {
    let dir = work.join("small");
    std::fs::create_dir_all(&dir)?;
    let frames = super::fixtures::sim_frames(STEPS, CAMS, HEIGHT, WIDTH)?;
    for i in 0..FILES {
        super::fixtures::aloha_sim(&dir.join(format!("episode_{i:02}.hdf5")), &frames, i * 7)?;
    }
    Ok(dir)
}

/// Generates the files, ingests them into `project`, runs the reference, prints the figures.
pub async fn run(state: &AppState, project: i64, work: &Path) -> anyhow::Result<()> {
    let w = work.to_path_buf();
    let dir = tokio::task::spawn_blocking(move || write_files(&w)).await??;
    let files = crate::ingest::identity::collect_files(&dir)?;
    let bytes: u64 = files.iter().map(|f| crate::ingest::identity::input_bytes(f)).sum();
    let mb = bytes as f64 / 1e6;
    println!("({} files, {:.2} MB each, {mb:.1} MB in all)", files.len(), mb / files.len() as f64);
    // What the identity costs (SHA-256 of every file, from the page cache), for the record.
    let (f2, t) = (files.clone(), Instant::now());
    tokio::task::spawn_blocking(move || f2.iter().try_for_each(|f| crate::ingest::identity::hash_file(f).map(|_| ())))
        .await??;
    println!("(hashing them all: {:.0} ms)", t.elapsed().as_secs_f64() * 1e3);
    let reqs: Vec<Request> = files
        .iter()
        .map(|f| Request {
            project_id: project,
            batch: "small".into(),
            source_name: f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            path: f.clone(),
            created_by: None,
            options: Default::default(),
        })
        .collect();
    let (cpu0, t) = (cpu_secs(), Instant::now());
    let outcomes = state.ingestor.ingest_files(reqs, |_, _| {}).await?;
    let secs = t.elapsed().as_secs_f64();
    let cpu = cpu_secs() - cpu0;
    let mut frames = 0;
    for o in outcomes.iter().flatten() {
        match o {
            Outcome::Ingested { frames: n, .. } => frames += n,
            other => anyhow::bail!("ingest failed: {other:?}"),
        }
    }
    println!(
        "cairn   {:>3} files  {secs:>6.2} s  {:>6.1} files/s  {:>6.0} frames/s  {:>6.1} MB/s  CPU {cpu:.2} s = {:.2} cores busy",
        files.len(),
        files.len() as f64 / secs,
        frames as f64 / secs,
        mb / secs,
        cpu / secs
    );
    let (exe, limits, d2, f0) =
        (state.ingestor.exe.clone(), state.ingestor.limits.clone(), work.to_path_buf(), files[0].clone());
    tokio::task::spawn_blocking(move || breakdown(&exe, &limits, &d2, &f0)).await??;
    let out = work.join("small_python");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out)?;
    match reference(&dir, &out).await {
        Ok((n, s, c)) => {
            println!(
                "python  {:>3} files  {s:>6.2} s  {:>6.1} files/s  {:>6.0} frames/s  {:>6.1} MB/s  CPU {c:.2} s = {:.2} cores busy",
                files.len(),
                files.len() as f64 / s,
                n / s,
                mb / s,
                c / s
            );
            println!("ratio: cairn is {:.2}× the Python pipeline (its time / Cairn's)", s / secs);
        }
        Err(why) => println!("python  not run ({why})"),
    }
    Ok(())
}

/// The unit costs behind the figure, each measured by itself: starting a parser child, a
/// thumbnail from a full or a reduced-scale decode, syncing a staged episode file by file or
/// as a folder.
fn breakdown(exe: &Path, limits: &crate::ingest::limits::Limits, work: &Path, file: &Path) -> anyhow::Result<()> {
    use crate::ingest::imaging;
    // A child started and ended with no file: what a parse of its own pays first.
    let t = Instant::now();
    for _ in 0..10 {
        let mut child = std::process::Command::new(exe)
            .args(["internal", "parse-episodes", "--limits", &serde_json::to_string(limits)?])
            .stdin(std::process::Stdio::null())
            .spawn()?;
        child.wait()?;
    }
    let start_ms = t.elapsed().as_secs_f64() * 100.0;
    let frames = super::fixtures::sim_frames(60, 1, HEIGHT, WIDTH)?.remove(0);
    let t = Instant::now();
    for f in &frames {
        let d = imaging::decode(f).map_err(anyhow::Error::msg)?;
        imaging::thumbnail(&d.rgb, d.width, d.height).map_err(anyhow::Error::msg)?;
    }
    let full_ms = t.elapsed().as_secs_f64() * 1e3 / frames.len() as f64;
    let t = Instant::now();
    for f in &frames {
        let (d, (w, h)) = imaging::decode_for_thumbnail(f).map_err(anyhow::Error::msg)?;
        let (tw, th) = imaging::thumb_size(w, h);
        imaging::thumbnail_sized(&d.rgb, d.width, d.height, tw, th).map_err(anyhow::Error::msg)?;
    }
    let reduced_ms = t.elapsed().as_secs_f64() * 1e3 / frames.len() as f64;
    // One episode staged (parsed in this process), then fresh copies of its files (written,
    // not yet on disk) synced both ways, in turn.
    let staged = work.join("small_staged");
    let _ = std::fs::remove_dir_all(&staged);
    std::fs::create_dir_all(&staged)?;
    crate::ingest::child::parse(file, &staged, None, &Default::default(), limits, |_| {})
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let (mut each, mut folder) = (0.0, 0.0);
    for round in 0..6 {
        let copy = work.join(format!("small_staged_{round}"));
        std::fs::create_dir_all(&copy)?;
        for e in std::fs::read_dir(&staged)? {
            let e = e?;
            std::fs::copy(e.path(), copy.join(e.file_name()))?;
        }
        let t = Instant::now();
        if round % 2 == 0 {
            for e in std::fs::read_dir(&copy)? {
                std::fs::File::open(e?.path())?.sync_all()?;
            }
            std::fs::File::open(&copy)?.sync_all()?;
            each += t.elapsed().as_secs_f64() * 1e3 / 3.0;
        } else {
            crate::media::sync_folder(&copy)?;
            folder += t.elapsed().as_secs_f64() * 1e3 / 3.0;
        }
        std::fs::remove_dir_all(&copy)?;
    }
    let _ = std::fs::remove_dir_all(&staged);
    println!(
        "(unit costs: a parser child's start {start_ms:.1} ms; a thumbnail from jpeg-decoder's full decode {full_ms:.2} ms, from zune-jpeg's reduced-scale decode {reduced_ms:.2} ms; an episode's folder synced file by file {each:.1} ms, at once {folder:.1} ms)"
    );
    Ok(())
}

/// Runs the reference on `dir` into `out`: (frames, seconds, CPU seconds), or why not.
async fn reference(dir: &Path, out: &Path) -> Result<(f64, f64, f64), String> {
    let python = std::env::var("CAIRN_BENCH_PYTHON")
        .or_else(|_| std::env::var("CAIRN_TEST_PYTHON"))
        .ok()
        .filter(|p| !p.is_empty())
        .ok_or("set CAIRN_BENCH_PYTHON to a Python with h5py and opencv-python-headless")?;
    let run = tokio::process::Command::new(&python)
        .args(["-c", SCRIPT])
        .arg(dir)
        .arg(out)
        .arg("2")
        .output()
        .await
        .map_err(|e| format!("{python}: {e}"))?;
    if !run.status.success() {
        let err = String::from_utf8_lossy(&run.stderr);
        return Err(format!("{python}: {}", err.lines().last().unwrap_or("failed")));
    }
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).map_err(|e| format!("{python} printed: {e}"))?;
    match (v["frames"].as_f64(), v["secs"].as_f64(), v["cpu_secs"].as_f64()) {
        (Some(n), Some(s), Some(c)) => Ok((n, s, c)),
        _ => Err(format!("{python} printed {v}")),
    }
}
