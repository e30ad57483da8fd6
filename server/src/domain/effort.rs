//! Time per annotation type: the annotate page attributes its active time to the part of the
//! record it led to (watching until a boundary is marked is segment time; the last look before
//! Submit is review), and heartbeats report the increments. The dashboard shows each type's
//! share and median per batch, so a lead sees which part of the protocol costs the time.

use super::validate::FieldError;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Most milliseconds one heartbeat may attribute to one type (as for `active_ms`).
const MAX_PER_HEARTBEAT: i64 = 600_000;

/// Active time per annotation type, ms.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TypeTimes {
    /// Outcome and failure cause, 0–600000.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 600000)]
    pub success: i64,
    /// Partial credit, 0–600000.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 600000)]
    pub partial_credit: i64,
    /// Phase segments, 0–600000.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 600000)]
    pub segments: i64,
    /// Contact events, 0–600000.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 600000)]
    pub events: i64,
    /// The language instruction, 0–600000.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 600000)]
    pub language: i64,
    /// Confidence, difficulty, metadata, undo, 0–600000.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 600000)]
    pub other: i64,
    /// After the last change, before the submit, 0–600000.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 600000)]
    pub review: i64,
}

impl TypeTimes {
    /// The types, as named on the dashboard, in record order.
    pub const NAMES: [&'static str; 7] =
        ["success", "partial credit", "segments", "events", "language", "other", "review"];

    /// The values in the order of [`TypeTimes::NAMES`].
    pub fn values(&self) -> [i64; 7] {
        [self.success, self.partial_credit, self.segments, self.events, self.language, self.other, self.review]
    }

    fn values_mut(&mut self) -> [&mut i64; 7] {
        [
            &mut self.success,
            &mut self.partial_credit,
            &mut self.segments,
            &mut self.events,
            &mut self.language,
            &mut self.other,
            &mut self.review,
        ]
    }

    /// Their sum, ms.
    pub fn total(&self) -> i64 {
        self.values().iter().sum()
    }

    /// Each value within 0–600000 (one heartbeat's worth); the first that is not names itself.
    pub fn check(&self) -> Result<(), FieldError> {
        let keys = ["success", "partial_credit", "segments", "events", "language", "other", "review"];
        for (key, v) in keys.iter().zip(self.values()) {
            if !(0..=MAX_PER_HEARTBEAT).contains(&v) {
                return Err(FieldError {
                    field: format!("type_ms.{key}").into(),
                    message: "must be between 0 and 600000 per heartbeat".into(),
                });
            }
        }
        Ok(())
    }

    /// Adds a heartbeat's increments, in record order, but never past `cap` in total: the
    /// types share the active time the server credited, so together they cannot claim more.
    pub fn add_capped(&mut self, more: &TypeTimes, cap: i64) {
        let mut room = (cap - self.total()).max(0);
        for (slot, v) in self.values_mut().into_iter().zip(more.values()) {
            let add = v.clamp(0, room);
            *slot += add;
            room -= add;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn increments_add_up_to_the_credited_active_time_at_most() {
        let mut t = TypeTimes::default();
        t.add_capped(&TypeTimes { segments: 4_000, events: 1_000, ..Default::default() }, 10_000);
        assert_eq!((t.segments, t.events, t.total()), (4_000, 1_000, 5_000));
        // 7 s more claimed with 3 s of room: record order fills what fits.
        t.add_capped(&TypeTimes { success: 2_000, language: 5_000, ..Default::default() }, 8_000);
        assert_eq!((t.success, t.language, t.total()), (2_000, 1_000, 8_000));
        t.add_capped(&TypeTimes { review: 9_000, ..Default::default() }, 7_000);
        assert_eq!(t.total(), 8_000, "a lower cap never takes time away");
    }

    #[test]
    fn out_of_range_values_name_their_type() {
        let bad = TypeTimes { events: -1, ..Default::default() };
        assert_eq!(bad.check().map_err(|e| e.field.to_string()), Err("type_ms.events".to_owned()));
        let big = TypeTimes { review: 600_001, ..Default::default() };
        assert!(big.check().is_err());
        assert!(TypeTimes { review: 600_000, ..Default::default() }.check().is_ok());
        let parsed: TypeTimes = serde_json::from_str(r#"{"segments": 5}"#).expect("missing types are 0");
        assert_eq!(parsed.total(), 5);
        assert!(serde_json::from_str::<TypeTimes>(r#"{"segment": 5}"#).is_err(), "unknown types are refused");
    }
}
