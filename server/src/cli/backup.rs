//! `cairn backup DIR` and `cairn restore DIR`: thin front ends of [`crate::backup`], with
//! progress bars.

use crate::backup::{self, BackupError, BackupManifest, DATABASE};
use crate::clock::system_ms;
use crate::config::Config;
use crate::db::Store;
use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;

fn bar(total: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(total.max(1));
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {bytes}/{total_bytes} ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message(what.to_owned());
    bar
}

/// Runs `cairn backup DIR`.
pub async fn backup(config: &Config, dest: &Path) -> anyhow::Result<()> {
    if dest.exists() {
        bail!("{} exists already: a backup goes into a new folder", dest.display());
    }
    let store = crate::serve::open_store(config).await?;
    let partial = backup::partial_of(dest);
    let _ = std::fs::remove_dir_all(&partial);
    std::fs::create_dir_all(&partial).with_context(|| partial.display().to_string())?;
    let result = write(config, &store, dest, &partial).await;
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&partial);
    }
    let m = result?;
    let bytes: u64 = m.files.iter().map(|f| f.bytes).sum();
    println!("backup written to {}: {} files, {} bytes", dest.display(), m.files.len(), bytes);
    if m.database == "postgres" {
        println!("the database is PostgreSQL: dump it with pg_dump as docs/operations.md describes");
    }
    Ok(())
}

async fn write(config: &Config, store: &Store, dest: &Path, partial: &Path) -> anyhow::Result<BackupManifest> {
    let mut files = Vec::new();
    let database = if Store::sqlite_file(&config.database_url).is_some() {
        // The database first: every media folder its snapshot refers to exists already and
        // never changes (module docs).
        let db = partial.join(DATABASE);
        store.backup_into(&db).await.with_context(|| format!("{}: database snapshot", db.display()))?;
        let (bytes, sha256) = crate::export::manifest::hash_file(&db).with_context(|| db.display().to_string())?;
        files.push(backup::BackupFile { path: DATABASE.into(), bytes, sha256 });
        "sqlite"
    } else {
        "postgres"
    };
    let (data, into) = (config.data_dir.clone(), partial.to_path_buf());
    let media = tokio::task::spawn_blocking(move || -> Result<_, BackupError> {
        let bar = bar(backup::media_bytes(&data)?, "media");
        let files = backup::copy_media(&data, &into, &mut |n| bar.inc(n));
        bar.finish_and_clear();
        files
    })
    .await??;
    files.extend(media);
    files.sort_by(|a, b| a.path.cmp(&b.path));
    let m = BackupManifest {
        cairn_version: env!("CARGO_PKG_VERSION").into(),
        created_ms: system_ms(),
        database: database.into(),
        files,
    };
    backup::seal(partial, dest, &m)?;
    Ok(m)
}

/// Runs `cairn restore DIR` into the configured data folder (and SQLite file), which must hold
/// no database and no media yet.
pub async fn restore(config: &Config, from: &Path) -> anyhow::Result<()> {
    let db_file = Store::sqlite_file(&config.database_url);
    if let Some(f) = db_file.as_ref().filter(|f| f.exists()) {
        bail!("{} exists: restore only into a fresh data folder (no database yet)", f.display());
    }
    let media = config.data_dir.join("media");
    let has_media =
        std::fs::read_dir(&media).is_ok_and(|mut d| d.any(|e| e.is_ok_and(|e| e.file_name() != ".staging")));
    if has_media {
        bail!("{} holds media: restore only into a fresh data folder", media.display());
    }
    let m = backup::verify(from)?;
    match (m.database.as_str(), &db_file) {
        ("sqlite", None) => bail!("the backup holds a SQLite database but the configured database is PostgreSQL"),
        ("postgres", Some(_)) => bail!("the backup's database is PostgreSQL (restore its dump with pg_restore)"),
        _ => {}
    }
    std::fs::create_dir_all(&config.data_dir).with_context(|| config.data_dir.display().to_string())?;
    let partial = config.data_dir.join(".restore.partial");
    let _ = std::fs::remove_dir_all(&partial);
    let total: u64 = m.files.iter().map(|f| f.bytes).sum();
    let (src, dst) = (from.to_path_buf(), partial.clone());
    let copied = tokio::task::spawn_blocking(move || {
        let bar = bar(total, "restore");
        let r = backup::copy_back(&src, &m, &dst, &mut |n| bar.inc(n));
        bar.finish_and_clear();
        r.map(|()| m)
    })
    .await?;
    let m = match copied {
        Ok(m) => m,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&partial);
            return Err(e.into());
        }
    };
    // Media first, the database last: a folder with a database is a finished restore.
    let _ = std::fs::remove_dir_all(&media);
    if partial.join("media").exists() {
        std::fs::rename(partial.join("media"), &media).with_context(|| media.display().to_string())?;
    }
    if let Some(f) = &db_file {
        if let Some(parent) = f.parent() {
            std::fs::create_dir_all(parent).with_context(|| parent.display().to_string())?;
        }
        std::fs::rename(partial.join(DATABASE), f).with_context(|| f.display().to_string())?;
    }
    let _ = std::fs::remove_dir_all(&partial);
    // Opening runs the migrations: a backup of an older version comes up to date.
    crate::serve::open_store(config).await?;
    println!("restored {} files from {} into {}", m.files.len(), from.display(), config.data_dir.display());
    if m.database == "postgres" {
        println!("media restored; restore the database from its pg_dump with pg_restore (docs/operations.md)");
    }
    Ok(())
}
