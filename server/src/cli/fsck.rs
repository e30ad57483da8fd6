//! `cairn fsck [--deep] [--repair]`: a thin front end of [`crate::fsck`] with a progress bar.
//! Exits non-zero while problems remain.

use crate::config::Config;
use crate::fsck::{self, Problem};
use crate::state::AppState;
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::HashSet;

/// Runs `cairn fsck`.
pub async fn run(config: Config, deep: bool, repair: bool) -> anyhow::Result<()> {
    let store = crate::serve::open_store(&config).await?;
    let state = AppState::open(store, config).await?;
    if state.media.bucket().is_some() {
        // The checks below read a local folder; a bucket's are not written yet.
        anyhow::bail!("cairn fsck checks the local media folder; with media_store = \"s3\" it has nothing to check");
    }
    let refs = state.store.media_refs().await?;
    let root = state.media.local().root().to_path_buf();
    let bar = ProgressBar::new(refs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("fsck [{bar:40}] {pos}/{len} episodes ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut problems = Vec::new();
    for r in &refs {
        let detail = state.episode(r.id).await?;
        let dir = state.media.local().dir(&r.media_key);
        let found = tokio::task::spawn_blocking(move || fsck::check_episode(&dir, &detail, deep)).await?;
        problems.extend(found.into_iter().map(|m| Problem {
            message: format!(
                "episode {} ({}, project {:?}): {m}; re-ingest the source file to repair",
                r.id, r.source_name, r.project
            ),
            repairable: false,
        }));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let keep: HashSet<&str> = refs.iter().map(|r| r.media_key.as_str()).collect();
    let mut orphans = orphans_of(&root, &keep)?;
    if repair && !orphans.is_empty() {
        let removed = state.ingestor.sweep().await?;
        println!("repair: removed {removed} abandoned folder(s) and file(s)");
        orphans = orphans_of(&root, &keep)?;
    }
    problems.extend(orphans);
    for p in &problems {
        println!("{}{}", p.message, if p.repairable && !repair { " (cairn fsck --repair removes it)" } else { "" });
    }
    let checked = if deep { "structure and every frame" } else { "structure" };
    if problems.is_empty() {
        println!("fsck: {} episodes checked ({checked}), no problems", refs.len());
        Ok(())
    } else {
        anyhow::bail!("fsck: {} episodes checked ({checked}), {} problem(s)", refs.len(), problems.len())
    }
}

/// Folders of the media root that no episode refers to (an interrupted ingest, a deleted
/// episode); staging (`.staging`) aside.
fn orphans_of(root: &std::path::Path, keep: &HashSet<&str>) -> std::io::Result<Vec<Problem>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(root)?.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if !name.starts_with('.') && entry.path().is_dir() && !keep.contains(name.as_str()) {
            out.push(Problem {
                message: format!("{}: no episode refers to this folder", entry.path().display()),
                repairable: true,
            });
        }
    }
    out.sort_by(|a, b| a.message.cmp(&b.message));
    Ok(out)
}
