//! Ingest of many files at once (`cairn ingest DIR`, the bench): files side by side, as many
//! as `ingest_max_parsers` allows, each worker keeping one parser child
//! ([`super::session::Session`]) for all the files it takes. With small files the per-file
//! costs (starting a child, syncing, committing) are as large as the parse, so running
//! episodes side by side is what keeps every core busy: while one worker waits for its
//! disk or the database, another parses.
//!
//! Each file is still one ingest of its own ([`Ingestor::ingest_file`]'s steps): hashed,
//! parsed, checked, committed and inserted by itself, so one bad file is reported by name
//! and leaves nothing behind while the others go in.

use super::pipeline::{Ingestor, Outcome, Parser, Request};
use super::session::Session;
use super::staging::Progress;
use crate::db::StoreError;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

impl Ingestor {
    /// Ingests every file of `reqs`: for each, its outcomes as [`Ingestor::ingest_file`]
    /// gives them, in the order of `reqs`. `on_progress` gets the file's index with each
    /// report of its parse. Only a failure of the store is an `Err`.
    pub async fn ingest_files(
        &self,
        reqs: Vec<Request>,
        on_progress: impl Fn(usize, Progress) + Send + Sync + 'static,
    ) -> Result<Vec<Vec<Outcome>>, StoreError> {
        let on_progress = Arc::new(on_progress);
        let workers = self.parsers.available_permits().clamp(1, reqs.len().max(1));
        let next = AtomicUsize::new(0);
        let results: Mutex<Vec<Option<Vec<Outcome>>>> = Mutex::new(vec![None; reqs.len()]);
        let (next, results_ref, reqs, on_progress) = (&next, &results, &reqs, &on_progress);
        let worker = move |_: usize| async move {
            let mut parser = Parser::Shared(Box::new(Session::new(&self.exe, &self.limits)));
            let mut outcome = Ok(());
            loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(req) = reqs.get(i) else { break };
                let report = on_progress.clone();
                match self.ingest_file_with(req.clone(), move |p| report(i, p), &mut parser).await {
                    Ok(out) => {
                        if let Ok(mut r) = results_ref.lock() {
                            r[i] = Some(out);
                        }
                    }
                    Err(e) => {
                        outcome = Err(e);
                        break;
                    }
                }
            }
            // Ending the child waits for it: off the runtime's threads.
            let _ = tokio::task::spawn_blocking(move || drop(parser)).await;
            outcome
        };
        futures_util::future::try_join_all((0..workers).map(worker)).await?;
        let results = results.into_inner().map_err(|_| StoreError::Other(anyhow::anyhow!("a worker panicked")))?;
        Ok(results.into_iter().map(Option::unwrap_or_default).collect())
    }
}
