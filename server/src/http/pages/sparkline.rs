//! Sparklines for the dashboard: a batch's agreement over time as a tiny inline SVG (no
//! script, so the strict CSP holds), with the ship and reconcile thresholds as guide lines.

use crate::domain::status::{AgreementKind, AgreementStatus};
use crate::workflow::history::Point;

/// Width and height of the drawing, in SVG units.
const W: f64 = 64.0;
const H: f64 = 20.0;

/// A sparkline ready for the template: every field is numbers and plain text.
pub struct Spark {
    /// `x,y x,y …` of the polyline.
    pub points: String,
    /// The last point (drawn as a dot).
    pub last: (String, String),
    /// y of the ship threshold.
    pub ship_y: String,
    /// y of the reconcile threshold.
    pub reconcile_y: String,
    /// Tooltip: every point in words.
    pub title: String,
}

fn y(v: f64) -> f64 {
    // Agreement below 0 is drawn on the floor: the interesting range is 0–1.
    H - 1.0 - v.clamp(0.0, 1.0) * (H - 2.0)
}

/// The sparkline of one annotation type over a batch's history; `None` with fewer than two
/// defined values (one point is not a trend).
pub fn of(points: &[Point], kind: AgreementKind, ship: f64, reconcile: f64) -> Option<Spark> {
    let series: Vec<(usize, f64, AgreementStatus)> = points
        .iter()
        .filter_map(|p| {
            p.types.iter().find(|t| t.kind == kind).and_then(|t| t.value.map(|v| (p.episodes, v, t.status)))
        })
        .collect();
    if series.len() < 2 {
        return None;
    }
    let step = (W - 2.0) / (series.len() - 1) as f64;
    let xy: Vec<(f64, f64)> = series.iter().enumerate().map(|(i, (_, v, _))| (1.0 + i as f64 * step, y(*v))).collect();
    let points = xy.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect::<Vec<_>>().join(" ");
    let (lx, ly) = xy[xy.len() - 1];
    let title = series
        .iter()
        .map(|(n, v, s)| format!("after {n} episode{}: {v:.3} ({s})", if *n == 1 { "" } else { "s" }))
        .collect::<Vec<_>>()
        .join("\n");
    Some(Spark {
        points,
        last: (format!("{lx:.1}"), format!("{ly:.1}")),
        ship_y: format!("{:.1}", y(ship)),
        reconcile_y: format!("{:.1}", y(reconcile)),
        title,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::workflow::history::PointValue;

    fn point(episodes: usize, v: Option<f64>) -> Point {
        Point {
            at_ms: 0,
            episodes,
            types: vec![PointValue { kind: AgreementKind::Success, value: v, status: AgreementStatus::Ship }],
        }
    }

    #[test]
    fn maps_values_into_the_box_and_skips_undefined_ones() {
        let pts = [point(1, Some(1.0)), point(2, None), point(3, Some(0.0)), point(4, Some(-0.5))];
        let s = of(&pts, AgreementKind::Success, 0.8, 0.6).expect("three defined values");
        assert_eq!(s.points, "1.0,1.0 32.0,19.0 63.0,19.0");
        assert_eq!(s.ship_y, "4.6");
        assert_eq!(s.reconcile_y, "8.2");
        assert!(s.title.starts_with("after 1 episode: 1.000 (ship)\nafter 3 episodes"));
        assert!(of(&pts[..2], AgreementKind::Success, 0.8, 0.6).is_none());
        assert!(of(&pts, AgreementKind::Events, 0.8, 0.6).is_none());
    }
}
