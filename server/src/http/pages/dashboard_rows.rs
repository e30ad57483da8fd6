//! The dashboard's rows, built from the agreement report, the holds, tier 1 and the submits:
//! plain functions of their inputs, so the page handler only loads and renders.

use super::fmt_ms;
use super::sparkline::{self, Spark};
use crate::db::{BatchTier1, SubmissionStats};
use crate::domain::status::{AgreementKind, GateCode};
use crate::workflow::agreement::{self, ProjectAgreement};
use crate::workflow::export::BatchPlan;
use crate::workflow::history::BatchHistory;

pub(super) struct Cell {
    pub(super) value: String,
    pub(super) status: &'static str,
    pub(super) title: String,
    pub(super) spark: Option<Spark>,
}

pub(super) struct BatchRow {
    pub(super) name: String,
    pub(super) episodes: usize,
    /// `open`, `halted`, or `re-opened` (under a later protocol version).
    pub(super) state: &'static str,
    /// What the batch needs, in words: ready, N to reconcile, halted, not ready (why), not started.
    pub(super) verdict: String,
    /// `ready`, `reconcile`, `halted`, `not_ready` or `not_started`, for its colour.
    pub(super) verdict_class: &'static str,
    pub(super) cells: Vec<Cell>,
}

/// A halt of a batch, with what the lead can do about it.
pub(super) struct HoldRow {
    pub(super) batch_id: i64,
    pub(super) batch: String,
    pub(super) halted: String,
    pub(super) halted_version: i64,
    pub(super) reason: String,
    /// Who re-opened it, when, under which version, and why.
    pub(super) reopened: Option<String>,
    /// Open, the viewer is a lead, and the protocol has a later version: the form is shown.
    pub(super) can_reopen: bool,
    /// Open, the viewer is a lead, but no revision yet: a link to the protocol page instead.
    pub(super) needs_revision: bool,
}

/// Tier-1 figures of a batch.
pub(super) struct Tier1Row {
    pub(super) batch: String,
    pub(super) auto_accepted: i64,
    pub(super) pending: i64,
    pub(super) agreed: i64,
    pub(super) disagreed: i64,
    pub(super) rate: String,
    /// Spot-checks agree less than 90%: the automation is not good enough for tier 1.
    pub(super) warn: bool,
}

pub(super) struct GateRow {
    pub(super) code: &'static str,
    pub(super) count: usize,
    pub(super) rate: String,
}

pub(super) struct AnnotatorRow {
    pub(super) name: String,
    pub(super) submits: usize,
    pub(super) rejected: usize,
    pub(super) by_gate: String,
    pub(super) median_active: String,
    /// Episodes per active hour at the median time.
    pub(super) per_hour: String,
    /// Under 80% of the throughput the protocol's expected time allows: ambiguity or fatigue.
    pub(super) slow: bool,
}

fn cells(b: &agreement::BatchAgreement, history: Option<&BatchHistory>, ship: f64, reconcile: f64) -> Vec<Cell> {
    AgreementKind::ALL
        .iter()
        .map(|t| match b.types.iter().find(|x| x.kind == *t) {
            Some(x) => Cell {
                value: match (x.value, x.raw_agreement) {
                    (Some(v), _) => format!("{v:.3}"),
                    // Every rating in one class: chance agreement is 1, so kappa is 0/0.
                    (None, Some(r)) if r >= 1.0 => "all agree (κ undefined)".into(),
                    (None, Some(r)) => format!("κ undefined, raw agreement {r:.2}"),
                    (None, None) => "–".into(),
                },
                status: x.status.as_str(),
                title: format!(
                    "{} over {} items, {} raters{}",
                    x.statistic,
                    x.items,
                    x.raters,
                    x.note.map(|n| format!(": {n}")).unwrap_or_default()
                ),
                spark: history.and_then(|h| sparkline::of(&h.points, *t, ship, reconcile)),
            },
            None => Cell { value: "–".into(), status: "insufficient", title: String::new(), spark: None },
        })
        .collect()
}

/// The verdict of a batch from its readiness, in words and as a class.
fn verdict(plan: Option<&BatchPlan>, annotated: bool) -> (String, &'static str) {
    match plan.map(|p| (p.readiness.state, p.readiness.reasons.join("; "))) {
        _ if !annotated => ("not started: no annotations yet".into(), "not_started"),
        Some(("ready", _)) => ("ready".into(), "ready"),
        Some(("reconcile", why)) => (why, "reconcile"),
        Some(("halted", _)) => ("halted".into(), "halted"),
        Some((_, why)) => (format!("not ready: {why}"), "not_ready"),
        None => ("not ready".into(), "not_ready"),
    }
}

/// One row per batch, those without annotations included ("not started"): its state, its
/// verdict, and per type the value, status and sparkline.
pub(super) fn batches(
    report: &ProjectAgreement,
    history: &[BatchHistory],
    readiness: &[BatchPlan],
    ship: f64,
    reconcile: f64,
) -> Vec<BatchRow> {
    let plan = |id: i64| readiness.iter().find(|p| p.id == id);
    let mut rows: Vec<BatchRow> = report
        .batches
        .iter()
        .map(|b| {
            let (verdict, verdict_class) = verdict(plan(b.batch_id), true);
            BatchRow {
                name: b.batch.clone(),
                episodes: b.episodes,
                state: if b.halted {
                    "halted"
                } else if b.holds.is_empty() {
                    "open"
                } else {
                    "re-opened"
                },
                verdict,
                verdict_class,
                cells: cells(b, history.iter().find(|h| h.batch_id == b.batch_id), ship, reconcile),
            }
        })
        .collect();
    for p in readiness.iter().filter(|p| !report.batches.iter().any(|b| b.batch_id == p.id)) {
        let (verdict, verdict_class) = verdict(Some(p), false);
        let cells = AgreementKind::ALL
            .iter()
            .map(|_| Cell { value: "–".into(), status: "insufficient", title: String::new(), spark: None })
            .collect();
        rows.push(BatchRow { name: p.name.clone(), episodes: 0, state: "open", verdict, verdict_class, cells });
    }
    rows.sort_by(|a, b| a.name.cmp(&b.name));
    rows
}

/// Every halt, with what a lead (`lead`) can do about it under protocol version `current`.
pub(super) fn holds(report: &ProjectAgreement, lead: bool, current: i64) -> Vec<HoldRow> {
    report
        .batches
        .iter()
        .flat_map(|b| b.holds.iter())
        .map(|h| HoldRow {
            batch_id: h.batch_id,
            batch: h.batch.clone(),
            halted: fmt_ms(h.halted_ms),
            halted_version: h.halted_version,
            reason: h.reason.clone(),
            reopened: h.reopened_ms.map(|at| {
                format!(
                    "re-opened {} under protocol v{}: {}",
                    fmt_ms(at),
                    h.reopened_version.unwrap_or(0),
                    h.reopen_note.as_deref().unwrap_or("")
                )
            }),
            can_reopen: lead && h.reopened_ms.is_none() && current > h.halted_version,
            needs_revision: lead && h.reopened_ms.is_none() && current <= h.halted_version,
        })
        .collect()
}

/// Tier-1 figures per batch, with the spot-checks' agreement with the automation.
pub(super) fn tier1(rows: Vec<BatchTier1>) -> Vec<Tier1Row> {
    rows.into_iter()
        .map(|t| {
            let checked = t.agreed + t.disagreed;
            let share = if checked == 0 { None } else { Some(t.agreed as f64 / checked as f64) };
            Tier1Row {
                batch: t.batch,
                auto_accepted: t.auto_accepted,
                pending: t.pending,
                agreed: t.agreed,
                disagreed: t.disagreed,
                rate: share.map(|r| format!("{:.0}%", r * 100.0)).unwrap_or_else(|| "–".into()),
                warn: share.is_some_and(|r| r < 0.9),
            }
        })
        .collect()
}

/// Rejections per gate, and the overall rate against the healthy band (8–12%; 0% warns that
/// the gates are too permissive).
pub(super) fn gates(subs: &SubmissionStats) -> (Vec<GateRow>, String, bool) {
    let (total, rejected) = (subs.total, subs.rejected);
    let pct = |n: usize| if total == 0 { "–".to_owned() } else { format!("{:.1}%", 100.0 * n as f64 / total as f64) };
    let gates = GateCode::ALL
        .iter()
        .map(|g| {
            let count = subs.failed_by_gate.get(g.as_str()).copied().unwrap_or(0);
            GateRow { code: g.as_str(), count, rate: pct(count) }
        })
        .collect();
    let rate = if total == 0 { 0.0 } else { rejected as f64 / total as f64 };
    let (rejection_summary, rejection_warning) = if total == 0 {
        ("No submissions yet.".to_owned(), false)
    } else if rejected == 0 {
        (
            format!(
                "0 of {total} submits rejected: gates that never reject are probably too permissive (healthy: 8–12%)."
            ),
            true,
        )
    } else {
        (
            format!("{rejected} of {total} submits rejected ({:.1}%; healthy: 8–12%).", rate * 100.0),
            !(0.08..=0.12).contains(&rate),
        )
    };
    (gates, rejection_summary, rejection_warning)
}

/// Per annotator: submits, rejections by gate, median active time, and throughput against
/// `expected_max_secs` (the protocol's longest expected time per episode).
pub(super) fn annotators(subs: &SubmissionStats, expected_max_secs: u32) -> Vec<AnnotatorRow> {
    subs.annotators
        .iter()
        .map(|a| {
            let median = a.median_active_ms;
            let rate = (median > 0).then(|| 3_600_000.0 / median as f64);
            let expected = 3_600.0 / f64::from(expected_max_secs.max(1));
            AnnotatorRow {
                per_hour: rate.map_or_else(|| "–".into(), |r| format!("{r:.0}/h")),
                slow: rate.is_some_and(|r| r < 0.8 * expected),
                name: a.username.clone(),
                submits: a.submits,
                rejected: a.rejected,
                by_gate: if a.by_gate.is_empty() {
                    "–".into()
                } else {
                    a.by_gate.iter().map(|(g, n)| format!("{g} ×{n}")).collect::<Vec<_>>().join(", ")
                },
                median_active: format!("{:.0} s", median as f64 / 1000.0),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::db::SubmissionRow;
    use crate::domain::status::SubmitStatus;

    fn sub(user: &str, rejected_by: Option<&str>, active_ms: i64) -> SubmissionRow {
        let gates = match rejected_by {
            Some(g) => serde_json::from_str(&format!(
                r#"[{{"code": "{g}", "passed": false, "detail": ""}}, {{"code": "speed_run", "passed": true, "detail": ""}}]"#
            ))
            .expect("gates"),
            None => Vec::new(),
        };
        SubmissionRow {
            user_id: 1,
            username: user.into(),
            status: if rejected_by.is_some() { SubmitStatus::Rejected } else { SubmitStatus::Accepted },
            gates: crate::db::Json(gates),
            active_ms: Some(active_ms),
        }
    }

    #[test]
    fn gate_rates_and_the_healthy_band() {
        let mut subs: Vec<SubmissionRow> = (0..9).map(|i| sub("ann", None, i * 1000)).collect();
        subs.push(sub("bob", Some("view_coverage"), 5000));
        let (rows, summary, warn) = gates(&SubmissionStats::of(&subs));
        assert_eq!(summary, "1 of 10 submits rejected (10.0%; healthy: 8–12%).");
        assert!(!warn);
        let cov = rows.iter().find(|g| g.code == "view_coverage").expect("row");
        assert_eq!((cov.count, cov.rate.as_str()), (1, "10.0%"));
        assert_eq!(
            rows.iter().find(|g| g.code == "speed_run").map(|g| g.count),
            Some(0),
            "passed gates are not rejections"
        );
        let (_, summary, warn) = gates(&SubmissionStats::of(&subs[..9]));
        assert!(warn && summary.starts_with("0 of 9 submits rejected: gates that never reject"), "{summary}");
        subs.push(sub("bob", Some("speed_run"), 0));
        subs.push(sub("bob", Some("speed_run"), 0));
        assert!(gates(&SubmissionStats::of(&subs)).2, "3 of 12 (25%) is above the band");
        let people = annotators(&SubmissionStats::of(&subs), 60);
        assert_eq!(people[1].name, "bob");
        assert_eq!((people[1].submits, people[1].rejected), (3, 3));
        assert_eq!(people[1].by_gate, "speed_run ×2, view_coverage ×1");
        assert_eq!(people[0].median_active, "4 s", "median of 0–8 s");
        // 4 s a piece is 900/h, far above the 60/h that 60 s allow: not slow.
        assert_eq!((people[0].per_hour.as_str(), people[0].slow), ("900/h", false));
        let slow = annotators(&SubmissionStats::of(&[sub("cat", None, 100_000)]), 60);
        assert_eq!((slow[0].per_hour.as_str(), slow[0].slow), ("36/h", true), "100 s each: 36/h < 80% of 60/h");
        let fine = annotators(&SubmissionStats::of(&[sub("dan", None, 70_000)]), 60);
        assert!(!fine[0].slow, "70 s each: 51/h ≥ 48/h");
    }

    #[test]
    fn tier1_warns_below_ninety_percent_agreement() {
        let row = |agreed, disagreed| BatchTier1 {
            batch_id: 1,
            batch: "b".into(),
            auto_accepted: 9,
            pending: 0,
            agreed,
            disagreed,
        };
        let t = tier1(vec![row(9, 1), row(8, 1), row(0, 0)]);
        assert_eq!((t[0].rate.as_str(), t[0].warn), ("90%", false));
        assert_eq!((t[1].rate.as_str(), t[1].warn), ("89%", true));
        assert_eq!((t[2].rate.as_str(), t[2].warn), ("–", false));
    }
}
