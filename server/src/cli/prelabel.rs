//! `cairn prelabel import FILE.jsonl --project P --source NAME`: automated labels, one JSON
//! object per line (`{"episode": "demo-a/episode_0.hdf5", "success": true, "confidence": 0.93}`).

use crate::config::Config;
use crate::domain::prelabel::Prelabel;
use crate::state::AppState;
use anyhow::Context;
use clap::Subcommand;
use std::path::PathBuf;

/// `cairn prelabel …`
#[derive(Subcommand, Debug)]
pub enum PrelabelCommand {
    /// Import pre-labels from a JSON-lines file.
    Import {
        /// The file: one label per line.
        file: PathBuf,
        /// Project name or id.
        #[arg(long)]
        project: String,
        /// The automation's name.
        #[arg(long)]
        source: String,
    },
}

/// Runs a `cairn prelabel` command.
pub async fn run(config: Config, cmd: PrelabelCommand) -> anyhow::Result<()> {
    let PrelabelCommand::Import { file, project, source } = cmd;
    let text = std::fs::read_to_string(&file).with_context(|| format!("reading {}", file.display()))?;
    let mut labels = Vec::new();
    for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let label: Prelabel =
            serde_json::from_str(line).with_context(|| format!("{} line {}", file.display(), n + 1))?;
        labels.push(label);
    }
    let store = crate::serve::open_store(&config).await?;
    let p = super::admin::find_project(&store, &project).await?;
    let state = AppState::open(store, config).await?;
    let (stored, routed) = crate::workflow::prelabels::import_prelabels(
        &state,
        crate::workflow::prelabels::Caller::Operator,
        p.id,
        &source,
        &labels,
    )
    .await
    .map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
    println!("{stored} pre-labels from {source:?} stored in {}", p.name);
    if routed > 0 {
        println!("tier 1 routed {routed} episodes with confident pre-labels (accepted automatically or spot-checked)");
    }
    Ok(())
}
