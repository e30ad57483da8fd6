//! A reviewer's decision, field by field: the final record built from "take A", "take B" or an
//! edit for each field on which the two annotations differ. Identical fields are taken as they
//! are; a differing field nobody chose is refused (one click must not make A's record final),
//! and so is a combination that contradicts itself (success taken from one side, a failure
//! cause from the other): the reviewer is told why, nothing is silently dropped.

use super::annotation::Record;
use super::validate::FieldError;
use std::collections::BTreeMap;

/// One field of the comparison: its key in forms, its name for people, and whether the
/// reviewer may type a value instead of taking a side.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    /// Form key (`take_<key>`, `edit_<key>`).
    pub key: &'static str,
    /// What the page calls it.
    pub name: &'static str,
    /// An edit is allowed.
    pub editable: bool,
}

/// Every field of a record, in the page's order.
pub const FIELDS: [Field; 10] = [
    Field { key: "success", name: "Success", editable: false },
    Field { key: "failure_cause", name: "Failure cause", editable: false },
    Field { key: "score", name: "Partial credit", editable: true },
    Field { key: "borderline", name: "Borderline", editable: false },
    Field { key: "confidence", name: "Confidence", editable: false },
    Field { key: "difficulty", name: "Difficulty", editable: false },
    Field { key: "instruction", name: "Instruction", editable: true },
    Field { key: "segments", name: "Segments", editable: false },
    Field { key: "events", name: "Events", editable: false },
    Field { key: "metadata", name: "Protocol fields", editable: false },
];

/// A reviewer's choice for one field.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Choice {
    /// Annotator A's value.
    A,
    /// Annotator B's value.
    B,
    /// A typed value (editable fields only).
    Edit(String),
}

/// A field's value as the page shows it (and as "differs" compares it).
pub fn shown(r: &Record, key: &str) -> String {
    match key {
        "success" => if r.success { "success" } else { "failure" }.to_owned(),
        "failure_cause" => r.failure_cause.clone().unwrap_or_else(|| "none".to_owned()),
        "score" => r.score.to_string(),
        "borderline" => if r.borderline { "yes" } else { "no" }.to_owned(),
        "confidence" => r.confidence.to_string(),
        "difficulty" => r.difficulty.to_string(),
        "instruction" => r.instruction.clone(),
        "segments" => r
            .segments
            .iter()
            .map(|s| format!("{} [{}, {})", s.phase, s.start_frame, s.end_frame))
            .collect::<Vec<_>>()
            .join("; "),
        "events" => r.events.iter().map(|e| format!("{} @ {}", e.kind, e.frame)).collect::<Vec<_>>().join("; "),
        "metadata" if r.metadata.is_empty() => "none".to_owned(),
        "metadata" => serde_json::Value::Object(r.metadata.clone()).to_string(),
        _ => String::new(),
    }
}

/// Whether the two annotations differ on `key` (exactly, not as rounded for display).
pub fn differs(a: &Record, b: &Record, key: &str) -> bool {
    match key {
        "success" => a.success != b.success,
        "failure_cause" => a.failure_cause != b.failure_cause,
        "score" => a.score != b.score,
        "borderline" => a.borderline != b.borderline,
        "confidence" => a.confidence.to_bits() != b.confidence.to_bits(),
        "difficulty" => a.difficulty.to_bits() != b.difficulty.to_bits(),
        "instruction" => a.instruction != b.instruction,
        "segments" => a.segments != b.segments,
        "events" => a.events != b.events,
        "metadata" => a.metadata != b.metadata,
        _ => false,
    }
}

fn side_name(c: &Choice) -> &'static str {
    if *c == Choice::B { "B" } else { "A" }
}

/// The final record from `choices` (by field key). Refused, naming the field: a differing
/// field without a choice, an edit of a field that takes none, an edit that is not a value,
/// and success and failure cause taken so that they contradict each other.
pub fn final_record(a: &Record, b: &Record, choices: &BTreeMap<String, Choice>) -> Result<Record, FieldError> {
    let missing: Vec<&str> =
        FIELDS.iter().filter(|f| differs(a, b, f.key) && !choices.contains_key(f.key)).map(|f| f.name).collect();
    if !missing.is_empty() {
        return Err(FieldError {
            field: "choices".into(),
            message: format!("choose A, B or an edit for every field that differs: {}", missing.join(", ")),
        });
    }
    // Identical fields take A's value (the same as B's), whatever was sent for them.
    let pick = |key: &str| match choices.get(key) {
        Some(Choice::B) if differs(a, b, key) => b,
        _ => a,
    };
    for f in FIELDS.iter().filter(|f| !f.editable) {
        if matches!(choices.get(f.key), Some(Choice::Edit(_))) {
            return Err(FieldError { field: f.key.into(), message: format!("{} takes A or B, not an edit", f.name) });
        }
    }
    let score = match choices.get("score") {
        Some(Choice::Edit(s)) => s.trim().parse::<i64>().map_err(|_| FieldError {
            field: "score".into(),
            message: format!("partial credit: {s:?} is not a whole number"),
        })?,
        _ => pick("score").score,
    };
    let instruction = match choices.get("instruction") {
        Some(Choice::Edit(s)) => s.trim().to_owned(),
        _ => pick("instruction").instruction.clone(),
    };
    let (success, cause) = (pick("success").success, pick("failure_cause").failure_cause.clone());
    let from = |key: &str| choices.get(key).map_or("both", side_name);
    match (success, &cause) {
        (true, Some(c)) => {
            return Err(FieldError {
                field: "failure_cause".into(),
                message: format!(
                    "success is taken from {} (succeeded) but the failure cause from {} ({c}): a successful \
                     episode has no failure cause; take both from the same side",
                    from("success"),
                    from("failure_cause")
                ),
            });
        }
        (false, None) => {
            return Err(FieldError {
                field: "failure_cause".into(),
                message: format!(
                    "success is taken from {} (failed) but the failure cause from {} (none): a failed \
                     episode needs its cause; take both from the same side",
                    from("success"),
                    from("failure_cause")
                ),
            });
        }
        _ => {}
    }
    Ok(Record {
        success,
        score,
        failure_cause: cause,
        borderline: pick("borderline").borderline,
        confidence: pick("confidence").confidence,
        difficulty: pick("difficulty").difficulty,
        instruction,
        segments: pick("segments").segments.clone(),
        events: pick("events").events.clone(),
        metadata: pick("metadata").metadata.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(v: serde_json::Value) -> Record {
        let mut base = serde_json::json!({"success": true, "score": 90, "confidence": 0.8, "difficulty": 0.2,
            "instruction": "pick up the cube", "segments": [{"phase": "reach", "start_frame": 0, "end_frame": 9}],
            "events": [{"type": "first_contact", "frame": 4}]});
        if let (Some(b), Some(o)) = (base.as_object_mut(), v.as_object()) {
            b.extend(o.clone());
        }
        serde_json::from_value(base).expect("record")
    }

    fn choose(pairs: &[(&str, Choice)]) -> BTreeMap<String, Choice> {
        pairs.iter().map(|(k, c)| ((*k).to_owned(), c.clone())).collect()
    }

    #[test]
    fn every_differing_field_needs_a_choice_and_identical_ones_are_taken() {
        let a = rec(serde_json::json!({}));
        let b = rec(serde_json::json!({"score": 70, "instruction": "grab the cube"}));
        let err = final_record(&a, &b, &BTreeMap::new()).expect_err("nothing chosen");
        assert_eq!(err.field, "choices");
        assert!(err.message.ends_with("Partial credit, Instruction"), "{}", err.message);
        let r = final_record(&a, &b, &choose(&[("score", Choice::B), ("instruction", Choice::A)])).expect("chosen");
        assert_eq!((r.score, r.instruction.as_str()), (70, "pick up the cube"));
        assert_eq!(r.segments, a.segments, "identical: taken as they are");
        // A "B" for an identical field changes nothing; an edit replaces the value.
        let r = final_record(
            &a,
            &b,
            &choose(&[("score", Choice::Edit(" 85 ".into())), ("instruction", Choice::B), ("events", Choice::B)]),
        )
        .expect("edited");
        assert_eq!((r.score, r.instruction.as_str(), r.events.clone()), (85, "grab the cube", a.events.clone()));
        let bad = final_record(&a, &b, &choose(&[("score", Choice::Edit("high".into())), ("instruction", Choice::A)]));
        assert_eq!(bad.map_err(|e| e.field), Err("score".into()));
        let bad = final_record(
            &a,
            &b,
            &choose(&[("score", Choice::A), ("instruction", Choice::A), ("success", Choice::Edit("x".into()))]),
        );
        assert_eq!(bad.map_err(|e| e.field), Err("success".into()));
    }

    #[test]
    fn contradicting_choices_are_refused_with_the_reason() {
        let a = rec(serde_json::json!({}));
        let b = rec(serde_json::json!({"success": false, "failure_cause": "grasp", "score": 30}));
        let both = |s: Choice, c: Choice| choose(&[("success", s), ("failure_cause", c), ("score", Choice::A)]);
        let err = final_record(&a, &b, &both(Choice::A, Choice::B)).expect_err("success with a cause");
        assert_eq!(err.field, "failure_cause");
        assert!(
            err.message.contains("success is taken from A (succeeded) but the failure cause from B (grasp)"),
            "{}",
            err.message
        );
        let err = final_record(&a, &b, &both(Choice::B, Choice::A)).expect_err("failure without a cause");
        assert!(err.message.contains("from B (failed) but the failure cause from A (none)"), "{}", err.message);
        let r = final_record(&a, &b, &both(Choice::B, Choice::B)).expect("consistent");
        assert_eq!((r.success, r.failure_cause.as_deref(), r.score), (false, Some("grasp"), 90));
    }

    #[test]
    fn differences_are_exact_and_shown_in_full() {
        let a = rec(serde_json::json!({"confidence": 0.801}));
        let b = rec(serde_json::json!({"confidence": 0.8}));
        assert!(differs(&a, &b, "confidence"));
        assert_ne!(shown(&a, "confidence"), shown(&b, "confidence"), "a difference is visible");
        assert!(FIELDS.iter().all(|f| !differs(&a, &a.clone(), f.key)));
        assert_eq!(shown(&a, "segments"), "reach [0, 9)");
    }
}
