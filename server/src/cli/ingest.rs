//! `cairn ingest`: episode files or folders into a project, with a progress bar and a summary.

use crate::config::Config;
use crate::ingest::pipeline::{Outcome, Request, collect_files};
use crate::ingest::ros_topics::TopicMap;
use crate::ingest::source::ReadOptions;
use crate::state::AppState;
use anyhow::bail;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// Arguments of `cairn ingest`.
#[derive(Args, Debug)]
pub struct IngestArgs {
    /// Project name or id.
    #[arg(long)]
    pub project: String,
    /// Batch to put the episodes in (created when new; checked and trimmed as the API does).
    #[arg(long, default_value = "default", value_parser = parse_batch)]
    pub batch: String,
    /// Seconds between rows for ALOHA files (implicit timeline; the API's bounds).
    #[arg(long, default_value = "0.02", value_parser = parse_dt, allow_negative_numbers = true)]
    pub dt: f64,
    /// ALOHA JPEGs are true RGB (not written by OpenCV from RGB arrays): no red/blue swap.
    #[arg(long)]
    pub aloha_rgb: bool,
    /// ROS 2 bags: a topic mapping file (TOML, or JSON for *.json): topic names, kinds,
    /// skipped topics, episodes by time range or split topic (docs/formats.md).
    #[arg(long, value_name = "FILE")]
    pub topics: Option<PathBuf>,
    /// Files or folders (searched recursively for *.hdf5, *.h5 and *.mcap; a rosbag2 folder
    /// is one input, and so is a folder holding meta/info.json: a LeRobot dataset).
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
}

// The API's own checks (`crate::domain::validate`), so the command line cannot store what the
// API refuses; clap prints the message with the flag and exits before anything is opened.
fn parse_batch(text: &str) -> Result<String, String> {
    crate::domain::batch_name(text).map_err(|e| e.message)
}

fn parse_dt(text: &str) -> Result<f64, String> {
    crate::domain::parse_row_interval(text).map_err(|e| e.message)
}

/// Runs `cairn ingest`.
pub async fn run(config: Config, args: IngestArgs) -> anyhow::Result<()> {
    let store = crate::serve::open_store(&config).await?;
    let project = super::admin::find_project(&store, &args.project).await?;
    let topics = args.topics.as_deref().map(TopicMap::load).transpose().map_err(|e| anyhow::anyhow!("--topics {e}"))?;
    let state = AppState::open(store, config).await?;
    state.ingestor.sweep().await?;
    let mut files = Vec::new();
    for p in &args.paths {
        files.extend(collect_files(p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?);
    }
    if files.is_empty() {
        bail!("no .hdf5, .h5 or .mcap files or LeRobot datasets under the given paths");
    }
    let sizes: Vec<u64> = files.iter().map(|f| crate::ingest::identity::input_bytes(f)).collect();
    let total: u64 = sizes.iter().sum();
    let bar = ProgressBar::new(total.max(1));
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} {elapsed_precise} [{wide_bar}] {bytes}/{total_bytes} {binary_bytes_per_sec} ETA {eta}\n  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let options = ReadOptions {
        dt_secs: args.dt,
        aloha_jpeg_bgr: state.config.aloha_jpeg_bgr && !args.aloha_rgb,
        topics,
        ..ReadOptions::default()
    };
    let started = Instant::now();
    let reqs: Vec<Request> = files
        .iter()
        .map(|file| Request {
            project_id: project.id,
            batch: args.batch.clone(),
            path: file.clone(),
            source_name: file
                .file_name()
                .map_or_else(|| file.display().to_string(), |n| n.to_string_lossy().into_owned()),
            created_by: None,
            options: options.clone(),
        })
        .collect();
    // The bar: the bytes of finished files plus the parsed share of those in progress (files
    // may run side by side, each reporting its own share).
    let partial: Arc<Vec<AtomicU64>> = Arc::new(sizes.iter().map(|_| AtomicU64::new(0)).collect());
    let position = Arc::new(AtomicU64::new(0));
    let (pb, part, pos, sz) = (bar.clone(), partial.clone(), position.clone(), sizes.clone());
    let count = files.len();
    bar.set_message(format!("{count} files"));
    let all = state
        .ingestor
        .ingest_files(reqs, move |i, p| {
            let frac = if p.frames_total > 0 { p.frames as f64 / p.frames_total as f64 } else { 0.0 };
            let now = (frac.min(1.0) * sz[i] as f64) as u64;
            let grown = now.saturating_sub(part[i].fetch_max(now, Ordering::Relaxed));
            pb.set_position(pos.fetch_add(grown, Ordering::Relaxed) + grown);
        })
        .await?;
    let mut frames = 0u64;
    let (mut ingested, mut present, mut failed) = (Vec::new(), Vec::new(), Vec::new());
    for (file, outcomes) in files.iter().zip(all) {
        let name = file.display().to_string();
        // A file of several episodes (robomimic) has one outcome per episode, named
        // `<file>#<part>`; a file of one keeps the path it was given.
        let several = outcomes.len() > 1;
        let shown = |source: String| {
            if several { format!("{}#{}", name, source.rsplit('#').next().unwrap_or("")) } else { name.clone() }
        };
        for outcome in outcomes {
            match outcome {
                Outcome::Ingested { episode_id, frames: n, source, .. } => {
                    frames += n;
                    ingested.push((shown(source), episode_id));
                }
                Outcome::AlreadyPresent { episode_id, source } => present.push((shown(source), episode_id)),
                Outcome::Failed { error, .. } => failed.push(error),
            }
        }
    }
    bar.finish_and_clear();
    let secs = started.elapsed().as_secs_f64().max(1e-9);
    println!(
        "{} ingested, {} already present, {} failed into {} / batch {} ({:.1} MB/s, {:.0} frames/s, {:.1} s)",
        ingested.len(),
        present.len(),
        failed.len(),
        project.name,
        args.batch,
        total as f64 / 1e6 / secs,
        frames as f64 / secs,
        secs
    );
    for (name, id) in &ingested {
        println!("  ingested        episode {id:<6} {name}");
        // What a ROS 2 bag left out, and the topics timed by log time, on the summary.
        if let Ok(ep) = state.store.episode(*id).await {
            for (key, what) in [("skipped_topics", "skipped topics"), ("log_time_topics", "log-time topics")] {
                if let Some(text) = ep.attrs.get(key).and_then(|v| v.as_str()) {
                    println!("                  {what}: {text}");
                }
            }
        }
    }
    for (name, id) in &present {
        println!("  already present episode {id:<6} {name}");
    }
    for error in &failed {
        println!("  failed          {error}");
    }
    if !failed.is_empty() {
        bail!("{} refused among {} files", failed.len(), files.len());
    }
    Ok(())
}
