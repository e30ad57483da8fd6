//! The phase model: a left-to-right hidden Markov model over per-frame features
//! (`features::FEATURES`), one state per phase of the protocol in its order, diagonal Gaussian
//! emissions, a self-transition probability per state; Viterbi decoding from the first phase
//! to the last. Fitted without labels on a project's episodes (Viterbi training from the
//! defaults: decode, re-estimate, until the decoding stops changing) and with labels from the
//! accepted and reconciled human segments (counted directly).

use super::features::{FEATURES, Frame};
use serde::{Deserialize, Serialize};

/// Smallest variance of a feature in a state (keeps a state that saw one value usable).
const MIN_VAR: f64 = 1e-3;
/// Frames of the prior's weight when re-estimating (keeps a rarely used state near its prior).
const PRIOR_FRAMES: f64 = 30.0;

/// A fitted (or default) phase model, stored per project and lane.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhaseModel {
    /// The phases, in order (the states).
    pub phases: Vec<String>,
    /// Per state, the mean of each feature.
    pub means: Vec<Vec<f64>>,
    /// Per state, the variance of each feature.
    pub vars: Vec<Vec<f64>>,
    /// Per state, the probability of staying another frame.
    pub stay: Vec<f64>,
    /// `defaults`, `episodes` (fitted without labels) or `labels` (from human segments).
    pub fitted_from: String,
    /// Episodes it was fitted on.
    pub episodes: usize,
}

/// A prototype (means, variances) of the features of a phase, by its name.
fn prototype(phase: &str) -> ([f64; 6], [f64; 6]) {
    // speed, opening, opening velocity, force (× onset), contact, load change (× onset)
    match phase {
        "reach" | "approach" => ([0.4, 0.9, -0.2, 0.1, 0.0, 1.0], [0.1, 0.05, 0.5, 0.1, 0.02, 1.0]),
        "grasp" | "align" | "insert" | "fasten" | "smooth" => {
            ([0.05, 0.6, 0.0, 0.2, 1.0, 1.0], [0.02, 0.1, 0.5, 0.2, 0.02, 1.0])
        }
        "transport" | "pull" | "fold" | "handover" => {
            ([0.5, 0.6, 0.0, 1.2, 1.0, 0.0], [0.1, 0.1, 0.2, 0.3, 0.02, 0.25])
        }
        "place" | "release" => ([0.1, 0.8, 0.3, 1.0, 0.4, 1.0], [0.1, 0.1, 0.5, 2.0, 0.25, 1.0]),
        "retract" => ([0.4, 0.9, 0.0, 0.1, 0.0, 1.0], [0.1, 0.05, 0.3, 0.1, 0.02, 1.0]),
        _ => ([0.3, 0.6, 0.0, 0.5, 0.5, 0.5], [0.2, 0.2, 1.0, 1.0, 0.3, 1.0]),
    }
}

impl PhaseModel {
    /// The defaults for a phase vocabulary: a prototype per phase name, about 30 frames each.
    pub fn defaults(phases: &[String]) -> PhaseModel {
        let (means, vars) = phases.iter().map(|p| prototype(p)).map(|(m, v)| (m.to_vec(), v.to_vec())).unzip();
        PhaseModel {
            phases: phases.to_vec(),
            means,
            vars,
            stay: vec![1.0 - 1.0 / 30.0; phases.len()],
            fitted_from: "defaults".into(),
            episodes: 0,
        }
    }

    /// Log-likelihood of a frame in state `k` (NaN features are skipped).
    pub fn log_emission(&self, k: usize, x: &Frame) -> f64 {
        let mut ll = 0.0;
        for (f, &v) in x.iter().enumerate() {
            if v.is_finite() {
                let var = self.vars[k][f].max(MIN_VAR);
                ll += -0.5 * ((2.0 * std::f64::consts::PI * var).ln() + (v - self.means[k][f]).powi(2) / var);
            }
        }
        ll
    }

    /// The most likely state of every frame: starts in the first phase and, when there are
    /// at least as many frames as phases, ends in the last, visiting each in order.
    pub fn viterbi(&self, obs: &[Frame]) -> Vec<usize> {
        let (n, k) = (obs.len(), self.phases.len());
        if n == 0 || k == 0 {
            return Vec::new();
        }
        let stay: Vec<f64> = self.stay.iter().map(|s| s.clamp(1e-6, 1.0 - 1e-6).ln()).collect();
        let go: Vec<f64> = self.stay.iter().map(|s| (1.0 - s.clamp(1e-6, 1.0 - 1e-6)).ln()).collect();
        let mut score = vec![f64::NEG_INFINITY; k];
        score[0] = self.log_emission(0, &obs[0]);
        let mut back = vec![vec![0usize; k]; n];
        for (t, x) in obs.iter().enumerate().skip(1) {
            let mut next = vec![f64::NEG_INFINITY; k];
            for s in 0..k {
                let (mut best, mut from) = (score[s] + stay[s], s);
                if s > 0 && score[s - 1] + go[s - 1] > best {
                    (best, from) = (score[s - 1] + go[s - 1], s - 1);
                }
                if best > f64::NEG_INFINITY {
                    next[s] = best + self.log_emission(s, x);
                }
                back[t][s] = from;
            }
            score = next;
        }
        let mut s = if n >= k { k - 1 } else { (0..k).max_by(|&a, &b| score[a].total_cmp(&score[b])).unwrap_or(0) };
        let mut path = vec![0; n];
        for t in (0..n).rev() {
            path[t] = s;
            s = back[t][s];
        }
        path
    }

    /// Re-estimates the model from frames with known states (`(frames, states)` per
    /// episode), blending each state with `prior` by `PRIOR_FRAMES` frames.
    pub fn estimate(prior: &PhaseModel, labelled: &[(Vec<Frame>, Vec<usize>)], fitted_from: &str) -> PhaseModel {
        let (k, nf) = (prior.phases.len(), FEATURES.len());
        let mut sum = vec![vec![0.0; nf]; k];
        let mut sq = vec![vec![0.0; nf]; k];
        let mut cnt = vec![vec![0.0; nf]; k];
        let (mut frames, mut runs) = (vec![0.0f64; k], vec![0.0f64; k]);
        for (obs, states) in labelled {
            for (t, (x, &s)) in obs.iter().zip(states).enumerate() {
                frames[s] += 1.0;
                if t == 0 || states[t - 1] != s {
                    runs[s] += 1.0;
                }
                for (f, &v) in x.iter().enumerate() {
                    if v.is_finite() {
                        sum[s][f] += v;
                        sq[s][f] += v * v;
                        cnt[s][f] += 1.0;
                    }
                }
            }
        }
        let mut m = prior.clone();
        for s in 0..k {
            for f in 0..nf {
                let (n, w) = (cnt[s][f], PRIOR_FRAMES);
                let (pm, pv) = (prior.means[s][f], prior.vars[s][f]);
                let mean = (sum[s][f] + w * pm) / (n + w);
                // Pooled second moment about the new mean, prior included.
                let second = (sq[s][f] + w * (pv + pm * pm)) / (n + w);
                m.means[s][f] = mean;
                m.vars[s][f] = (second - mean * mean).max(MIN_VAR);
            }
            if runs[s] > 0.0 {
                let mean_len = frames[s] / runs[s];
                m.stay[s] = (1.0 - 1.0 / mean_len.max(1.5)).clamp(0.3, 0.999);
            }
        }
        m.fitted_from = fitted_from.to_owned();
        m.episodes = labelled.len();
        m
    }

    /// Fits without labels (Viterbi training): decodes every episode, re-estimates from the
    /// decoded states, and repeats until the decoding stops changing (at most `rounds`).
    pub fn fit_unlabelled(&self, episodes: &[Vec<Frame>], rounds: usize) -> PhaseModel {
        let mut model = self.clone();
        let mut last: Vec<Vec<usize>> = Vec::new();
        for _ in 0..rounds {
            let paths: Vec<Vec<usize>> = episodes.iter().map(|e| model.viterbi(e)).collect();
            if paths == last {
                break;
            }
            let labelled: Vec<(Vec<Frame>, Vec<usize>)> = episodes.iter().cloned().zip(paths.iter().cloned()).collect();
            model = PhaseModel::estimate(self, &labelled, "episodes");
            last = paths;
        }
        model.fitted_from = "episodes".into();
        model.episodes = episodes.len();
        model
    }
}

/// Segments from a state path: `(state, start frame, end frame exclusive)`.
pub fn runs(path: &[usize]) -> Vec<(usize, i64, i64)> {
    let mut out: Vec<(usize, i64, i64)> = Vec::new();
    for (t, &s) in path.iter().enumerate() {
        let t = t as i64;
        match out.last_mut() {
            Some(last) if last.0 == s => last.2 = t + 1,
            _ => out.push((s, t, t + 1)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two states, one feature (the others NaN), means 0 and 1, variance 0.5, so a frame's
    /// log-likelihood is c − (x − μ)². Frames [0, 0.6, 1]: the paths are "switch before frame
    /// 1" (emission −0.16, transitions ln(1−stay₀) + ln stay₁) and "switch before frame 2"
    /// (−0.36, ln stay₀ + ln(1−stay₀)).
    fn model(stay0: f64, stay1: f64) -> PhaseModel {
        PhaseModel {
            phases: vec!["a".into(), "b".into()],
            means: vec![vec![0.0; FEATURES.len()], vec![1.0; FEATURES.len()]],
            vars: vec![vec![0.5; FEATURES.len()], vec![0.5; FEATURES.len()]],
            stay: vec![stay0, stay1],
            fitted_from: "test".into(),
            episodes: 0,
        }
    }

    fn obs(xs: &[f64]) -> Vec<Frame> {
        xs.iter().map(|&x| [x, f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN]).collect()
    }

    #[test]
    fn viterbi_by_hand() {
        // stay 0.5/0.5: −0.16 + ln .5 + ln .5 = −1.546 beats −0.36 + ln .5 + ln .5 = −1.746.
        assert_eq!(model(0.5, 0.5).viterbi(&obs(&[0.0, 0.6, 1.0])), vec![0, 1, 1]);
        // stay 0.9/0.5: −0.16 + ln .1 + ln .5 = −3.156 loses to −0.36 + ln .9 + ln .1 = −2.768.
        assert_eq!(model(0.9, 0.5).viterbi(&obs(&[0.0, 0.6, 1.0])), vec![0, 0, 1]);
        // Left to right: it never goes back (−1 for [0, 1, 1] against −2), and it ends in the last state.
        assert_eq!(model(0.5, 0.5).viterbi(&obs(&[0.0, 1.0, 0.0])), vec![0, 1, 1]);
        assert_eq!(model(0.5, 0.5).viterbi(&obs(&[0.0, 0.0, 0.0])).last(), Some(&1));
    }

    #[test]
    fn estimate_counts_labelled_frames() {
        let prior = model(0.5, 0.5);
        let frames = obs(&[0.0, 0.0, 0.0, 2.0, 2.0, 2.0]);
        let m = PhaseModel::estimate(&prior, &[(frames, vec![0, 0, 0, 1, 1, 1])], "labels");
        // Mean of state 1: (3 × 2 + 30 × 1) / 33.
        assert!((m.means[1][0] - 36.0 / 33.0).abs() < 1e-12);
        // One run of 3 frames: stay = 1 − 1/3.
        assert!((m.stay[0] - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(runs(&[0, 0, 1, 1, 1]), vec![(0, 0, 2), (1, 2, 5)]);
    }
}
