//! The dashboard's "Time per annotation type": per batch, each type's median active time per
//! annotation and its share of the batch's annotation time, from the time the annotate page
//! attributes to each part of the record (`domain::effort`).

use crate::domain::effort::TypeTimes;

/// One batch's row: how many annotations carry timings, then per type "median s (share%)".
pub struct EffortRow {
    pub batch: String,
    pub measured: usize,
    pub cells: Vec<String>,
    /// The index of the type taking the largest share (marked on the page).
    pub top: Option<usize>,
}

/// Rows per batch, in the order given (by batch name); annotations without timings (made
/// before the page measured them, or through the API) are left out.
pub fn rows(times: &[(String, TypeTimes)]) -> Vec<EffortRow> {
    let mut out: Vec<EffortRow> = Vec::new();
    let mut start = 0;
    while start < times.len() {
        let batch = &times[start].0;
        let end = times[start..].iter().position(|(b, _)| b != batch).map_or(times.len(), |n| start + n);
        let measured: Vec<[i64; 7]> =
            times[start..end].iter().map(|(_, t)| t).filter(|t| t.total() > 0).map(TypeTimes::values).collect();
        if !measured.is_empty() {
            out.push(row(batch, &measured));
        }
        start = end;
    }
    out
}

fn row(batch: &str, measured: &[[i64; 7]]) -> EffortRow {
    let total: i64 = measured.iter().flatten().sum();
    let mut cells = Vec::with_capacity(7);
    let mut sums = [0i64; 7];
    for (k, sum) in sums.iter_mut().enumerate() {
        let mut column: Vec<i64> = measured.iter().map(|v| v[k]).collect();
        column.sort_unstable();
        *sum = column.iter().sum();
        let share = if total > 0 { *sum as f64 / total as f64 * 100.0 } else { 0.0 };
        cells.push(format!("{:.0} s ({share:.0}%)", median(&column) / 1000.0));
    }
    let top = sums.iter().enumerate().max_by_key(|(_, s)| **s).filter(|(_, s)| **s > 0).map(|(k, _)| k);
    EffortRow { batch: batch.to_owned(), measured: measured.len(), cells, top }
}

/// The median of sorted values (the mean of the middle two for an even count).
fn median(sorted: &[i64]) -> f64 {
    let n = sorted.len();
    match n {
        0 => 0.0,
        _ if n % 2 == 1 => sorted[n / 2] as f64,
        _ => (sorted[n / 2 - 1] + sorted[n / 2]) as f64 / 2.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(segments: i64, events: i64, review: i64) -> TypeTimes {
        TypeTimes { segments, events, review, ..Default::default() }
    }

    #[test]
    fn medians_and_shares_per_batch() {
        let times = vec![
            ("a".to_owned(), t(10_000, 2_000, 1_000)),
            ("a".to_owned(), t(30_000, 4_000, 3_000)),
            ("a".to_owned(), TypeTimes::default()),
            ("b".to_owned(), t(0, 6_000, 0)),
            ("c".to_owned(), TypeTimes::default()),
        ];
        let r = rows(&times);
        assert_eq!(r.len(), 2, "a batch without timings has no row");
        assert_eq!((r[0].batch.as_str(), r[0].measured), ("a", 2), "an annotation without timings is left out");
        // Segments: median of 10 and 30 s is 20 s; 40 of 50 s in total is 80%.
        assert_eq!(r[0].cells[2], "20 s (80%)");
        assert_eq!(r[0].cells[3], "3 s (12%)");
        assert_eq!(r[0].cells[6], "2 s (8%)");
        assert_eq!(r[0].cells[0], "0 s (0%)");
        assert_eq!(r[0].top, Some(2));
        assert_eq!((r[1].cells[3].as_str(), r[1].top), ("6 s (100%)", Some(3)));
    }
}
