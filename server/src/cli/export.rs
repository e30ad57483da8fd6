//! `cairn export --project P --format lerobot|hdf5|jsonl --out DIR [--batch B]…
//! [--include-unready] [--min-weight W] [--images video|inline]`: the same pipeline as the
//! API, run in this process against the store (an operator's command, like `cairn ingest`),
//! with a progress bar and a summary.

use crate::config::Config;
use crate::export::job::{self, Progress};
use crate::state::AppState;
use crate::workflow::export::{self as plan, ExportRequest};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// Arguments of `cairn export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Project name or id.
    #[arg(long)]
    pub project: String,
    /// `lerobot`, `hdf5` or `jsonl`.
    #[arg(long)]
    pub format: String,
    /// Output folder (must not exist; written under a hidden staging name, renamed when complete).
    #[arg(long)]
    pub out: PathBuf,
    /// Only these batches (repeatable); default: every batch.
    #[arg(long = "batch")]
    pub batches: Vec<String>,
    /// Also export batches that are not ready (never halted ones); the manifest says so.
    #[arg(long)]
    pub include_unready: bool,
    /// Drop episodes whose training weight is below W (0–1).
    #[arg(long, value_name = "W")]
    pub min_weight: Option<f64>,
    /// LeRobot cameras: `video` (MP4, the default) or `inline` (the stored JPEG bytes).
    #[arg(long)]
    pub images: Option<String>,
}

struct Bar(ProgressBar);

impl Progress for Bar {
    async fn report(&mut self, done: u64, total: u64) {
        self.0.set_length(total.max(1));
        self.0.set_position(done);
    }
}

/// Runs `cairn export`.
pub async fn run(config: Config, args: ExportArgs) -> anyhow::Result<()> {
    let store = crate::serve::open_store(&config).await?;
    let project =
        super::admin::find_project(&store, &args.project).await.map_err(|e| anyhow::anyhow!("--project: {e}"))?;
    let state = AppState::open(store, config).await?;
    let req = ExportRequest {
        format: args.format.clone(),
        batches: Some(args.batches.clone()),
        include_unready: Some(args.include_unready),
        min_weight: args.min_weight,
        images: args.images.clone(),
    };
    let flag = |e: crate::error::Error| match e {
        crate::error::Error::Invalid { field, message } => {
            let f = field.split('[').next().unwrap_or(&field).replace('_', "-");
            let f = if f == "batches" { "batch".to_owned() } else { f };
            anyhow::anyhow!("--{f}: {message}")
        }
        other => anyhow::anyhow!("{other}"),
    };
    let options = req.check().map_err(flag)?;
    let plan = plan::plan(&state, &project, options).await.map_err(flag)?;
    let who = format!("cli:{}", std::env::var("USER").unwrap_or_else(|_| "unknown".into()));
    let bar = ProgressBar::new(1);
    bar.set_style(
        ProgressStyle::with_template("{spinner} {elapsed_precise} [{wide_bar}] {pos}/{len} episodes ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let detail = serde_json::json!({"out": args.out.display().to_string(), "options": plan.options});
    let subject = format!("export to {}", args.out.display());
    let action = crate::domain::status::AuditAction::ExportStarted;
    state
        .store
        .record_audit(
            &crate::db::Actor::Operator,
            action,
            Some(project.id),
            &subject,
            &detail,
            crate::clock::system_ms(),
        )
        .await?;
    let mut progress = Bar(bar.clone());
    let m = job::run_into(&state, &plan, &args.out, 0, &who, &mut progress).await.map_err(|e| anyhow::anyhow!(e));
    bar.finish_and_clear();
    let m = m?;
    let bytes: u64 = m.files.iter().map(|f| f.bytes).sum();
    println!(
        "exported {} episodes of {} as {} into {} ({} files, {:.1} MB)",
        m.episodes.len(),
        project.name,
        plan.options.format,
        args.out.display(),
        m.files.len(),
        bytes as f64 / 1e6
    );
    let mut by: std::collections::BTreeMap<&str, usize> = Default::default();
    m.excluded.iter().for_each(|e| *by.entry(e.reason).or_default() += 1);
    for (reason, n) in by {
        println!("excluded {n}: {reason}");
    }
    if m.includes_unready {
        println!("note: --include-unready exported batches that are not ready (see manifest.json)");
    }
    Ok(())
}
