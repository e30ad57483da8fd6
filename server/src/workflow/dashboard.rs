//! The lead's dashboard as one read model: everything the page shows, loaded for a caller
//! who may see agreement. The agreement report, its history and the failure causes come from
//! the per-batch summaries (`workflow/summaries.rs`: only changed batches are read), the
//! submit figures from SQL aggregates; the export section (leads and admins) adds each
//! batch's readiness and the project's exports. The page only turns this into rows.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::{BatchTier1, CurrentProtocol, ExportRow, OpenSlots, QueueSizes, SubmissionStats};
use crate::domain::Project;
use crate::domain::batch_agreement::Thresholds;
use crate::domain::protocol_spec::Protocol;
use crate::error::Result;
use crate::state::AppState;
use crate::workflow::agreement::ProjectAgreement;
use crate::workflow::export::{self, BatchPlan};
use crate::workflow::failure_causes::CauseRow;
use crate::workflow::history::BatchHistory;
use crate::workflow::summaries;

/// What the dashboard shows of a project.
pub struct Dashboard {
    /// The project.
    pub project: Project,
    /// The current protocol version.
    pub protocol_version: i64,
    /// The current protocol.
    pub protocol: Protocol,
    /// Agreement per batch and type, with the batches' holds.
    pub report: ProjectAgreement,
    /// Agreement over time, per batch.
    pub history: Vec<BatchHistory>,
    /// Tier-1 figures per batch.
    pub tier1: Vec<BatchTier1>,
    /// The submits' gate and throughput figures.
    pub submissions: SubmissionStats,
    /// Queue sizes.
    pub sizes: QueueSizes,
    /// Annotation slots still to hand out, and those held by halted batches.
    pub slots: OpenSlots,
    /// Failures by cause per batch, then per operator.
    pub causes: (Vec<CauseRow>, Vec<CauseRow>),
    /// Every batch's readiness (its verdict), batches without annotations included.
    pub readiness: Vec<BatchPlan>,
    /// Leads and admins: the project's exports.
    pub exports: Option<Vec<ExportRow>>,
    /// Per submitted annotation, by batch name: active time per annotation type.
    pub type_times: Vec<(String, crate::domain::effort::TypeTimes)>,
    /// The episode checks per batch.
    pub checks: crate::db::BatchChecks,
    /// The automation's correction rates and the detectors' evaluation.
    pub corrections: crate::workflow::corrections::Corrections,
}

/// Loads the dashboard of `project_id` for `user` (reviewers, leads, admins).
pub async fn load(state: &AppState, user: &CurrentUser, project_id: i64) -> Result<Dashboard> {
    let project = authz::project(state, user, project_id, ProjectAction::ViewAgreement).await?;
    let CurrentProtocol { version: protocol_version, protocol } =
        state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?;
    let store = &state.store;
    let thresholds = Thresholds::from(protocol.thresholds);
    let batches = summaries::of_project(state, project.id, &thresholds).await?;
    let history = summaries::history(&batches);
    let causes = summaries::causes(&batches);
    let report = summaries::report(&batches, thresholds, &store.project_holds(project.id).await?);
    let readiness = export::readiness(state, &project, &protocol, Some(&report)).await?;
    let exports =
        if authz::may(user, ProjectAction::Export) { Some(store.project_exports(project.id).await?) } else { None };
    let corrections = crate::workflow::corrections::of_project(state, &project, &protocol).await?;
    Ok(Dashboard {
        tier1: store.project_tier1(project.id).await?,
        submissions: store.submission_stats(project.id).await?,
        sizes: store.queue_sizes(project.id).await?,
        slots: store.open_slots(project.id, protocol.overlap).await?,
        type_times: store.type_times(project.id).await?.into_iter().map(|(b, t)| (b, t.into_inner())).collect(),
        checks: store.batch_check_counts(project.id, crate::domain::checks::CHECK_VERSION).await?,
        corrections,
        project,
        protocol_version,
        protocol,
        report,
        history,
        causes,
        readiness,
        exports,
    })
}
