use super::*;

/// A joint whose speed rises and falls irregularly (two incommensurate sines), at 250 Hz.
fn joint(secs: f64) -> (Vec<i64>, Vec<Vec<f64>>) {
    let q = |s: f64| vec![(0.7 * s).sin() + 0.5 * (2.3 * s + 1.0).sin(), 0.3 * (1.1 * s).cos()];
    let times: Vec<i64> = (0..(secs * 250.0) as i64).map(|i| i * 4_000_000).collect();
    let values = times.iter().map(|&t| q(t as f64 / 1e9)).collect();
    (times, values)
}

/// A 30 fps camera whose stamps are `offset_ms` late: frame `j` stamped `t_j` shows the joint
/// at `t_j − offset`; its motion energy is the joint's displacement over the frame interval
/// (computed from the formula, not the checks' path), times a scale, plus a little noise.
fn camera(secs: f64, offset_ms: f64) -> (Vec<i64>, Vec<f64>) {
    let q = |s: f64| [(0.7 * s).sin() + 0.5 * (2.3 * s + 1.0).sin(), 0.3 * (1.1 * s).cos()];
    let times: Vec<i64> = (0..(secs * 30.0) as i64).map(|j| j * 33_333_333 + 7_000_000).collect();
    let shown = |j: usize| q(times[j] as f64 / 1e9 - offset_ms / 1e3);
    let motion = (0..times.len())
        .map(|j| {
            if j == 0 {
                return f64::NAN;
            }
            let (a, b) = (shown(j - 1), shown(j));
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
            40.0 * d + ((j * 7919) % 11) as f64 * 0.002
        })
        .collect();
    (times, motion)
}

#[test]
fn offsets_are_found_within_a_few_milliseconds_and_flagged_beyond_the_slop() {
    let (jt, jv) = joint(20.0);
    let path = JointPath::of(&jt, &jv);
    let t = CheckThresholds::default();
    for want in [66.7, -40.0, 0.0, 12.5, -150.0] {
        let (ft, motion) = camera(20.0, want);
        let o = estimate_offset(&ft, &motion, &path, t.clock_max_lag_ms).expect("estimate");
        assert!((o.ms - want).abs() < 3.0, "wanted {want} ms, got {o:?}");
        assert!(o.corr > 0.9, "{o:?}");
        let flag = clock_flag("front", "joints", &o, 599, &t);
        assert_eq!(flag.is_some(), want.abs() > 50.0, "{want}: {flag:?}");
    }
    let (ft, motion) = camera(20.0, -40.0);
    let o = estimate_offset(&ft, &motion, &path, 500.0).expect("estimate");
    let hardware = CheckThresholds { clock_slop_ms: 10.0, ..t };
    let f = clock_flag("front", "joints", &o, 599, &hardware).expect("beyond 10 ms");
    assert_eq!((f.code.as_str(), f.start_frame, f.end_frame, f.threshold), ("clock_offset", 0, 599, 10.0));
    assert!((f.value + 40.0).abs() < 3.0, "{f:?}");
}

#[test]
fn a_camera_that_sees_no_motion_gives_no_confident_offset() {
    let (jt, jv) = joint(20.0);
    let path = JointPath::of(&jt, &jv);
    let (ft, _) = camera(20.0, 0.0);
    // Noise only, unrelated to the joints.
    let noise: Vec<f64> = (0..ft.len()).map(|j| ((j * 7919 + 13) % 101) as f64 / 100.0).collect();
    let o = estimate_offset(&ft, &noise, &path, 500.0);
    let t = CheckThresholds::default();
    assert!(o.is_none_or(|o| clock_flag("front", "joints", &o, 599, &t).is_none()), "{o:?}");
    // A camera too short for the lags searched: no estimate.
    assert_eq!(estimate_offset(&ft[..20], &noise[..20], &path, 500.0), None);
}

#[test]
fn the_joint_path_is_the_distance_travelled() {
    // 2 s at 0.5 rad/s on one joint: 1 rad.
    let times: Vec<i64> = (0..=500).map(|i| i * 4_000_000).collect();
    let values: Vec<Vec<f64>> = times.iter().map(|&t| vec![0.5 * t as f64 / 1e9, 0.0]).collect();
    let p = JointPath::of(&times, &values);
    assert!((p.path.last().copied().unwrap_or(0.0) - 1.0).abs() < 0.02, "{:?}", p.path.last());
    assert!((p.at(1_000_000_000).expect("inside") - 0.5).abs() < 0.02);
    assert_eq!(p.at(3_000_000_000), None);
}
