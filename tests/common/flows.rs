//! Shared flows of the workflow tests: annotation records and double annotation straight
//! through the store, so each test file states only what differs.

use cairn::db::Store;
use serde_json::{Value, json};

/// An annotation record: `success` and `score`, a failure cause exactly when it failed, no
/// segments or events, then `overrides` (an object) on top.
pub fn record(success: bool, score: i64, overrides: Value) -> Value {
    let mut r = json!({"success": success, "score": score,
        "failure_cause": if success { Value::Null } else { json!("grasp") },
        "borderline": false, "confidence": 0.8, "difficulty": 0.4, "instruction": "pick up the red cube",
        "segments": [], "events": [], "metadata": {}});
    if let (Some(base), Value::Object(extra)) = (r.as_object_mut(), overrides) {
        base.extend(extra);
    }
    r
}

/// Two annotators label the episodes `ids` through the store (`labels[i][slot]` is the
/// `(success, score)` of episode `ids[i]` by `users[slot]`), each record made by `make`, under
/// protocol version `version`. Returns nothing: what the test checks comes after.
pub async fn double_annotate(
    store: &Store,
    project: i64,
    ids: &[i64],
    users: [i64; 2],
    labels: &[[(bool, i64); 2]],
    make: impl Fn(bool, i64) -> Value,
    version: i64,
) {
    for (slot, user) in users.iter().enumerate() {
        for _ in 0..labels.len() {
            let a = store.next_assignment_with(project, *user, 2, 0).await.expect("next").expect("an assignment");
            let i = ids.iter().position(|id| *id == a.episode_id).expect("one of ours");
            let (s, score) = labels[i][slot];
            store.submit(&a, &make(s, score).to_string(), s, "[]", version, 0).await.expect("submit");
        }
    }
}
