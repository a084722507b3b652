//! MultiRocket and Hydra against aeon, on the fixture `fixtures/multirocket_hydra_aeon.json`
//! written by `fixtures/make_multirocket_hydra_fixture.py` (aeon's `MultiRocket`,
//! `HydraTransformer` and `_SparseScaler`, the parts of its `MultiRocketHydraClassifier`).
//! `PROPRIO_MRH_FIXTURE=FILE` reads another fixture (CI writes a fresh one with aeon).
//!
//! * given aeon's dilations, channel combinations and biases of the series and of their first
//!   differences, our 4 pooled features of each equal aeon's (exactly on inputs where every
//!   convolution sum is exact in `f32`, but MPV, a mean in `f64`, within 1e-5; on arbitrary
//!   floats all but a few outputs within rounding of a bias);
//! * given aeon's random training window per (dilation, kernel), our biases of both
//!   representations equal aeon's (but for rounding ties, as MiniRocket's): aeon fits the
//!   differences' biases on the correct convolution while its transform of them reads the
//!   taps before the centre one step late and over the raw series' channel combinations, and
//!   so do we;
//! * given aeon's kernels and channel draws, our Hydra features equal aeon's (torch's `f32`
//!   convolution) within rounding, but for the few steps where two kernels tie within
//!   rounding; our sparse scaler of aeon's training features gives its scaled test features.

use proprio_data::Windows;
use proprio_models::{HydraTransform, MiniRocketTransform, MultiRocketTransform, SparseScaler};
use serde_json::Value;

mod aeon;
use aeon::{floats, ints, windows};

fn fixture() -> Value {
    aeon::fixture("PROPRIO_MRH_FIXTURE", "multirocket_hydra_aeon.json")
}

fn size(v: &Value) -> usize {
    v.as_u64().expect("integer") as usize
}

/// First differences in `f32`, as numpy's `np.diff` of float32 series.
fn differences(x: &Windows) -> Windows {
    let (w, c) = (x.w, x.c);
    let mut out = Windows::new(w - 1, c);
    for i in 0..x.len() {
        let v = x.get(i);
        let d: Vec<f32> = (0..(w - 1) * c).map(|j| v[j + c] - v[j]).collect();
        out.push(&d, x.labels[i], x.episodes[i], 0);
    }
    out
}

fn minirocket_of(p: &Value, w: usize, c: usize) -> MiniRocketTransform {
    let sizes = ints(&p["n_channels_per_combination"]);
    let flat = ints(&p["channel_indices"]);
    let mut combinations = Vec::new();
    let mut at = 0;
    for s in sizes {
        combinations.push(flat[at..at + s].to_vec());
        at += s;
    }
    assert_eq!(at, flat.len());
    let biases: Vec<f32> = floats(&p["biases"]).iter().map(|&b| b as f32).collect();
    MiniRocketTransform::from_parts(
        w,
        c,
        ints(&p["dilations"]),
        ints(&p["n_features_per_dilation"]),
        &combinations,
        biases,
    )
    .expect("aeon's parameters are a valid transform")
}

fn multirocket_of(case: &Value) -> MultiRocketTransform {
    let (w, c) = (size(&case["n_timepoints"]), size(&case["n_channels"]));
    MultiRocketTransform::from_parts(
        minirocket_of(&case["raw"], w, c),
        minirocket_of(&case["diff"], w - 1, c),
    )
    .expect("aeon's two transforms fit together")
}

/// Features of ours and aeon's apart by more than `tol · (1 + |aeon's|)`.
fn mismatches(ours: &[f32], theirs: &[f64], tol: f64) -> Vec<usize> {
    assert_eq!(ours.len(), theirs.len(), "feature count");
    (0..ours.len())
        .filter(|&i| {
            // The fixture holds f32 values in their shortest decimal form.
            let b = f64::from(theirs[i] as f32);
            (f64::from(ours[i]) - b).abs() > tol * (1.0 + b.abs())
        })
        .collect()
}

#[test]
fn multirocket_features_match_aeon_given_its_parameters() {
    let fx = fixture();
    let cases = fx["multirocket"].as_array().unwrap();
    assert!(!cases.is_empty());
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let t = multirocket_of(case);
        let n = t.raw().n_features();
        assert_eq!(t.n_features(), 8 * n);
        for key in ["train", "test"] {
            let x = windows(&case[format!("x_{key}").as_str()], |i| i % 3);
            let ours = t.transform(&x).unwrap();
            let theirs = floats(&case[format!("features_{key}").as_str()]);
            assert_eq!(ours.len(), x.len() * t.n_features(), "{name}");
            if name.starts_with("dyadic") {
                // Exact but for MPV (blocks 2 and 6 of each row): a mean in f64 of f32 sums.
                let exact: Vec<usize> = mismatches(&ours, &theirs, 0.0)
                    .into_iter()
                    .filter(|&i| (i % t.n_features()) / n % 4 != 2)
                    .collect();
                assert!(
                    exact.is_empty(),
                    "{name} {key}: {} exact features differ, first at {} (ours {}, aeon's {})",
                    exact.len(),
                    exact[0],
                    ours[exact[0]],
                    theirs[exact[0]]
                );
                let mpv = mismatches(&ours, &theirs, 1e-5);
                assert!(mpv.is_empty(), "{name} {key}: {} MPV differ", mpv.len());
            } else {
                // Arbitrary floats: an output within rounding of a bias may fall either side.
                let bad = mismatches(&ours, &theirs, 1e-5);
                assert!(
                    bad.len() * 200 <= ours.len(),
                    "{name} {key}: {} of {} features differ",
                    bad.len(),
                    ours.len()
                );
                println!(
                    "{name} {key}: {} of {} features differ",
                    bad.len(),
                    ours.len()
                );
            }
            println!("{name} {key}: {} features as aeon's", ours.len());
        }
    }
}

#[test]
fn multirocket_biases_match_aeon_given_its_training_windows() {
    let fx = fixture();
    for case in fx["multirocket"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let (w, c) = (size(&case["n_timepoints"]), size(&case["n_channels"]));
        let train = windows(&case["x_train"], |i| i % 3);
        let dyadic = name.starts_with("dyadic");
        for (part, x) in [("raw", train.clone()), ("diff", differences(&train))] {
            // Each with its own channel combinations (what aeon fits the biases with).
            let transform = minirocket_of(&case[part], x.w, c);
            assert_eq!(x.w, if part == "raw" { w } else { w - 1 });
            let p = &case[part];
            let want: Vec<f32> = floats(&p["biases"]).iter().map(|&b| b as f32).collect();
            let refit = transform
                .with_biases_from(&x, &ints(&p["bias_examples"]))
                .unwrap();
            let got = refit.biases();
            assert_eq!(got.len(), want.len());
            let (mut tie, mut bad) = (0, 0);
            for (&a, &b) in got.iter().zip(&want) {
                if a == b {
                    continue;
                }
                if (dyadic && a.to_bits().abs_diff(b.to_bits()) == 1)
                    || (!dyadic && (a - b).abs() <= 1e-5 * (1.0 + b.abs()))
                {
                    // aeon's fastmath rounding tie, or sums rounded in another order.
                    tie += 1;
                } else {
                    bad += 1;
                    eprintln!("{name} {part}: ours {a}, aeon {b}");
                }
            }
            assert_eq!(bad, 0, "{name} {part}: {bad} biases differ");
            if dyadic {
                assert!(tie * 10 <= got.len(), "{name} {part}: {tie} ties");
            }
            println!("{name} {part}: {} biases, {tie} within rounding", got.len());
        }
    }
}

#[test]
fn hydra_features_match_aeon_given_its_kernels() {
    let fx = fixture();
    let cases = fx["hydra"].as_array().unwrap();
    assert!(!cases.is_empty());
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let (w, c) = (size(&case["n_timepoints"]), size(&case["n_channels"]));
        let weights: Vec<f32> = floats(&case["weights"]).iter().map(|&v| v as f32).collect();
        let channels: Vec<u32> = ints(&case["channels"]).iter().map(|&v| v as u32).collect();
        let dilations = ints(&case["dilations"]);
        assert_eq!(dilations, HydraTransform::dilations_for(w), "{name}");
        let t = HydraTransform::from_parts(
            w,
            c,
            size(&case["k"]),
            size(&case["g"]),
            size(&case["channels_per_group"]),
            dilations,
            weights,
            channels,
        )
        .expect("aeon's kernels are a valid transform");
        for key in ["train", "test"] {
            let x = windows(&case[format!("x_{key}").as_str()], |i| i % 3);
            let ours = t.transform(&x).unwrap();
            let theirs = floats(&case[format!("features_{key}").as_str()]);
            // A tie within rounding moves one step's count (and its max) to another kernel.
            let bad = mismatches(&ours, &theirs, 1e-4);
            assert!(
                bad.len() * 100 <= ours.len(),
                "{name} {key}: {} of {} features differ, first at {:?}",
                bad.len(),
                ours.len(),
                bad.first().map(|&i| (ours[i], theirs[i]))
            );
            println!(
                "{name} {key}: {} features, {} differ from aeon's",
                ours.len(),
                bad.len()
            );
        }
        // The sparse scaler of aeon's training features, on aeon's test features.
        let f_train: Vec<f32> = floats(&case["features_train"])
            .iter()
            .map(|&v| v as f32)
            .collect();
        let f_test: Vec<f32> = floats(&case["features_test"])
            .iter()
            .map(|&v| v as f32)
            .collect();
        let p = t.n_features();
        let s = SparseScaler::fit(&f_train, f_train.len() / p, p);
        let want = floats(&case["scaled_test"]);
        for (i, (&v, &b)) in f_test.iter().zip(&want).enumerate() {
            let a = s.apply_one(i % p, v);
            assert!(
                (a - b).abs() <= 1e-4 * (1.0 + b.abs()),
                "{name}: scaled feature {i}: ours {a}, aeon {b}"
            );
        }
    }
}
