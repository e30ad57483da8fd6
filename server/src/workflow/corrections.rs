//! The correction rates of a project's automation (issue 11, part 3) and the detectors'
//! evaluation against the human final labels, for the API (`GET /api/v1/projects/{id}/
//! corrections`) and the dashboard. Every pre-label source counts, the built-in detectors'
//! and imported ones: per source over the project and per source and batch, how many human
//! records were compared with its pre-label, how many corrected it, the differences by kind
//! and what the rate means (`domain::corrections`). A built-in detector is reported per
//! detector version (`prelabel_versions`), so a re-run at a new version adds its rows beside
//! the old version's instead of replacing them. The evaluation is `cairn detect
//! --evaluate`'s (`workflow::detect_fit::evaluate`), on the current rows only.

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
    /// The detector version (`DETECT_VERSION` of the run) for a built-in detector; null for
    /// an imported source, which is judged as it is stored now.
    pub version: Option<i64>,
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
    /// Per source and version over the project, by source then version.
    pub sources: Vec<CorrectionRate>,
    /// Per source, version and batch, by source, version, then batch.
    pub batches: Vec<CorrectionRate>,
    /// The built-in detectors against the human final labels.
    pub evaluation: Evaluation,
}

/// A source and its detector version (none for imported sources).
type Key = (String, Option<i64>);

fn rate((source, version): &Key, batch: Option<&str>, t: &Tally) -> Option<CorrectionRate> {
    let r = t.rate()?;
    Some(CorrectionRate {
        source: source.clone(),
        version: *version,
        batch: batch.map(str::to_owned),
        compared: t.compared,
        corrected: t.corrected,
        rate: r,
        reading: Reading::of(r),
        counts: t.counts,
    })
}

/// Compares every pre-label with every human record of its episode, under the protocol's
/// tolerances and required types: (per source and version, per source, version and batch),
/// sources and pairs that compared nothing left out.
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
    let mut per_source: BTreeMap<Key, Tally> = BTreeMap::new();
    let mut per_batch: BTreeMap<(Key, String), Tally> = BTreeMap::new();
    for p in prelabels {
        let Some(records) = of_episode.get(&p.episode_id) else { continue };
        let proposal = Proposal::of(&p.source, p.success, p.judges_success, p.extra);
        let key: Key = (p.source, p.version);
        for h in records {
            let Some(c) = compare(&proposal, &h.record, required, tol) else { continue };
            per_source.entry(key.clone()).or_default().add(c);
            per_batch.entry((key.clone(), p.batch.clone())).or_default().add(c);
        }
    }
    let sources = per_source.iter().filter_map(|(k, t)| rate(k, None, t)).collect();
    let batches = per_batch.iter().filter_map(|((k, b), t)| rate(k, Some(b), t)).collect();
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
