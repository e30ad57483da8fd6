//! The dashboard's export section (leads and admins): each batch's readiness, the Export form
//! with its format choice, and the project's exports with their state and download link.
//! `POST /projects/{id}/exports` starts one and returns to the dashboard; a refusal (nothing
//! ready, a bad value) re-renders the dashboard with the reason.

use super::fmt_ms;
use crate::db::ExportRow;
use crate::domain::status::ExportState;
use crate::workflow::export::{BatchPlan, ExportRequest};
use serde::Deserialize;

/// A batch's readiness as the dashboard shows it.
pub struct ReadinessRow {
    /// Batch name.
    pub batch: String,
    /// `ready`, `reconcile`, `halted` or `not_ready` (the CSS state).
    pub state: &'static str,
    /// "ready to export", "3 items to reconcile", "halted", "not ready".
    pub label: String,
    /// Why, when not ready.
    pub reasons: String,
}

/// An export as the dashboard lists it.
pub struct ExportLine {
    /// Export id.
    pub id: i64,
    /// Format.
    pub format: String,
    /// `running`, `done` or `failed`.
    pub state: String,
    /// "12/40 episodes", "40 exported, 3 excluded", or the failure's reason.
    pub detail: String,
    /// When it started.
    pub when: String,
}

/// The export section's rows from the dashboard's readiness and exports.
pub fn section(batches: Vec<BatchPlan>, exports: Vec<ExportRow>) -> (Vec<ReadinessRow>, Vec<ExportLine>) {
    let readiness = batches
        .into_iter()
        .map(|b| {
            let label = match b.readiness.state {
                "ready" => "ready to export".to_owned(),
                "halted" => "halted".to_owned(),
                "reconcile" => b.readiness.reasons.first().cloned().unwrap_or_default(),
                _ => "not ready".to_owned(),
            };
            let reasons = if b.readiness.state == "not_ready" || b.readiness.state == "halted" {
                b.readiness.reasons.join("; ")
            } else {
                String::new()
            };
            ReadinessRow { batch: b.name, state: b.readiness.state, label, reasons }
        })
        .collect();
    (readiness, exports.into_iter().map(line).collect())
}

fn line(r: ExportRow) -> ExportLine {
    let detail = match r.state {
        ExportState::Running => format!("{}/{} episodes", r.done_episodes, r.total_episodes),
        ExportState::Done => {
            let n: i64 = r.excluded.values().sum();
            format!("{} exported, {n} excluded", r.exported)
        }
        ExportState::Failed => r.error.clone().unwrap_or_default(),
    };
    ExportLine { id: r.id, format: r.format, state: r.state.as_str().to_owned(), detail, when: fmt_ms(r.created_ms) }
}

/// The Export form.
#[derive(Deserialize)]
pub struct ExportForm {
    format: String,
    #[serde(default)]
    include_unready: Option<String>,
    #[serde(default)]
    images: Option<String>,
}

impl ExportForm {
    /// The request the form describes.
    pub fn request(&self) -> ExportRequest {
        ExportRequest {
            format: self.format.clone(),
            batches: None,
            include_unready: Some(self.include_unready.as_deref().is_some_and(|v| !v.is_empty())),
            min_weight: None,
            images: self.images.clone().filter(|s| !s.is_empty()),
        }
    }
}
