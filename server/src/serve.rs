//! Opening the store and running the HTTP server until SIGINT/SIGTERM.

use crate::config::{Config, redact_url};
use crate::db::Store;
use crate::state::AppState;
use std::time::Duration;
use tokio::net::TcpListener;

/// Connects to the configured database and applies pending migrations.
pub async fn open_store(config: &Config) -> anyhow::Result<Store> {
    let store = Store::connect(&config.database_url, config.db_max_connections)
        .await
        .map_err(|e| anyhow::anyhow!("connecting to {}: {e}", redact_url(&config.database_url)))?;
    store.migrate().await.map_err(|e| anyhow::anyhow!("migrating {}: {e}", redact_url(&config.database_url)))?;
    // Every command opens the store; `serve` says so once, at info (`run`).
    tracing::debug!(backend = store.backend_name(), url = %redact_url(&config.database_url), "database ready");
    Ok(store)
}

/// Serves `state` on `listener` until `shutdown` resolves, then finishes in-flight requests.
/// Connections are served with the configured header-read and idle timeouts and connection
/// cap (`crate::http::listen`).
pub async fn serve_on(
    state: AppState,
    listener: TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    let janitor = tokio::spawn(janitor(state.clone()));
    // Every instance checks the episodes without a result, whoever ingested them.
    let checker = tokio::spawn(crate::workflow::checks::worker(state.clone()));
    // And runs the built-in detectors on them (pre-labels `cairn.contact`, `cairn.phases`, …).
    let detector = tokio::spawn(crate::workflow::detect::worker(state.clone()));
    let limits = crate::http::listen::Limits::of(&state.config);
    let result = crate::http::listen::serve(listener, crate::http::router(state.clone()), limits, shutdown).await;
    janitor.abort();
    checker.abort();
    detector.abort();
    state.store.close().await;
    result.map_err(Into::into)
}

/// `cairn serve`: binds, logs where to go, serves until a signal.
pub async fn run(config: Config) -> anyhow::Result<()> {
    let store = open_store(&config).await?;
    tracing::info!(backend = store.backend_name(), url = %redact_url(&config.database_url), "database ready");
    let listener =
        TcpListener::bind(config.listen).await.map_err(|e| anyhow::anyhow!("binding {}: {e}", config.listen))?;
    let addr = listener.local_addr()?;
    tracing::info!(%addr, data_dir = %config.data_dir.display(), secure_cookies = config.secure_cookies, "cairn {} listening on http://{addr}", env!("CARGO_PKG_VERSION"));
    let state = AppState::open(store, config).await?;
    match state.ingestor.sweep().await {
        Ok(0) => {}
        Ok(n) => tracing::info!(removed = n, "removed unfinished ingest leftovers from the media store"),
        Err(e) => tracing::warn!(error = %e, "media sweep failed"),
    }
    // The cheap form of `cairn fsck`: every episode's media folder (or bucket key) is there.
    match state.store.media_refs().await {
        Ok(refs) => {
            let missing = match state.media.missing(refs.iter().map(|r| (r.id, r.media_key.as_str()))).await {
                Ok(m) => m,
                Err(e) => {
                    tracing::warn!(error = %e, "media check failed");
                    Vec::new()
                }
            };
            if !missing.is_empty() {
                let first: Vec<String> = missing.iter().take(5).map(|id| id.to_string()).collect();
                tracing::warn!(
                    episodes = missing.len(),
                    first = %first.join(", "),
                    "media missing for some episodes: run `cairn fsck`"
                );
            } else {
                tracing::info!(episodes = refs.len(), "media folders present for every episode");
            }
        }
        Err(e) => tracing::warn!(error = %e, "media check failed"),
    }
    match crate::export::job::recover(&state).await {
        Ok(0) => {}
        Ok(n) => tracing::warn!(failed = n, "exports interrupted by the last shutdown marked failed, folders removed"),
        Err(e) => tracing::warn!(error = %e, "export recovery failed"),
    }
    // The reconciliation queue is synced where its inputs change (a submit, a protocol save);
    // a database written by an older Cairn, which synced on reads, is brought up to date once.
    match crate::workflow::reconcile::sync_all(&state).await {
        Ok(0) => {}
        Ok(n) => tracing::info!(opened = n, "reconciliation items opened for earlier disagreements"),
        Err(e) => tracing::warn!(error = ?e, "syncing the reconciliation queues failed"),
    }
    serve_on(state, listener, shutdown_signal()).await?;
    tracing::info!("shut down cleanly");
    Ok(())
}

/// Resolves on SIGINT (Ctrl-C) or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = term => {},
    }
    tracing::info!("shutdown signal received; finishing in-flight requests");
}

/// Deletes expired sessions, stale login-failure records and rejected submits past their
/// retention at start and every ten minutes. Safe to run in every instance at once: each pass
/// is an idempotent delete.
async fn janitor(state: AppState) {
    let mut tick = tokio::time::interval(Duration::from_secs(600));
    loop {
        tick.tick().await;
        let now = state.clock.now_ms();
        let ms = |d: Duration| i64::try_from(d.as_millis()).unwrap_or(i64::MAX);
        let c = &state.config;
        match state.store.purge_sessions(now - ms(c.session_idle), now - ms(c.session_absolute)).await {
            Ok(n) if n > 0 => tracing::info!(sessions = n, "purged expired sessions"),
            Ok(_) => {}
            Err(e) => tracing::warn!(error = %e, "session purge failed"),
        }
        if let Err(e) = state.store.clear_login_failures("", now - ms(c.login_window)).await {
            tracing::warn!(error = %e, "login-failure purge failed");
        }
        if let Some(keep) = c.rejected_submissions_retention {
            match state.store.purge_rejected_submissions(now - ms(keep)).await {
                Ok(n) if n > 0 => tracing::info!(submissions = n, "purged rejected submits past their retention"),
                Ok(_) => {}
                Err(e) => tracing::warn!(error = %e, "rejected-submit purge failed"),
            }
        }
    }
}
