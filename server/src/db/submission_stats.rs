//! The dashboard's gate and throughput figures as aggregates: rejection rates per gate and
//! per annotator, and each annotator's median active time, grouped and ranked by the database
//! (JSON of the gate verdicts unnested in SQL) instead of every submit read into memory.
//! [`SubmissionStats::of`] is the same figures from the submits themselves, the reference the
//! tests compare against.

use super::{Backend, Store, StoreError, SubmissionRow, with_pool};
use crate::domain::status::SubmitStatus;
use std::collections::BTreeMap;

/// One annotator's submits.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct AnnotatorStats {
    pub username: String,
    pub submits: usize,
    pub rejected: usize,
    /// Failed gate verdicts of the rejected submits, per gate code.
    pub by_gate: BTreeMap<String, usize>,
    /// The median active time (ms; the upper median; no view counts as 0).
    pub median_active_ms: i64,
}

/// A project's submits in figures.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SubmissionStats {
    pub total: usize,
    pub rejected: usize,
    /// Per gate code: submits with at least one failed verdict of it.
    pub failed_by_gate: BTreeMap<String, usize>,
    /// Per annotator, by name.
    pub annotators: Vec<AnnotatorStats>,
}

impl SubmissionStats {
    /// The figures of `subs` (every submit of a project).
    pub fn of(subs: &[SubmissionRow]) -> SubmissionStats {
        let mut out = SubmissionStats::default();
        let mut per: BTreeMap<String, (AnnotatorStats, Vec<i64>)> = BTreeMap::new();
        for s in subs {
            let rejected = s.status == SubmitStatus::Rejected;
            out.total += 1;
            out.rejected += usize::from(rejected);
            let mut codes: Vec<&str> = s.gates.0.iter().filter(|g| !g.passed).map(|g| g.code.as_str()).collect();
            let e = per.entry(s.username.clone()).or_default();
            e.0.submits += 1;
            if rejected {
                e.0.rejected += 1;
                for c in &codes {
                    *e.0.by_gate.entry((*c).to_owned()).or_default() += 1;
                }
            }
            e.1.push(s.active_ms.unwrap_or(0));
            codes.sort_unstable();
            codes.dedup();
            for c in codes {
                *out.failed_by_gate.entry(c.to_owned()).or_default() += 1;
            }
        }
        out.annotators = per
            .into_iter()
            .map(|(username, (mut a, mut active))| {
                active.sort_unstable();
                a.median_active_ms = active.get(active.len() / 2).copied().unwrap_or(0);
                AnnotatorStats { username, ..a }
            })
            .collect();
        out
    }
}

const FROM: &str = "from submissions s join assignments a on a.id = s.assignment_id join users u on u.id = a.user_id";

impl Store {
    /// [`SubmissionStats`] of the project, from three grouped queries.
    pub async fn submission_stats(&self, project_id: i64) -> Result<SubmissionStats, StoreError> {
        let counts = format!(
            "select u.username, count(*), sum(case when s.status = 'rejected' then 1 else 0 end) {FROM} \
             where a.project_id = $1 group by u.username"
        );
        let medians = format!(
            "select username, m from (select u.username, coalesce(v.active_ms, 0) as m, \
             row_number() over (partition by u.username order by coalesce(v.active_ms, 0)) as rn, \
             count(*) over (partition by u.username) as c {FROM} left join assignment_views v on v.assignment_id = a.id \
             where a.project_id = $1) t where rn = c / 2 + 1"
        );
        let (unnest, code, failed) = match self.backend {
            Backend::Sqlite(_) => {
                (", json_each(s.gates) j", "json_extract(j.value, '$.code')", "json_extract(j.value, '$.passed') = 0")
            }
            Backend::Postgres(_) => (
                " cross join lateral json_array_elements(s.gates::json) j",
                "(j ->> 'code')",
                "(j ->> 'passed') = 'false'",
            ),
        };
        let gates = format!(
            "select u.username, {code} as code, count(distinct s.id), sum(case when s.status = 'rejected' then 1 else 0 end) \
             {FROM}{unnest} where a.project_id = $1 and {failed} group by u.username, {code}"
        );
        type Counts = Vec<(String, i64, i64)>;
        type Gates = Vec<(String, String, i64, i64)>;
        let (counts, medians, gates): (Counts, Vec<(String, i64)>, Gates) = with_pool!(self, |pool| {
            (
                sqlx::query_as(&counts).bind(project_id).fetch_all(pool).await?,
                sqlx::query_as(&medians).bind(project_id).fetch_all(pool).await?,
                sqlx::query_as(&gates).bind(project_id).fetch_all(pool).await?,
            )
        });
        let n = |x: i64| usize::try_from(x).unwrap_or(0);
        let mut per: BTreeMap<String, AnnotatorStats> = BTreeMap::new();
        let mut out = SubmissionStats::default();
        for (username, submits, rejected) in counts {
            out.total += n(submits);
            out.rejected += n(rejected);
            per.insert(
                username.clone(),
                AnnotatorStats { username, submits: n(submits), rejected: n(rejected), ..Default::default() },
            );
        }
        for (username, m) in medians {
            if let Some(a) = per.get_mut(&username) {
                a.median_active_ms = m;
            }
        }
        for (username, code, any, rejected) in gates {
            *out.failed_by_gate.entry(code.clone()).or_default() += n(any);
            if let (Some(a), true) = (per.get_mut(&username), rejected > 0) {
                *a.by_gate.entry(code).or_default() += n(rejected);
            }
        }
        out.annotators = per.into_values().collect();
        Ok(out)
    }
}
