//! The dashboard's "Automation" cards: the correction rate of every pre-label source per
//! batch with the domain's reading, and the detectors against the human final labels
//! (`workflow::corrections`, `docs/detectors.md`).

use crate::domain::corrections::{Counts, Reading};
use crate::workflow::corrections::{CorrectionRate, Corrections, Evaluation};

/// One row of the correction table.
pub struct CorrectionRow {
    pub source: String,
    /// "v2" for a built-in detector's version, "–" for an imported source.
    pub version: String,
    /// The batch, or "all batches" for the source's row over the project.
    pub batch: String,
    /// Whether this is the source's row over the project.
    pub total: bool,
    pub compared: usize,
    pub corrected: usize,
    /// "25%".
    pub rate: String,
    /// `needs_work`, `full_review` or `sample_review` (a CSS class).
    pub reading: &'static str,
    /// The reading in words.
    pub reading_text: &'static str,
    /// "2 events moved, 1 success flipped", or "–".
    pub differences: String,
}

/// One line of the evaluation card: what, and "a of b (p%)" or "no data".
pub struct EvaluationLine {
    pub what: String,
    pub value: String,
}

/// Both cards.
pub struct AutomationCards {
    pub rows: Vec<CorrectionRow>,
    /// Episodes the evaluation compared.
    pub evaluated: usize,
    pub evaluation: Vec<EvaluationLine>,
}

fn reading_class(r: Reading) -> &'static str {
    match r {
        Reading::NeedsWork => "needs_work",
        Reading::FullReview => "full_review",
        Reading::SampleReview => "sample_review",
    }
}

/// The differences in words, the non-zero kinds only.
pub fn differences(c: &Counts) -> String {
    let parts: Vec<String> = [
        (c.events_moved, "event moved", "events moved"),
        (c.events_added, "event added", "events added"),
        (c.events_removed, "event removed", "events removed"),
        (c.boundaries_moved, "boundary moved", "boundaries moved"),
        (c.boundaries_added, "boundary added", "boundaries added"),
        (c.boundaries_removed, "boundary removed", "boundaries removed"),
        (c.success_flipped, "success flipped", "successes flipped"),
    ]
    .into_iter()
    .filter(|(n, ..)| *n > 0)
    .map(|(n, one, many)| format!("{n} {}", if n == 1 { one } else { many }))
    .collect();
    if parts.is_empty() { "–".to_owned() } else { parts.join(", ") }
}

fn row(r: &CorrectionRate) -> CorrectionRow {
    CorrectionRow {
        source: r.source.clone(),
        version: r.version.map_or_else(|| "–".to_owned(), |v| format!("v{v}")),
        batch: r.batch.clone().unwrap_or_else(|| "all batches".to_owned()),
        total: r.batch.is_none(),
        compared: r.compared,
        corrected: r.corrected,
        rate: format!("{:.0}%", r.rate * 100.0),
        reading: reading_class(r.reading),
        reading_text: r.reading.text(),
        differences: differences(&r.counts),
    }
}

fn share(a: usize, b: usize, of: Option<f64>) -> String {
    match of {
        Some(s) => format!("{a} of {b} ({:.0}%)", s * 100.0),
        None => "no data".to_owned(),
    }
}

fn evaluation(e: &Evaluation, event_frames: i64, boundary_frames: i64) -> Vec<EvaluationLine> {
    vec![
        EvaluationLine {
            what: format!("Contact events within ±{event_frames} frames"),
            value: share(e.events_within, e.events, e.events_share),
        },
        EvaluationLine {
            what: format!("Phase boundaries within ±{boundary_frames} frames"),
            value: share(e.boundaries_within, e.boundaries, e.boundaries_share),
        },
        EvaluationLine {
            what: "Success calls right".to_owned(),
            value: share(e.success_right, e.success, e.success_accuracy),
        },
    ]
}

/// The cards: per source and version its row over the project, then its batches.
pub fn cards(c: &Corrections, event_frames: i64, boundary_frames: i64) -> AutomationCards {
    let mut rows = Vec::new();
    for s in &c.sources {
        rows.push(row(s));
        rows.extend(c.batches.iter().filter(|b| b.source == s.source && b.version == s.version).map(row));
    }
    AutomationCards {
        rows,
        evaluated: c.evaluation.episodes,
        evaluation: evaluation(&c.evaluation, event_frames, boundary_frames),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn differences_name_the_non_zero_kinds() {
        let c = Counts { events_moved: 2, success_flipped: 1, boundaries_added: 1, ..Counts::default() };
        assert_eq!(differences(&c), "2 events moved, 1 boundary added, 1 success flipped");
        assert_eq!(differences(&Counts::default()), "–");
    }

    #[test]
    fn each_source_leads_its_batches() {
        let r = |source: &str, version: Option<i64>, batch: Option<&str>, corrected: usize| CorrectionRate {
            source: source.into(),
            version,
            batch: batch.map(Into::into),
            compared: 4,
            corrected,
            rate: corrected as f64 / 4.0,
            reading: Reading::of(corrected as f64 / 4.0),
            counts: Counts::default(),
        };
        let e = Evaluation {
            episodes: 0,
            events: 0,
            events_within: 0,
            events_share: None,
            boundaries: 4,
            boundaries_within: 3,
            boundaries_share: Some(0.75),
            success: 0,
            success_right: 0,
            success_accuracy: None,
        };
        let c = Corrections {
            sources: vec![r("a", None, None, 1), r("b", Some(1), None, 0), r("b", Some(2), None, 2)],
            batches: vec![r("a", None, Some("b1"), 1), r("b", Some(1), Some("b1"), 0), r("b", Some(2), Some("b1"), 2)],
            evaluation: e,
        };
        let k = cards(&c, 5, 3);
        let order: Vec<(&str, &str, &str)> =
            k.rows.iter().map(|r| (r.source.as_str(), r.version.as_str(), r.batch.as_str())).collect();
        assert_eq!(
            order,
            [
                ("a", "–", "all batches"),
                ("a", "–", "b1"),
                ("b", "v1", "all batches"),
                ("b", "v1", "b1"),
                ("b", "v2", "all batches"),
                ("b", "v2", "b1")
            ],
            "each version leads its own batches"
        );
        assert_eq!((k.rows[0].rate.as_str(), k.rows[0].reading), ("25%", "needs_work"));
        assert_eq!(k.rows[2].reading, "sample_review");
        assert_eq!((k.rows[4].rate.as_str(), k.rows[4].reading), ("50%", "needs_work"));
        assert_eq!(k.evaluation[0].value, "no data");
        assert_eq!(k.evaluation[1].value, "3 of 4 (75%)");
        assert_eq!(k.evaluation[1].what, "Phase boundaries within ±3 frames");
    }
}
