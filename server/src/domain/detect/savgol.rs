//! Savitzky–Golay smoothing, as `scipy.signal.savgol_filter(x, window, order)` computes it
//! with its default `mode="interp"`: inside, the least-squares polynomial of the window around
//! each sample evaluated at its centre; at each end, the polynomial fitted to the first (last)
//! `window` samples evaluated at the samples the centred windows do not reach.

/// Smooths `x` with an odd `window` and a polynomial `order` < `window`. A signal shorter than
/// the window, or a window that is not odd, comes back unchanged (there is nothing to fit).
pub fn savgol(x: &[f64], window: usize, order: usize) -> Vec<f64> {
    let n = x.len();
    if window.is_multiple_of(2) || order >= window || n < window {
        return x.to_vec();
    }
    let half = window / 2;
    let centre = fit_weights(window, order, half as f64);
    let mut out = vec![0.0; n];
    for i in half..n - half {
        out[i] = centre.iter().zip(&x[i - half..=i + half]).map(|(w, v)| w * v).sum();
    }
    for i in 0..half {
        let w = fit_weights(window, order, i as f64);
        out[i] = w.iter().zip(&x[..window]).map(|(w, v)| w * v).sum();
        let w = fit_weights(window, order, (window - 1 - i) as f64);
        out[n - 1 - i] = w.iter().zip(&x[n - window..]).map(|(w, v)| w * v).sum();
    }
    out
}

/// The weights that give the value at position `at` (0 = the window's first sample) of the
/// least-squares polynomial of `order` through `window` equally spaced samples:
/// `e(at)ᵀ (AᵀA)⁻¹ Aᵀ` with `A[j][k] = (j − centre)^k`.
fn fit_weights(window: usize, order: usize, at: f64) -> Vec<f64> {
    let m = order + 1;
    let c = (window - 1) as f64 / 2.0;
    let pow = |x: f64, k: usize| x.powi(i32::try_from(k).unwrap_or(i32::MAX));
    // Normal equations AᵀA, solved for the row vector e(at)ᵀ (AᵀA)⁻¹ (it is symmetric).
    let mut ata = vec![vec![0.0; m]; m];
    for j in 0..window {
        let x = j as f64 - c;
        for (r, row) in ata.iter_mut().enumerate() {
            for (k, v) in row.iter_mut().enumerate() {
                *v += pow(x, r + k);
            }
        }
    }
    let e: Vec<f64> = (0..m).map(|k| pow(at - c, k)).collect();
    let y = solve(ata, e);
    (0..window).map(|j| (0..m).map(|k| y[k] * pow(j as f64 - c, k)).sum()).collect()
}

/// Solves `a · y = b` by Gaussian elimination with partial pivoting (small, well-posed systems).
pub(super) fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let m = b.len();
    for col in 0..m {
        let p = (col..m).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs())).unwrap_or(col);
        a.swap(col, p);
        b.swap(col, p);
        let pivot = a[col].clone();
        for r in col + 1..m {
            let f = a[r][col] / pivot[col];
            for (x, p) in a[r].iter_mut().zip(&pivot).skip(col) {
                *x -= f * p;
            }
            b[r] -= f * b[col];
        }
    }
    let mut y = vec![0.0; m];
    for r in (0..m).rev() {
        let s: f64 = (r + 1..m).map(|k| a[r][k] * y[k]).sum();
        y[r] = (b[r] - s) / a[r][r];
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values computed independently with SciPy 1.17.1 (`tests/fixtures/savgol.json`, from
    /// `make_savgol.py`): `savgol_filter(x, 7, 2)` of a noisy step and of a short ramp.
    #[test]
    fn matches_scipy() {
        let doc: serde_json::Value =
            serde_json::from_str(include_str!("../../../../tests/fixtures/savgol.json")).expect("savgol.json");
        for case in doc["cases"].as_array().expect("cases") {
            let f = |k: &str| -> Vec<f64> {
                case[k].as_array().expect(k).iter().map(|v| v.as_f64().expect("number")).collect()
            };
            let (x, want) = (f("x"), f("y"));
            let w = case["window"].as_u64().expect("window") as usize;
            let o = case["order"].as_u64().expect("order") as usize;
            let got = savgol(&x, w, o);
            assert_eq!(got.len(), want.len());
            for (i, (g, e)) in got.iter().zip(&want).enumerate() {
                assert!((g - e).abs() < 1e-9, "{}: sample {i}: {g} vs scipy {e}", case["name"]);
            }
        }
    }

    #[test]
    fn a_quadratic_passes_unchanged_and_short_input_too() {
        let x: Vec<f64> = (0..12).map(|i| 0.5 * (i as f64).powi(2) - 3.0 * i as f64 + 1.0).collect();
        for (a, b) in savgol(&x, 7, 2).iter().zip(&x) {
            assert!((a - b).abs() < 1e-9);
        }
        assert_eq!(savgol(&[1.0, 5.0, 2.0], 7, 2), vec![1.0, 5.0, 2.0]);
    }
}
