//! MultiRocket-Hydra as a classifier of the project: UEA BasicMotions on the default split
//! (aeon's `MultiRocketHydraClassifier` gives 1.0 there with seeds 0-4), model files that give
//! bit-identical probabilities, the same model on any number of threads, and clear errors on
//! unusable training data.

use proprio_data::Windows;
use proprio_models::{
    decode, Classifier, ModelError, MultiRocketHydra, MultiRocketTransform, Trainer, TrainingSet,
};

mod series;
use series::{basic_motions, read, waves};

/// The published MiniRocket figure on BasicMotions is 1.0 (MR-Hydra has none published for it);
/// the test asks for at least 0.99, the issue's ±0.01, with aeon's default hyper-parameters.
#[test]
fn basic_motions_test_accuracy_is_at_least_0_99() {
    let mut classes = Vec::new();
    let train = read(&basic_motions().join("BasicMotions_TRAIN.ts"), &mut classes);
    let test = read(&basic_motions().join("BasicMotions_TEST.ts"), &mut classes);
    assert_eq!(
        (train.w, train.c, train.len(), test.len()),
        (100, 6, 40, 40)
    );
    for seed in [0, 1] {
        let t = std::time::Instant::now();
        let data = TrainingSet {
            windows: &train,
            n_classes: classes.len(),
            class_weight: None,
            seed,
        };
        let model = defaults().fit_multirocket_hydra(&data).unwrap();
        let acc = model.score(&test);
        println!(
            "BasicMotions, seed {seed}: test accuracy {acc:.3}, alpha {:.3}, beta {:.2}, {} + {} features, {:.2?}",
            model.alpha(),
            model.inverse_temperature(),
            model.hydra().n_features(),
            model.multirocket().n_features(),
            t.elapsed()
        );
        assert!(acc >= 0.99, "seed {seed}: accuracy {acc}");
        // aeon's sizes: 4 dilations of 1,024 Hydra features; 8 · 84 · 74 MultiRocket features.
        assert_eq!(model.hydra().n_features(), 4_096);
        assert_eq!(model.multirocket().n_features(), 49_728);
        for row in model.predict_proba(&test).chunks(4) {
            assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }
}

fn defaults() -> proprio_models::MultiRocketHydraValidParams {
    MultiRocketHydra::params().check().unwrap()
}

fn small() -> proprio_models::MultiRocketHydraValidParams {
    MultiRocketHydra::params()
        .n_kernels(840)
        .hydra_groups(16)
        .check()
        .unwrap()
}

#[test]
fn model_files_give_bit_identical_probabilities() {
    let train = waves(3, 6, 30, 3, 1);
    let test = waves(3, 2, 30, 3, 2);
    let data = TrainingSet {
        windows: &train,
        n_classes: 4,
        class_weight: None,
        seed: 3,
    };
    let trainer = small();
    assert_eq!(trainer.kind(), "multirocket-hydra");
    assert!(trainer.needs_time_steps().is_some());
    let model = trainer.fit(&data).unwrap();
    assert_eq!(model.kind(), "multirocket-hydra");
    assert_eq!(model.input_shape(), (30, 3));
    let p = model.predict_proba(&test);
    assert!(model.score(&test) > 0.9, "accuracy {}", model.score(&test));
    // Class 3 never occurs in training: probability 0.
    assert!(p.chunks(4).all(|r| r[3] == 0.0));
    let bytes = model.to_bytes();
    let back = decode("multirocket-hydra", &bytes).unwrap().unwrap();
    let q = back.predict_proba(&test);
    assert_eq!(
        p.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        q.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(back.to_bytes(), bytes);
    // One window at a time (the streaming recognizer's call) gives the same numbers.
    for i in [0, 5] {
        let one = test.select(&[i]);
        let r = model.predict_proba(&one);
        assert_eq!(&r[..], &p[i * 4..(i + 1) * 4]);
    }
    // Same seed, same model, on any number of threads; another seed, other draws.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let again = one.install(|| trainer.fit(&data).unwrap());
    assert_eq!(again.to_bytes(), bytes);
    let other = trainer.fit(&TrainingSet { seed: 4, ..data }).unwrap();
    assert_ne!(other.to_bytes(), bytes);
    // Corrupt files are refused, not misread.
    for bad in [&bytes[..bytes.len() / 2], &bytes[..0], &[7u8; 16][..]] {
        assert!(matches!(
            MultiRocketHydra::from_bytes(bad),
            Err(ModelError::Corrupt(_))
        ));
    }
    let mut trailing = bytes.clone();
    trailing.push(0);
    assert!(MultiRocketHydra::from_bytes(&trailing).is_err());
}

fn fit_error(windows: &Windows, n_classes: usize) -> String {
    let data = TrainingSet {
        windows,
        n_classes,
        class_weight: None,
        seed: 0,
    };
    small().fit(&data).err().expect("an error").to_string()
}

#[test]
fn bad_training_data_is_an_error_saying_what_to_fix() {
    // Too short for the differences' kernels.
    let short = waves(2, 3, 9, 1, 0);
    let e = fit_error(&short, 2);
    assert!(
        e.contains("at least 10 time steps") && e.contains("--window"),
        "{e}"
    );
    // NaN and infinity.
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut w = waves(2, 3, 12, 2, 0);
        w.data[12 * 2 + 5] = bad;
        let e = fit_error(&w, 2);
        assert!(
            e.contains("NaN or infinite") && e.contains("window 1"),
            "{e}"
        );
    }
    // One class.
    let mut one = waves(2, 3, 12, 1, 0);
    one.labels.iter_mut().for_each(|l| *l = 1);
    let e = fit_error(&one, 2);
    assert!(
        e.contains("at least two classes") && e.contains("MultiRocket-Hydra"),
        "{e}"
    );
    assert!(fit_error(&Windows::new(12, 1), 2).contains("no training windows"));
    // Bad hyper-parameters name themselves.
    let msg = |p: proprio_models::MultiRocketHydraParams| p.check().unwrap_err().to_string();
    assert!(msg(MultiRocketHydra::params().n_kernels(83)).contains("n_kernels"));
    assert!(msg(MultiRocketHydra::params().max_dilations(0)).contains("max_dilations"));
    assert!(msg(MultiRocketHydra::params().hydra_kernels(0)).contains("hydra_kernels"));
    assert!(msg(MultiRocketHydra::params().hydra_groups(0)).contains("hydra_groups"));
    assert!(msg(MultiRocketHydra::params().hydra_max_channels(1)).contains("hydra_max_channels"));
    assert!(msg(MultiRocketHydra::params().alphas(vec![])).contains("alphas"));
    // The transform alone refuses short windows too.
    assert!(MultiRocketTransform::fit(&short, 168, 32, 0).is_err());
}

#[test]
fn non_finite_windows_at_prediction_still_give_distributions() {
    let train = waves(2, 4, 16, 2, 5);
    let data = TrainingSet {
        windows: &train,
        n_classes: 2,
        class_weight: None,
        seed: 0,
    };
    let model = small().fit(&data).unwrap();
    let mut test = waves(2, 1, 16, 2, 6);
    test.data[3] = f32::NAN;
    test.data[40] = f32::INFINITY;
    test.data[70] = f32::NEG_INFINITY;
    for row in model.predict_proba(&test).chunks(2) {
        assert!(row.iter().all(|p| p.is_finite()), "{row:?}");
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}
