//! The dashboard's "Episode checks": per batch, how many episodes the checks have seen and
//! the share of episodes with a finding of each code (`docs/checks.md`).

/// The codes that have findings in the project, and one row per batch.
pub struct ChecksCard {
    pub codes: Vec<String>,
    pub rows: Vec<ChecksRow>,
}

/// One batch: its episodes, how many are checked, per code "n (p%)" of its episodes.
pub struct ChecksRow {
    pub batch: String,
    pub episodes: i64,
    pub checked: i64,
    pub cells: Vec<String>,
}

/// The card from per-batch totals `(batch, episodes, checked)` and per-batch code counts
/// `(batch, code, episodes flagged)`; shares are of the batch's checked episodes.
pub fn card(totals: &[(String, i64, i64)], counts: &[(String, String, i64)]) -> ChecksCard {
    let mut codes: Vec<String> = counts.iter().map(|(_, c, _)| c.clone()).collect();
    codes.sort();
    codes.dedup();
    let rows = totals
        .iter()
        .map(|(batch, episodes, checked)| {
            let cells = codes
                .iter()
                .map(|code| {
                    let n = counts.iter().find(|(b, c, _)| b == batch && c == code).map_or(0, |x| x.2);
                    if n == 0 {
                        "–".to_owned()
                    } else {
                        format!("{n} ({:.0}%)", n as f64 / (*checked).max(1) as f64 * 100.0)
                    }
                })
                .collect();
            ChecksRow { batch: batch.clone(), episodes: *episodes, checked: *checked, cells }
        })
        .collect();
    ChecksCard { codes, rows }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_are_of_the_checked_episodes_per_batch() {
        let totals = vec![("a".to_owned(), 10, 8), ("b".to_owned(), 4, 0)];
        let counts =
            vec![("a".to_owned(), "frozen_frames".to_owned(), 2), ("a".to_owned(), "dropped_frames".to_owned(), 1)];
        let c = card(&totals, &counts);
        assert_eq!(c.codes, ["dropped_frames", "frozen_frames"]);
        assert_eq!(c.rows[0].cells, ["1 (12%)", "2 (25%)"]);
        assert_eq!((c.rows[1].checked, c.rows[1].cells.clone()), (0, vec!["–".to_owned(), "–".to_owned()]));
    }
}
