//! What the correction rates compare (`domain::corrections`): a project's pre-labels with
//! their episode's batch (imported ones from `prelabels`, the built-in detectors' from
//! `prelabel_versions`, every detector version's), and the human records of the episodes that
//! have one (accepted annotations and reconciled records). Each is one aggregated row
//! (`db/aggregated.rs`): the records are embedded as stored and decoded in one pass.

use super::{Store, StoreError};
use crate::domain::annotation::Record;
use crate::domain::prelabel::PrelabelExtra;

/// A stored pre-label as the correction rates read it.
#[derive(Clone, Debug, PartialEq)]
pub struct PrelabelRow {
    pub episode_id: i64,
    /// The episode's batch name.
    pub batch: String,
    pub source: String,
    /// The detector version that wrote a built-in detector's row; none for imported ones.
    pub version: Option<i64>,
    pub success: bool,
    /// Whether the row's success call is a judgement of success.
    pub judges_success: bool,
    /// Its proposed instruction, segments and events.
    pub extra: PrelabelExtra,
}

/// A human record of an episode with a pre-label.
#[derive(Clone, Debug, PartialEq)]
pub struct HumanRow {
    pub episode_id: i64,
    /// A reviewer's reconciled record (else an accepted annotation).
    pub reconciled: bool,
    pub record: Record,
}

type PrelabelElement = (i64, String, String, Option<i64>, bool, bool, PrelabelExtra);

/// The built-in detectors' sources, whose rows of every version are in `prelabel_versions`.
const BUILT_IN: &str = "('cairn.contact', 'cairn.phases', 'cairn.success')";

fn boolean(column: &str) -> String {
    format!("(case when {column} then 'true' else 'false' end)")
}

impl Store {
    /// Every pre-label of a project with its episode's batch, by episode, source and version:
    /// the imported ones as stored now, the built-in detectors' of every version they were
    /// stored at (a re-run at a new version keeps the old version's rows).
    pub async fn correction_prelabels(&self, project_id: i64) -> Result<Vec<PrelabelRow>, StoreError> {
        let (batch, source) = (self.quoted("b.name"), self.quoted("p.source"));
        let element = |version: &str| {
            super::aggregated::element(&[
                "p.episode_id",
                &batch,
                &source,
                version,
                &boolean("p.success"),
                &boolean("p.judges_success"),
                "p.extra",
            ])
        };
        let join = "join episodes e on e.id = p.episode_id join batches b on b.id = e.batch_id where p.project_id = $1";
        let imported = format!("from prelabels p {join} and p.source not in {BUILT_IN}");
        let detected = format!("from prelabel_versions p {join}");
        let mut rows: Vec<PrelabelElement> =
            self.aggregated(&element("'null'"), &imported, project_id, "pre-labels of project").await?;
        rows.extend(
            self.aggregated::<PrelabelElement>(
                &element("p.version"),
                &detected,
                project_id,
                "detector versions of project",
            )
            .await?,
        );
        let mut out: Vec<PrelabelRow> = rows
            .into_iter()
            .map(|(episode_id, batch, source, version, success, judges_success, extra)| PrelabelRow {
                episode_id,
                batch,
                source,
                version,
                success,
                judges_success,
                extra,
            })
            .collect();
        out.sort_unstable_by(|a, b| (a.episode_id, &a.source, a.version).cmp(&(b.episode_id, &b.source, b.version)));
        Ok(out)
    }

    /// The accepted annotations and reconciled records of a project's episodes that have a
    /// pre-label, by episode (annotations before the reconciled record).
    pub async fn correction_records(&self, project_id: i64) -> Result<Vec<HumanRow>, StoreError> {
        let with_prelabel = "(exists (select 1 from prelabels p where p.episode_id = e.id) \
                             or exists (select 1 from prelabel_versions v where v.episode_id = e.id))";
        let annotations: Vec<(i64, Record)> = self
            .aggregated(
                &super::aggregated::element(&["n.episode_id", "n.record"]),
                &format!(
                    "from annotations n join episodes e on e.id = n.episode_id where e.project_id = $1 and {with_prelabel}"
                ),
                project_id,
                "annotations of project",
            )
            .await?;
        let reconciled: Vec<(i64, Record)> = self
            .aggregated(
                &super::aggregated::element(&["r.episode_id", "r.final_record"]),
                &format!(
                    "from reconciliations r join episodes e on e.id = r.episode_id where r.project_id = $1 \
                     and r.status = 'resolved' and r.final_record is not null and {with_prelabel}"
                ),
                project_id,
                "reconciled records of project",
            )
            .await?;
        let mut out: Vec<HumanRow> = annotations
            .into_iter()
            .map(|(episode_id, record)| HumanRow { episode_id, reconciled: false, record })
            .chain(reconciled.into_iter().map(|(episode_id, record)| HumanRow { episode_id, reconciled: true, record }))
            .collect();
        out.sort_by_key(|h| (h.episode_id, h.reconciled));
        Ok(out)
    }
}
