//! The `/annotations` group of an ALOHA export: the final record's fields and its
//! provenance as attributes, the phase of every frame, and the segments and events as
//! compound tables. ALOHA/ACT files have no annotation slot (`docs/export-hdf5-jsonl.md`), so
//! this group is Cairn's; ACT's loader never opens it.

use super::attrs::{self, h5err, vlen};
use crate::domain::annotation::Segment;
use crate::export::episode::{ExportContext, ExportEpisode, Tier};
use crate::export::writer::ExportError;
use hdf5::types::VarLenUnicode;
use hdf5::{File, H5Type};
use ndarray::Array1;
use std::path::Path;

/// One row of `/annotations/segments`.
#[derive(H5Type, Clone)]
#[repr(C)]
struct SegmentRow {
    phase: VarLenUnicode,
    phase_index: i32,
    start_frame: i64,
    end_frame: i64,
    arm: VarLenUnicode,
}

/// One row of `/annotations/events`.
#[derive(H5Type, Clone)]
#[repr(C)]
struct EventRow {
    #[hdf5(rename = "type")]
    kind: VarLenUnicode,
    frame: i64,
    arm: VarLenUnicode,
}

/// The phase index of every frame of one lane: the position of the segment's phase in
/// `phase_names`, -1 outside every segment. Segments of other lanes (`arm`) are ignored.
pub fn phase_per_frame(
    segments: &[Segment],
    arm: Option<&str>,
    phase_names: &[String],
    rows: usize,
) -> Result<Vec<i32>, String> {
    let mut out = vec![-1i32; rows];
    for (i, s) in segments.iter().enumerate().filter(|(_, s)| s.arm.as_deref() == arm) {
        let p = phase_names
            .iter()
            .position(|n| *n == s.phase)
            .ok_or_else(|| format!("segments[{i}].phase {:?} is not a phase of the protocol", s.phase))?;
        let (a, b) = (usize::try_from(s.start_frame), usize::try_from(s.end_frame));
        let (Ok(a), Ok(b)) = (a, b) else {
            return Err(format!("segments[{i}] has negative frames"));
        };
        if a >= b || b > rows {
            return Err(format!("segments[{i}] covers frames {a}..{b}, outside the episode's {rows} frames"));
        }
        out[a..b].fill(i32::try_from(p).unwrap_or(i32::MAX));
    }
    Ok(out)
}

/// Writes `/annotations` into `file` for an episode of `rows` frames.
pub fn write(
    file: &File,
    path: &Path,
    ctx: &ExportContext,
    ep: &ExportEpisode,
    rows: usize,
) -> Result<(), ExportError> {
    let id = ep.detail.episode.id;
    let g = attrs::group(path, file, "annotations")?;
    let label = &ep.label;
    let r = &label.record;
    attrs::scalar(path, &g, "success", r.success)?;
    attrs::scalar(path, &g, "score", r.score)?;
    attrs::string(path, &g, "failure_cause", r.failure_cause.as_deref().unwrap_or(""))?;
    attrs::scalar(path, &g, "borderline", r.borderline)?;
    attrs::scalar(path, &g, "confidence", r.confidence)?;
    attrs::scalar(path, &g, "difficulty", r.difficulty)?;
    attrs::string(path, &g, "instruction", &r.instruction)?;
    attrs::strings(path, &g, "instructions", &label.instructions)?;
    let json = |v: serde_json::Result<String>| v.map_err(|e| h5err(path, "/annotations", e));
    attrs::string(path, &g, "metadata", &json(serde_json::to_string(&r.metadata))?)?;
    attrs::string(path, &g, "tier", tier_name(ep.label.tier))?;
    attrs::strings(path, &g, "annotators", &label.annotators)?;
    attrs::scalar(path, &g, "annotation_ms", label.annotation_ms)?;
    attrs::scalar(path, &g, "protocol_version", label.protocol_version)?;
    attrs::scalar(path, &g, "weight", ep.weight)?;
    attrs::string(path, &g, "batch", &ep.batch)?;
    attrs::string(path, &g, "agreement", &json(serde_json::to_string(&ep.agreement))?)?;
    attrs::strings(path, &g, "phase_names", &ctx.phase_names)?;
    attrs::strings(path, &g, "arms", &ctx.arms)?;

    let lanes: Vec<(String, Option<&str>)> = if ctx.arms.is_empty() {
        vec![("phase".into(), None)]
    } else {
        ctx.arms.iter().map(|a| (format!("phase_{a}"), Some(a.as_str()))).collect()
    };
    for (name, arm) in lanes {
        let phase = phase_per_frame(&r.segments, arm, &ctx.phase_names, rows)
            .map_err(|m| ExportError::Other(format!("episode {id}: {m}")))?;
        let ds = g
            .new_dataset_builder()
            .with_data(&Array1::from(phase))
            .create(name.as_str())
            .map_err(|e| h5err(path, &format!("/annotations/{name}"), e))?;
        // The names on the dataset too, so a reader holding only `phase` can decode it.
        attrs::strings(path, &ds, "phase_names", &ctx.phase_names)?;
    }

    let segs: Vec<SegmentRow> = r
        .segments
        .iter()
        .map(|s| {
            Ok(SegmentRow {
                phase: vlen(path, "/annotations/segments", &s.phase)?,
                phase_index: ctx.phase_names.iter().position(|n| *n == s.phase).map_or(-1, |p| p as i32),
                start_frame: s.start_frame,
                end_frame: s.end_frame,
                arm: vlen(path, "/annotations/segments", s.arm.as_deref().unwrap_or(""))?,
            })
        })
        .collect::<Result<_, ExportError>>()?;
    table(path, &g, "segments", segs)?;
    let events: Vec<EventRow> = r
        .events
        .iter()
        .map(|e| {
            Ok(EventRow {
                kind: vlen(path, "/annotations/events", &e.kind)?,
                frame: e.frame,
                arm: vlen(path, "/annotations/events", e.arm.as_deref().unwrap_or(""))?,
            })
        })
        .collect::<Result<_, ExportError>>()?;
    table(path, &g, "events", events)
}

/// A 1-D compound dataset (possibly empty).
fn table<T: H5Type>(path: &Path, g: &hdf5::Group, name: &str, rows: Vec<T>) -> Result<(), ExportError> {
    g.new_dataset_builder()
        .with_data(&Array1::from(rows))
        .create(name)
        .map(|_| ())
        .map_err(|e| h5err(path, &format!("/annotations/{name}"), e))
}

/// `reconciled`, `tier1` or `consensus`: the tier as every export spells it (its serde name,
/// which the test below holds it to).
pub fn tier_name(tier: Tier) -> &'static str {
    match tier {
        Tier::Reconciled => "reconciled",
        Tier::Tier1 => "tier1",
        Tier::Consensus => "consensus",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::annotation::Segment;

    #[test]
    fn tier_names_are_the_serde_names() {
        for t in [Tier::Reconciled, Tier::Tier1, Tier::Consensus] {
            assert_eq!(serde_json::to_value(t).expect("json"), tier_name(t));
        }
    }

    fn seg(phase: &str, a: i64, b: i64, arm: Option<&str>) -> Segment {
        Segment { phase: phase.into(), start_frame: a, end_frame: b, arm: arm.map(str::to_owned) }
    }

    #[test]
    fn phases_per_frame_with_gaps_and_lanes() {
        let names: Vec<String> = ["reach", "grasp", "place"].map(String::from).to_vec();
        let segs = [seg("reach", 1, 3, None), seg("place", 4, 6, None), seg("grasp", 0, 6, Some("left"))];
        assert_eq!(phase_per_frame(&segs, None, &names, 7).expect("ok"), [-1, 0, 0, -1, 2, 2, -1]);
        assert_eq!(phase_per_frame(&segs, Some("left"), &names, 7).expect("ok"), [1, 1, 1, 1, 1, 1, -1]);
        assert!(phase_per_frame(&segs, None, &names, 5).expect_err("past the end").contains("segments[1]"));
        let unknown = [seg("dance", 0, 1, None)];
        assert!(phase_per_frame(&unknown, None, &names, 5).expect_err("unknown").contains("\"dance\""));
    }
}
