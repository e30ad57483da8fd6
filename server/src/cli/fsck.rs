//! `cairn fsck [--deep] [--repair]`: a thin front end of [`crate::fsck`] with a progress bar,
//! over the local media folder or the bucket, whichever the configuration names.
//! Exits non-zero while problems remain.

use crate::config::Config;
use crate::fsck::{self, Problem};
use crate::media::Source;
use crate::media::bucket::{Bucket, COMPLETE};
use crate::state::AppState;
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::HashSet;

/// Runs `cairn fsck`.
pub async fn run(config: Config, deep: bool, repair: bool) -> anyhow::Result<()> {
    let store = crate::serve::open_store(&config).await?;
    let state = AppState::open(store, config).await?;
    let refs = state.store.media_refs().await?;
    let bar = ProgressBar::new(refs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("fsck [{bar:40}] {pos}/{len} episodes ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut problems = Vec::new();
    for r in &refs {
        let detail = state.episode(r.id).await?;
        let found = match state.media.bucket() {
            None => {
                let dir = state.media.local().dir(&r.media_key);
                tokio::task::spawn_blocking(move || fsck::check_episode(&Source::Folder(&dir), &detail, deep)).await?
            }
            // Without its marker a key's upload never finished: its objects are not to be read.
            Some(b) if !b.exists(&r.media_key).await? => vec![format!(
                "{}: the upload is incomplete or missing (no {COMPLETE} object)",
                Source::Bucket(b, &r.media_key).display("")
            )],
            Some(b) => {
                let (b, key) = (b.clone(), r.media_key.clone());
                tokio::task::spawn_blocking(move || fsck::check_episode(&Source::Bucket(&b, &key), &detail, deep))
                    .await?
            }
        };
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
    let mut orphans = unreferenced(&state, &keep).await?;
    if repair && orphans.iter().any(|p| p.repairable) {
        let removed = state.ingestor.sweep().await?;
        println!("repair: removed {removed} abandoned folder(s), key(s) and file(s)");
        orphans = unreferenced(&state, &keep).await?;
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

/// Media no episode refers to: folders of the local media root, or keys of the bucket.
async fn unreferenced(state: &AppState, keep: &HashSet<&str>) -> anyhow::Result<Vec<Problem>> {
    match state.media.bucket() {
        None => Ok(orphans_of(state.media.local().root(), keep)?),
        Some(b) => bucket_orphans(b, keep).await,
    }
}

/// Keys of the bucket that no episode refers to. One younger than `s3_sweep_grace_secs` is
/// not reported: it may be an ingest on another instance between its upload and its row,
/// which is also why the sweep leaves it.
async fn bucket_orphans(b: &Bucket, keep: &HashSet<&str>) -> anyhow::Result<Vec<Problem>> {
    let grace = b.settings().sweep_grace;
    let now = std::time::SystemTime::now();
    let mut out: Vec<Problem> = Vec::new();
    let mut young = 0;
    for (key, objects) in b.inventory().await? {
        if keep.contains(key.as_str()) {
            continue;
        }
        if now.duration_since(objects.newest).is_ok_and(|age| age >= grace) {
            let state = if objects.complete { "complete" } else { "incomplete" };
            out.push(Problem {
                message: format!(
                    "{}: no episode refers to this key ({state} upload)",
                    Source::Bucket(b, &key).display("")
                ),
                repairable: true,
            });
        } else {
            young += 1;
        }
    }
    if young > 0 {
        println!(
            "note: {young} unreferenced key(s) newer than s3_sweep_grace_secs ({} s) left alone: ingests in flight, \
             or swept once older",
            grace.as_secs()
        );
    }
    out.sort_by(|a, b| a.message.cmp(&b.message));
    Ok(out)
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
