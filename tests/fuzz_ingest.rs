//! Bounded work on untrusted files, and the fuzz corpus generator.
//!
//! [`corpus`] makes mutated copies of the committed fixtures (1 KiB zeroed at a random place,
//! truncations, bit flips: what an attacker or a bad disk produces) plus crafted files (a
//! "diamond" of groups that link the same members many times, a camera declaring 46 GB of
//! frames it never stored), and mutated ROS 2 bags (MCAP). The normal suite ingests a small, fixed-seed sample through the
//! real pipeline and asserts: no panic, the server still answers, every parse ends within its
//! size-derived time limit (plus slack for the machine), nothing partial is left, and every
//! refusal names the dataset at fault or says "file-level". A larger run:
//! `CAIRN_FUZZ_N=1000 CAIRN_FUZZ_SEED=7 cargo test --test fuzz_ingest -- --ignored`.

mod common;
#[path = "support/crafted.rs"]
mod crafted;

use cairn::ingest::pipeline::{Outcome, Request, names_dataset};
use common::{Auth, TestApp, fixtures};
use crafted::{declared_but_empty, diamond};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const GOOD: [&str; 5] = ["aloha_raw", "aloha_jpeg", "native", "flat", "flat_ns"];

/// The ROS 2 bags mutated too: zstd chunks and an uncompressed one.
const GOOD_MCAP: [&str; 2] = ["ros2_zstd/ros2_zstd", "ros2_bag/ros2_bag"];

/// One mutated copy of an HDF5 fixture, named for what was done to it.
fn mutate(rng: &mut impl Rng, dir: &Path, i: usize) -> PathBuf {
    let base = GOOD[rng.gen_range(0..GOOD.len())];
    mutate_file(rng, dir, i, base, "hdf5")
}

/// One mutated copy of `<base>.<ext>` in the fixtures.
fn mutate_file(rng: &mut impl Rng, dir: &Path, i: usize, base: &str, ext: &str) -> PathBuf {
    let mut bytes = std::fs::read(fixtures().join(format!("{base}.{ext}"))).expect("fixture");
    let len = bytes.len();
    let what = match rng.gen_range(0..3) {
        0 => {
            let at = rng.gen_range(0..len.saturating_sub(1024).max(1));
            bytes[at..(at + 1024).min(len)].fill(0);
            format!("zero1k@{at}")
        }
        1 => {
            let to = rng.gen_range(8..len);
            bytes.truncate(to);
            format!("truncate@{to}")
        }
        _ => {
            let flips = rng.gen_range(1..16);
            for _ in 0..flips {
                let at = rng.gen_range(0..len);
                bytes[at] ^= 1 << rng.gen_range(0..8);
            }
            format!("flip{flips}")
        }
    };
    let path = dir.join(format!("{i:04}-{}-{what}.{ext}", base.rsplit('/').next().unwrap_or(base)));
    std::fs::write(&path, bytes).expect("write");
    path
}

/// The corpus: `n` mutants from `seed`, then the crafted files.
pub fn corpus(dir: &Path, seed: u64, n: usize) -> Vec<PathBuf> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut files: Vec<PathBuf> = (0..n).map(|i| mutate(&mut rng, dir, i)).collect();
    let d = dir.join("diamond-40.hdf5");
    diamond(&d, 40);
    files.push(d);
    let e = dir.join("declared-46GB.hdf5");
    declared_but_empty(&e, 50_000);
    files.push(e);
    files
}

/// `n` mutants of the ROS 2 bags from `seed` (MCAP records, chunks and CDR payloads).
pub fn mcap_corpus(dir: &Path, seed: u64, n: usize) -> Vec<PathBuf> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let base = GOOD_MCAP[rng.gen_range(0..GOOD_MCAP.len())];
            mutate_file(&mut rng, dir, 10_000 + i, base, "mcap")
        })
        .collect()
}

/// Ingests every file and checks the invariants; returns how many were refused.
async fn run(app: &TestApp, files: &[PathBuf]) -> usize {
    let p = app.state.store.create_project("F", cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
    let limits = app.state.ingestor.limits.clone();
    let (mut refused, mut ingested) = (0, 0);
    for file in files {
        let name = file.file_name().expect("name").to_string_lossy().into_owned();
        let size = std::fs::metadata(file).expect("meta").len();
        let req = Request {
            project_id: p.id,
            batch: "fuzz".into(),
            path: file.clone(),
            source_name: name.clone(),
            created_by: None,
            options: Default::default(),
        };
        let started = Instant::now();
        let out = app.state.ingestor.ingest(req, |_| {}).await.expect("the store keeps working");
        // Slack for hashing, verification and a loaded machine; the parse itself is bounded.
        let bound = Duration::from_secs(limits.wall_for(size) + 20);
        assert!(started.elapsed() < bound, "{name} took {:?}, over {bound:?}", started.elapsed());
        match out {
            Outcome::Failed { error, .. } => {
                refused += 1;
                if error.contains("took longer than") {
                    eprintln!("time limit: {error}");
                }
                let why = error.strip_prefix(&format!("{name}: ")).unwrap_or_else(|| panic!("names the file: {error}"));
                assert!(names_dataset(why), "{name}: the refusal names no dataset and is not file-level: {why}");
                assert!(!why.contains("RUST_BACKTRACE") && !why.contains("panicked"), "{name}: {why}");
            }
            Outcome::Ingested { .. } | Outcome::AlreadyPresent { .. } => ingested += 1,
        }
    }
    // Nothing partial: one media folder per distinct ingested episode, empty staging, no spool.
    let media = app.db.dir.path().join("media");
    let folders = std::fs::read_dir(&media).expect("media").flatten().filter(|e| e.file_name() != ".staging").count();
    let episodes = app.state.store.list_episodes(p.id, None, 1, 0).await.expect("list").total;
    assert_eq!(folders as i64, episodes, "a media folder per episode, nothing else");
    assert!(episodes as usize <= ingested);
    assert_eq!(std::fs::read_dir(media.join(".staging")).expect("staging").count(), 0, "no staging leftovers");
    assert_eq!(app.get("/readyz", &Auth::None).await.status, 200, "the server still serves");
    refused
}

#[tokio::test]
async fn a_sample_of_the_fuzz_corpus_is_refused_cleanly_and_quickly() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut files = corpus(dir.path(), 20_261_215, 16);
    files.extend(mcap_corpus(dir.path(), 20_261_222, 8));
    for db in common::backends().await {
        let mut config = db.config();
        // The floor is lowered so that a file which makes libhdf5 loop costs seconds here.
        config.ingest_limits.min_wall_secs = 10;
        let app = TestApp::with_config(db, config).await;
        let refused = run(&app, &files).await;
        assert!(refused >= 2, "at least the crafted files are refused");
    }
}

#[tokio::test]
async fn a_diamond_and_a_declared_but_empty_camera_are_refused_at_once_by_name() {
    let dir = tempfile::tempdir().expect("tmp");
    let app = TestApp::new(common::sqlite()).await;
    let p = app.state.store.create_project("F", cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
    let ingest = |path: PathBuf| {
        let req = Request {
            project_id: p.id,
            batch: "b".into(),
            source_name: path.file_name().expect("n").to_string_lossy().into_owned(),
            path,
            created_by: None,
            options: Default::default(),
        };
        app.state.ingestor.ingest(req, |_| {})
    };
    let d = dir.path().join("diamond.hdf5");
    diamond(&d, 30);
    let started = Instant::now();
    let out = ingest(d).await.expect("store");
    let Outcome::Failed { error, .. } = out else { panic!("{out:?}") };
    assert!(
        error.contains("file-level") && error.contains("diamond") && error.contains("ingest_max_objects"),
        "{error}"
    );
    let e = dir.path().join("empty.hdf5");
    declared_but_empty(&e, 50_000);
    let out = ingest(e).await.expect("store");
    let Outcome::Failed { error, .. } = out else { panic!("{out:?}") };
    assert!(error.contains("/observations/images/cam_high declares shape (50000, 480, 640, 3)"), "{error}");
    assert!(error.contains("46.1 GB") && error.contains("fill values"), "{error}");
    // Both are refused by the audit, before any frame is read: well inside the floor.
    assert!(started.elapsed() < Duration::from_secs(30), "{:?}", started.elapsed());
}

#[tokio::test]
#[ignore = "the full corpus; set CAIRN_FUZZ_N and CAIRN_FUZZ_SEED"]
async fn the_full_fuzz_corpus() {
    let n = std::env::var("CAIRN_FUZZ_N").ok().and_then(|v| v.parse().ok()).unwrap_or(1000);
    let seed = std::env::var("CAIRN_FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(1);
    let dir = tempfile::tempdir().expect("tmp");
    let mut files = corpus(dir.path(), seed, n);
    files.extend(mcap_corpus(dir.path(), seed, n / 4));
    let app = TestApp::new(common::sqlite()).await;
    let refused = run(&app, &files).await;
    eprintln!("{} files, {refused} refused", files.len());
}

fn request(project: i64, path: PathBuf) -> Request {
    common::ingest_request(project, path)
}

#[tokio::test]
async fn a_parse_over_its_size_derived_time_limit_is_stopped_naming_the_limit_and_the_dataset() {
    let dir = tempfile::tempdir().expect("tmp");
    let slow = dir.path().join("slow.hdf5");
    crafted::slow_aloha(&slow, 100);
    let size = std::fs::metadata(&slow).expect("meta").len();
    let app = TestApp::new(common::sqlite()).await;
    let p = app.state.store.create_project("F", cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
    let mut ingestor = app.state.ingestor.clone();
    // The flat maximum stays at 900 s; the file's own limit is 2 s plus 1 s per GB.
    (ingestor.limits.min_wall_secs, ingestor.limits.wall_secs_per_gb) = (2, 1);
    assert_eq!(ingestor.limits.wall_for(size), 3, "a {size}-byte file");
    let started = Instant::now();
    let out = ingestor.ingest(request(p.id, slow), |_| {}).await.expect("store");
    let Outcome::Failed { error, .. } = out else { panic!("{out:?}") };
    assert!(
        error.contains("parsing took longer than 3 s and was stopped while reading /observations/images/cam_high"),
        "{error}"
    );
    assert!(
        error.contains("ingest_min_timeout_secs = 2") && error.contains("ingest_timeout_secs_per_gb = 1"),
        "{error}"
    );
    assert!(started.elapsed() < Duration::from_secs(15), "stopped at its limit, not at 900 s");
    assert_eq!(std::fs::read_dir(app.db.dir.path().join("media/.staging")).expect("staging").count(), 0);
}

#[tokio::test]
async fn at_most_ingest_max_parsers_parse_at_once() {
    let dir = tempfile::tempdir().expect("tmp");
    let db = common::sqlite();
    let mut config = db.config();
    config.ingest_max_parsers = 1;
    let app = TestApp::with_config(db, config).await;
    let p = app.state.store.create_project("F", cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
    let (me, mine) = (std::process::id(), dir.path().display().to_string());
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    // Counts this process's parser children, as often as it can, while the ingests run.
    let watcher = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut most = 0;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                most = most.max(parser_children(me, &mine));
            }
            most
        })
    };
    // All files are written before any parser starts: a child spawned while this process
    // writes a file with libhdf5 inherits its descriptor and its lock.
    let files: Vec<PathBuf> = [8, 9, 10]
        .iter()
        .map(|n| {
            let file = dir.path().join(format!("slow{n}.hdf5"));
            crafted::slow_aloha(&file, *n);
            file
        })
        .collect();
    let mut tasks = Vec::new();
    for file in files {
        let ingestor = app.state.ingestor.clone();
        tasks.push(tokio::spawn(async move { ingestor.ingest(request(p.id, file), |_| {}).await }));
    }
    for t in tasks {
        let out = t.await.expect("join").expect("store");
        assert!(matches!(out, Outcome::Ingested { .. }), "{out:?}");
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    assert_eq!(watcher.join().expect("watcher"), 1, "one parser at a time, the others queued");
}

/// How many processes whose parent is `parent` run `parse-episode` on a file in `under`
/// (other tests in this binary run parsers of their own meanwhile).
fn parser_children(parent: u32, under: &str) -> usize {
    let Ok(dir) = std::fs::read_dir("/proc") else { return 0 };
    dir.flatten()
        .filter(|e| {
            let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
            let ppid =
                stat.rsplit_once(") ").and_then(|(_, r)| r.split(' ').nth(1)).and_then(|p| p.parse::<u32>().ok());
            let cmd =
                String::from_utf8_lossy(&std::fs::read(e.path().join("cmdline")).unwrap_or_default()).into_owned();
            ppid == Some(parent) && cmd.contains("parse-episode") && cmd.contains(under)
        })
        .count()
}

#[tokio::test]
async fn a_parser_over_its_memory_limit_says_which_limit_and_which_dataset() {
    let dir = tempfile::tempdir().expect("tmp");
    let big = dir.path().join("big-chunk.hdf5");
    // One 276 MB chunk: reading any frame needs it whole in memory.
    crafted::slow_aloha(&big, 300);
    let app = TestApp::new(common::sqlite()).await;
    let p = app.state.store.create_project("F", cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
    let mut ingestor = app.state.ingestor.clone();
    ingestor.limits.memory_bytes = 256 << 20;
    let out = ingestor.ingest(request(p.id, big), |_| {}).await.expect("store");
    let Outcome::Failed { error, .. } = out else { panic!("{out:?}") };
    assert!(error.contains("/observations/images/cam_high: cannot read frame 0"), "{error}");
    assert!(error.contains("memory limit of 256 MiB, ingest_memory_mb"), "{error}");
    assert_eq!(std::fs::read_dir(app.db.dir.path().join("media/.staging")).expect("staging").count(), 0);
}

#[tokio::test]
#[ignore = "every 1 KiB window of every fixture zeroed in turn (about 500 files); minutes"]
async fn every_zeroed_kib_of_the_fixtures() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut files = Vec::new();
    for base in GOOD {
        let bytes = std::fs::read(fixtures().join(format!("{base}.hdf5"))).expect("fixture");
        for at in (0..bytes.len()).step_by(1024) {
            let mut b = bytes.clone();
            b[at..(at + 1024).min(bytes.len())].fill(0);
            let path = dir.path().join(format!("{base}-zero1k@{at}.hdf5"));
            std::fs::write(&path, b).expect("write");
            files.push(path);
        }
    }
    let db = common::sqlite();
    let mut config = db.config();
    config.ingest_limits.min_wall_secs = 5;
    let app = TestApp::with_config(db, config).await;
    let refused = run(&app, &files).await;
    eprintln!("{} files, {refused} refused", files.len());
}

#[tokio::test]
async fn the_issues_looping_files_are_stopped_at_their_limits_naming_where() {
    // Found by `every_zeroed_kib_of_the_fixtures`: the 97 kB native fixture with 1 KiB zeroed
    // at 4096 makes libhdf5 loop while the structure is audited, at 24576 while the wrist
    // camera's JPEGs are read. Without the limits each held a core for the 15-minute default.
    let dir = tempfile::tempdir().expect("tmp");
    let bytes = std::fs::read(fixtures().join("native.hdf5")).expect("fixture");
    let zeroed = |at: usize| {
        let mut b = bytes.clone();
        b[at..at + 1024].fill(0);
        let path = dir.path().join(format!("native-zero1k@{at}.hdf5"));
        std::fs::write(&path, b).expect("write");
        path
    };
    let db = common::sqlite();
    let mut config = db.config();
    config.ingest_limits.min_wall_secs = 3;
    let app = TestApp::with_config(db, config).await;
    let p = app.state.store.create_project("F", cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
    let started = Instant::now();
    let out = app.state.ingestor.ingest(request(p.id, zeroed(4096)), |_| {}).await.expect("store");
    let Outcome::Failed { error, .. } = out else { panic!("{out:?}") };
    assert!(
        error.contains(
            "file-level: opening and auditing the file's structure took longer than 3 s (ingest_min_timeout_secs)"
        ),
        "{error}"
    );
    let out = app.state.ingestor.ingest(request(p.id, zeroed(24576)), |_| {}).await.expect("store");
    let Outcome::Failed { error, .. } = out else { panic!("{out:?}") };
    assert!(
        error.contains("parsing took longer than 4 s and was stopped while reading /cameras/wrist/jpeg"),
        "{error}"
    );
    assert!(started.elapsed() < Duration::from_secs(30), "{:?}", started.elapsed());
    assert_eq!(std::fs::read_dir(app.db.dir.path().join("media/.staging")).expect("staging").count(), 0);
    assert_eq!(app.state.store.list_episodes(p.id, None, 1, 0).await.expect("list").total, 0);
}
