use super::*;

fn ch<'a>(stream: &'a str, times: &'a [i64], values: &'a [f64]) -> Channel<'a> {
    Channel { stream, channel: "gripper", times, values }
}

#[test]
fn a_gripper_that_does_not_open_is_a_mismatch_and_a_grasp_or_a_slow_gripper_is_not() {
    // 100 Hz for 10 s; commanded: open (1) until 2 s, closed (0) until 5 s, open after.
    let times: Vec<i64> = (0..1000).map(|i| i * 10_000_000).collect();
    let s = |i: usize| i as f64 / 100.0;
    let cmd: Vec<f64> = (0..1000).map(|i| if (2.0..5.0).contains(&s(i)) { 0.0 } else { 1.0 }).collect();
    // Measured: closes over 0.5 s and stalls at 0.4 on the object (a grasp), opens over
    // 0.5 s at 5 s, and from 7.0 s to 8.0 s reads closed (0.1) although commanded open.
    let meas: Vec<f64> = (0..1000)
        .map(|i| match s(i) {
            x if (2.0..2.5).contains(&x) => 1.0 - (x - 2.0) / 0.5 * 0.6,
            x if (2.5..5.0).contains(&x) => 0.4,
            x if (5.0..5.5).contains(&x) => 0.4 + (x - 5.0) / 0.5 * 0.6,
            x if (7.0..8.0).contains(&x) => 0.1,
            _ => 1.0,
        })
        .collect();
    let t = CheckThresholds::default();
    let flags = mismatch_flags(&ch("action", &times, &cmd), &ch("gripper", &times, &meas), &times, &t);
    let got: Vec<(i64, i64)> = flags.iter().map(|f| (f.start_frame, f.end_frame)).collect();
    assert_eq!(got, [(700, 799)], "{flags:?}");
    assert!((flags[0].value - 0.9).abs() < 1e-9);
    assert!(chatter_flags(&ch("gripper", &times, &meas), &times, &t).is_empty(), "one grasp is no chatter");
}

#[test]
fn rapid_reversals_are_chatter() {
    // 200 Hz for 6 s: steady open, then from 3 s a 4 Hz open/close oscillation of 30% for 1 s,
    // with small noise throughout.
    let times: Vec<i64> = (0..1200).map(|i| i * 5_000_000).collect();
    let v: Vec<f64> = (0..1200)
        .map(|i| {
            let s = i as f64 / 200.0;
            let wobble =
                if (3.0..4.0).contains(&s) { 0.15 * (2.0 * std::f64::consts::PI * 4.0 * s).sin() } else { 0.0 };
            0.8 + wobble + ((i * 7919) % 7) as f64 * 0.001
        })
        .collect();
    let t = CheckThresholds::default();
    let c = ch("gripper", &times, &v);
    // 4 Hz for 1 s: 8 turning points; the first at 3.0625 s (a peak), the last at 3.9375 s.
    let rev = reversals(&c, &t);
    assert_eq!(rev.len(), 8, "{rev:?}");
    let flags = chatter_flags(&c, &times, &t);
    assert_eq!(flags.len(), 1, "{flags:?}");
    let f = &flags[0];
    assert_eq!((f.code.as_str(), f.value), ("gripper_chatter", 8.0));
    assert!((f.start_frame - 612).abs() <= 2 && (f.end_frame - 787).abs() <= 2, "{f:?}");
}

#[test]
fn gripper_channels_pair_by_name_or_alone() {
    let aloha = ["left_waist".to_owned(), "left_gripper".to_owned(), "right_gripper".to_owned()];
    let (m, c, p) = gripper_channels(&[("joint_position", "qpos", &aloha[..]), ("action", "action", &aloha[..])]);
    assert_eq!((m.len(), c.len()), (2, 2));
    assert_eq!(p, [((0, 1), (1, 1)), ((0, 2), (1, 2))]);
    let one = ["width".to_owned()];
    let act = ["j1".to_owned(), "gripper_cmd".to_owned()];
    let (_, _, p) = gripper_channels(&[("gripper", "gripper", &one[..]), ("action", "action", &act[..])]);
    assert_eq!(p, [((0, 0), (1, 1))], "the only measured with the only commanded");
}
