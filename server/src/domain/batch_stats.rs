//! Batch agreement from per-episode parts: what [`super::batch_agreement::batch`] needs of each
//! episode's records, computed once per episode, so that a batch is re-measured after a submit
//! by replacing one episode's part instead of re-reading and re-decoding the whole batch.
//!
//! **Why the figures are identical to a full measurement.** [`batch`](super::batch_agreement::batch)
//! itself measures through these parts: a full measurement builds every episode's part and
//! combines them, an incremental one keeps the parts and replaces the changed episode's. The
//! combination ([`BatchStats::measure`]) visits the parts in episode order and adds up floats
//! in the same sequence either way; the per-frame phase labels of the segment kappa, the one
//! input too large to keep, are kept as integer counts per phase name, which add up exactly.
//! `tests/batch_stats.rs` checks both on random batches: incremental against full, and full
//! against the pre-parts implementation, bit for bit.
//!
//! Cost: building a part is linear in the episode (its records, frames and spans); measuring
//! is linear in the batch's episodes with a few arithmetic operations each (no decoding, no
//! per-frame work), and in the distinct instructions for the uniqueness share, kept as counts.

use super::agreement::{self, Span};
use super::annotation::Record;
use super::batch_agreement::Thresholds;
use std::collections::BTreeMap;

/// The segment kappa's inputs from one double-annotated episode: the phases of the first two
/// annotators' frames as counts per phase (0: no phase, then the episode's phase names in the
/// order they were met, first annotator's spans first).
#[derive(Clone, Debug, PartialEq)]
pub struct FrameCounts {
    /// Phase names, ids 1.. in the order met.
    pub names: Vec<String>,
    /// Frames per id, first annotator (index 0: no phase).
    pub a: Vec<u64>,
    /// Frames per id, second annotator.
    pub b: Vec<u64>,
    /// Frames both put in the same phase (or both in none).
    pub agree: u64,
    /// Frames compared.
    pub frames: u64,
}

/// What one episode contributes to its batch's agreement.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodePart {
    /// Its records (slot order).
    pub records: usize,
    /// Success calls, slot order.
    pub success: Vec<bool>,
    /// The failure causes given, slot order.
    pub causes: Vec<String>,
    /// Partial credit, slot order.
    pub scores: Vec<i64>,
    /// Instructions normalised for the uniqueness share (every record).
    pub normalised: Vec<String>,
    /// Double-annotated episodes only: the first two annotators' segment frames.
    pub frames: Option<FrameCounts>,
    /// Double-annotated: the share of boundaries matched within tolerance.
    pub boundary_share: f64,
    /// Double-annotated: events matched (counted on both sides) and events in all.
    pub events_matched: usize,
    pub events_total: usize,
    /// Double-annotated: the absolute frame errors of the matched events.
    pub event_errors: Vec<f64>,
    /// Double-annotated: instruction similarity of every pair of annotators (i < j order).
    pub similarities: Vec<f64>,
}

fn spans(x: &Record) -> Vec<Span> {
    x.segments.iter().map(|s| Span { phase: s.phase.clone(), start: s.start_frame, end: s.end_frame }).collect()
}

impl EpisodePart {
    /// The part of an episode of `frames` frames with these records (slot order).
    pub fn of(frames: i64, records: &[Record], t: &Thresholds) -> EpisodePart {
        let normalised = records
            .iter()
            .map(|x| x.instruction.split_whitespace().collect::<Vec<_>>().join(" ").to_lowercase())
            .collect();
        let mut part = EpisodePart {
            records: records.len(),
            success: records.iter().map(|x| x.success).collect(),
            causes: records.iter().filter_map(|x| x.failure_cause.clone()).collect(),
            scores: records.iter().map(|x| x.score).collect(),
            normalised,
            frames: None,
            boundary_share: 0.0,
            events_matched: 0,
            events_total: 0,
            event_errors: Vec::new(),
            similarities: Vec::new(),
        };
        if records.len() < 2 {
            return part;
        }
        let (a, b) = (spans(&records[0]), spans(&records[1]));
        let mut names = Vec::new();
        let fa = agreement::frame_phase_ids(&a, frames, &mut names);
        let fb = agreement::frame_phase_ids(&b, frames, &mut names);
        let n = fa.len().min(fb.len());
        let (mut ca, mut cb) = (vec![0u64; names.len() + 1], vec![0u64; names.len() + 1]);
        let mut agree = 0u64;
        for (&x, &y) in fa[..n].iter().zip(&fb[..n]) {
            ca[x as usize] += 1;
            cb[y as usize] += 1;
            agree += u64::from(x == y);
        }
        part.frames = Some(FrameCounts { names, a: ca, b: cb, agree, frames: n as u64 });
        part.boundary_share = agreement::boundary_agreement(
            &agreement::boundaries(&a, frames),
            &agreement::boundaries(&b, frames),
            t.boundary_frames,
        );
        let mut types: BTreeMap<&str, (Vec<i64>, Vec<i64>)> = BTreeMap::new();
        for e in &records[0].events {
            types.entry(&e.kind).or_default().0.push(e.frame);
        }
        for e in &records[1].events {
            types.entry(&e.kind).or_default().1.push(e.frame);
        }
        for (a, b) in types.values() {
            let m = agreement::match_within(a, b, t.event_frames);
            part.events_matched += 2 * m.len();
            part.events_total += a.len() + b.len();
            part.event_errors.extend(m.into_iter().map(|e| e as f64));
        }
        for i in 0..records.len() {
            for j in i + 1..records.len() {
                part.similarities
                    .push(agreement::instruction_similarity(&records[i].instruction, &records[j].instruction));
            }
        }
        part
    }
}

/// A batch's parts by episode (any key that orders the episodes as the batch lists them), and
/// the instruction counts of the uniqueness share, kept as parts come and go.
#[derive(Clone, Debug, Default)]
pub struct BatchStats {
    parts: BTreeMap<i64, EpisodePart>,
    instructions: BTreeMap<String, usize>,
    instruction_total: usize,
}

impl BatchStats {
    /// Replaces the part of `episode` (`None`: it has no records any more).
    pub fn set(&mut self, episode: i64, part: Option<EpisodePart>) {
        if let Some(old) = self.parts.remove(&episode) {
            for s in &old.normalised {
                if let Some(n) = self.instructions.get_mut(s) {
                    *n -= 1;
                    if *n == 0 {
                        self.instructions.remove(s);
                    }
                }
            }
            self.instruction_total -= old.normalised.len();
        }
        let Some(part) = part.filter(|p| p.records > 0) else { return };
        for s in &part.normalised {
            *self.instructions.entry(s.clone()).or_default() += 1;
        }
        self.instruction_total += part.normalised.len();
        self.parts.insert(episode, part);
    }

    /// The parts, in episode order.
    pub fn parts(&self) -> impl Iterator<Item = &EpisodePart> {
        self.parts.values()
    }

    /// The part of one episode.
    pub fn part(&self, episode: i64) -> Option<&EpisodePart> {
        self.parts.get(&episode)
    }

    /// Distinct normalised instructions, and instructions in all.
    pub fn instruction_counts(&self) -> (usize, usize) {
        (self.instructions.len(), self.instruction_total)
    }

    /// Episodes with two or more records.
    pub fn double(&self) -> usize {
        self.parts.values().filter(|p| p.records >= 2).count()
    }

    /// The segment kappa's counts over the double-annotated episodes, in the phase order a
    /// pass over the batch's frames would meet the names: (frames per id for each annotator,
    /// agreeing frames, frames).
    pub fn frame_counts(&self) -> (Vec<u64>, Vec<u64>, u64, u64) {
        let mut names: Vec<&str> = Vec::new();
        let (mut ca, mut cb) = (vec![0u64], vec![0u64]);
        let (mut agree, mut n) = (0u64, 0u64);
        for f in self.parts.values().filter_map(|p| p.frames.as_ref()) {
            let mut global = Vec::with_capacity(f.names.len() + 1);
            global.push(0usize);
            for name in &f.names {
                let id = match names.iter().position(|x| x == name) {
                    Some(i) => i + 1,
                    None => {
                        names.push(name);
                        ca.push(0);
                        cb.push(0);
                        names.len()
                    }
                };
                global.push(id);
            }
            for (local, &g) in global.iter().enumerate() {
                ca[g] += f.a[local];
                cb[g] += f.b[local];
            }
            agree += f.agree;
            n += f.frames;
        }
        (ca, cb, agree, n)
    }
}
