//! Batch agreement measured incrementally (per-episode parts, `domain::batch_stats`) against
//! full measurements on random batches, many seeds: the parts kept through a random sequence of
//! submits and send-backs measure exactly (bit for bit) what a fresh measurement of the same
//! annotations gives, and a fresh measurement gives exactly what the implementation before the
//! parts gave (kept below as the oracle).

use cairn::domain::agreement::{self, Metric, Span};
use cairn::domain::annotation::{Event, Record, Segment};
use cairn::domain::batch_agreement::{self, Thresholds, TypeAgreement, UNIQUENESS_FLOOR};
use cairn::domain::batch_stats::{BatchStats, EpisodePart};
use cairn::domain::status::{AgreementKind, AgreementStatus};
use std::collections::BTreeMap;

/// splitmix64, deterministic per seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> i64 {
        (self.next() % n) as i64
    }
}

const PHASES: [&str; 5] = ["reach", "grasp", "transport", "place", "retreat"];
const WORDS: [&str; 8] = ["pick", "up", "the", "red", "cup", "place", "tray", "blue"];
const CAUSES: [&str; 3] = ["grasp", "transport", "timeout"];
const EVENTS: [&str; 3] = ["first_contact", "stable_grasp", "release"];

/// A random record over a small vocabulary (so that labels agree often enough to matter).
fn record(rng: &mut Rng, frames: i64) -> Record {
    let success = rng.below(3) > 0;
    let words = 1 + rng.below(6);
    let instruction = (0..words)
        .map(|_| WORDS[rng.below(WORDS.len() as u64) as usize])
        .collect::<Vec<_>>()
        .join(if rng.below(4) == 0 { "  " } else { " " });
    let mut segments = Vec::new();
    let mut at = rng.below(5) - 2;
    for _ in 0..rng.below(6) {
        let len = rng.below(frames.max(1) as u64 / 2 + 3) - 1;
        segments.push(Segment {
            phase: PHASES[rng.below(5) as usize].into(),
            start_frame: at,
            end_frame: at + len,
            arm: None,
        });
        at += len + rng.below(4) - 1;
    }
    let events = (0..rng.below(5))
        .map(|_| Event {
            kind: EVENTS[rng.below(3) as usize].into(),
            frame: rng.below(frames.max(1) as u64 + 4) - 2,
            arm: None,
        })
        .collect();
    Record {
        success,
        score: rng.below(6) * 20,
        failure_cause: (!success && rng.below(3) > 0).then(|| CAUSES[rng.below(3) as usize].to_owned()),
        borderline: false,
        confidence: 0.5,
        difficulty: 0.5,
        instruction: if rng.below(5) == 0 { instruction.to_uppercase() } else { instruction },
        segments,
        events,
        metadata: serde_json::Map::new(),
    }
}

fn thresholds(rng: &mut Rng) -> Thresholds {
    Thresholds { ship: 0.8, reconcile: 0.6, boundary_frames: rng.below(6), event_frames: rng.below(8) }
}

/// Exact comparison, NaN included: the debug text of an f64 is its shortest round-trip form.
fn same(a: &[TypeAgreement], b: &[TypeAgreement]) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

#[test]
fn a_fresh_measurement_is_the_old_implementation_bit_for_bit() {
    let mut defined: BTreeMap<String, usize> = BTreeMap::new();
    for seed in 0..600 {
        let mut rng = Rng(seed);
        let t = thresholds(&mut rng);
        let items: Vec<(i64, Vec<Record>)> = (0..rng.below(25))
            .map(|_| {
                let frames = rng.below(80);
                let n = [0, 1, 2, 2, 2, 3, 4][rng.below(7) as usize];
                (frames, (0..n).map(|_| record(&mut rng, frames)).collect())
            })
            .collect();
        let (new, old) = (batch_agreement::batch(&items, &t), reference(&items, &t));
        assert!(same(&new, &old), "seed {seed}:\nparts {new:?}\nold   {old:?}");
        for a in new.iter().filter(|a| a.value.is_some()) {
            *defined.entry(format!("{:?}", a.kind)).or_insert(0) += 1;
        }
    }
    // The random batches exercise every statistic with a value, not only the undefined cases.
    assert_eq!(defined.len(), 8, "{defined:?}");
    assert!(defined.values().all(|n| *n >= 50), "{defined:?}");
}

#[test]
fn parts_kept_through_submits_and_send_backs_measure_what_a_fresh_measurement_does() {
    for seed in 0..120 {
        let mut rng = Rng(1_000 + seed);
        let t = thresholds(&mut rng);
        let episodes = 1 + rng.below(20);
        let frames: Vec<i64> = (0..episodes).map(|_| rng.below(60)).collect();
        let mut records: BTreeMap<i64, Vec<Record>> = BTreeMap::new();
        let mut stats = BatchStats::default();
        for step in 0..50 {
            let e = rng.below(episodes as u64);
            let f = frames[e as usize];
            let rs = records.entry(e).or_default();
            if rs.is_empty() || rng.below(4) > 0 {
                // A submit: a record in the next slot.
                rs.push(record(&mut rng, f));
            } else {
                // A send-back: one record goes.
                let i = rng.below(rs.len() as u64) as usize;
                rs.remove(i);
            }
            stats.set(e, Some(EpisodePart::of(f, rs, &t)));
            let items: Vec<(i64, Vec<Record>)> =
                records.iter().filter(|(_, r)| !r.is_empty()).map(|(e, r)| (frames[*e as usize], r.clone())).collect();
            let kept = batch_agreement::measure(&stats, &t);
            let fresh = batch_agreement::batch(&items, &t);
            assert!(same(&kept, &fresh), "seed {seed} step {step}:\nkept  {kept:?}\nfresh {fresh:?}");
            assert!(same(&fresh, &reference(&items, &t)), "seed {seed} step {step}: fresh vs old");
            assert_eq!(stats.double(), items.iter().filter(|(_, r)| r.len() >= 2).count());
        }
    }
}

// The implementation before per-episode parts (commit e158b8f), verbatim but for its name:
// the oracle the parts must reproduce bit for bit.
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

fn reference(items: &[(i64, Vec<Record>)], t: &Thresholds) -> Vec<TypeAgreement> {
    let multi: Vec<&(i64, Vec<Record>)> = items.iter().filter(|(_, r)| r.len() >= 2).collect();
    let raters = items.iter().map(|(_, r)| r.len()).max().unwrap_or(0);
    let two = multi.iter().all(|(_, r)| r.len() == 2);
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
    let success: Vec<Vec<bool>> = multi.iter().map(|(_, r)| r.iter().map(|x| x.success).collect()).collect();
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
    let causes: Vec<Vec<String>> = multi
        .iter()
        .map(|(_, r)| r.iter().filter_map(|x| x.failure_cause.clone()).collect::<Vec<_>>())
        .filter(|c| c.len() >= 2)
        .collect();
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
        (0..raters).map(|s| items.iter().map(|(_, r)| r.get(s).map(|x| x.score as f64)).collect()).collect();
    push(
        AgreementKind::PartialCredit,
        "krippendorff_alpha_interval",
        if multi.is_empty() { None } else { agreement::krippendorff(&data, Metric::Interval) },
        None,
        multi.len(),
        None,
    );

    // Segments: frame-level phase kappa over the first two annotators, and boundary matching.
    let (mut fa, mut fb, mut bshare, mut names) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (frames, r) in &multi {
        let spans = |x: &Record| {
            x.segments
                .iter()
                .map(|s| Span { phase: s.phase.clone(), start: s.start_frame, end: s.end_frame })
                .collect::<Vec<_>>()
        };
        let (a, b) = (spans(&r[0]), spans(&r[1]));
        fa.extend(agreement::frame_phase_ids(&a, *frames, &mut names));
        fb.extend(agreement::frame_phase_ids(&b, *frames, &mut names));
        bshare.push(agreement::boundary_agreement(
            &agreement::boundaries(&a, *frames),
            &agreement::boundaries(&b, *frames),
            t.boundary_frames,
        ));
    }
    let k = agreement::cohen_ids(&fa, &fb);
    push(
        AgreementKind::Segments,
        "frame_phase_kappa",
        k.value,
        if k.items > 0 { Some(k.observed) } else { None },
        k.items,
        None,
    );
    let mean = |v: &[f64]| if v.is_empty() { None } else { Some(v.iter().sum::<f64>() / v.len() as f64) };
    push(AgreementKind::SegmentBoundaries, "share_within_tolerance", mean(&bshare), None, bshare.len(), None);

    // Events: per type, matched within tolerance; share of events matched and their error.
    let (mut matched, mut total, mut errors) = (0usize, 0usize, Vec::new());
    for (_, r) in &multi {
        let mut types: BTreeMap<&str, (Vec<i64>, Vec<i64>)> = BTreeMap::new();
        for e in &r[0].events {
            types.entry(&e.kind).or_default().0.push(e.frame);
        }
        for e in &r[1].events {
            types.entry(&e.kind).or_default().1.push(e.frame);
        }
        for (a, b) in types.values() {
            let m = agreement::match_within(a, b, t.event_frames);
            matched += 2 * m.len();
            total += a.len() + b.len();
            errors.extend(m.into_iter().map(|e| e as f64));
        }
    }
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
    let mut sims = Vec::new();
    for (_, r) in &multi {
        for i in 0..r.len() {
            for j in i + 1..r.len() {
                sims.push(agreement::instruction_similarity(&r[i].instruction, &r[j].instruction));
            }
        }
    }
    push(AgreementKind::Instruction, "word_jaccard", mean(&sims), None, multi.len(), None);

    // Batch level: the share of distinct instructions (a batch where most episodes carry the
    // same text was labelled by copy-paste). Flagged (halt) under UNIQUENESS_FLOOR.
    let all: Vec<String> = items
        .iter()
        .flat_map(|(_, r)| {
            r.iter().map(|x| x.instruction.split_whitespace().collect::<Vec<_>>().join(" ").to_lowercase())
        })
        .collect();
    if !all.is_empty() {
        let distinct = all.iter().collect::<std::collections::BTreeSet<_>>().len();
        let share = distinct as f64 / all.len() as f64;
        out.push(TypeAgreement {
            kind: AgreementKind::InstructionUniqueness,
            statistic: "distinct_share",
            value: Some(share),
            raw_agreement: None,
            items: all.len(),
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
