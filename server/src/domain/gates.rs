//! Quality gates on a submitted annotation: named checks with stable reason codes. A submit
//! that fails any gate is rejected: it is kept (for the rejection rates) and the assignment
//! goes back to the annotator with the reasons.

use super::annotation::Record;
use super::status::GateCode;
use super::tier1::Route;
use super::views::ViewStats;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// One gate's verdict.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Gate {
    /// `view_coverage`, `speed_run`, `prelabel_disagreement`, `missing_phase`,
    /// `instruction_vocabulary` or `instruction_copy_paste`.
    #[schema(value_type = String)]
    pub code: GateCode,
    /// Whether the annotation passed it.
    pub passed: bool,
    /// What was measured, in words the annotator can act on.
    pub detail: String,
}

/// What the gates judge besides the record.
pub struct Context<'a> {
    /// View analytics of the assignment.
    pub views: &'a ViewStats,
    /// Fraction of reference-camera frames displayed.
    pub coverage: f64,
    /// Minimum coverage (0.8).
    pub min_coverage: f64,
    /// The protocol's expected minimum annotation time, seconds.
    pub expected_min_secs: u32,
    /// Fraction of it below which the work is a speed run (0.6).
    pub speed_fraction: f64,
    /// The protocol's phases; a successful episode must have each.
    pub phases: &'a [String],
    /// Whether the protocol requires an instruction.
    pub language: bool,
    /// The protocol's vocabulary (empty: the vocabulary gate checks length only).
    pub vocabulary: &'a super::protocol_spec::Vocabulary,
    /// Instructions this annotator gave other episodes of the batch.
    pub own_other_instructions: &'a [String],
    /// Whether the protocol says episodes differ (so identical instructions are copy-paste).
    pub episodes_differ: bool,
    /// The automated pre-label of success, if any.
    pub prelabel_success: Option<bool>,
    /// The episode's tier-1 route (`spot_check`, `escalated`), if it has one. A spot-check
    /// exists to catch the pre-label's mistakes, so disagreeing with it there is not a gate
    /// failure: it is the finding, and it escalates the episode to tier 2.
    pub tier1_route: Option<super::tier1::Route>,
}

fn normalise(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ").to_lowercase()
}

/// Runs every gate, in a fixed order.
pub fn check(r: &Record, c: &Context<'_>) -> Vec<Gate> {
    let mut out = Vec::new();
    let pct = |x: f64| format!("{:.0}%", x * 100.0);
    out.push(Gate {
        code: GateCode::ViewCoverage,
        passed: c.coverage >= c.min_coverage,
        detail: format!(
            "{} of the frames were displayed; at least {} are needed",
            pct(c.coverage),
            pct(c.min_coverage)
        ),
    });
    let need_ms = f64::from(c.expected_min_secs) * 1000.0 * c.speed_fraction;
    out.push(Gate {
        code: GateCode::SpeedRun,
        passed: c.views.active_ms as f64 >= need_ms,
        detail: format!(
            "{:.0} s of active time; at least {:.0} s expected",
            c.views.active_ms as f64 / 1000.0,
            need_ms / 1000.0
        ),
    });
    out.push(match (c.prelabel_success, c.tier1_route) {
        (Some(_), Some(Route::SpotCheck)) => Gate {
            code: GateCode::PrelabelDisagreement,
            passed: true,
            detail:
                "tier-1 spot-check: label what you see; a disagreement with the pre-label sends the episode to tier 2"
                    .into(),
        },
        (Some(_), Some(Route::Escalated)) => Gate {
            code: GateCode::PrelabelDisagreement,
            passed: true,
            detail: "a spot-check disputed this episode's pre-label; it is not used as a check".into(),
        },
        (Some(p), _) if p != r.success && !r.borderline => Gate {
            code: GateCode::PrelabelDisagreement,
            passed: false,
            detail: format!(
                "the automated pre-label says {}; flag the episode borderline if you are sure",
                if p { "success" } else { "failure" }
            ),
        },
        (Some(_), _) => Gate {
            code: GateCode::PrelabelDisagreement,
            passed: true,
            detail: "agrees with the pre-label, or flagged borderline".into(),
        },
        (None, _) => {
            Gate { code: GateCode::PrelabelDisagreement, passed: true, detail: "no pre-label for this episode".into() }
        }
    });
    // A successful episode shows every phase; a failed one at least the first.
    let required: &[String] = if r.success { c.phases } else { &c.phases[..c.phases.len().min(1)] };
    let missing: Vec<&str> =
        required.iter().filter(|p| !r.segments.iter().any(|s| &s.phase == *p)).map(String::as_str).collect();
    out.push(Gate {
        code: GateCode::MissingPhase,
        passed: missing.is_empty(),
        detail: if missing.is_empty() {
            "every required phase is marked".into()
        } else {
            // The page prefixes the gate's name ("missing phase: …"): the detail does not repeat it.
            let s = if missing.len() == 1 { "" } else { "s" };
            format!("no segment for the phase{s} {}", missing.join(", "))
        },
    });
    out.push(vocabulary_gate(r, c));
    let mine = normalise(&r.instruction);
    let copied = c.episodes_differ && !mine.is_empty() && c.own_other_instructions.iter().any(|o| normalise(o) == mine);
    out.push(Gate {
        code: GateCode::InstructionCopyPaste,
        passed: !copied,
        detail: if copied {
            "the same instruction as on another episode of this batch".into()
        } else {
            "the instruction is this episode's own".into()
        },
    });
    out
}

/// The instruction against the vocabulary: long enough, an object with two attributes, only
/// known words, no alias in place of an object's name.
fn vocabulary_gate(r: &Record, c: &Context<'_>) -> Gate {
    let gate = |passed: bool, detail: String| Gate { code: GateCode::InstructionVocabulary, passed, detail };
    let words = super::agreement::words(&r.instruction);
    if c.language && words.len() < 4 {
        return gate(false, "the instruction is too short: name the object with at least two attributes".into());
    }
    let v = c.vocabulary;
    if v.is_empty() {
        return gate(true, "no vocabulary in the protocol; length checked only".into());
    }
    for o in &v.objects {
        if let Some(a) = o.aliases.iter().find(|a| words.contains(&a.to_lowercase())) {
            return gate(false, format!("uses {a:?} for the {}; the protocol calls it {:?}", o.name, o.name));
        }
    }
    let known = v.words();
    let unknown: Vec<&str> = words
        .iter()
        .map(String::as_str)
        .filter(|w| !known.iter().any(|k| k == w) && !w.chars().all(|c| c.is_ascii_digit()))
        .collect();
    if !unknown.is_empty() {
        return gate(false, format!("words outside the project vocabulary: {}", unknown.join(", ")));
    }
    let named = v.objects.iter().any(|o| words.contains(&o.name.to_lowercase()));
    let attributes = v.attributes();
    let count = words.iter().filter(|w| attributes.contains(w)).count();
    if named && count < 2 {
        return gate(
            false,
            format!("the object is named with {count} attribute(s); use at least two (colour, material, shape, size)"),
        );
    }
    gate(true, "the instruction uses the project's words".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec() -> Record {
        serde_json::from_value(serde_json::json!({
            "success": true, "score": 90, "confidence": 0.9, "difficulty": 0.2,
            "instruction": "pick up the red cube and place it on the white tray",
            "segments": [{"phase": "reach", "start_frame": 0, "end_frame": 5}, {"phase": "grasp", "start_frame": 5, "end_frame": 9}],
            "events": []
        }))
        .expect("record")
    }

    fn phases(p: &[&str]) -> &'static [String] {
        Box::leak(p.iter().map(|x| (*x).to_owned()).collect::<Vec<_>>().into_boxed_slice())
    }

    fn empty() -> &'static super::super::protocol_spec::Vocabulary {
        Box::leak(Box::default())
    }

    fn base<'a>(views: &'a ViewStats, others: &'a [String]) -> Context<'a> {
        Context {
            views,
            coverage: 0.9,
            min_coverage: 0.8,
            expected_min_secs: 30,
            speed_fraction: 0.6,
            phases: phases(&["reach", "grasp"]),
            language: true,
            vocabulary: empty(),
            own_other_instructions: others,
            episodes_differ: true,
            prelabel_success: None,
            tier1_route: None,
        }
    }

    fn failing(r: &Record, c: &Context<'_>) -> Vec<&'static str> {
        check(r, c).into_iter().filter(|g| !g.passed).map(|g| g.code.as_str()).collect()
    }

    #[test]
    fn each_gate_trips_and_passes() {
        let r = rec();
        let views = ViewStats { active_ms: 30_000, ..Default::default() };
        let slow = ViewStats { active_ms: 17_999, ..Default::default() };
        let others = vec!["pick up the blue cube".to_owned()];
        let copy = vec!["Pick up the red cube and  place it on the white tray".to_owned()];
        let ok = base(&views, &others);
        assert!(failing(&r, &ok).is_empty(), "a careful annotation passes every gate");
        assert_eq!(failing(&r, &Context { coverage: 0.79, ..base(&views, &others) }), ["view_coverage"]);
        assert_eq!(failing(&r, &base(&slow, &others)), ["speed_run"]);
        assert_eq!(
            failing(&r, &Context { prelabel_success: Some(false), ..base(&views, &others) }),
            ["prelabel_disagreement"]
        );
        let mut borderline = rec();
        borderline.borderline = true;
        assert!(
            failing(&borderline, &Context { prelabel_success: Some(false), ..base(&views, &others) }).is_empty(),
            "borderline excuses it"
        );
        for route in [Route::SpotCheck, Route::Escalated] {
            let c = Context { prelabel_success: Some(false), tier1_route: Some(route), ..base(&views, &others) };
            assert!(failing(&r, &c).is_empty(), "a {route:?} disagreement is a finding, not a careless label");
        }
        let three = Context { phases: phases(&["reach", "grasp", "place"]), ..base(&views, &others) };
        assert_eq!(failing(&r, &three), ["missing_phase"]);
        let detail = check(&r, &three).into_iter().find(|g| g.code == GateCode::MissingPhase).map(|g| g.detail);
        assert_eq!(detail.as_deref(), Some("no segment for the phase place"), "the page prefixes the gate's name");
        let mut failed = rec();
        failed.success = false;
        assert!(failing(&failed, &three).is_empty(), "a failure needs only the first phase");
        let vocabulary: super::super::protocol_spec::Vocabulary = serde_json::from_value(serde_json::json!({
            "objects": [{"name": "cube", "aliases": ["block"]}, {"name": "tray"}],
            "colours": ["red", "white"], "shapes": ["small"],
            "verbs": {"pick": ["grasp"], "place": ["put"]},
            "spatial": ["on", "up"], "other": ["the", "and", "it"]
        }))
        .expect("vocabulary");
        let vocab = Context { vocabulary: &vocabulary, ..base(&views, &others) };
        assert!(failing(&r, &vocab).is_empty(), "red + white: two attributes, every word known");
        let mut odd = rec();
        odd.instruction = "pick up the red cube and place it on the wooden tray".into();
        assert_eq!(failing(&odd, &vocab), ["instruction_vocabulary"], "wooden is not a known word");
        odd.instruction = "pick up the red block and place it on the tray".into();
        assert_eq!(failing(&odd, &vocab), ["instruction_vocabulary"], "block is an alias of cube");
        odd.instruction = "pick up the cube and place it on the tray".into();
        assert_eq!(failing(&odd, &vocab), ["instruction_vocabulary"], "no attributes");
        let mut short = rec();
        short.instruction = "the cube".into();
        assert_eq!(failing(&short, &ok), ["instruction_vocabulary"]);
        assert_eq!(failing(&r, &base(&views, &copy)), ["instruction_copy_paste"]);
        assert!(failing(&r, &Context { episodes_differ: false, ..base(&views, &copy) }).is_empty());
    }
}
