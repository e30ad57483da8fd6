//! Where the object was set down, against the batch: one episode's signals show that the arm
//! held the object and opened, not where. The arm's joint vector at the release (the place
//! pose; no kinematics needed) shows where, and a batch of the same task usually places in
//! about the same spot. So a pose far from the batch's usual one is a misplace: an object set
//! down beside the tray reads as held and let go like any other.
//!
//! The usual pose is the median, joint by joint, of the reference poses (the batch's when it
//! has at least [`MIN_BATCH`], else the project's: `workflow::detect_place`). A pose's
//! distance is its Euclidean distance from it in joint space, and the batch's typical
//! distance the median of the reference poses' own distances (never less than
//! [`DISTANCE_FLOOR`] of the arm's travel, so that a batch of scripted replays that place on
//! the same spot is not split by sub-millimetre differences). A pose more than [`FAR_RATIO`]
//! typical distances out is far. One distance over all joints, not one test per joint: a
//! joint that barely moves and places in two tight clusters (the simulated set's y) made a
//! per-joint robust z call ordinary places far, and the misplace shows in several joints at
//! once. Without the per-joint scaling the joints are compared in their own units (rad, or m
//! on a gantry), which is what "where the arm was" means; a rig that mixes units in one joint
//! vector weights them as they come.

use serde::{Deserialize, Serialize};

/// The fewest reference poses that judge one: a batch with fewer uses the project's.
pub const MIN_BATCH: usize = 8;
/// Typical distances from the usual pose beyond which a place pose is far.
pub const FAR_RATIO: f64 = 4.0;
/// The smallest typical distance, as a share of the arm's travel (the norm of the joints'
/// median travel within an episode).
pub const DISTANCE_FLOOR: f64 = 0.02;

/// An episode's place pose: the joints at the release (for two arms, one after the other) and
/// each joint's travel over the episode (max − min), same order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlacePose {
    pub pose: Vec<f64>,
    pub travel: Vec<f64>,
}

/// A place pose far from the usual one: its distance in typical distances, and how many
/// reference poses the usual one was taken over.
#[derive(Clone, Debug, PartialEq)]
pub struct Far {
    pub ratio: f64,
    pub batch: usize,
}

/// For each of `poses`, whether it is far from the usual pose of `reference`. Poses of
/// another length than the reference's first (another rig) are not judged, nor any against a
/// reference of fewer than [`MIN_BATCH`].
pub fn far_poses(poses: &[&PlacePose], reference: &[&PlacePose]) -> Vec<Option<Far>> {
    let Some((centre, typical, n)) = usual(reference) else { return vec![None; poses.len()] };
    poses
        .iter()
        .map(|p| {
            if p.pose.len() != centre.len() {
                return None;
            }
            let ratio = distance(&p.pose, &centre) / typical;
            (ratio > FAR_RATIO).then_some(Far { ratio, batch: n })
        })
        .collect()
}

/// Each pose's distance from the set's usual pose, in typical distances, whatever the set's
/// size (for reports: a set below [`MIN_BATCH`] judges nothing). Poses of another length
/// than the first's read NaN.
pub fn ratios(poses: &[&PlacePose]) -> Vec<f64> {
    match usual_of(poses, 1) {
        Some((centre, typical, _)) => poses
            .iter()
            .map(|p| if p.pose.len() == centre.len() { distance(&p.pose, &centre) / typical } else { f64::NAN })
            .collect(),
        None => vec![f64::NAN; poses.len()],
    }
}

/// The usual pose of a reference set, its typical distance, and the poses it was taken over
/// (none below [`MIN_BATCH`]).
pub fn usual(reference: &[&PlacePose]) -> Option<(Vec<f64>, f64, usize)> {
    usual_of(reference, MIN_BATCH)
}

fn usual_of(reference: &[&PlacePose], min: usize) -> Option<(Vec<f64>, f64, usize)> {
    let dims = reference.first()?.pose.len();
    let same: Vec<&PlacePose> =
        reference.iter().copied().filter(|p| p.pose.len() == dims && p.travel.len() == dims).collect();
    if same.len() < min || dims == 0 {
        return None;
    }
    let centre: Vec<f64> = (0..dims).map(|j| median(same.iter().map(|p| p.pose[j]).collect())).collect();
    let travel: Vec<f64> = (0..dims).map(|j| median(same.iter().map(|p| p.travel[j].abs()).collect())).collect();
    let floor = DISTANCE_FLOOR * travel.iter().map(|t| t * t).sum::<f64>().sqrt();
    let typical = median(same.iter().map(|p| distance(&p.pose, &centre)).collect()).max(floor);
    (typical > 0.0).then_some((centre, typical, same.len()))
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(v: &[f64]) -> PlacePose {
        PlacePose { pose: v.to_vec(), travel: vec![1.0; v.len()] }
    }

    fn judge(candidates: &[PlacePose], reference: &[PlacePose]) -> Vec<Option<Far>> {
        let c: Vec<&PlacePose> = candidates.iter().collect();
        let r: Vec<&PlacePose> = reference.iter().collect();
        far_poses(&c, &r)
    }

    /// Eight poses in two joints: (0,0), (±1,0), (0,±1), (1,1), (−1,−1), (10,10). The median of
    /// each joint over −1, −1, 0, 0, 0, 1, 1, 10 is 0; the distances from (0,0) are 0, 1, 1, 1,
    /// 1, √2, √2, √200, whose median is 1 (the floor, 0.02 × √2, is below it).
    fn eight() -> Vec<PlacePose> {
        [[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [1.0, 1.0], [-1.0, -1.0], [10.0, 10.0]]
            .iter()
            .map(|p| pose(p))
            .collect()
    }

    #[test]
    fn a_pose_far_from_the_usual_one_is_far_and_the_others_are_not() {
        let batch = eight();
        let far = judge(&batch, &batch);
        assert!(far[..7].iter().all(Option::is_none), "{far:?}");
        let f = far[7].as_ref().expect("(10, 10) is √200 = 14.1 typical distances out");
        assert!((f.ratio - 200f64.sqrt()).abs() < 1e-9 && f.batch == 8, "{f:?}");
        // Candidates against the same reference: 3 and 4 typical distances are within, 4.5 is out.
        let far = judge(&[pose(&[3.0, 0.0]), pose(&[0.0, 4.0]), pose(&[4.5, 0.0])], &batch);
        assert_eq!(far[..2], [None, None]);
        assert!((far[2].as_ref().expect("far").ratio - 4.5).abs() < 1e-9);
        // The report's ratios are the same distances, for a set of any size.
        let refs: Vec<&PlacePose> = batch.iter().collect();
        let r = ratios(&refs);
        assert!((r[7] - 200f64.sqrt()).abs() < 1e-9 && (r[5] - 2f64.sqrt()).abs() < 1e-9, "{r:?}");
    }

    #[test]
    fn a_batch_that_places_on_one_spot_is_not_split_by_tiny_differences() {
        // Eight identical poses: the typical distance is the floor, 0.02 × |(1, 1)| = 0.02828.
        // 0.1 out is 3.54 of it (not far), 0.2 is 7.07 (far).
        let same: Vec<PlacePose> = (0..8).map(|_| pose(&[0.0, 0.0])).collect();
        let far = judge(&[pose(&[0.1, 0.0]), pose(&[0.2, 0.0])], &same);
        assert!(far[0].is_none(), "{far:?}");
        let r = far[1].as_ref().expect("far").ratio;
        assert!((r - 0.2 / (0.02 * 2f64.sqrt())).abs() < 1e-9, "{r}");
    }

    #[test]
    fn a_small_reference_or_another_rigs_pose_is_not_judged() {
        let seven = &eight()[..7];
        assert!(judge(&[pose(&[50.0, 50.0])], seven).iter().all(Option::is_none), "fewer than eight poses");
        assert_eq!(judge(&[pose(&[50.0, 50.0, 50.0])], &eight()), vec![None], "three joints against two");
    }
}
