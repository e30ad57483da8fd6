//! `cairn check --project P [--batch B]`: runs the episode checks (tier 0) now, without a
//! server, with a progress bar and a summary per code; re-running replaces the earlier flags.

use crate::config::Config;
use crate::state::AppState;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::BTreeMap;

/// Arguments of `cairn check`.
#[derive(Args, Debug)]
pub struct CheckArgs {
    /// Project name or id.
    #[arg(long)]
    pub project: String,
    /// Only this batch (by name).
    #[arg(long)]
    pub batch: Option<String>,
}

/// Runs `cairn check`.
pub async fn run(config: Config, args: CheckArgs) -> anyhow::Result<()> {
    let store = crate::serve::open_store(&config).await?;
    let project = super::admin::find_project(&store, &args.project).await?;
    let state = AppState::open(store, config).await?;
    let mut ids = Vec::new();
    for b in state.store.batches(project.id).await? {
        if args.batch.as_deref().is_none_or(|name| name == b.name) {
            ids.extend(state.store.batch_episode_ids(b.id).await?);
        }
    }
    if ids.is_empty() {
        anyhow::bail!(
            "project {:?} has no episodes{}",
            project.name,
            args.batch.map(|b| format!(" in batch {b:?}")).unwrap_or_default()
        );
    }
    let bar = ProgressBar::new(ids.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("checking [{bar:40}] {pos}/{len} episodes ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let (mut by_code, mut flagged, mut failed) = (BTreeMap::<String, usize>::new(), 0, Vec::new());
    for id in &ids {
        match crate::workflow::checks::check_episode(&state, *id).await {
            Ok(flags) => {
                flagged += usize::from(!flags.is_empty());
                for f in flags {
                    *by_code.entry(f.code).or_default() += 1;
                }
            }
            Err(e) => failed.push(format!("episode {id}: {}", e.public_message())),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    println!("checked {} episodes of {:?}: {flagged} with flags, {} failed", ids.len(), project.name, failed.len());
    for (code, n) in by_code {
        println!("  {code}: {n}");
    }
    for f in &failed {
        println!("  {f}");
    }
    state.store.close().await;
    if failed.is_empty() { Ok(()) } else { anyhow::bail!("{} episodes could not be checked", failed.len()) }
}
