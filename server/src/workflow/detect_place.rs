//! The place rule over a project's batches (`domain::detect::place`): after an episode's
//! detectors ran, every success of the project is re-judged by where it set the object down,
//! as the batch outlier check re-judges durations. Each is compared with its batch's usual
//! place pose when the batch has `place::MIN_BATCH` poses, else with the project's (a batch of
//! four, as the demo's, is too few to tell a misplace from the spread), so a verdict changes
//! as episodes arrive. A success whose pose is far becomes a failure, below tier 1's
//! confidence so that a person looks, with the reason; one that is no longer far gets the
//! signals' own call back. The poses live in `place_poses`, so this reads no pre-label.

use crate::domain::detect::DETECT_VERSION;
use crate::domain::detect::place::{Far, PlacePose, far_poses, usual};
use crate::domain::detect::success::SuccessCall;
use crate::error::Result;
use crate::state::AppState;
use std::collections::BTreeMap;

/// The confidence of a success the place rule turned into a failure: below tier 1's default
/// 0.9, so that a person confirms it.
pub const MISPLACED_CONFIDENCE: f64 = 0.7;

/// The call for an episode whose signals said `own`, given whether its pose is far from the
/// usual one of its `scope` (`batch` or `project`).
pub fn verdict(own: &SuccessCall, far: Option<&Far>, scope: &str) -> SuccessCall {
    match far {
        Some(f) if own.success => SuccessCall {
            success: false,
            confidence: MISPLACED_CONFIDENCE,
            reason: format!(
                "{}, but set down far from where this {scope} usually places: {:.1} typical distances from the \
                 usual place pose of {} episodes",
                own.reason, f.ratio, f.batch
            ),
            judged: own.judged,
        },
        _ => own.clone(),
    }
}

/// The signals' own call as `detect::labels` stores it (`signals` of the `cairn.success` row
/// and of `place_poses`).
pub fn signals_json(c: &SuccessCall) -> serde_json::Value {
    serde_json::json!({"success": c.success, "confidence": c.confidence, "reason": c.reason, "judged": c.judged})
}

fn parse_call(s: &str) -> Option<SuccessCall> {
    let v: serde_json::Value = serde_json::from_str(s).ok()?;
    Some(SuccessCall {
        success: v["success"].as_bool()?,
        confidence: v["confidence"].as_f64()?,
        reason: v["reason"].as_str()?.to_owned(),
        judged: v["judged"].as_bool()?,
    })
}

/// Re-judges the successes of project `project_id` by their place poses; stores the calls
/// that changed and returns them (episode, new call).
pub async fn rejudge(state: &AppState, project_id: i64) -> Result<Vec<(i64, SuccessCall)>> {
    let mut rows = Vec::new();
    for (episode, batch, pose, signals, far) in state.store.project_place_poses(project_id).await? {
        // A row that does not parse (written by another version) takes no part.
        let (Ok(pose), Some(own)) = (serde_json::from_str::<PlacePose>(&pose), parse_call(&signals)) else { continue };
        rows.push((episode, batch, pose, own, far));
    }
    let project: Vec<&PlacePose> = rows.iter().map(|r| &r.2).collect();
    let mut batches: BTreeMap<i64, Vec<usize>> = BTreeMap::new();
    for (i, r) in rows.iter().enumerate() {
        batches.entry(r.1).or_default().push(i);
    }
    let mut changed = Vec::new();
    for members in batches.values() {
        let own: Vec<&PlacePose> = members.iter().map(|&i| &rows[i].2).collect();
        let (reference, scope) = if usual(&own).is_some() { (&own, "batch") } else { (&project, "project") };
        for (&i, far) in members.iter().zip(far_poses(&own, reference)) {
            let (episode, _, _, call, was_far) = &rows[i];
            if far.is_some() == *was_far {
                continue;
            }
            let c = verdict(call, far.as_ref(), scope);
            let restated = (c.success, c.confidence, c.judged, c.reason.as_str());
            state.store.restate_success(*episode, DETECT_VERSION, restated, far.is_some()).await?;
            changed.push((*episode, c));
        }
    }
    Ok(changed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_far_success_becomes_a_failure_below_tier_one_and_a_failure_stays() {
        let own = SuccessCall { success: true, confidence: 0.9, reason: "held, then released".into(), judged: true };
        let far = Far { ratio: 5.27, batch: 10 };
        let v = verdict(&own, Some(&far), "project");
        assert!(!v.success && v.judged);
        assert!(v.confidence < 0.9);
        assert!(v.reason.contains("where this project usually places: 5.3 typical distances"), "{}", v.reason);
        assert!(v.reason.contains("of 10 episodes"), "{}", v.reason);
        assert_eq!(verdict(&own, None, "batch"), own);
        assert_eq!(parse_call(&signals_json(&own).to_string()), Some(own.clone()));
        let failed = SuccessCall { success: false, ..own };
        assert_eq!(verdict(&failed, Some(&far), "batch"), failed);
    }
}
