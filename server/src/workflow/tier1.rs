//! Tier 1: routes a project's episodes with confident pre-labels, when its protocol enables
//! it. Runs after pre-labels are imported and after a protocol is saved; an episode is routed
//! once (a later pre-label or protocol does not undo the decision) and never after a human
//! started it.

use crate::db::CurrentProtocol;
use crate::domain::Project;
use crate::domain::tier1;
use crate::error::Error;
use crate::state::AppState;

/// Routes every candidate of the project; returns how many episodes were routed.
pub async fn route(state: &AppState, project: &Project) -> Result<usize, Error> {
    let now = state.clock.now_ms();
    let CurrentProtocol { version, protocol } =
        state.store.current_protocol(project.id, project.task_type, now).await?;
    if !protocol.tier1.enabled {
        return Ok(0);
    }
    let rate = protocol.tier1.spot_check;
    let n = state
        .store
        .route_tier1(project.id, protocol.tier1.min_confidence, version, now, |candidates, routed| {
            tier1::plan(candidates, routed, rate, &mut rand::thread_rng())
        })
        .await?;
    if n > 0 {
        tracing::info!(project = project.id, routed = n, "tier 1 routed episodes with confident pre-labels");
    }
    Ok(n)
}
