//! What the episode player (static/js/reconcile/main.js) needs from the pages that show it:
//! the reconcile item (two annotators) and the episode page (every annotation, and the final
//! record). The data goes in one `data-player` attribute, so the script computes nothing the
//! server already decided.

use crate::domain::annotation::Record;
use crate::domain::differences::Difference;
use crate::domain::protocol_spec::Protocol;
use crate::domain::status::SpotCheckOutcome;
use crate::domain::tier1::Route;
use crate::error::Error;
use crate::state::AppState;

/// The player's data: the episode to load, one lane per side (`names[i]`, `sides[i]`), the
/// protocol's phases and events, the tolerances, and the differences between sides 0 and 1.
pub fn player_json(
    episode: i64,
    names: &[&str],
    sides: &[&Record],
    protocol: &Protocol,
    diffs: &[Difference],
) -> String {
    let marks: Vec<serde_json::Value> =
        sides.iter().map(|r| serde_json::json!({"segments": r.segments, "events": r.events})).collect();
    serde_json::json!({
        "episode": episode,
        "names": names,
        "protocol": {"phases": protocol.phases, "events": protocol.events, "bimanual": protocol.bimanual},
        "tolerance": {"boundary": protocol.thresholds.boundary_frames, "event": protocol.thresholds.event_frames},
        "marks": marks,
        "differences": diffs,
    })
    .to_string()
}

/// The pre-label line of an episode: reviewers are not blind, and an escalated episode is one
/// where the automation and a human already disagreed (or a lead sent it to tier 2).
pub async fn prelabel_line(state: &AppState, episode: i64) -> Result<Option<String>, Error> {
    let Some(crate::db::BestPrelabel { success, confidence, source }) = state.store.prelabel(episode).await? else {
        return Ok(None);
    };
    let call = if success { "success" } else { "failure" };
    let mut line = format!("Pre-label: {call}, confidence {confidence:.2} ({source})");
    match state.store.episode_route(episode).await? {
        Some(r) if r.route == Route::Escalated && r.outcome == Some(SpotCheckOutcome::Disagreed) => {
            line.push_str(" — a tier-1 spot-check disputed it, so the episode went to full tier-2 annotation");
        }
        Some(r) if r.route == Route::Escalated => line.push_str(" — a lead sent it to full tier-2 annotation"),
        Some(r) if r.route == Route::AutoAccepted => line.push_str(" — accepted on it (tier 1)"),
        _ => {}
    }
    Ok(Some(line))
}
