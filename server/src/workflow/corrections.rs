//! The correction rates of a project's automation (issue 11, part 3) and the detectors'
//! evaluation against the human final labels, for the API (`GET /api/v1/projects/{id}/
//! corrections`) and the dashboard. Every pre-label source counts, the built-in detectors'
//! and imported ones: per source over the project and per source and batch, how many human
//! records were compared with its pre-label, how many corrected it, the differences by kind
//! and what the rate means (`domain::corrections`). The evaluation is `cairn detect
//! --evaluate`'s (`workflow::detect_fit::evaluate`).

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::{HumanRow, PrelabelRow};
use crate::domain::Project;
use crate::domain::corrections::{Counts, Proposal, Reading, Required, Tally, compare};
use crate::domain::detect::evaluate::Score;
use crate::domain::final_label::Tolerances;
use crate::domain::protocol_spec::Protocol;
use crate::error::Result;
use crate::state::AppState;
use serde::Serialize;
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// One source's correction figures, in one batch or over the whole project.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct CorrectionRate {
    /// The pre-label source (`cairn.contact`, `cairn.phases`, `cairn.success`, or an
    /// imported one's name).
    pub source: String,
    /// The batch; null for the source's figures over the project.
    pub batch: Option<String>,
    /// Accepted annotations and reconciled records compared with the source's pre-label.
    pub compared: usize,
    /// Of those, the ones that changed anything of it.
    pub corrected: usize,
    /// corrected / compared, 0–1.
    pub rate: f64,
    /// `needs_work` above 20%, `sample_review` below 10%, else `full_review`.
    pub reading: Reading,
    /// The differences by kind, summed over the compared records.
    pub counts: Counts,
}

/// The detectors' output against the human final labels (`cairn detect --evaluate`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, ToSchema)]
pub struct Evaluation {
    /// Episodes with a human final label (reconciled or consensus) and detector output.
    pub episodes: usize,
    /// Human events, and those with a contact-detector event of the same type and arm
    /// within the event tolerance (±5 frames).
    pub events: usize,
    pub events_within: usize,
    /// events_within / events; null without human events.
    pub events_share: Option<f64>,
    /// Human phase boundaries, and those the phase detector placed within the boundary
    /// tolerance (±3 frames).
    pub boundaries: usize,
    pub boundaries_within: usize,
    /// boundaries_within / boundaries.
    pub boundaries_share: Option<f64>,
    /// Episodes with a success call of the success detector, and those it called right.
    pub success: usize,
    pub success_right: usize,
    /// success_right / success.
    pub success_accuracy: Option<f64>,
}

impl From<Score> for Evaluation {
    fn from(s: Score) -> Self {
        let share = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
        Evaluation {
            episodes: s.episodes,
            events: s.events,
            events_within: s.events_within,
            events_share: share(s.events_within, s.events),
            boundaries: s.boundaries,
            boundaries_within: s.boundaries_within,
            boundaries_share: share(s.boundaries_within, s.boundaries),
            success: s.success,
            success_right: s.success_right,
            success_accuracy: share(s.success_right, s.success),
        }
    }
}

/// A project's correction rates and the detectors' evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct Corrections {
    /// Per source over the project, by source.
    pub sources: Vec<CorrectionRate>,
    /// Per source and batch, by source then batch.
    pub batches: Vec<CorrectionRate>,
    /// The built-in detectors against the human final labels.
    pub evaluation: Evaluation,
}

fn rate(source: &str, batch: Option<&str>, t: &Tally) -> Option<CorrectionRate> {
    let r = t.rate()?;
    Some(CorrectionRate {
        source: source.to_owned(),
        batch: batch.map(str::to_owned),
        compared: t.compared,
        corrected: t.corrected,
        rate: r,
        reading: Reading::of(r),
        counts: t.counts,
    })
}

/// Compares every pre-label with every human record of its episode, under the protocol's
/// tolerances and required types: (per source, per source and batch), sources and pairs that
/// compared nothing left out.
pub fn measure(
    protocol: &Protocol,
    prelabels: Vec<PrelabelRow>,
    humans: &[HumanRow],
) -> (Vec<CorrectionRate>, Vec<CorrectionRate>) {
    let t = &protocol.thresholds;
    let tol = Tolerances { boundary_frames: t.boundary_frames, event_frames: t.event_frames };
    let requires = |k: &str| protocol.required.iter().any(|r| r == k);
    let required = Required { events: requires("events"), segments: requires("segments") };
    let mut of_episode: BTreeMap<i64, Vec<&HumanRow>> = BTreeMap::new();
    for h in humans {
        of_episode.entry(h.episode_id).or_default().push(h);
    }
    let mut per_source: BTreeMap<String, Tally> = BTreeMap::new();
    let mut per_batch: BTreeMap<(String, String), Tally> = BTreeMap::new();
    for p in prelabels {
        let Some(records) = of_episode.get(&p.episode_id) else { continue };
        let proposal = Proposal::of(&p.source, p.success, p.judges_success, p.extra);
        for h in records {
            let Some(c) = compare(&proposal, &h.record, required, tol) else { continue };
            per_source.entry(p.source.clone()).or_default().add(c);
            per_batch.entry((p.source.clone(), p.batch.clone())).or_default().add(c);
        }
    }
    let sources = per_source.iter().filter_map(|(s, t)| rate(s, None, t)).collect();
    let batches = per_batch.iter().filter_map(|((s, b), t)| rate(s, Some(b), t)).collect();
    (sources, batches)
}

/// The correction rates and the evaluation of a project whose access the caller has checked.
pub async fn of_project(state: &AppState, project: &Project, protocol: &Protocol) -> Result<Corrections> {
    let prelabels = state.store.correction_prelabels(project.id).await?;
    let humans = state.store.correction_records(project.id).await?;
    let (sources, batches) = measure(protocol, prelabels, &humans);
    let evaluation = super::detect_fit::evaluate(state, project).await?.into();
    Ok(Corrections { sources, batches, evaluation })
}

/// [`of_project`] for a caller who may read agreement figures (reviewers, leads, admins).
pub async fn load(state: &AppState, user: &CurrentUser, project_id: i64) -> Result<Corrections> {
    let project = authz::project(state, user, project_id, ProjectAction::ViewAgreement).await?;
    let protocol = state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?.protocol;
    of_project(state, &project, &protocol).await
}
