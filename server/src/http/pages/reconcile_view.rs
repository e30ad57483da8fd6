//! The reviewer's item page as it is drawn: both annotators' segments and events as SVG lanes
//! (the picture without JavaScript; differences outlined) and both forms field by field.

use crate::domain::adjudicate::{self, FIELDS};
use crate::domain::annotation::Record;
use crate::domain::differences::Difference;
use std::collections::HashMap;

pub(super) struct SegView {
    pub(super) x: f64,
    pub(super) label_x: f64,
    pub(super) w: f64,
    pub(super) index: usize,
    pub(super) phase: String,
    pub(super) title: String,
    pub(super) diff: bool,
}

pub(super) struct EventView {
    pub(super) x: f64,
    pub(super) title: String,
    pub(super) diff: bool,
}

pub(super) struct LaneView {
    pub(super) y: i64,
    pub(super) label: String,
    pub(super) segments: Vec<SegView>,
    pub(super) events: Vec<EventView>,
}

pub(super) struct FieldView {
    pub(super) key: &'static str,
    pub(super) name: &'static str,
    pub(super) a: String,
    pub(super) b: String,
    pub(super) differs: bool,
    pub(super) editable: bool,
    /// What the reviewer chose on a refused save (`a`, `b`, `edit`), kept for the re-render.
    pub(super) chosen: String,
    /// Their edit, likewise.
    pub(super) edit: String,
}

/// The SVG lanes (the page's picture without JavaScript): a segment or an event is outlined
/// when one of its marks is in the difference list, the same list the player's markers show.
pub(super) fn lanes(
    sides: [&Record; 2],
    names: [&str; 2],
    frames: i64,
    phases: &[String],
    diffs: &[Difference],
) -> Vec<LaneView> {
    let x = |f: i64| 1000.0 * f as f64 / frames.max(1) as f64;
    // (side, arm, kind, frame) of every mark a difference names; a phase difference outlines
    // the segments it overlaps.
    let marked = |side: usize, arm: &Option<String>, kind: &str, f: i64| {
        diffs.iter().any(|d| d.kind == kind && d.arm == *arm && [d.a, d.b][side] == Some(f))
    };
    let in_phase_diff = |arm: &Option<String>, s: i64, e: i64| {
        diffs.iter().any(|d| d.kind == "phase" && d.arm == *arm && d.a.unwrap_or(0) < e && d.b.unwrap_or(0) > s)
    };
    sides
        .into_iter()
        .zip(names)
        .enumerate()
        .map(|(i, (me, name))| LaneView {
            y: i as i64 * 70,
            label: name.to_owned(),
            segments: me
                .segments
                .iter()
                .map(|s| SegView {
                    x: x(s.start_frame),
                    label_x: x(s.start_frame) + 4.0,
                    w: (x(s.end_frame) - x(s.start_frame)).max(1.0),
                    index: phases.iter().position(|p| *p == s.phase).unwrap_or(0) % 8,
                    phase: s.phase.clone(),
                    title: format!("{} [{}, {})", s.phase, s.start_frame, s.end_frame),
                    diff: marked(i, &s.arm, "boundary", s.start_frame)
                        || marked(i, &s.arm, "boundary", s.end_frame)
                        || in_phase_diff(&s.arm, s.start_frame, s.end_frame),
                })
                .collect(),
            events: me
                .events
                .iter()
                .map(|e| EventView {
                    x: x(e.frame),
                    title: format!("{} at {}", e.kind, e.frame),
                    diff: diffs.iter().any(|d| {
                        d.kind == "event" && d.what == e.kind && d.arm == e.arm && [d.a, d.b][i] == Some(e.frame)
                    }),
                })
                .collect(),
        })
        .collect()
}

/// Both forms field by field, with what a refused save had chosen.
pub(super) fn fields(a: &Record, b: &Record, form: Option<&HashMap<String, String>>) -> Vec<FieldView> {
    let sent = |k: String| form.and_then(|f| f.get(&k)).cloned().unwrap_or_default();
    FIELDS
        .iter()
        .map(|f| FieldView {
            key: f.key,
            name: f.name,
            a: adjudicate::shown(a, f.key),
            b: adjudicate::shown(b, f.key),
            differs: adjudicate::differs(a, b, f.key),
            editable: f.editable,
            chosen: sent(format!("take_{}", f.key)),
            edit: sent(format!("edit_{}", f.key)),
        })
        .collect()
}
