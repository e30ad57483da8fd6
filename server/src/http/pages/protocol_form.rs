//! The protocol as an HTML form and back. Field names are the protocol's JSON paths
//! (`thresholds.reconcile`, `metadata_fields[0].type`), so a validation error names the input
//! it is about. Lists are edited as text: phases one per line, vocabulary words separated by
//! commas, objects and verbs as `name: alias, alias` lines; metadata fields as table rows.

use crate::domain::FieldError;
use crate::domain::check_thresholds::{CheckThresholds, FIELDS};
use crate::domain::detect::DetectorParams;
use crate::domain::protocol::EVENT_TYPES;
use crate::domain::protocol_spec::{
    Expected, MetadataField, Protocol, ProtocolThresholds, Queue, Tier1, VocabObject, Vocabulary,
};
use crate::domain::weights::{WeightBand, Weights};
use std::collections::{BTreeMap, HashMap};

/// Annotation types a protocol can require, with their labels.
pub const TYPES: [(&str, &str); 6] = [
    ("success", "Success"),
    ("partial_credit", "Partial credit"),
    ("language", "Language instruction"),
    ("segments", "Phase segments"),
    ("events", "Contact events"),
    ("quality", "Quality scores"),
];

/// Number fields of the thresholds and tier 1: (name, label, step, hint).
pub const NUMBERS: [(&str, &str, &str, &str); 10] = [
    ("thresholds.coverage", "View coverage", "0.01", "share of frames an annotator must display (0.8)"),
    ("thresholds.speed", "Speed", "0.01", "share of the expected minimum time below which work is a speed run (0.6)"),
    ("thresholds.ship", "Ship above", "0.01", "agreement above this ships (0.8)"),
    ("thresholds.reconcile", "Reconcile from", "0.01", "from this up to ship: reconcile; below: halt (0.6)"),
    ("thresholds.boundary_frames", "Boundary tolerance", "1", "frames (3)"),
    ("thresholds.event_frames", "Event tolerance", "1", "frames (5)"),
    ("thresholds.min_items", "Episodes before a halt", "1", "double-annotated episodes a halt needs (10)"),
    ("overlap", "Annotators per episode", "1", "tier 2 (2)"),
    ("tier1.min_confidence", "Confident pre-label", "0.01", "lowest confidence accepted automatically (0.9)"),
    ("tier1.spot_check", "Spot-check share", "0.01", "of each batch's confident episodes, sent to a human (0.1)"),
];

/// Rows of the metadata table beyond the protocol's fields (for adding new ones).
pub const BLANK_ROWS: usize = 3;

fn list(v: &[String]) -> String {
    v.join(", ")
}

fn named(name: &str, extra: &[String]) -> String {
    if extra.is_empty() { name.to_owned() } else { format!("{name}: {}", extra.join(", ")) }
}

/// The form's fields for a protocol.
pub fn to_pairs(p: &Protocol) -> HashMap<String, String> {
    let mut f = HashMap::new();
    let mut put = |k: &str, v: String| {
        f.insert(k.to_owned(), v);
    };
    for (t, _) in TYPES {
        if p.required.iter().any(|r| r == t) {
            put(&format!("required.{t}"), "on".into());
        }
    }
    for e in &p.events {
        put(&format!("events.{e}"), "on".into());
    }
    for (k, on) in [
        ("bimanual", p.bimanual),
        ("language", p.language),
        ("episodes_differ", p.episodes_differ),
        ("tier1.enabled", p.tier1.enabled),
        ("queue.by_uncertainty", p.queue.by_uncertainty),
        ("detectors.suggestions_for_annotators", p.detectors.as_ref().is_some_and(|d| d.suggestions_for_annotators)),
    ] {
        if on {
            put(k, "on".into());
        }
    }
    put("phases", p.phases.join("\n"));
    put("weights", weights_text(&p.weights));
    put("segment_count.min", p.segment_count[0].to_string());
    put("segment_count.max", p.segment_count[1].to_string());
    put("expected_secs.min", p.expected_secs.min.to_string());
    put("expected_secs.max", p.expected_secs.max.to_string());
    let t = &p.thresholds;
    for (k, v) in [
        ("thresholds.coverage", t.coverage.to_string()),
        ("thresholds.speed", t.speed.to_string()),
        ("thresholds.ship", t.ship.to_string()),
        ("thresholds.reconcile", t.reconcile.to_string()),
        ("thresholds.boundary_frames", t.boundary_frames.to_string()),
        ("thresholds.event_frames", t.event_frames.to_string()),
        ("thresholds.min_items", t.min_items.to_string()),
        ("overlap", p.overlap.to_string()),
        ("tier1.min_confidence", p.tier1.min_confidence.to_string()),
        ("tier1.spot_check", p.tier1.spot_check.to_string()),
    ] {
        put(k, v);
    }
    let v = &p.vocabulary;
    put("vocabulary.objects", v.objects.iter().map(|o| named(&o.name, &o.aliases)).collect::<Vec<_>>().join("\n"));
    put("vocabulary.verbs", v.verbs.iter().map(|(k, s)| named(k, s)).collect::<Vec<_>>().join("\n"));
    for (k, words) in [
        ("vocabulary.colours", &v.colours),
        ("vocabulary.materials", &v.materials),
        ("vocabulary.shapes", &v.shapes),
        ("vocabulary.spatial", &v.spatial),
        ("vocabulary.other", &v.other),
    ] {
        put(k, list(words));
    }
    for (k, v) in p.checks.pairs() {
        put(&format!("checks.{k}"), v.to_string());
    }
    for (i, m) in p.metadata_fields.iter().enumerate() {
        put(&format!("metadata_fields[{i}].name"), m.name.clone());
        put(&format!("metadata_fields[{i}].type"), m.kind.clone());
        put(&format!("metadata_fields[{i}].allowed"), list(&m.allowed));
        if m.required {
            put(&format!("metadata_fields[{i}].required"), "on".into());
        }
    }
    f
}

fn words(s: &str) -> Vec<String> {
    s.split([',', '\n']).map(str::trim).filter(|w| !w.is_empty()).map(str::to_owned).collect()
}

/// `name: a, b` lines as (name, [a, b]).
fn named_lines(s: &str) -> Vec<(String, Vec<String>)> {
    s.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(|l| match l.split_once(':') {
            Some((n, rest)) => (n.trim().to_owned(), words(rest)),
            None => (l.to_owned(), Vec::new()),
        })
        .collect()
}

fn number<T: std::str::FromStr>(f: &HashMap<String, String>, k: &str) -> Result<T, FieldError> {
    let raw = f.get(k).map(|s| s.trim()).unwrap_or("");
    raw.parse()
        .map_err(|_| FieldError { field: k.to_owned().into(), message: format!("{raw:?} is not a valid number") })
}

/// The form's metadata rows with a name, in row order (blank rows dropped). A protocol's
/// `metadata_fields[i]` is the i-th of these, so the page renumbers them the same way.
pub fn metadata_rows(f: &HashMap<String, String>) -> Vec<MetadataField> {
    let mut indices: Vec<usize> =
        f.keys().filter_map(|k| k.strip_prefix("metadata_fields[")?.split_once(']')?.0.parse().ok()).collect();
    indices.sort_unstable();
    indices.dedup();
    let text = |k: String| f.get(&k).map(|v| v.trim().to_owned()).unwrap_or_default();
    indices
        .into_iter()
        .filter_map(|i| {
            let name = text(format!("metadata_fields[{i}].name"));
            (!name.is_empty()).then(|| MetadataField {
                name,
                kind: text(format!("metadata_fields[{i}].type")),
                required: f.get(&format!("metadata_fields[{i}].required")).is_some_and(|v| !v.is_empty()),
                allowed: words(&text(format!("metadata_fields[{i}].allowed"))),
            })
        })
        .collect()
}

/// The protocol the form describes (not yet validated: [`Protocol::validate`] does that).
pub fn parse(f: &HashMap<String, String>) -> Result<Protocol, FieldError> {
    let on = |k: &str| f.get(k).is_some_and(|v| !v.is_empty());
    let text = |k: &str| f.get(k).cloned().unwrap_or_default();
    let metadata_fields = metadata_rows(f);
    let verbs: BTreeMap<String, Vec<String>> = named_lines(&text("vocabulary.verbs")).into_iter().collect();
    Ok(Protocol {
        required: TYPES.iter().filter(|(t, _)| on(&format!("required.{t}"))).map(|(t, _)| (*t).to_owned()).collect(),
        phases: text("phases").lines().map(str::trim).filter(|l| !l.is_empty()).map(str::to_owned).collect(),
        segment_count: [number(f, "segment_count.min")?, number(f, "segment_count.max")?],
        events: EVENT_TYPES.iter().filter(|e| on(&format!("events.{e}"))).map(|e| (*e).to_owned()).collect(),
        bimanual: on("bimanual"),
        language: on("language"),
        expected_secs: Expected { min: number(f, "expected_secs.min")?, max: number(f, "expected_secs.max")? },
        vocabulary: Vocabulary {
            objects: named_lines(&text("vocabulary.objects"))
                .into_iter()
                .map(|(name, aliases)| VocabObject { name, aliases })
                .collect(),
            colours: words(&text("vocabulary.colours")),
            materials: words(&text("vocabulary.materials")),
            shapes: words(&text("vocabulary.shapes")),
            spatial: words(&text("vocabulary.spatial")),
            verbs,
            other: words(&text("vocabulary.other")),
        },
        metadata_fields,
        thresholds: ProtocolThresholds {
            coverage: number(f, "thresholds.coverage")?,
            speed: number(f, "thresholds.speed")?,
            ship: number(f, "thresholds.ship")?,
            reconcile: number(f, "thresholds.reconcile")?,
            boundary_frames: number(f, "thresholds.boundary_frames")?,
            event_frames: number(f, "thresholds.event_frames")?,
            min_items: number(f, "thresholds.min_items")?,
        },
        overlap: number(f, "overlap")?,
        episodes_differ: on("episodes_differ"),
        tier1: Tier1 {
            enabled: on("tier1.enabled"),
            min_confidence: number(f, "tier1.min_confidence")?,
            spot_check: number(f, "tier1.spot_check")?,
        },
        weights: parse_weights(&text("weights"))?,
        checks: checks(f, CheckThresholds::default())?,
        // The form has one field of the detectors' parameters: `save` keeps the current ones
        // and sets it (`detectors`).
        detectors: None,
        queue: Queue { by_uncertainty: on("queue.by_uncertainty") },
    })
}

/// The checks' thresholds of the form (`checks.<field>`): `base` with every field the form
/// has set from it (a form without them keeps `base`).
pub fn checks(f: &HashMap<String, String>, base: CheckThresholds) -> Result<CheckThresholds, FieldError> {
    FIELDS.iter().try_fold(base, |t, (k, ..)| match f.get(&format!("checks.{k}")) {
        Some(raw) => t.with(k, raw),
        None => Ok(t),
    })
}

/// The detectors' parameters of the form: `base` (the current ones; their numbers are set
/// through the API) with the one the form has, whether annotators see the detectors'
/// suggestions (a checkbox: absent is off).
pub fn detectors(f: &HashMap<String, String>, base: DetectorParams) -> DetectorParams {
    let on = f.get("detectors.suggestions_for_annotators").is_some_and(|v| !v.is_empty());
    DetectorParams { suggestions_for_annotators: on, ..base }
}

/// Weights as form text: one band per line, `up_to: weight` or `up_to: from-to`.
pub fn weights_text(w: &Weights) -> String {
    w.0.iter()
        .map(|b| {
            if b.from == b.to { format!("{}: {}", b.up_to, b.to) } else { format!("{}: {}-{}", b.up_to, b.from, b.to) }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The weights of the form's text (see [`weights_text`]); blank means the defaults; a line
/// that does not parse names `weights[i]`.
fn parse_weights(s: &str) -> Result<Weights, FieldError> {
    if s.trim().is_empty() {
        return Ok(Weights::default());
    }
    let lines = s.lines().map(str::trim).filter(|l| !l.is_empty());
    let bands = lines
        .enumerate()
        .map(|(i, l)| {
            let bad = || FieldError {
                field: format!("weights[{i}]").into(),
                message: format!("{l:?} is not `up_to: weight` or `up_to: from-to`"),
            };
            let (up_to, w) = l.split_once(':').ok_or_else(bad)?;
            let up_to = up_to.trim().parse().map_err(|_| bad())?;
            let (from, to) = match w.trim().split_once('-') {
                Some((a, b)) => (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?),
                None => {
                    let v = w.trim().parse().map_err(|_| bad())?;
                    (v, v)
                }
            };
            Ok(WeightBand { up_to, from, to })
        })
        .collect::<Result<Vec<_>, FieldError>>()?;
    Ok(Weights(bands))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::TaskType;

    #[test]
    fn every_default_protocol_survives_the_form() {
        for t in TaskType::ALL {
            // The detectors' parameters are not on the form (`save` keeps the current ones).
            let p = Protocol { detectors: None, ..Protocol::for_task(t) };
            assert_eq!(parse(&to_pairs(&p)).expect("parses"), p, "{t:?}");
        }
    }

    #[test]
    fn vocabulary_metadata_and_tier1_survive_the_form() {
        let mut p = Protocol { detectors: None, ..Protocol::for_task(TaskType::PickPlace) };
        p.vocabulary = serde_json::from_value(serde_json::json!({
            "objects": [{"name": "cup", "aliases": ["mug", "beaker"]}, {"name": "tray"}],
            "colours": ["red", "light blue"], "shapes": ["small"], "spatial": ["on", "left of"],
            "verbs": {"pick": ["grasp", "grab"], "place": []}, "other": ["the"]}))
        .expect("vocabulary");
        p.metadata_fields = vec![
            MetadataField {
                name: "lighting".into(),
                kind: "choice".into(),
                required: true,
                allowed: vec!["good".into(), "dim".into()],
            },
            MetadataField { name: "note".into(), kind: "text".into(), required: false, allowed: vec![] },
        ];
        p.tier1 = Tier1 { enabled: true, min_confidence: 0.95, spot_check: 0.2 };
        p.thresholds.min_items = 25;
        p.queue.by_uncertainty = true;
        assert_eq!(parse(&to_pairs(&p)).expect("parses"), p);
    }

    #[test]
    fn check_thresholds_survive_the_form_and_a_form_without_them_keeps_the_base() {
        let mut p = Protocol { detectors: None, ..Protocol::for_task(TaskType::PickPlace) };
        p.checks.clock_slop_ms = 10.0;
        p.checks.blur_frames = 4;
        p.checks.outlier_z = 3.0;
        let f = to_pairs(&p);
        assert_eq!(f.get("checks.clock_slop_ms").map(String::as_str), Some("10"));
        assert_eq!(parse(&f).expect("parses"), p);
        let mut older = f.clone();
        older.retain(|k, _| !k.starts_with("checks."));
        assert_eq!(checks(&older, p.checks), Ok(p.checks), "absent fields keep their values");
        let mut bad = f;
        bad.insert("checks.blur_frames".into(), "many".into());
        assert_eq!(parse(&bad).map_err(|e| e.field.into_owned()), Err("checks.blur_frames".to_owned()));
    }

    #[test]
    fn the_suggestions_flag_survives_the_form_and_keeps_the_other_detector_parameters() {
        let base = DetectorParams { force_onset_n: 0.7, ..DetectorParams::default() };
        let on = Protocol {
            detectors: Some(DetectorParams { suggestions_for_annotators: true, ..base.clone() }),
            ..Protocol::for_task(TaskType::PickPlace)
        };
        let f = to_pairs(&on);
        assert_eq!(f.get("detectors.suggestions_for_annotators").map(String::as_str), Some("on"));
        assert_eq!(detectors(&f, base.clone()), on.detectors.clone().expect("set"));
        let off = to_pairs(&Protocol::for_task(TaskType::PickPlace));
        assert!(!off.contains_key("detectors.suggestions_for_annotators"), "blind by default");
        let kept = detectors(&off, DetectorParams { suggestions_for_annotators: true, ..base.clone() });
        assert_eq!(kept, base, "an unticked box turns it off, the numbers stay");
    }

    #[test]
    fn a_bad_number_names_its_field_and_blank_rows_are_ignored() {
        let p = Protocol::for_task(TaskType::PickPlace);
        let mut f = to_pairs(&p);
        f.insert("metadata_fields[0].name".into(), "   ".into());
        f.insert("metadata_fields[2].name".into(), "operator".into());
        f.insert("metadata_fields[2].type".into(), "text".into());
        let q = parse(&f).expect("parses");
        assert_eq!(q.metadata_fields.iter().map(|m| m.name.as_str()).collect::<Vec<_>>(), ["operator"]);
        f.insert("weights".into(), "40: 0\n100: 0.5-x".into());
        assert_eq!(parse(&f).map_err(|e| e.field.into_owned()), Err("weights[1]".to_owned()));
        f.insert("weights".into(), "40: 0\n70: 0.2-0.6\n100: 1".into());
        let w = parse(&f).expect("parses").weights;
        assert_eq!(w.0[1], WeightBand { up_to: 70, from: 0.2, to: 0.6 });
        f.insert("thresholds.ship".into(), "high".into());
        assert_eq!(parse(&f).map_err(|e| e.field.into_owned()), Err("thresholds.ship".to_owned()));
    }
}
