//! Property tests: `try_predict_proba` of every classifier of this crate gives an error, never
//! a panic, for windows of any shape and any values (NaN, infinities, extremes, none at all),
//! and a distribution per window exactly when the windows are a consistent batch of the
//! fitted shape with finite values.

use std::sync::OnceLock;

use proprio_data::Windows;
use proprio_models::{Classifier, MiniRocket, ModelError, RandomForest, Svm, Trainer, TrainingSet};
use proptest::prelude::*;

/// The fitted shape: MiniRocket needs at least 9 steps.
const W: usize = 10;
const C: usize = 2;
const M: usize = 3;

/// One model of each kind, fitted once on three classes of ramps with different slopes.
fn models() -> &'static [Box<dyn Classifier>] {
    static MODELS: OnceLock<Vec<Box<dyn Classifier>>> = OnceLock::new();
    MODELS.get_or_init(|| {
        let mut windows = Windows::new(W, C);
        for i in 0..30 {
            let k = i % M;
            let v: Vec<f32> = (0..W * C)
                .map(|j| (k as f32 + 0.5) * (j / C) as f32 + ((i * 7 + j) % 5) as f32 * 0.1)
                .collect();
            windows.push(&v, k, i, 0);
        }
        let data = TrainingSet {
            windows: &windows,
            n_classes: M,
            class_weight: None,
            seed: 1,
        };
        let trainers: Vec<Box<dyn Trainer>> = vec![
            Box::new(RandomForest::params().n_trees(8).check().unwrap()),
            Box::new(Svm::params().check().unwrap()),
            Box::new(MiniRocket::params().n_features(84 * 3).check().unwrap()),
        ];
        trainers.iter().map(|t| t.fit(&data).unwrap()).collect()
    })
}

/// Any f32, weighted towards the values that break arithmetic.
fn value() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -10.0f32..10.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(f32::MAX),
        1 => Just(-f32::MAX),
        1 => Just(f32::MIN_POSITIVE),
        1 => any::<f32>(),
    ]
}

/// Windows of a shape near the fitted one (often equal), with a value count and index
/// vectors that are sometimes inconsistent with it.
fn windows() -> impl Strategy<Value = Windows> {
    let shape = prop_oneof![2 => Just((W, C)), 1 => (0..=W + 2, 0..=C + 1)];
    (shape, 0usize..4, 0usize..8, any::<bool>()).prop_flat_map(|((w, c), n, break_at, finite)| {
        let len = if break_at == 0 {
            (n * w * c).saturating_sub(1)
        } else {
            n * w * c
        };
        let values = if finite {
            proptest::collection::vec(-10.0f32..10.0, len).boxed()
        } else {
            proptest::collection::vec(value(), len).boxed()
        };
        values.prop_map(move |data| Windows {
            w,
            c,
            data,
            labels: vec![0; n],
            episodes: (0..n).collect(),
            // One missing start makes the batch inconsistent.
            starts: vec![
                0;
                if break_at == 1 {
                    n.saturating_sub(1)
                } else {
                    n
                }
            ],
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn try_predict_proba_is_an_error_or_distributions(ws in windows()) {
        let valid = (ws.w, ws.c) == (W, C)
            && ws.validate().is_ok()
            && ws.data.iter().all(|v| v.is_finite());
        for model in models() {
            match model.try_predict_proba(&ws) {
                Ok(p) => {
                    prop_assert!(valid, "{} predicted invalid windows", model.kind());
                    prop_assert_eq!(p.len(), ws.len() * M);
                    for row in p.chunks(M) {
                        let s: f64 = row.iter().sum();
                        prop_assert!(row.iter().all(|x| x.is_finite() && *x >= 0.0), "{row:?}");
                        prop_assert!((s - 1.0).abs() < 1e-9, "{} row sums to {s}", model.kind());
                    }
                }
                Err(ModelError::Input(m)) => {
                    prop_assert!(!valid, "{} refused valid windows: {m}", model.kind());
                }
                Err(e) => prop_assert!(false, "not an input error: {e}"),
            }
        }
    }
}

/// The messages say what is wrong, and where.
#[test]
fn input_errors_name_the_problem() {
    let model = &models()[0];
    let msg = |w: &Windows| model.try_predict_proba(w).unwrap_err().to_string();
    let e = msg(&Windows::new(30, 4));
    assert!(
        e.contains("windows of 30 × 4") && e.contains("rf model was fitted on 10 × 2"),
        "{e}"
    );
    let mut w = Windows::new(W, C);
    w.push(&[1.0; W * C], 0, 5, 7);
    w.data[W * C - 1] = f32::NAN;
    let e = msg(&w);
    assert!(
        e.contains("window 0 (episode 5, start 7)") && e.contains("step 9, channel 1"),
        "{e}"
    );
    w.data.pop();
    assert!(msg(&w).contains("hold 19 values, expected 1 windows × 10 × 2 = 20"));
    // No windows: an empty prediction, as `predict_proba` gives.
    assert_eq!(
        model.try_predict_proba(&Windows::new(W, C)).unwrap(),
        Vec::<f64>::new()
    );
}

/// Valid windows are predicted by every model, as `predict_proba` predicts them.
#[test]
fn valid_windows_are_predicted_by_every_model() {
    let mut ws = Windows::new(W, C);
    for i in 0..3 {
        let v: Vec<f32> = (0..W * C).map(|j| (i * j) as f32 * 0.3).collect();
        ws.push(&v, 0, i, 0);
    }
    for model in models() {
        let p = model.try_predict_proba(&ws).unwrap();
        assert_eq!(p.len(), 3 * M, "{}", model.kind());
        assert_eq!(p, model.predict_proba(&ws), "{}", model.kind());
    }
}
