//! The failure-cause distribution a lead reads on the dashboard, per batch and per operator
//! (the episode's operator, from its file): of the annotations, how many call the episode a
//! failure and for which cause, so "40% grasp failures" points at the operator to retrain or
//! the batch to look at.

use crate::db::BatchAnnotation;
use crate::domain::protocol::FAILURE_CAUSES;
use std::collections::{BTreeMap, HashMap};

/// One group's counts.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CauseRow {
    /// The batch or operator name ("unknown operator" when the file names none).
    pub group: String,
    /// Annotations counted.
    pub annotations: usize,
    /// Of them, failures per cause, in the order of [`FAILURE_CAUSES`].
    pub by_cause: [usize; 5],
}

impl CauseRow {
    /// Failures of any cause.
    pub fn failures(&self) -> usize {
        self.by_cause.iter().sum()
    }
}

/// Per batch and per operator (both by name): the annotations and their failures by cause.
/// `operators` maps an episode to its operator.
pub fn distribution(rows: &[BatchAnnotation], operators: &HashMap<i64, String>) -> (Vec<CauseRow>, Vec<CauseRow>) {
    let mut batches: BTreeMap<String, CauseRow> = BTreeMap::new();
    let mut people: BTreeMap<String, CauseRow> = BTreeMap::new();
    let row = |group: &str| CauseRow { group: group.to_owned(), annotations: 0, by_cause: [0; 5] };
    for r in rows {
        let operator = operators.get(&r.episode_id).map_or("unknown operator", String::as_str);
        let cause = r.record.0.failure_cause.as_deref().and_then(|c| FAILURE_CAUSES.iter().position(|x| *x == c));
        for (map, key) in [(&mut batches, r.batch.as_str()), (&mut people, operator)] {
            let e = map.entry(key.to_owned()).or_insert_with(|| row(key));
            e.annotations += 1;
            if let (false, Some(i)) = (r.record.0.success, cause) {
                e.by_cause[i] += 1;
            }
        }
    }
    (batches.into_values().collect(), people.into_values().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::db::Json;

    fn ann(batch: &str, episode: i64, cause: Option<&str>) -> BatchAnnotation {
        let record = serde_json::json!({"success": cause.is_none(), "score": if cause.is_none() { 90 } else { 10 },
            "failure_cause": cause, "confidence": 0.8, "difficulty": 0.2});
        BatchAnnotation {
            batch_id: 1,
            batch: batch.into(),
            episode_id: episode,
            frame_count: 10,
            user_id: 1,
            slot: 0,
            annotation_id: episode,
            record: Json(serde_json::from_value(record).expect("record")),
            protocol_version: Some(1),
            created_ms: 0,
        }
    }

    #[test]
    fn failures_are_counted_by_cause_per_batch_and_per_operator() {
        let rows = [
            ann("b1", 1, Some("grasp")),
            ann("b1", 1, Some("grasp")),
            ann("b1", 2, None),
            ann("b2", 3, Some("timeout")),
            ann("b2", 4, None),
        ];
        let operators: HashMap<i64, String> =
            [(1, "ada".to_owned()), (2, "ada".to_owned()), (3, "bo".to_owned())].into();
        let (batches, people) = distribution(&rows, &operators);
        assert_eq!(batches[0], CauseRow { group: "b1".into(), annotations: 3, by_cause: [0, 2, 0, 0, 0] });
        assert_eq!(batches[1], CauseRow { group: "b2".into(), annotations: 2, by_cause: [0, 0, 0, 0, 1] });
        let names: Vec<(&str, usize, usize)> =
            people.iter().map(|p| (p.group.as_str(), p.annotations, p.failures())).collect();
        assert_eq!(names, [("ada", 3, 2), ("bo", 1, 1), ("unknown operator", 1, 0)]);
    }
}
