//! Inter-annotator agreement statistics, as plain functions over labels.
//!
//! - Binary and nominal labels: Cohen's kappa for two raters, Fleiss' kappa for more.
//! - Partial credit (0–100): Krippendorff's alpha with the interval metric. Alpha rather than
//!   quadratic-weighted kappa because it takes any number of raters and missing ratings (a
//!   batch where some episodes have two annotations and some three), and treats the scale as the
//!   numbers it is. Quadratic-weighted kappa is provided too, for two-rater comparisons.
//! - Segments: frame-level phase kappa (each frame labelled with its phase, or "none") and the
//!   share of boundaries matched within a tolerance.
//! - Events: the share matched within a tolerance, and the mean absolute frame error.
//! - Instructions: a lexical similarity (token-set Jaccard over normalised words), behind a
//!   function that an embedding model can replace.
//!
//! Every statistic that can be undefined (all ratings in one class: expected agreement 1)
//! returns `None` for its value and still reports the raw agreement.
//! Reference values: `tests/fixtures/agreement/` (scikit-learn, statsmodels, krippendorff).

use std::collections::{BTreeMap, BTreeSet};
use std::hash::Hash;

/// A kappa-style result.
#[derive(Clone, Debug, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct Kappa {
    /// The statistic; `None` when undefined (expected agreement is 1).
    pub value: Option<f64>,
    /// Observed (raw) agreement.
    pub observed: f64,
    /// Agreement expected by chance.
    pub expected: f64,
    /// Items rated.
    pub items: usize,
}

/// Cohen's kappa of two raters' labels of the same items (`a[i]` and `b[i]` rate item i).
pub fn cohen<T: Eq + Hash + Ord + Clone>(a: &[T], b: &[T]) -> Kappa {
    let n = a.len().min(b.len());
    if n == 0 {
        return Kappa { value: None, observed: 0.0, expected: 0.0, items: 0 };
    }
    let mut ca: BTreeMap<&T, f64> = BTreeMap::new();
    let mut cb: BTreeMap<&T, f64> = BTreeMap::new();
    let mut agree = 0.0;
    for i in 0..n {
        *ca.entry(&a[i]).or_default() += 1.0;
        *cb.entry(&b[i]).or_default() += 1.0;
        if a[i] == b[i] {
            agree += 1.0;
        }
    }
    let nf = n as f64;
    let po = agree / nf;
    let pe: f64 = ca.iter().map(|(k, x)| x / nf * cb.get(k).copied().unwrap_or(0.0) / nf).sum();
    Kappa { value: kappa(po, pe), observed: po, expected: pe, items: n }
}

/// [`cohen`] over small dense ids (frame phase ids: 0 for no phase, then one per phase name),
/// counted in arrays instead of maps: a batch of 1 000 episodes of 300 frames is 300 000
/// pairs, and the per-frame map inserts were most of the batch's agreement time.
pub fn cohen_ids(a: &[u32], b: &[u32]) -> Kappa {
    let n = a.len().min(b.len());
    let k = a[..n].iter().chain(&b[..n]).copied().max().map_or(0, |m| m as usize + 1);
    let (mut ca, mut cb) = (vec![0u64; k], vec![0u64; k]);
    let mut agree = 0u64;
    for (&x, &y) in a[..n].iter().zip(&b[..n]) {
        ca[x as usize] += 1;
        cb[y as usize] += 1;
        agree += u64::from(x == y);
    }
    cohen_counts(&ca, &cb, agree, n as u64)
}

/// [`cohen_ids`] from its counts: items per id for each rater (`a[id]`, `b[id]`), items both
/// gave the same id, items. Counts add up exactly, so a batch's frame counts can be kept per
/// episode and combined (`crate::domain::batch_stats`) with the same result.
pub fn cohen_counts(a: &[u64], b: &[u64], agree: u64, n: u64) -> Kappa {
    if n == 0 {
        return Kappa { value: None, observed: 0.0, expected: 0.0, items: 0 };
    }
    let nf = n as f64;
    let po = agree as f64 / nf;
    // Summed in id order, as `cohen` sums in key order, so both give the same bits.
    let pe: f64 = a
        .iter()
        .zip(b.iter().chain(std::iter::repeat(&0)))
        .filter(|(x, _)| **x > 0)
        .map(|(x, y)| *x as f64 / nf * *y as f64 / nf)
        .sum();
    Kappa { value: kappa(po, pe), observed: po, expected: pe, items: n as usize }
}

fn kappa(po: f64, pe: f64) -> Option<f64> {
    if (1.0 - pe).abs() < 1e-12 { None } else { Some((po - pe) / (1.0 - pe)) }
}

/// Cohen's kappa with quadratic weights over the integer categories `lo..=hi` (scikit-learn's
/// `cohen_kappa_score(weights="quadratic", labels=range(lo, hi+1))`).
pub fn quadratic_kappa(a: &[i64], b: &[i64], lo: i64, hi: i64) -> Option<f64> {
    let n = a.len().min(b.len());
    let k = usize::try_from(hi - lo + 1).ok()?;
    if n == 0 || k < 2 {
        return None;
    }
    let idx = |v: i64| usize::try_from(v.clamp(lo, hi) - lo).unwrap_or(0);
    let mut rows = vec![0.0; k];
    let mut cols = vec![0.0; k];
    let mut observed = 0.0;
    for i in 0..n {
        let (x, y) = (idx(a[i]), idx(b[i]));
        rows[x] += 1.0;
        cols[y] += 1.0;
        observed += ((x as f64) - (y as f64)).powi(2);
    }
    let mut expected = 0.0;
    for (x, r) in rows.iter().enumerate() {
        if *r == 0.0 {
            continue;
        }
        for (y, c) in cols.iter().enumerate() {
            expected += r * c / n as f64 * ((x as f64) - (y as f64)).powi(2);
        }
    }
    if expected == 0.0 { None } else { Some(1.0 - observed / expected) }
}

/// Fleiss' kappa: `ratings[i]` holds every rater's label of item i (items with fewer than two
/// labels are skipped; the rater count may vary, as in statsmodels' `aggregate_raters` with
/// equal counts per item).
pub fn fleiss<T: Eq + Hash + Ord + Clone>(ratings: &[Vec<T>]) -> Kappa {
    let items: Vec<&Vec<T>> = ratings.iter().filter(|r| r.len() >= 2).collect();
    if items.is_empty() {
        return Kappa { value: None, observed: 0.0, expected: 0.0, items: 0 };
    }
    let mut totals: BTreeMap<&T, f64> = BTreeMap::new();
    let mut all = 0.0;
    let mut p_sum = 0.0;
    for item in &items {
        let mut counts: BTreeMap<&T, f64> = BTreeMap::new();
        for label in item.iter() {
            *counts.entry(label).or_default() += 1.0;
            *totals.entry(label).or_default() += 1.0;
            all += 1.0;
        }
        let m = item.len() as f64;
        p_sum += (counts.values().map(|c| c * c).sum::<f64>() - m) / (m * (m - 1.0));
    }
    let po = p_sum / items.len() as f64;
    let pe: f64 = totals.values().map(|c| (c / all).powi(2)).sum();
    Kappa { value: kappa(po, pe), observed: po, expected: pe, items: items.len() }
}

/// The distance metric of Krippendorff's alpha.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metric {
    /// δ = 0 for equal values, else 1.
    Nominal,
    /// δ² = (a − b)².
    Interval,
}

/// Krippendorff's alpha. `data[r][i]` is rater r's value for item i, `None` when missing.
/// Items with fewer than two values are not pairable and are left out.
pub fn krippendorff(data: &[Vec<Option<f64>>], metric: Metric) -> Option<f64> {
    let items = data.iter().map(Vec::len).max().unwrap_or(0);
    let d2 = |a: f64, b: f64| match metric {
        Metric::Nominal => f64::from(u8::from(a != b)),
        Metric::Interval => (a - b).powi(2),
    };
    let mut pairable: Vec<f64> = Vec::new();
    let mut d_o = 0.0;
    for i in 0..items {
        let values: Vec<f64> = data.iter().filter_map(|r| r.get(i).copied().flatten()).collect();
        let m = values.len();
        if m < 2 {
            continue;
        }
        let mut within = 0.0;
        for (x, a) in values.iter().enumerate() {
            for (y, b) in values.iter().enumerate() {
                if x != y {
                    within += d2(*a, *b);
                }
            }
        }
        d_o += within / (m as f64 - 1.0);
        pairable.extend(values);
    }
    let n = pairable.len() as f64;
    if n < 2.0 {
        return None;
    }
    d_o /= n;
    // Expected disagreement over all pairs of pairable values; by value counts, so it stays
    // quadratic only in the number of distinct values.
    let mut counts: BTreeMap<u64, (f64, f64)> = BTreeMap::new();
    for v in &pairable {
        counts.entry(v.to_bits()).or_insert((*v, 0.0)).1 += 1.0;
    }
    let mut d_e = 0.0;
    for (a, na) in counts.values() {
        for (b, nb) in counts.values() {
            d_e += na * nb * d2(*a, *b);
        }
    }
    d_e /= n * (n - 1.0);
    if d_e == 0.0 { None } else { Some(1.0 - d_o / d_e) }
}

/// A segment as the agreement functions see it: phase and frames `[start, end)`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Span {
    pub phase: String,
    /// First frame.
    pub start: i64,
    /// End frame (exclusive).
    pub end: i64,
}

/// Each frame's phase (or "" for none) over `frames` frames.
pub fn frame_labels(spans: &[Span], frames: i64) -> Vec<String> {
    let mut out = vec![String::new(); usize::try_from(frames.max(0)).unwrap_or(0)];
    for s in spans {
        for f in s.start.max(0)..s.end.min(frames) {
            out[usize::try_from(f).unwrap_or(0)] = s.phase.clone();
        }
    }
    out
}

/// The phase of every frame as a small integer (0 outside segments, else 1 + the phase's
/// position in `names`, which collects the names as they are met): the same labelling as
/// [`frame_labels`], without a string per frame, so a batch's frame-level kappa over hundreds
/// of thousands of frames allocates next to nothing.
pub fn frame_phase_ids(spans: &[Span], frames: i64, names: &mut Vec<String>) -> Vec<u32> {
    let mut out = vec![0u32; usize::try_from(frames.max(0)).unwrap_or(0)];
    for s in spans {
        let id = match names.iter().position(|n| *n == s.phase) {
            Some(i) => i,
            None => {
                names.push(s.phase.clone());
                names.len() - 1
            }
        };
        let id = u32::try_from(id + 1).unwrap_or(u32::MAX);
        for f in s.start.max(0)..s.end.min(frames) {
            out[usize::try_from(f).unwrap_or(0)] = id;
        }
    }
    out
}

/// Matches two sorted frame lists one-to-one within `tol` frames, nearest pairs first.
/// Returns the matched pairs' absolute errors.
pub fn match_within(a: &[i64], b: &[i64], tol: i64) -> Vec<i64> {
    match_pairs(a, b, tol).into_iter().map(|(i, j)| (a[i] - b[j]).abs()).collect()
}

/// The one-to-one matching of [`match_within`] as index pairs `(i in a, j in b)`, nearest
/// pairs first: the reviewer's page needs to know which marks found no partner, not only how
/// many did.
pub fn match_pairs(a: &[i64], b: &[i64], tol: i64) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(i64, usize, usize)> = Vec::new();
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            let d = (x - y).abs();
            if d <= tol {
                pairs.push((d, i, j));
            }
        }
    }
    pairs.sort_unstable();
    let (mut used_a, mut used_b) = (BTreeSet::new(), BTreeSet::new());
    let mut out = Vec::new();
    for (_, i, j) in pairs {
        if used_a.contains(&i) || used_b.contains(&j) {
            continue;
        }
        used_a.insert(i);
        used_b.insert(j);
        out.push((i, j));
    }
    out
}

/// The boundaries of a segmentation: every start and end, without the episode's own ends.
pub fn boundaries(spans: &[Span], frames: i64) -> Vec<i64> {
    let set: BTreeSet<i64> = spans.iter().flat_map(|s| [s.start, s.end]).filter(|f| *f > 0 && *f < frames).collect();
    set.into_iter().collect()
}

/// Share of boundaries that the two annotators agree on within `tol` frames: matched pairs
/// over the mean count (an F1 of boundary matching). Both empty: 1.
pub fn boundary_agreement(a: &[i64], b: &[i64], tol: i64) -> f64 {
    if a.is_empty() && b.is_empty() {
        return 1.0;
    }
    2.0 * match_within(a, b, tol).len() as f64 / (a.len() + b.len()) as f64
}

/// Words of an instruction: lowercase alphanumeric runs.
pub fn words(text: &str) -> BTreeSet<String> {
    text.to_lowercase().split(|c: char| !c.is_alphanumeric()).filter(|w| !w.is_empty()).map(str::to_owned).collect()
}

/// Lexical similarity of two instructions: Jaccard index of their word sets (1 for two empty
/// texts). Stands in for an embedding similarity; same range and meaning (1 = same content).
pub fn instruction_similarity(a: &str, b: &str) -> f64 {
    // The word sets of [`words`], as sorted borrowed slices: this runs for every pair of
    // instructions of a batch after every submit and export, and owned sets cost an
    // allocation per word.
    let (la, lb) = (a.to_lowercase(), b.to_lowercase());
    fn set(t: &str) -> Vec<&str> {
        let mut v: Vec<&str> = t.split(|c: char| !c.is_alphanumeric()).filter(|w| !w.is_empty()).collect();
        v.sort_unstable();
        v.dedup();
        v
    }
    let (x, y) = (set(&la), set(&lb));
    if x.is_empty() && y.is_empty() {
        return 1.0;
    }
    let (mut i, mut j, mut common) = (0, 0, 0usize);
    while i < x.len() && j < y.len() {
        match x[i].cmp(y[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => (i, j, common) = (i + 1, j + 1, common + 1),
        }
    }
    common as f64 / (x.len() + y.len() - common) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cohen_by_hand() {
        // 2×2 table [[20, 5], [10, 15]]: po = 0.7, pe = 0.5·0.6 + 0.5·0.4 = 0.5, κ = 0.4.
        let mut a = Vec::new();
        let mut b = Vec::new();
        for (x, y, n) in [(1, 1, 20), (1, 0, 5), (0, 1, 10), (0, 0, 15)] {
            for _ in 0..n {
                a.push(x);
                b.push(y);
            }
        }
        let k = cohen(&a, &b);
        assert!((k.observed - 0.7).abs() < 1e-12 && (k.expected - 0.5).abs() < 1e-12);
        assert!((k.value.expect("defined") - 0.4).abs() < 1e-12);
        let same = cohen(&[1, 1, 1], &[1, 1, 1]);
        assert_eq!((same.value, same.observed), (None, 1.0), "one class: undefined, raw agreement 1");
    }

    #[test]
    fn phase_ids_label_frames_as_the_phase_names_do() {
        let span = |phase: &str, start, end| Span { phase: phase.into(), start, end };
        let a = [span("reach", 0, 4), span("grasp", 4, 7), span("reach", 9, 12)];
        let b = [span("grasp", 2, 10)];
        let mut names = Vec::new();
        let (ia, ib) = (frame_phase_ids(&a, 12, &mut names), frame_phase_ids(&b, 12, &mut names));
        let name = |i: u32| if i == 0 { String::new() } else { names[i as usize - 1].clone() };
        assert_eq!(ia.iter().map(|&i| name(i)).collect::<Vec<_>>(), frame_labels(&a, 12));
        assert_eq!(ib.iter().map(|&i| name(i)).collect::<Vec<_>>(), frame_labels(&b, 12));
        let (ka, kb) = (cohen(&ia, &ib), cohen(&frame_labels(&a, 12), &frame_labels(&b, 12)));
        assert!((ka.value.expect("defined") - kb.value.expect("defined")).abs() < 1e-12);
    }

    #[test]
    fn dense_kappa_equals_the_general_one() {
        // A deterministic pseudo-random walk over five phase ids, with runs like real labels.
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = |m: u64| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % m) as u32
        };
        for len in [1usize, 7, 300, 5000] {
            let a: Vec<u32> = (0..len).map(|i| if i % 40 < 30 { (i / 40 % 5) as u32 } else { next(5) }).collect();
            let b: Vec<u32> = a.iter().map(|&v| if next(10) < 2 { next(5) } else { v }).collect();
            let (dense, general) = (cohen_ids(&a, &b), cohen(&a, &b));
            assert_eq!(dense.items, general.items);
            assert_eq!(dense.observed.to_bits(), general.observed.to_bits(), "{len}");
            assert_eq!(dense.expected.to_bits(), general.expected.to_bits(), "{len}");
            assert_eq!(dense.value.map(f64::to_bits), general.value.map(f64::to_bits), "{len}");
        }
        assert_eq!(cohen_ids(&[], &[]).items, 0);
    }

    #[test]
    fn krippendorff_by_hand() {
        // Krippendorff (2011), nominal example without missing values: two raters, ten items.
        let r1 = [0., 1., 0., 0., 0., 0., 0., 0., 1., 0.];
        let r2 = [1., 1., 1., 0., 0., 1., 0., 0., 0., 0.];
        let data = vec![r1.iter().map(|v| Some(*v)).collect(), r2.iter().map(|v| Some(*v)).collect()];
        // o: (0,0)=10, (1,1)=2, (0,1)=(1,0)=4 → n=20, n0=14, n1=6; α = 1 − 19·8/(2·14·6) = 0.0952…
        let a = krippendorff(&data, Metric::Nominal).expect("defined");
        assert!((a - (1.0 - 19.0 * 8.0 / (2.0 * 14.0 * 6.0))).abs() < 1e-12, "{a}");
    }

    #[test]
    fn matching_and_similarity() {
        assert_eq!(match_within(&[10, 50, 90], &[12, 48, 200], 3), vec![2, 2]);
        assert!((boundary_agreement(&[10, 50, 90], &[12, 48, 200], 3) - 4.0 / 6.0).abs() < 1e-12);
        assert_eq!(
            boundaries(
                &[Span { phase: "a".into(), start: 0, end: 10 }, Span { phase: "b".into(), start: 10, end: 30 }],
                30
            ),
            vec![10]
        );
        assert_eq!(frame_labels(&[Span { phase: "a".into(), start: 1, end: 3 }], 4), vec!["", "a", "a", ""]);
        assert!((instruction_similarity("Pick up the red cup", "pick up the RED mug") - 4.0 / 6.0).abs() < 1e-12);
        // The same Jaccard index as the word sets give, on repeats, punctuation and Unicode.
        let pairs = [
            ("", ""),
            ("", "a"),
            ("a a a", "a"),
            ("Put it, then put it back!", "put back"),
            ("Ärger über", "ärger ÜBER x"),
        ];
        for (a, b) in pairs {
            let (x, y) = (words(a), words(b));
            let reference = if x.is_empty() && y.is_empty() {
                1.0
            } else {
                x.intersection(&y).count() as f64 / x.union(&y).count() as f64
            };
            assert_eq!(instruction_similarity(a, b), reference, "{a:?} vs {b:?}");
        }
    }
}
