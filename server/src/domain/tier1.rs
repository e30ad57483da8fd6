//! Tier 1 of the pipeline (`shared/domain.md`): which episodes skip human annotation. When the
//! protocol enables it, an episode with a confident pre-label is accepted automatically,
//! except a random share of each batch (10% by default) that goes to one human as a
//! spot-check; a spot-check that disagrees with the pre-label sends the episode to full
//! tier-2 annotation.

use rand::Rng;
use serde::Serialize;
use utoipa::ToSchema;

/// Where tier 1 sent an episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Route {
    /// Accepted on its pre-label: nobody annotates it.
    AutoAccepted,
    /// One human checks it against the pre-label.
    SpotCheck,
    /// The spot-check disagreed: the protocol's full overlap of annotators.
    Escalated,
}

impl Route {
    /// As stored.
    pub fn as_str(self) -> &'static str {
        match self {
            Route::AutoAccepted => "auto_accepted",
            Route::SpotCheck => "spot_check",
            Route::Escalated => "escalated",
        }
    }
}

impl TryFrom<String> for Route {
    type Error = String;

    /// The stored text back into a route (the store decodes the column with this).
    fn try_from(s: String) -> Result<Route, String> {
        match s.as_str() {
            "auto_accepted" => Ok(Route::AutoAccepted),
            "spot_check" => Ok(Route::SpotCheck),
            "escalated" => Ok(Route::Escalated),
            other => Err(format!("unknown tier-1 route {other:?}")),
        }
    }
}

/// An episode tier 1 may route: it has a confident pre-label and no human has started it.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow)]
pub struct Candidate {
    pub episode_id: i64,
    pub batch_id: i64,
    /// The most confident pre-label's success call.
    pub success: bool,
    pub confidence: f64,
    pub source: String,
}

/// What a batch already has: episodes routed, and how many of them were spot-checks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, sqlx::FromRow)]
pub struct BatchRouted {
    pub batch_id: i64,
    /// Episodes routed by tier 1.
    pub routed: i64,
    /// Of those, spot-checks (pending, agreed or escalated).
    pub spot: i64,
}

/// How many of `new` confident episodes of a batch become spot-checks, so that the batch's
/// spot-checks stay at `⌈rate × confident episodes⌉` across imports: at least one per batch,
/// never fewer than the rate, and a later import does not re-draw earlier ones.
pub fn spot_checks_needed(routed: usize, spot: usize, new: usize, rate: f64) -> usize {
    // The epsilon keeps 30 × 0.1 = 3.0000000000000004 from rounding up to 4.
    let want = ((routed + new) as f64 * rate - 1e-9).ceil().max(0.0) as usize;
    want.saturating_sub(spot).min(new)
}

/// Routes candidates: per batch, a uniformly random `spot_checks_needed` of them become
/// spot-checks and the rest are accepted automatically.
pub fn plan(candidates: &[Candidate], routed: &[BatchRouted], rate: f64, rng: &mut impl Rng) -> Vec<(i64, Route)> {
    let mut out = Vec::with_capacity(candidates.len());
    let mut batches: Vec<i64> = candidates.iter().map(|c| c.batch_id).collect();
    batches.dedup();
    batches.sort_unstable();
    batches.dedup();
    for b in batches {
        let here: Vec<&Candidate> = candidates.iter().filter(|c| c.batch_id == b).collect();
        let before = routed.iter().find(|r| r.batch_id == b).copied().unwrap_or_default();
        let k = spot_checks_needed(before.routed as usize, before.spot as usize, here.len(), rate);
        let spot = rand::seq::index::sample(rng, here.len(), k).into_vec();
        for (i, c) in here.iter().enumerate() {
            out.push((c.episode_id, if spot.contains(&i) { Route::SpotCheck } else { Route::AutoAccepted }));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cands(batch: i64, n: i64) -> Vec<Candidate> {
        (0..n)
            .map(|i| Candidate {
                episode_id: batch * 1000 + i,
                batch_id: batch,
                success: true,
                confidence: 0.95,
                source: "clf".into(),
            })
            .collect()
    }

    #[test]
    fn ten_percent_rounded_up_per_batch() {
        assert_eq!(spot_checks_needed(0, 0, 20, 0.1), 2);
        assert_eq!(spot_checks_needed(0, 0, 30, 0.1), 3);
        assert_eq!(spot_checks_needed(0, 0, 21, 0.1), 3);
        assert_eq!(spot_checks_needed(0, 0, 1, 0.1), 1, "a batch with one confident episode still gets checked");
        assert_eq!(spot_checks_needed(0, 0, 0, 0.1), 0);
    }

    #[test]
    fn later_imports_top_up_without_redrawing() {
        // 10 routed with 1 spot-check, then 10 more: the batch needs 2 in all, so 1 more.
        assert_eq!(spot_checks_needed(10, 1, 10, 0.1), 1);
        // Already above the rate (the first import was small): no more.
        assert_eq!(spot_checks_needed(2, 1, 3, 0.1), 0);
        assert_eq!(spot_checks_needed(0, 0, 5, 1.0), 5);
    }

    #[test]
    fn plan_routes_every_candidate_with_the_right_number_of_checks() {
        let mut all = cands(1, 20);
        all.extend(cands(2, 7));
        let mut rng = rand::thread_rng();
        let routes = plan(&all, &[BatchRouted { batch_id: 2, routed: 3, spot: 1 }], 0.1, &mut rng);
        assert_eq!(routes.len(), 27);
        let spot = |b: i64| routes.iter().filter(|(e, r)| e / 1000 == b && *r == Route::SpotCheck).count();
        assert_eq!(spot(1), 2);
        assert_eq!(spot(2), 0, "⌈0.1 × 10⌉ = 1 and the batch already has one");
    }

    #[test]
    fn the_draw_is_random() {
        // 100 draws of 2 out of 20: a fixed choice would give one set every time.
        let all = cands(1, 20);
        let mut rng = rand::thread_rng();
        let mut seen = std::collections::BTreeSet::new();
        let mut hits = [0usize; 20];
        for _ in 0..100 {
            let chosen: Vec<i64> = plan(&all, &[], 0.1, &mut rng)
                .into_iter()
                .filter(|(_, r)| *r == Route::SpotCheck)
                .map(|(e, _)| e)
                .collect();
            for e in &chosen {
                hits[(*e - 1000) as usize] += 1;
            }
            seen.insert(chosen);
        }
        assert!(seen.len() > 20, "only {} distinct spot-check sets in 100 draws", seen.len());
        assert!(hits.iter().all(|h| *h > 0), "some episode was never drawn: {hits:?}");
    }
}
