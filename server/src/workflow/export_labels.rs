//! Each exported episode's final label and training weight (`docs/export.md`): what one batch
//! needs read in one step ([`read`], the database's part, run ahead of the writer by the export
//! job) and decided in another ([`decide`], pure CPU work on the blocking pool), so that
//! reading batch k + 1 overlaps deciding and writing batch k.

use super::export::Plan;
use crate::db::{ItemRow, LabelRow, RouteRow};
use crate::domain::annotation::Record;
use crate::domain::final_label::{self, Exclusion, Route, Stored, Tolerances};
use crate::domain::status::{ItemStatus, SpotCheckOutcome};
use crate::domain::tier1;
use crate::error::Error;
use crate::export::episode::FinalLabel;
use crate::state::AppState;
use std::collections::HashMap;

/// One episode's outcome: its final label and weight, or why it is not exported.
pub type Outcome = Result<(FinalLabel, f64), Exclusion>;

/// What deciding one batch's labels reads: its accepted annotations by episode, its
/// reconciliation items, tier-1 routes and lead exclusions.
pub struct BatchLabels {
    labels: HashMap<i64, Vec<LabelRow>>,
    items: HashMap<i64, ItemRow>,
    routes: HashMap<i64, RouteRow>,
    excluded: HashMap<i64, String>,
}

/// Reads what [`decide`] needs for batch `batch_id`. The four reads run concurrently (each on
/// its own pooled connection).
pub async fn read(state: &AppState, batch_id: i64) -> Result<BatchLabels, Error> {
    let store = &state.store;
    let (rows, items, routes, excluded) = tokio::try_join!(
        store.batch_labels(batch_id),
        store.batch_items(batch_id),
        store.batch_routes(batch_id),
        store.batch_exclusions(batch_id),
    )?;
    let mut labels: HashMap<i64, Vec<LabelRow>> = HashMap::with_capacity(rows.len() / 2 + 1);
    for l in rows {
        labels.entry(l.episode_id).or_default().push(l);
    }
    Ok(BatchLabels {
        labels,
        items: items.into_iter().map(|i| (i.episode_id, i)).collect(),
        routes: routes.into_iter().map(|r| (r.episode_id, r)).collect(),
        excluded: excluded.into_iter().collect(),
    })
}

/// Who made an annotation, under which protocol, in how much active time: what a final label
/// records besides the record itself.
struct Provenance {
    username: String,
    protocol_version: Option<i64>,
    active_ms: i64,
}

/// Decides each of `episodes` (of the batch `read` was read for), in the order given.
pub fn decide(plan: &Plan, mut read: BatchLabels, episodes: &[i64]) -> Vec<(i64, Outcome)> {
    let p = &plan.protocol;
    let tol = Tolerances { boundary_frames: p.thresholds.boundary_frames, event_frames: p.thresholds.event_frames };
    let mut out = Vec::with_capacity(episodes.len());
    for &id in episodes {
        // The records move into the rule; what the label needs besides stays with `rows`.
        let (records, rows): (Vec<Record>, Vec<Provenance>) = read
            .labels
            .remove(&id)
            .unwrap_or_default()
            .into_iter()
            .map(|r| {
                let from =
                    Provenance { username: r.username, protocol_version: r.protocol_version, active_ms: r.active_ms };
                (r.record.into_inner(), from)
            })
            .unzip();
        let item = read.items.get(&id);
        let reconciled = match item.and_then(|i| i.final_record.as_ref()) {
            Some(r) if item.is_some_and(|i| i.status == ItemStatus::Resolved) => Some(r.0.clone()),
            _ => None,
        };
        let route = read.routes.get(&id);
        let stored = Stored {
            reconciled,
            open_item: item.is_some_and(|i| i.status == ItemStatus::Open),
            route: match route {
                Some(r) if r.route == tier1::Route::AutoAccepted => Route::AutoAccepted(prelabel_record(r)),
                Some(r) if r.route == tier1::Route::SpotCheck => {
                    Route::SpotCheck(r.outcome.map(|o| o == SpotCheckOutcome::Agreed))
                }
                _ => Route::Tier2,
            },
            annotations: records,
            overlap: usize::try_from(p.overlap).unwrap_or(2),
        };
        let outcome = final_label::decide(&stored, tol).map(|d| {
            let versions = d.from.iter().filter_map(|&i| rows[i].protocol_version).max();
            let mut annotators: Vec<String> = d.from.iter().map(|&i| rows[i].username.clone()).collect();
            if let Some(reviewer) = item.and_then(|i| i.resolver.clone()).filter(|_| stored.reconciled.is_some()) {
                annotators.push(reviewer);
            }
            let weight = p.weights.weight(d.record.score);
            let label = FinalLabel {
                annotation_ms: d.from.iter().map(|&i| rows[i].active_ms).sum(),
                protocol_version: route
                    .filter(|_| d.from.is_empty())
                    .map(|r| r.protocol_version)
                    .or(versions)
                    .unwrap_or(plan.protocol_version),
                record: d.record,
                tier: d.tier,
                annotators,
                instructions: d.instructions,
            };
            (label, weight)
        });
        let outcome = match outcome {
            _ if read.excluded.contains_key(&id) => {
                let reason = read.excluded.get(&id).map_or("", String::as_str);
                match reason.strip_prefix("check: ") {
                    Some(why) => Err(Exclusion { code: "check_excluded", detail: format!("an episode check: {why}") }),
                    None => Err(Exclusion { code: "excluded", detail: format!("excluded by a lead: {reason}") }),
                }
            }
            Ok((_, w)) if w < plan.options.min_weight => Err(Exclusion {
                code: "below_min_weight",
                detail: format!("weight {w} is below {}", plan.options.min_weight),
            }),
            other => other,
        };
        out.push((id, outcome));
    }
    out
}

/// The record of a pre-label accepted automatically: its success call and confidence, the
/// end of the success or failure band as partial credit (a binary classifier gives no
/// partial credit), no failure cause or difficulty estimate, and its optional instruction,
/// segments and events.
fn prelabel_record(r: &RouteRow) -> Record {
    let extra = r.extra.clone().map(crate::db::Json::into_inner).unwrap_or_default();
    Record {
        success: r.success,
        score: if r.success { 100 } else { 0 },
        failure_cause: None,
        borderline: false,
        confidence: r.confidence,
        difficulty: 0.0,
        instruction: extra.instruction.unwrap_or_default(),
        segments: extra.segments.unwrap_or_default(),
        events: extra.events.unwrap_or_default(),
        metadata: serde_json::Map::new(),
    }
}
