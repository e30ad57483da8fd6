//! Agreement of a batch, per annotation type, from its submitted annotations, and the status
//! the thresholds give it: `ship` (> 0.8), `reconcile` (0.6–0.8), `halt` (< 0.6).

use super::agreement::{self, Metric};
use super::annotation::Record;
use super::batch_stats::{BatchStats, EpisodePart};
use super::status::{AgreementKind, AgreementStatus};
use serde::Serialize;
use utoipa::ToSchema;

/// The share of distinct instructions under which a batch is flagged (`halt`): 20%.
pub const UNIQUENESS_FLOOR: f64 = 0.2;

/// The version of the statistics below: measurements remembered under another version are
/// not reused ([`crate::state::AgreementCache`]). Bump it with any change to what [`batch`]
/// computes.
pub const AGREEMENT_VERSION: u32 = 1;

/// Thresholds (`shared/domain.md`): ship above `ship`, reconcile from `reconcile`, else halt.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, ToSchema)]
pub struct Thresholds {
    /// Above this: ship.
    pub ship: f64,
    /// From this up to `ship`: reconcile; below: halt.
    pub reconcile: f64,
    /// Boundary tolerance, frames.
    pub boundary_frames: i64,
    /// Event tolerance, frames.
    pub event_frames: i64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds { ship: 0.8, reconcile: 0.6, boundary_frames: 3, event_frames: 5 }
    }
}

impl From<super::protocol_spec::ProtocolThresholds> for Thresholds {
    fn from(t: super::protocol_spec::ProtocolThresholds) -> Self {
        Thresholds {
            ship: t.ship,
            reconcile: t.reconcile,
            boundary_frames: t.boundary_frames,
            event_frames: t.event_frames,
        }
    }
}

/// One annotation type's agreement in a batch.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct TypeAgreement {
    /// `success`, `failure_cause`, `partial_credit`, `segments`, `segment_boundaries`, `events`, `instruction`.
    #[serde(rename = "type")]
    pub kind: AgreementKind,
    /// The statistic's name.
    pub statistic: &'static str,
    /// Its value; null when undefined (all ratings in one class) or too few items.
    pub value: Option<f64>,
    /// Raw agreement where it applies.
    pub raw_agreement: Option<f64>,
    /// Items (episodes; frames for frame-level kappa) compared.
    pub items: usize,
    /// Most annotators on one item.
    pub raters: usize,
    /// `ship`, `reconcile`, `halt`, or `insufficient` (fewer than two annotators on any item).
    pub status: AgreementStatus,
    /// Why the value is what it is, when that needs saying.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<&'static str>,
    /// Extra figures (mean absolute frame error of matched events).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_abs_error_frames: Option<f64>,
}

fn status(
    value: Option<f64>,
    raw: Option<f64>,
    t: &Thresholds,
    items: usize,
) -> (AgreementStatus, Option<&'static str>) {
    if items == 0 {
        return (AgreementStatus::Insufficient, Some("no episode has two or more submitted annotations"));
    }
    let (v, note) = match (value, raw) {
        (Some(v), _) => (v, None),
        (None, Some(r)) => (r, Some("kappa undefined: every rating is in one class; status from raw agreement")),
        (None, None) => return (AgreementStatus::Insufficient, Some("not enough variation to compute the statistic")),
    };
    let s = if v > t.ship {
        AgreementStatus::Ship
    } else if v >= t.reconcile {
        AgreementStatus::Reconcile
    } else {
        AgreementStatus::Halt
    };
    (s, note)
}

/// Agreement of one batch: `items[e]` are the records of episode e (in slot order) with its
/// frame count. Measured through the episodes' parts ([`measure`]), as the re-measure after a
/// submit measures a batch whose parts it keeps.
pub fn batch(items: &[(i64, Vec<Record>)], t: &Thresholds) -> Vec<TypeAgreement> {
    let mut stats = BatchStats::default();
    for (i, (frames, records)) in items.iter().enumerate() {
        stats.set(i as i64, Some(EpisodePart::of(*frames, records, t)));
    }
    measure(&stats, t)
}

/// Agreement of the batch whose episodes' parts `stats` holds (built under the same `t`).
pub fn measure(stats: &BatchStats, t: &Thresholds) -> Vec<TypeAgreement> {
    let multi: Vec<&EpisodePart> = stats.parts().filter(|p| p.records >= 2).collect();
    let raters = stats.parts().map(|p| p.records).max().unwrap_or(0);
    let two = multi.iter().all(|p| p.records == 2);
    let mut out = Vec::new();
    let mut push = |kind, statistic, value: Option<f64>, raw: Option<f64>, n: usize, extra: Option<f64>| {
        let (s, note) = status(value, raw, t, n);
        out.push(TypeAgreement {
            kind,
            statistic,
            value,
            raw_agreement: raw,
            items: n,
            raters,
            status: s,
            note,
            mean_abs_error_frames: extra,
        });
    };

    // Success: Cohen for two raters, Fleiss for more.
    let success: Vec<Vec<bool>> = multi.iter().map(|p| p.success.clone()).collect();
    let k = nominal(&success, two);
    push(
        AgreementKind::Success,
        if two { "cohen_kappa" } else { "fleiss_kappa" },
        k.value,
        Some(k.observed),
        k.items,
        None,
    );

    // Failure cause, on episodes where at least two annotators gave one.
    let causes: Vec<Vec<String>> = multi.iter().map(|p| p.causes.clone()).filter(|c| c.len() >= 2).collect();
    let two_causes = causes.iter().all(|c| c.len() == 2);
    let k = nominal(&causes, two_causes);
    push(
        AgreementKind::FailureCause,
        if two_causes { "cohen_kappa" } else { "fleiss_kappa" },
        k.value,
        if k.items > 0 { Some(k.observed) } else { None },
        k.items,
        None,
    );

    // Partial credit: Krippendorff's alpha, interval metric (raters by slot, missing allowed).
    let data: Vec<Vec<Option<f64>>> =
        (0..raters).map(|s| stats.parts().map(|p| p.scores.get(s).map(|x| *x as f64)).collect()).collect();
    push(
        AgreementKind::PartialCredit,
        "krippendorff_alpha_interval",
        if multi.is_empty() { None } else { agreement::krippendorff(&data, Metric::Interval) },
        None,
        multi.len(),
        None,
    );

    // Segments: frame-level phase kappa over the first two annotators, and boundary matching.
    let (ca, cb, agree, frames) = stats.frame_counts();
    let k = agreement::cohen_counts(&ca, &cb, agree, frames);
    push(
        AgreementKind::Segments,
        "frame_phase_kappa",
        k.value,
        if k.items > 0 { Some(k.observed) } else { None },
        k.items,
        None,
    );
    let mean = |v: &[f64]| if v.is_empty() { None } else { Some(v.iter().sum::<f64>() / v.len() as f64) };
    let bshare: Vec<f64> = multi.iter().map(|p| p.boundary_share).collect();
    push(AgreementKind::SegmentBoundaries, "share_within_tolerance", mean(&bshare), None, bshare.len(), None);

    // Events: per type, matched within tolerance; share of events matched and their error.
    let matched: usize = multi.iter().map(|p| p.events_matched).sum();
    let total: usize = multi.iter().map(|p| p.events_total).sum();
    let errors: Vec<f64> = multi.iter().flat_map(|p| p.event_errors.iter().copied()).collect();
    let share = if total == 0 { None } else { Some(matched as f64 / total as f64) };
    push(
        AgreementKind::Events,
        "share_within_tolerance",
        share,
        None,
        if total == 0 { 0 } else { multi.len() },
        mean(&errors),
    );

    // Instructions: mean pairwise lexical similarity.
    let sims: Vec<f64> = multi.iter().flat_map(|p| p.similarities.iter().copied()).collect();
    push(AgreementKind::Instruction, "word_jaccard", mean(&sims), None, multi.len(), None);

    // Batch level: the share of distinct instructions (a batch where most episodes carry the
    // same text was labelled by copy-paste). Flagged (halt) under UNIQUENESS_FLOOR.
    let (distinct, all) = stats.instruction_counts();
    if all > 0 {
        let share = distinct as f64 / all as f64;
        out.push(TypeAgreement {
            kind: AgreementKind::InstructionUniqueness,
            statistic: "distinct_share",
            value: Some(share),
            raw_agreement: None,
            items: all,
            raters,
            status: if share < UNIQUENESS_FLOOR { AgreementStatus::Halt } else { AgreementStatus::Ship },
            note: (share < UNIQUENESS_FLOOR)
                .then_some("fewer than 20% of the instructions are distinct: re-annotate the batch's language"),
            mean_abs_error_frames: None,
        });
    }
    out
}

fn nominal<T: Eq + std::hash::Hash + Ord + Clone>(items: &[Vec<T>], two: bool) -> agreement::Kappa {
    if two {
        let a: Vec<T> = items.iter().map(|r| r[0].clone()).collect();
        let b: Vec<T> = items.iter().map(|r| r[1].clone()).collect();
        agreement::cohen(&a, &b)
    } else {
        agreement::fleiss(items)
    }
}
