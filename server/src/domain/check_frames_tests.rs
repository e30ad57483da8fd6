use super::*;

#[test]
fn laplacian_variance_brightness_and_motion_match_hand_values() {
    // A one-pixel checkerboard of 0 and 255: every interior Laplacian is ±4 · 255, mean 0.
    let (w, h) = (8, 6);
    let board: Vec<u8> = (0..w * h).map(|i| if (i % w + i / w) % 2 == 0 { 0 } else { 255 }).collect();
    let s = frame_stats(&board, w, h, None);
    assert!((s.sharpness - 1020.0f64.powi(2)).abs() < 1e-6, "{s:?}");
    assert!((s.mean - 127.5).abs() < 1e-9 && (s.std - 127.5).abs() < 1e-9, "{s:?}");
    assert!(s.motion.is_nan());
    let flat = vec![40u8; w * h];
    let s = frame_stats(&flat, w, h, Some(&vec![50u8; w * h]));
    assert_eq!((s.sharpness, s.std, s.motion), (0.0, 0.0, 10.0));
}

fn stats(sharpness: f64, mean: f64, std: f64) -> FrameStats {
    FrameStats { mean, std, sharpness, motion: 0.0 }
}

#[test]
fn blurred_runs_are_found_against_the_cameras_median() {
    // 60 frames of sharpness ~100; frames 20–24 at 20 (blurred), 40–41 at 20 (too short), and
    // 50–55 black (left to the black check).
    let all: Vec<FrameStats> = (0..60)
        .map(|j| match j {
            20..=24 | 40..=41 => stats(20.0, 120.0, 40.0),
            50..=55 => stats(0.5, 3.0, 1.0),
            _ => stats(100.0 + (j % 7) as f64, 120.0, 40.0),
        })
        .collect();
    let ref_of: Vec<i64> = (0..60).map(|j| j * 2).collect();
    let t = CheckThresholds::default();
    let flags = blur_flags("wrist", &all, &ref_of, &t);
    let got: Vec<(i64, i64)> = flags.iter().map(|f| (f.start_frame, f.end_frame)).collect();
    assert_eq!(got, [(40, 48)], "frames 20–24 on the reference timeline");
    assert!(flags[0].value < 0.21 && flags[0].value > 0.18, "{flags:?}");
    let black = black_flags("wrist", &all, &ref_of, &t);
    let got: Vec<(i64, i64, f64, Severity)> =
        black.iter().map(|f| (f.start_frame, f.end_frame, f.value, f.severity)).collect();
    assert_eq!(got, [(100, 110, 6.0, Severity::Warn)]);
    assert!(black[0].detail.contains("black"));
    let sharp: Vec<FrameStats> = (0..60).map(|j| stats(100.0 + (j % 13) as f64 * 3.0, 120.0, 40.0)).collect();
    assert!(blur_flags("wrist", &sharp, &ref_of, &t).is_empty(), "a clean camera");
    let dark: Vec<FrameStats> = (0..60).map(|_| stats(0.0, 2.0, 1.0)).collect();
    assert_eq!(black_flags("wrist", &dark, &ref_of, &t)[0].severity, Severity::Exclude, "a dead camera");
}
