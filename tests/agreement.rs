//! Agreement statistics against reference values computed independently with scikit-learn,
//! statsmodels and the krippendorff package (`tests/fixtures/agreement/make_reference.py`).

use cairn::domain::agreement::{Metric, cohen, fleiss, krippendorff, quadratic_kappa};
use serde_json::Value;

fn reference() -> Value {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/agreement/reference.json");
    serde_json::from_str(&std::fs::read_to_string(path).expect("reference.json")).expect("json")
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array().expect("array").iter().map(|x| x.as_str().map_or_else(|| x.to_string(), str::to_owned)).collect()
}

fn close(got: Option<f64>, want: &Value, what: &str) {
    match (got, want.as_f64()) {
        (None, None) => {}
        (Some(g), Some(w)) => assert!((g - w).abs() < 1e-9, "{what}: {g} vs reference {w}"),
        (g, _) => panic!("{what}: {g:?} vs reference {want}"),
    }
}

#[test]
fn cohen_matches_scikit_learn() {
    for case in reference()["cohen"].as_array().expect("cases") {
        let name = case["name"].as_str().expect("name");
        let k = cohen(&strings(&case["a"]), &strings(&case["b"]));
        close(k.value, &case["kappa"], name);
        close(Some(k.observed), &case["observed_agreement"], name);
    }
}

#[test]
fn quadratic_kappa_matches_scikit_learn() {
    for case in reference()["cohen_quadratic"].as_array().expect("cases") {
        let ints = |v: &Value| v.as_array().expect("a").iter().map(|x| x.as_i64().expect("int")).collect::<Vec<_>>();
        close(
            quadratic_kappa(&ints(&case["a"]), &ints(&case["b"]), 0, 100),
            &case["kappa"],
            case["name"].as_str().expect("n"),
        );
    }
}

#[test]
fn fleiss_matches_statsmodels() {
    for case in reference()["fleiss"].as_array().expect("cases") {
        let name = case["name"].as_str().expect("name");
        let ratings: Vec<Vec<String>> = case["ratings"].as_array().expect("r").iter().map(strings).collect();
        let k = fleiss(&ratings);
        close(k.value, &case["kappa"], name);
        close(Some(k.observed), &case["observed_agreement"], name);
    }
}

#[test]
fn krippendorff_matches_the_krippendorff_package() {
    let r = reference();
    for (key, metric) in [("krippendorff_interval", Metric::Interval), ("krippendorff_nominal", Metric::Nominal)] {
        for case in r[key].as_array().expect("cases") {
            let name = case["name"].as_str().expect("name");
            // Nominal labels are strings: map each distinct label to a number.
            let mut labels: Vec<String> = Vec::new();
            let data: Vec<Vec<Option<f64>>> = case["ratings"]
                .as_array()
                .expect("raters")
                .iter()
                .map(|rater| {
                    rater
                        .as_array()
                        .expect("items")
                        .iter()
                        .map(|v| match v {
                            Value::Null => None,
                            Value::Number(n) => n.as_f64(),
                            other => {
                                let s = other.as_str().unwrap_or_default().to_owned();
                                let i = labels.iter().position(|l| *l == s).unwrap_or_else(|| {
                                    labels.push(s);
                                    labels.len() - 1
                                });
                                Some(i as f64)
                            }
                        })
                        .collect()
                })
                .collect();
            close(krippendorff(&data, metric), &case["alpha"], &format!("{key} {name}"));
        }
    }
}
