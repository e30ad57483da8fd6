//! The episode browser's rules: an episode's state in the pipeline, the filters a lead or
//! reviewer narrows the list with, the sort orders, and paging. Pure functions over
//! [`EpisodeFacts`], which `workflow::browse` assembles from the store. The list itself runs
//! these rules in SQL (`db/browse_query.rs`); [`Filter::matches`], [`sort`] and [`page`] are
//! their definition, which `tests/browse_sql.rs` holds the SQL to.

use crate::domain::status::ItemStatus;
use crate::domain::tier1::Route;
use std::cmp::Ordering;

/// Where an episode is in the pipeline; the latest stage it reached wins.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum EpisodeState {
    /// Nobody holds it (and no pre-label accepted it).
    Unassigned,
    /// Someone is annotating it.
    InProgress,
    /// Annotated (or accepted on its pre-label), nobody is still working on it.
    Submitted,
    /// A reviewer decided its final record.
    Reconciled,
    /// A finished export included it.
    Exported,
}

impl EpisodeState {
    /// Every state, in pipeline order.
    pub const ALL: [EpisodeState; 5] = [
        EpisodeState::Unassigned,
        EpisodeState::InProgress,
        EpisodeState::Submitted,
        EpisodeState::Reconciled,
        EpisodeState::Exported,
    ];

    /// As in the query string.
    pub fn as_str(self) -> &'static str {
        match self {
            EpisodeState::Unassigned => "unassigned",
            EpisodeState::InProgress => "in_progress",
            EpisodeState::Submitted => "submitted",
            EpisodeState::Reconciled => "reconciled",
            EpisodeState::Exported => "exported",
        }
    }

    /// In words.
    pub fn label(self) -> &'static str {
        match self {
            EpisodeState::InProgress => "in progress",
            other => other.as_str(),
        }
    }
}

/// What the browser knows about one episode.
#[derive(Clone, Debug, Default)]
pub struct EpisodeFacts {
    pub id: i64,
    pub source_name: String,
    pub batch_id: i64,
    pub batch: String,
    pub frame_count: i64,
    pub duration_ns: i64,
    pub task: Option<String>,
    /// Everyone who holds or held an assignment (skipped ones included), in slot order.
    pub annotators: Vec<String>,
    /// Assignments in progress.
    pub in_progress: usize,
    /// Submitted annotations.
    pub annotations: usize,
    /// The success call: the reconciled record's, else the one every annotation makes.
    pub outcome: Option<bool>,
    /// Failure causes named by the annotations or the reconciled record, each once.
    pub causes: Vec<String>,
    /// The reconciliation item, if the annotators disagreed.
    pub item: Option<ItemStatus>,
    /// An annotator's open flag (why they skipped it).
    pub skipped: Option<String>,
    /// A lead's exclusion (why).
    pub excluded: Option<String>,
    /// The most confident pre-label: (source, success, confidence).
    pub prelabel: Option<(String, bool, f64)>,
    /// Tier 1's route.
    pub route: Option<Route>,
    /// Included by a finished export.
    pub exported: bool,
    /// The episode checks' findings: (code, how many), by code.
    pub checks: Vec<(String, usize)>,
}

impl EpisodeFacts {
    /// The episode's state (see [`EpisodeState`]).
    pub fn state(&self) -> EpisodeState {
        if self.exported {
            EpisodeState::Exported
        } else if self.item == Some(ItemStatus::Resolved) {
            EpisodeState::Reconciled
        } else if self.in_progress > 0 {
            EpisodeState::InProgress
        } else if self.annotations > 0 || self.route == Some(Route::AutoAccepted) {
            EpisodeState::Submitted
        } else {
            EpisodeState::Unassigned
        }
    }
}

/// The browser's filters; `None` passes everything.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Filter {
    pub batch: Option<String>,
    pub state: Option<EpisodeState>,
    /// The success call.
    pub outcome: Option<bool>,
    pub cause: Option<String>,
    /// `skipped`, `excluded` or `any` (either).
    pub flag: Option<String>,
    pub annotator: Option<String>,
    /// `open`, `resolved` or `any` (an item either way).
    pub disagreement: Option<String>,
    /// Text in the source name or task (case-insensitive).
    pub text: Option<String>,
    /// An episode check's code, or `any` (any finding).
    pub check: Option<String>,
}

impl Filter {
    /// Whether `e` passes every filter.
    pub fn matches(&self, e: &EpisodeFacts) -> bool {
        let flag_ok = match self.flag.as_deref() {
            None => true,
            Some("skipped") => e.skipped.is_some(),
            Some("excluded") => e.excluded.is_some(),
            Some(_) => e.skipped.is_some() || e.excluded.is_some(),
        };
        let item_ok = match self.disagreement.as_deref() {
            None => true,
            Some("open") => e.item == Some(ItemStatus::Open),
            Some("resolved") => e.item == Some(ItemStatus::Resolved),
            Some(_) => e.item.is_some(),
        };
        let text_ok = self.text.as_deref().is_none_or(|t| {
            let t = t.to_lowercase();
            e.source_name.to_lowercase().contains(&t)
                || e.task.as_deref().is_some_and(|x| x.to_lowercase().contains(&t))
        });
        let check_ok = match self.check.as_deref() {
            None => true,
            Some("any") => !e.checks.is_empty(),
            Some(code) => e.checks.iter().any(|(c, _)| c == code),
        };
        flag_ok
            && item_ok
            && check_ok
            && text_ok
            && self.batch.as_deref().is_none_or(|b| e.batch == b)
            && self.state.is_none_or(|s| e.state() == s)
            && self.outcome.is_none_or(|o| e.outcome == Some(o))
            && self.cause.as_deref().is_none_or(|c| e.causes.iter().any(|x| x == c))
            && self.annotator.as_deref().is_none_or(|a| e.annotators.iter().any(|x| x == a))
    }
}

/// The columns the list sorts by.
pub const SORT_KEYS: [&str; 7] = ["id", "source", "batch", "frames", "state", "annotations", "confidence"];

/// Orders `rows` by `key` (one of [`SORT_KEYS`]; ties by id), descending when `desc`.
pub fn sort(rows: &mut [EpisodeFacts], key: &str, desc: bool) {
    let confidence = |e: &EpisodeFacts| e.prelabel.as_ref().map_or(-1.0, |p| p.2);
    rows.sort_by(|a, b| {
        let o = match key {
            "source" => a.source_name.cmp(&b.source_name),
            "batch" => a.batch.cmp(&b.batch),
            "frames" => a.frame_count.cmp(&b.frame_count),
            "state" => a.state().cmp(&b.state()),
            "annotations" => a.annotations.cmp(&b.annotations),
            "confidence" => confidence(a).partial_cmp(&confidence(b)).unwrap_or(Ordering::Equal),
            _ => Ordering::Equal,
        };
        let o = o.then(a.id.cmp(&b.id));
        if desc { o.reverse() } else { o }
    });
}

/// The episodes of page `page` (from 1) of `per_page`, and how many matched.
pub fn page(rows: Vec<EpisodeFacts>, page: usize, per_page: usize) -> (Vec<EpisodeFacts>, usize) {
    let total = rows.len();
    let start = page.saturating_sub(1).saturating_mul(per_page);
    (rows.into_iter().skip(start).take(per_page).collect(), total)
}

#[cfg(test)]
#[path = "browse_tests.rs"]
mod tests;
