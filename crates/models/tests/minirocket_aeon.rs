//! MiniRocket against aeon (the reference implementation's port) and scikit-learn, on the
//! fixture `fixtures/minirocket_aeon.json` written by `fixtures/make_minirocket_fixture.py`
//! (aeon's `MiniRocket`, scikit-learn's `StandardScaler` + `RidgeClassifierCV`):
//!
//! * given aeon's dilations, channel combinations and biases, our features equal aeon's
//!   (exactly on inputs where every sum is exact in `f32`; all but a handful of rounding
//!   ties on arbitrary floats);
//! * given aeon's random choice of training window per (dilation, kernel), our biases equal
//!   aeon's (numba's quantile) but for a few values at a rounding tie, one `f32` step apart
//!   (aeon compiles `_fit_biases` with `fastmath`; numba without it gives exactly ours);
//! * our dilations and features per dilation are aeon's for many lengths and sizes, except
//!   where `(w - 1) / 8` is an integer but no power of two (w = 25 here): numpy's vectorised
//!   `power` gives `2^log2(3) = 2.9999999999999996` on this machine (AVX-512), so aeon's largest
//!   dilation is 2 where the exact value, ours, is 3;
//! * our ridge picks scikit-learn's `α` with its leave-one-out score, and gives its decision
//!   function, with and without class weights, on both sides of `n = p`, for two classes.

use proprio_models::{
    balanced_class_weights, minirocket_dilations, ridge_alphas, ridge_classifier_cv,
    MiniRocketTransform,
};
use serde_json::Value;

mod aeon;
use aeon::{floats, ints, windows};

fn fixture() -> Value {
    aeon::fixture("PROPRIO_MR_FIXTURE", "minirocket_aeon.json")
}

fn transform_of(case: &Value) -> MiniRocketTransform {
    let sizes = ints(&case["n_channels_per_combination"]);
    let flat = ints(&case["channel_indices"]);
    let mut combinations = Vec::new();
    let mut at = 0;
    for s in sizes {
        combinations.push(flat[at..at + s].to_vec());
        at += s;
    }
    assert_eq!(at, flat.len());
    let biases: Vec<f32> = floats(&case["biases"]).iter().map(|&b| b as f32).collect();
    MiniRocketTransform::from_parts(
        case["n_timepoints"].as_u64().unwrap() as usize,
        case["n_channels"].as_u64().unwrap() as usize,
        ints(&case["dilations"]),
        ints(&case["n_features_per_dilation"]),
        &combinations,
        biases,
    )
    .expect("aeon's parameters are a valid transform")
}

/// (mismatches, largest difference) between our features and aeon's.
fn compare(ours: &[f32], theirs: &[f64]) -> (usize, f64) {
    assert_eq!(ours.len(), theirs.len(), "feature count");
    let mut bad = 0;
    let mut worst = 0.0f64;
    for (&a, &b) in ours.iter().zip(theirs) {
        let d = (f64::from(a) - b).abs();
        if a != b as f32 {
            bad += 1;
        }
        worst = worst.max(d);
    }
    (bad, worst)
}

#[test]
fn features_match_aeon_given_its_parameters() {
    let fx = fixture();
    for case in fx["transforms"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let t = transform_of(case);
        let train = windows(&case["x_train"], |_| 0);
        let test = windows(&case["x_test"], |_| 0);
        assert_eq!(t.input_shape(), (train.w, train.c), "{name}");
        for (x, key) in [(&train, "features_train"), (&test, "features_test")] {
            let ours = t.transform(x).unwrap();
            let theirs = floats(&case[key]);
            let (bad, worst) = compare(&ours, &theirs);
            if name.starts_with("dyadic") {
                assert_eq!(
                    bad, 0,
                    "{name} {key}: {bad} features differ (worst {worst})"
                );
            } else {
                // Arbitrary floats: a step whose output lies within rounding of a bias may
                // fall either side; each such flip moves a feature by one step of the PPV.
                let frac = bad as f64 / ours.len() as f64;
                assert!(
                    frac < 0.002,
                    "{name} {key}: {bad} of {} features differ",
                    ours.len()
                );
                let step = 1.0 / (t.input_shape().0 as f64 - 8.0 * 4.0);
                assert!(
                    worst <= 2.0 * step + 1e-6,
                    "{name} {key}: worst difference {worst}"
                );
            }
            println!(
                "{name} {key}: {} features, {bad} differ, worst {worst:.2e}",
                ours.len()
            );
        }
    }
}

#[test]
fn biases_match_aeon_given_its_training_windows() {
    let fx = fixture();
    for case in fx["transforms"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let t = transform_of(case);
        let train = windows(&case["x_train"], |_| 0);
        let examples = ints(&case["bias_examples"]);
        let want: Vec<f32> = floats(&case["biases"]).iter().map(|&b| b as f32).collect();
        let refit = t.with_biases_from(&train, &examples).unwrap();
        let got = refit.biases();
        assert_eq!(got.len(), want.len());
        let dyadic = name.starts_with("dyadic");
        let (mut tie, mut near, mut bad) = (0, 0, 0);
        for (i, (&a, &b)) in got.iter().zip(&want).enumerate() {
            if a == b {
                continue;
            }
            if dyadic && a.to_bits().abs_diff(b.to_bits()) == 1 {
                // One f32 step apart: the rounding tie of aeon's fastmath build.
                tie += 1;
            } else if !dyadic && (a - b).abs() <= 1e-5 * (1.0 + b.abs()) {
                // Arbitrary floats: the outputs' sums rounded in another order.
                near += 1;
            } else {
                bad += 1;
                eprintln!("{name}: bias {i}: ours {a}, aeon {b}");
            }
        }
        assert_eq!(bad, 0, "{name}: {bad} biases differ");
        assert!(
            tie * 50 <= got.len(),
            "{name}: {tie} biases one rounding step apart"
        );
        println!(
            "{name}: {} biases, {tie} one f32 step from aeon's, {near} within 1e-5",
            got.len()
        );
    }
}

#[test]
fn dilations_match_aeon() {
    let fx = fixture();
    let cases = fx["dilations"].as_array().unwrap();
    assert!(cases.len() > 100);
    for case in cases {
        let t = case["n_timepoints"].as_u64().unwrap() as usize;
        let f = case["n_features"].as_u64().unwrap() as usize;
        let m = case["max_dilations"].as_u64().unwrap() as usize;
        let (d, per) = minirocket_dilations(t, f, m);
        let top = (t - 1) / 8;
        let theirs = ints(&case["dilations"]);
        if d != theirs && t % 8 == 1 && !top.is_power_of_two() {
            // numpy's inexact 2^log2((w - 1) / 8): ours reaches the exact top dilation.
            assert_eq!(d.last(), Some(&top), "w {t}");
            assert!(theirs.last().is_some_and(|&l| l < top), "w {t}");
            assert_eq!(per.iter().sum::<usize>(), f / 84);
            continue;
        }
        assert_eq!(d, ints(&case["dilations"]), "w {t}, {f} features, max {m}");
        assert_eq!(
            per,
            ints(&case["n_features_per_dilation"]),
            "w {t}, {f} features, max {m}"
        );
    }
    // And the fixture's transforms were fitted with them.
    for case in fx["transforms"].as_array().unwrap() {
        let t = case["n_timepoints"].as_u64().unwrap() as usize;
        let f = case["n_features_asked"].as_u64().unwrap() as usize;
        let (d, per) = minirocket_dilations(t, f, 32);
        assert_eq!(d, ints(&case["dilations"]));
        assert_eq!(per, ints(&case["n_features_per_dilation"]));
    }
}

#[test]
fn ridge_matches_scikit_learn() {
    let fx = fixture();
    let alphas = ridge_alphas();
    for case in fx["ridge"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let n = case["n"].as_u64().unwrap() as usize;
        let p = case["p"].as_u64().unwrap() as usize;
        let k = case["n_classes"].as_u64().unwrap() as usize;
        let x = floats(&case["x"]);
        let y = ints(&case["y"]);
        let x_test = floats(&case["x_test"]);
        // StandardScaler: population deviation, in f64.
        let mut mean = vec![0.0; p];
        let mut sd = vec![0.0; p];
        for j in 0..p {
            mean[j] = (0..n).map(|i| x[i * p + j]).sum::<f64>() / n as f64;
            sd[j] = ((0..n)
                .map(|i| (x[i * p + j] - mean[j]).powi(2))
                .sum::<f64>()
                / n as f64)
                .sqrt();
        }
        let z = |v: &[f64]| -> Vec<f64> {
            v.iter()
                .enumerate()
                .map(|(i, &a)| (a - mean[i % p]) / sd[i % p])
                .collect()
        };
        let weights: Option<Vec<f64>> = case["balanced"].as_bool().unwrap().then(|| {
            let cw = balanced_class_weights(&y, k);
            y.iter().map(|&l| cw[l]).collect()
        });
        let fit = ridge_classifier_cv(z(&x), n, p, &y, weights.as_deref(), None, &alphas).unwrap();
        let want_alpha = case["alpha"].as_f64().unwrap();
        assert!(
            (fit.alpha - want_alpha).abs() <= 1e-12 * want_alpha,
            "{name}: alpha {} vs scikit-learn's {want_alpha} (scores {:?})",
            fit.alpha,
            fit.scores
        );
        let want_score = case["best_score"].as_f64().unwrap();
        assert!(
            (fit.best_score() - want_score).abs() <= 1e-8 * want_score.abs().max(1.0),
            "{name}: best score {} vs {want_score}",
            fit.best_score()
        );
        let dec = fit.decision_function(&z(&x_test));
        let want = floats(&case["decision"]);
        let got: Vec<f64> = if k == 2 {
            dec.chunks(2).map(|r| r[1]).collect()
        } else {
            dec
        };
        assert_eq!(got.len(), want.len(), "{name}");
        for (a, b) in got.iter().zip(&want) {
            assert!(
                (a - b).abs() < 1e-8 * (1.0 + b.abs()),
                "{name}: decision {a} vs {b}"
            );
        }
        println!(
            "{name}: alpha {} score {:.6} as scikit-learn",
            fit.alpha,
            fit.best_score()
        );
    }
}
