//! Export planning: the options checked and each batch's readiness (`docs/export.md`); each
//! episode's final label is decided in [`super::export_labels`]. The rules are pure
//! ([`readiness`], [`crate::domain::final_label`], [`crate::domain::weights`]); this layer
//! reads what they need, one batch at a time, so memory follows the largest batch and not the
//! project. A batch's agreement is measured again only when its annotations changed since it
//! was last measured (`state/agreement_cache.rs`).

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::{BatchCounts, CurrentProtocol, Fingerprint};
use crate::domain::Project;
use crate::domain::annotation::Record;
use crate::domain::batch_agreement::{self, Thresholds, TypeAgreement};
use crate::domain::protocol_spec::Protocol;
use crate::domain::readiness::{self, BatchFacts, Readiness};
use crate::error::Error;
use crate::export::episode::TypeAgreementSummary;
use crate::state::AppState;
use crate::workflow::agreement::ProjectAgreement;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// What a lead asks for (`POST /api/v1/projects/{id}/exports`, `cairn export`).
#[derive(Clone, Debug, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ExportRequest {
    /// `lerobot`, `hdf5` or `jsonl`.
    #[schema(value_type = FormatName)]
    pub format: String,
    /// Batch names (each one of the project's); all batches when absent or empty.
    #[serde(default)]
    pub batches: Option<Vec<String>>,
    /// Also export batches that are not ready (never halted ones); the manifest says so.
    #[serde(default)]
    pub include_unready: Option<bool>,
    /// Drop episodes whose training weight is below this (0–1).
    #[serde(default)]
    #[schema(minimum = 0.0, maximum = 1.0)]
    pub min_weight: Option<f64>,
    /// LeRobot cameras: `video` (default) or `inline` JPEG images.
    #[serde(default)]
    #[schema(value_type = Option<ImagesName>)]
    pub images: Option<String>,
}

/// The export formats, as the OpenAPI document names them (requests carry the name as text,
/// so that an unknown one is refused with the list of formats).
#[derive(ToSchema)]
#[schema(rename_all = "lowercase")]
pub enum FormatName {
    Lerobot,
    Hdf5,
    Jsonl,
}

/// How a LeRobot export stores camera frames, as the OpenAPI document names them.
#[derive(ToSchema)]
#[schema(rename_all = "lowercase")]
pub enum ImagesName {
    Video,
    Inline,
}

/// The checked options, as the manifest records them.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct ExportOptions {
    /// `lerobot`, `hdf5` or `jsonl`.
    pub format: String,
    /// Batch names asked for (empty: all).
    pub batches: Vec<String>,
    /// Whether unready batches were included.
    pub include_unready: bool,
    /// Lowest training weight exported.
    pub min_weight: f64,
    /// `video` or `inline`.
    pub images: String,
}

/// The formats.
pub const FORMATS: [&str; 3] = ["lerobot", "hdf5", "jsonl"];

impl ExportRequest {
    /// Checks the request; a bad value names its field.
    pub fn check(&self) -> Result<ExportOptions, Error> {
        if !FORMATS.contains(&self.format.as_str()) {
            return Err(Error::invalid("format", format!("{:?} is not one of {}", self.format, FORMATS.join(", "))));
        }
        let min_weight = self.min_weight.unwrap_or(0.0);
        if !(min_weight.is_finite() && (0.0..=1.0).contains(&min_weight)) {
            return Err(Error::invalid("min_weight", "must be between 0 and 1"));
        }
        let images = self.images.clone().unwrap_or_else(|| "video".into());
        if !["video", "inline"].contains(&images.as_str()) {
            return Err(Error::invalid("images", format!("{images:?} is not video or inline")));
        }
        Ok(ExportOptions {
            format: self.format.clone(),
            batches: self.batches.clone().unwrap_or_default(),
            include_unready: self.include_unready.unwrap_or(false),
            min_weight,
            images,
        })
    }
}

/// One batch of an export plan.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct BatchPlan {
    /// Batch id.
    pub id: i64,
    /// Batch name.
    pub name: String,
    /// Episodes in it.
    pub episodes: i64,
    /// Its readiness.
    pub readiness: Readiness,
    /// Its agreement per annotation type.
    #[schema(value_type = Vec<Object>)]
    pub agreement: Vec<TypeAgreementSummary>,
    /// Whether its episodes are exported.
    pub included: bool,
}

/// What an export will do.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The project.
    pub project: Project,
    /// The current protocol version (weights, tolerances and readiness come from it).
    pub protocol_version: i64,
    /// The protocol.
    pub protocol: Protocol,
    /// The options.
    pub options: ExportOptions,
    /// Selected batches, by name.
    pub batches: Vec<BatchPlan>,
}

/// Each batch of a project with its readiness and agreement (the dashboard's export column
/// and the plan's first step). `report`: the project's agreement report when the caller has
/// measured it already (the dashboard), so agreement is not measured twice; without it each
/// batch is measured from one read of its annotations, one batch at a time.
pub async fn readiness(
    state: &AppState,
    project: &Project,
    protocol: &Protocol,
    report: Option<&ProjectAgreement>,
) -> Result<Vec<BatchPlan>, Error> {
    let holds = state.store.project_holds(project.id).await?;
    let thresholds = Thresholds::from(protocol.thresholds);
    let counts: BTreeMap<i64, BatchCounts> =
        state.store.batch_counts(project.id).await?.into_iter().map(|c| (c.batch_id, c)).collect();
    let fingerprints: BTreeMap<i64, Fingerprint> = match report {
        Some(_) => BTreeMap::new(),
        None => state.store.batch_fingerprints(project.id).await?.into_iter().collect(),
    };
    let mut out = Vec::new();
    for b in state.store.batches(project.id).await? {
        let types = match report {
            Some(r) => r.batches.iter().find(|x| x.batch_id == b.id).map(|x| x.types.clone()).unwrap_or_default(),
            None => {
                let fingerprint = fingerprints.get(&b.id).copied().unwrap_or_default();
                match state.agreement.get(b.id, fingerprint, &thresholds) {
                    Some(types) => types.as_ref().clone(),
                    None => measure(state, b.id, &thresholds).await?,
                }
            }
        };
        let c = counts.get(&b.id).copied().unwrap_or_default();
        let halted = holds.iter().find(|h| h.batch_id == b.id && h.reopened_ms.is_none()).map(|h| h.reason.as_str());
        let readiness = readiness::readiness(BatchFacts {
            halted,
            types: &types,
            required: &protocol.required,
            open_items: usize::try_from(c.open_items).unwrap_or(0),
            tier2: b.episode_count > c.tier1_routed && protocol.overlap >= 2,
        });
        let agreement = types
            .iter()
            .map(|t| TypeAgreementSummary {
                kind: t.kind.as_str().to_owned(),
                statistic: t.statistic.to_owned(),
                value: t.value,
                status: t.status.as_str().to_owned(),
            })
            .collect();
        out.push(BatchPlan {
            id: b.id,
            name: b.name,
            episodes: b.episode_count,
            readiness,
            agreement,
            included: false,
        });
    }
    Ok(out)
}

/// Measures one batch from one read of its annotations and remembers the result under the
/// fingerprint of the rows read (`state/agreement_cache.rs`).
pub(crate) async fn measure(
    state: &AppState,
    batch_id: i64,
    thresholds: &Thresholds,
) -> Result<Vec<TypeAgreement>, Error> {
    let rows = state.store.batch_annotations(batch_id).await?;
    let fingerprint = Fingerprint::of(&rows);
    // The records move into their episode's group (one batch, so no batch key).
    let mut episodes: BTreeMap<i64, (i64, Vec<Record>)> = BTreeMap::new();
    for r in rows {
        episodes.entry(r.episode_id).or_insert((r.frame_count, Vec::new())).1.push(r.record.into_inner());
    }
    let items: Vec<(i64, Vec<Record>)> = episodes.into_values().collect();
    let types = batch_agreement::batch(&items, thresholds);
    state.agreement.put(batch_id, fingerprint, thresholds, std::sync::Arc::new(types.clone()));
    Ok(types)
}

/// Plans an export of `project` (the caller checked access). Unknown batches are a 422 naming
/// `batches[i]`; nothing to export is a 409 that lists why each batch is not ready.
pub async fn plan(state: &AppState, project: &Project, options: ExportOptions) -> Result<Plan, Error> {
    let CurrentProtocol { version: protocol_version, protocol } =
        state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?;
    let all = readiness(state, project, &protocol, None).await?;
    for (i, name) in options.batches.iter().enumerate() {
        if !all.iter().any(|b| &b.name == name) {
            return Err(Error::invalid(
                format!("batches[{i}]"),
                format!("no batch {name:?} in project {}", project.name),
            ));
        }
    }
    let mut selected: Vec<BatchPlan> =
        all.into_iter().filter(|b| options.batches.is_empty() || options.batches.contains(&b.name)).collect();
    for b in &mut selected {
        // A halted batch is never exported, whatever the options.
        b.included =
            b.episodes > 0 && (b.readiness.ready() || (options.include_unready && b.readiness.state != "halted"));
    }
    if !selected.iter().any(|b| b.included) {
        let why: Vec<String> = selected
            .iter()
            .map(|b| {
                let reasons = if b.episodes == 0 { "no episodes".to_owned() } else { b.readiness.reasons.join("; ") };
                format!("batch {}: {reasons}", b.name)
            })
            .collect();
        return Err(Error::Conflict(format!("nothing ready to export: {}", why.join(" · "))));
    }
    Ok(Plan { project: project.clone(), protocol_version, protocol, options, batches: selected })
}

/// Authorizes and plans an export for a lead or admin of the project. A project that does
/// not exist is a 404, as on every project route, and so is one the caller is not a member
/// of: the same answer, so outsiders learn nothing.
pub async fn plan_for(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    req: &ExportRequest,
) -> Result<Plan, Error> {
    let project = authz::project(state, user, project_id, ProjectAction::Export).await?;
    plan(state, &project, req.check()?).await
}
