//! The service layer, between the front ends (API handlers, pages, CLI) and the store.
//!
//! The rule: every state-changing operation and every cross-table read model lives here, takes
//! the caller and checks [`crate::authz`] itself, so the API and the pages cannot disagree about
//! what is allowed. The rules are pure functions in [`crate::domain`]; this layer loads,
//! decides (by calling them) and writes. It never reaches up into the HTTP layer (`tests/layers.rs`).
//!
//! - [`submit`]: the submit of an annotation (validation, idempotency, gates, durable write,
//!   re-measure) and the view-analytics heartbeat, checked against
//!   [`crate::deliveries`] (the frames the server sent); [`next`]: handing out work.
//! - [`agreement`], [`history`]: the agreement report and its course over time.
//! - [`holds`]: halting a batch whose agreement is too low, re-opening it under a revision.
//! - [`reconcile`]: the reconciliation queue, synced where its inputs change.
//! - [`tier1`]: routing confident pre-labels; [`prelabels`]: importing them; [`bulk`]: a lead's
//!   bulk actions on selected episodes (approve, tier 2, exclude, include); [`browse`]: the
//!   episode browser's read model; [`checks`]: the episode checks (tier 0), in the background
//!   and on demand; [`corrections`]: the automation's correction rates and the detectors'
//!   evaluation; [`suggestions`]: the detectors' output on the annotate page, when the
//!   protocol lets annotators see it.
//! - [`protocols`], [`projects`], [`accounts`]: protocol versions, projects and members, a
//!   user's own password and tokens.
//! - [`audit`]: the audit log of accounts, memberships, protocols, re-opens, pre-label imports
//!   and exports.
//! - [`export`]: export plans (batch readiness, each episode's final label and weight);
//!   [`export_jobs`]: starting, listing, reading and downloading exports.

pub mod accounts;
pub mod agreement;
pub mod audit;
pub mod browse;
pub mod bulk;
pub mod check_media;
pub mod checks;
pub mod corrections;
pub mod dashboard;
pub mod detect;
pub mod detect_fit;
pub mod detect_place;
mod detect_signals;
pub mod export;
pub mod export_jobs;
pub mod export_labels;
pub mod failure_causes;
pub mod history;
pub mod holds;
pub mod next;
pub mod prelabels;
pub mod projects;
pub mod protocols;
pub mod reconcile;
pub mod remeasure;
pub mod skips;
pub mod submit;
pub mod suggestions;
pub mod summaries;
pub mod tier1;
pub mod timing;
pub mod users;

use crate::db::BatchAnnotation;
use crate::domain::annotation::Record;
use std::collections::BTreeMap;

/// One batch's annotations: episode → (reference frames, records in slot order).
pub type Episodes = BTreeMap<i64, (i64, Vec<Record>)>;

/// Annotations grouped by (batch name, batch id), keeping those `keep` accepts.
pub fn group(rows: &[BatchAnnotation], keep: impl Fn(&BatchAnnotation) -> bool) -> BTreeMap<(String, i64), Episodes> {
    let mut out: BTreeMap<(String, i64), Episodes> = BTreeMap::new();
    for r in rows.iter().filter(|r| keep(r)) {
        out.entry((r.batch.clone(), r.batch_id))
            .or_default()
            .entry(r.episode_id)
            .or_insert((r.frame_count, Vec::new()))
            .1
            .push(r.record.0.clone());
    }
    out
}
