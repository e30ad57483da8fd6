use super::*;
use crate::domain::check_signals::Samples;

/// 30 fps frame times with a deterministic ±2 ms jitter, without the frames in `drop`.
fn camera(n: i64, drop: &[i64]) -> Vec<i64> {
    (0..n).filter(|k| !drop.contains(k)).map(|k| k * 33_333_333 + ((k * 7919) % 5 - 2) * 1_000_000).collect()
}

#[test]
fn dropped_frames_are_counted_exactly_per_gap_with_positions() {
    let reference = camera(300, &[]);
    let times = camera(300, &[50, 120, 121, 200, 201, 202]);
    let flags = dropped_frames("front", &times, &reference, &CheckThresholds::default());
    let got: Vec<(f64, i64, i64)> = flags.iter().map(|f| (f.value, f.start_frame, f.end_frame)).collect();
    assert_eq!(got, [(1.0, 49, 51), (2.0, 119, 122), (3.0, 199, 203)], "round(gap / period) − 1 each");
    assert!(flags.iter().all(|f| f.code == "dropped_frames" && f.camera.as_deref() == Some("front")));
    // The jitter in the detail is the steady intervals' (±2 ms steps: under 2 ms), not the gaps'.
    let jitter: f64 = flags[0]
        .detail
        .rsplit("jitter without gaps ")
        .next()
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .expect("jitter");
    assert!(jitter > 0.5 && jitter < 2.5, "{jitter}");
    assert!(dropped_frames("front", &reference, &reference, &CheckThresholds::default()).is_empty(), "clean");
}

#[test]
fn the_old_estimate_undercounted_a_jittered_single_drop() {
    // A one-frame drop whose gap came out 1.9 periods long: twice the median was the old gap
    // threshold, and the estimate rounded down.
    let mut times: Vec<i64> = (0..100).map(|k| k * 33_333_333).collect();
    times.retain(|&t| t != 40 * 33_333_333);
    times[40] -= 3_333_333;
    let flags = dropped_frames("wrist", &times, &times, &CheckThresholds::default());
    assert_eq!(flags.len(), 1);
    assert_eq!(flags[0].value, 1.0);
}

#[test]
fn frozen_runs_are_found_and_a_dead_camera_excludes() {
    // Frames 10–15 are one picture (6 in a row), 30–32 another (3 in a row).
    let same: Vec<bool> = (0..40).map(|j| (11..16).contains(&j) || (31..33).contains(&j)).collect();
    let ref_of: Vec<i64> = (0..40).collect();
    let flags = frozen_frames("top", &same, &ref_of, &CheckThresholds::default());
    let got: Vec<(i64, i64, f64, Severity)> =
        flags.iter().map(|f| (f.start_frame, f.end_frame, f.value, f.severity)).collect();
    assert_eq!(got, [(10, 15, 6.0, Severity::Info)], "6 in a row found, 3 in a row are not");
    let dead: Vec<bool> = (0..40).map(|j| j > 0).collect();
    let flags = frozen_frames("top", &dead, &ref_of, &CheckThresholds::default());
    assert_eq!((flags.len(), flags[0].severity), (1, Severity::Exclude));
}

fn samples<'a>(name: &'a str, channels: &'a [String], times: &'a [i64], values: &'a [Vec<f64>]) -> Samples<'a> {
    Samples { name, channels, times, values }
}

#[test]
fn a_joint_within_the_margin_of_its_limit_is_flagged_with_its_frames() {
    let channels = vec!["waist".to_owned(), "elbow".to_owned()];
    let times: Vec<i64> = (0..100).map(|i| i * 10_000_000).collect();
    // The elbow rises to 1.53 against an upper limit of 1.6 between samples 40 and 60.
    let values: Vec<Vec<f64>> = (0..100).map(|i| vec![0.0, if (40..=60).contains(&i) { 1.53 } else { 1.0 }]).collect();
    let s = samples("qpos", &channels, &times, &values);
    let flags = joint_limit_flags(&s, &[-3.0, -1.6], &[3.0, 1.6], &times, &CheckThresholds::default());
    assert_eq!(flags.len(), 1);
    let f = &flags[0];
    assert_eq!((f.channel.as_deref(), f.start_frame, f.end_frame), (Some("elbow"), 40, 60));
    assert!((f.value - 0.07).abs() < 1e-9 && f.threshold == 0.1);
    assert!(joint_limit_flags(&s, &[-3.0, -2.0], &[3.0, 2.0], &times, &CheckThresholds::default()).is_empty());
}

#[test]
fn force_spikes_saturation_and_frozen_channels() {
    let channels: Vec<String> = ["fx", "fy", "fz", "tx", "ty", "tz"].iter().map(|s| (*s).to_owned()).collect();
    let times: Vec<i64> = (0..1000).map(|i| i * 1_000_000).collect();
    // 1 kHz noise around 5 N; a 40 N spike at sample 100; fz ramps up 1 N a sample and clips
    // at 50 N over 300–311; tz, live until 400, then stuck at one value below its peak for 0.6 s.
    let values: Vec<Vec<f64>> = (0..1000)
        .map(|i| {
            let noise = ((i * 7919) % 13) as f64 * 0.01;
            let fx = 5.0 + noise + if i == 100 { 40.0 } else { 0.0 };
            let fz = match i {
                251..=299 => (i - 250) as f64,
                300..=311 => 50.0,
                312..=360 => (361 - i) as f64,
                _ => 1.0 + noise,
            };
            let tz = if i >= 400 { 0.10055 } else { 0.1 + noise * 0.01 };
            vec![fx, noise, fz, noise * 0.1, noise * 0.2, tz]
        })
        .collect();
    let s = samples("wrench", &channels, &times, &values);
    let flags = ft_flags(&s, &times, &CheckThresholds::default());
    let got: Vec<(&str, Option<&str>, i64, i64)> =
        flags.iter().map(|f| (f.code.as_str(), f.channel.as_deref(), f.start_frame, f.end_frame)).collect();
    assert!(got.contains(&("ft_spike", None, 100, 100)), "{got:?}");
    assert!(got.contains(&("ft_saturation", Some("fz"), 300, 311)), "{got:?}");
    assert!(got.contains(&("ft_frozen", Some("tz"), 400, 999)), "{got:?}");
    assert!(got.contains(&("ft_spike", None, 101, 101)), "the spike's fall: {got:?}");
    assert_eq!(got.len(), 4, "nothing else: {got:?}");
    let clean: Vec<Vec<f64>> = (0..1000)
        .map(|i| vec![5.0 + ((i * 31) % 17) as f64 * 0.01, 0.1, 1.0 + (i % 7) as f64 * 0.001, 0.0, 0.0, (i % 3) as f64])
        .collect();
    let s = samples("wrench", &channels, &times, &clean);
    let flags = ft_flags(&s, &times, &CheckThresholds::default());
    assert!(flags.iter().all(|f| f.code != "ft_spike"), "{flags:?}");
}

#[test]
fn a_force_step_that_holds_is_a_jump_and_a_drifting_bias_is_found() {
    let channels: Vec<String> = ["fx", "fy", "fz", "tx", "ty", "tz"].iter().map(|s| (*s).to_owned()).collect();
    // 500 Hz for 6 s. fz: noise around 2 N, a step to 22 N at sample 1000 (2.0 s) that stays until
    // 1500, then back down in a 1 s ramp. fx: the bias creeps from 1.0 N to 4.0 N over the
    // episode (quiet at both ends). tz: clean.
    let times: Vec<i64> = (0..3000).map(|i| i * 2_000_000).collect();
    let values: Vec<Vec<f64>> = (0..3000)
        .map(|i| {
            let noise = ((i * 7919) % 13) as f64 * 0.01 - 0.06;
            let fz = match i {
                1000..=1499 => 22.0,
                1500..=1999 => 22.0 - (i - 1500) as f64 * 0.04,
                _ => 2.0,
            } + noise;
            let fx = 1.0 + 3.0 * i as f64 / 2999.0 + noise;
            vec![fx, noise, fz, noise * 0.01, noise * 0.01, 0.05 + noise * 0.01]
        })
        .collect();
    let s = samples("wrench", &channels, &times, &values);
    let flags = ft_flags(&s, &times, &CheckThresholds::default());
    let got: Vec<(&str, Option<&str>, i64)> =
        flags.iter().map(|f| (f.code.as_str(), f.channel.as_deref(), f.start_frame)).collect();
    assert!(got.contains(&("ft_jump", None, 1000)), "{got:?}");
    let drift: Vec<&Flag> = flags.iter().filter(|f| f.code == "ft_drift").collect();
    assert_eq!(drift.len(), 1, "{got:?}");
    // The windows' means: 1.0 + 3.0 · (mean index / 2999) over the first and last 250 samples.
    let want = 3.0 * (2999.0 - 249.0) / 2999.0;
    assert_eq!(drift[0].channel.as_deref(), Some("fx"));
    assert!((drift[0].value - want).abs() < 0.01, "{} against {want}", drift[0].value);
    assert_eq!(got.len(), 2, "nothing else (the ramp is no jump, a spike no step): {got:?}");
}
