//! Training weights from partial credit: part of the protocol and versioned with it
//! (`docs/export.md`, "Training weights"). The defaults are `shared/domain.md`'s taxonomy:
//! 0–40 → 0 (excluded from full-task training), 41–60 → 0.3 to 0.5 linearly, 61–80 → 0.7,
//! 81–100 → 1.0.

use super::FieldError;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// One band of partial credit and its weight: scores from the previous band's `up_to` + 1
/// (0 for the first) to `up_to`, inclusive, weighted linearly from `from` (at the band's
/// lowest score) to `to` (at `up_to`). A constant band has `from == to`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct WeightBand {
    /// Highest score of the band, inclusive.
    pub up_to: i64,
    /// Weight at the band's lowest score.
    pub from: f64,
    /// Weight at `up_to`.
    pub to: f64,
}

/// The bands, in ascending order of `up_to`; the last ends at 100.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(transparent)]
pub struct Weights(pub Vec<WeightBand>);

impl Default for Weights {
    fn default() -> Self {
        let b = |up_to, from, to| WeightBand { up_to, from, to };
        Weights(vec![b(40, 0.0, 0.0), b(60, 0.3, 0.5), b(80, 0.7, 0.7), b(100, 1.0, 1.0)])
    }
}

impl Weights {
    /// The weight of a partial-credit score (clamped to 0–100). Rounded to 6 decimals so the
    /// same score always prints the same digits in every format.
    pub fn weight(&self, score: i64) -> f64 {
        let s = score.clamp(0, 100);
        let mut lo = 0;
        for b in &self.0 {
            if s <= b.up_to {
                let w = if b.up_to == lo {
                    b.to
                } else {
                    b.from + (b.to - b.from) * (s - lo) as f64 / (b.up_to - lo) as f64
                };
                return (w * 1e6).round() / 1e6;
            }
            lo = b.up_to + 1;
        }
        // Unreachable for validated weights (the last band ends at 100).
        self.0.last().map_or(1.0, |b| b.to)
    }

    /// Checks weights a lead wants to save; the first problem names its field
    /// (`weights[1].up_to`).
    pub fn validate(&self) -> Result<(), FieldError> {
        let err = |f: String, m: &str| Err(FieldError { field: f.into(), message: m.to_owned() });
        if self.0.is_empty() || self.0.len() > 20 {
            return err("weights".into(), "must list 1 to 20 bands");
        }
        let mut prev = -1;
        for (i, b) in self.0.iter().enumerate() {
            if b.up_to <= prev || b.up_to > 100 {
                return err(format!("weights[{i}].up_to"), "bands must end in ascending order, at most 100");
            }
            for (name, v) in [("from", b.from), ("to", b.to)] {
                if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                    return err(format!("weights[{i}].{name}"), "must be between 0 and 1");
                }
            }
            prev = b.up_to;
        }
        if prev != 100 {
            return err(format!("weights[{}].up_to", self.0.len() - 1), "the last band must end at 100");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_follow_the_domain_taxonomy() {
        let w = Weights::default();
        w.validate().expect("defaults are valid");
        for (score, weight) in [
            (0, 0.0),
            (20, 0.0),
            (40, 0.0),
            (41, 0.3),
            (50, 0.3 + 0.2 * 9.0 / 19.0),
            (60, 0.5),
            (61, 0.7),
            (80, 0.7),
            (81, 1.0),
            (100, 1.0),
        ] {
            assert!((w.weight(score) - weight).abs() < 1e-6, "score {score}: {} != {weight}", w.weight(score));
        }
        assert_eq!(w.weight(-5), 0.0);
        assert_eq!(w.weight(150), 1.0);
    }

    #[test]
    fn bad_bands_name_their_field() {
        let b = |up_to, from, to| WeightBand { up_to, from, to };
        let field = |w: Vec<WeightBand>| Weights(w).validate().expect_err("refused").field.into_owned();
        assert_eq!(field(vec![]), "weights");
        assert_eq!(field(vec![b(50, 0.0, 0.0), b(40, 1.0, 1.0)]), "weights[1].up_to");
        assert_eq!(field(vec![b(50, 0.0, 0.0), b(90, 1.0, 1.0)]), "weights[1].up_to");
        assert_eq!(field(vec![b(100, 0.0, 1.5)]), "weights[0].to");
        assert_eq!(field(vec![b(100, f64::NAN, 1.0)]), "weights[0].from");
        // One linear band over the whole range.
        let w = Weights(vec![b(100, 0.0, 1.0)]);
        assert!((w.weight(50) - 0.5).abs() < 1e-9);
    }
}
