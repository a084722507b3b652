//! MiniRocket as a classifier of the project: UEA BasicMotions (the published 1.0 on the
//! default split; aeon's `MiniRocketClassifier` gives 1.0 for seeds 0-4 too), model files that
//! give bit-identical probabilities, and clear errors on unusable training data.

use proprio_data::Windows;
use proprio_models::{decode, Classifier, MiniRocket, ModelError, Trainer, TrainingSet};

mod series;
use series::{basic_motions, read, waves};

fn fit(windows: &Windows, n_classes: usize, seed: u64) -> MiniRocket {
    let data = TrainingSet {
        windows,
        n_classes,
        class_weight: None,
        seed,
    };
    MiniRocket::params()
        .check()
        .unwrap()
        .fit_minirocket(&data)
        .unwrap()
}

#[test]
fn basic_motions_test_accuracy_is_the_published_one() {
    let mut classes = Vec::new();
    let train = read(&basic_motions().join("BasicMotions_TRAIN.ts"), &mut classes);
    let test = read(&basic_motions().join("BasicMotions_TEST.ts"), &mut classes);
    assert_eq!(
        (train.w, train.c, train.len(), test.len()),
        (100, 6, 40, 40)
    );
    for seed in [0, 1] {
        let t = std::time::Instant::now();
        let model = fit(&train, classes.len(), seed);
        let acc = model.score(&test);
        println!(
            "BasicMotions, seed {seed}: test accuracy {acc:.3}, alpha {:.3}, beta {:.2}, {} features, {:.2?}",
            model.alpha(),
            model.inverse_temperature(),
            model.transform().n_features(),
            t.elapsed()
        );
        assert!((acc - 1.0).abs() <= 0.01, "seed {seed}: accuracy {acc}");
        assert_eq!(model.transform().n_features(), 9_996);
        for row in model.predict_proba(&test).chunks(4) {
            assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }
}

#[test]
fn model_files_give_bit_identical_probabilities() {
    let train = waves(3, 6, 24, 2, 1);
    let test = waves(3, 2, 24, 2, 2);
    let data = TrainingSet {
        windows: &train,
        n_classes: 4,
        class_weight: None,
        seed: 3,
    };
    let trainer = MiniRocket::params().n_features(1_000).check().unwrap();
    assert_eq!(trainer.kind(), "minirocket");
    assert!(trainer.needs_time_steps().is_some());
    let model = trainer.fit(&data).unwrap();
    assert_eq!(model.kind(), "minirocket");
    assert_eq!(model.input_shape(), (24, 2));
    let p = model.predict_proba(&test);
    assert!(model.score(&test) > 0.9, "accuracy {}", model.score(&test));
    // Class 3 never occurs in training: probability 0.
    assert!(p.chunks(4).all(|r| r[3] == 0.0));
    let bytes = model.to_bytes();
    let back = decode("minirocket", &bytes).unwrap().unwrap();
    let q = back.predict_proba(&test);
    assert_eq!(
        p.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        q.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(back.to_bytes(), bytes);
    // Same seed, same model, on any number of threads.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let again = one.install(|| trainer.fit(&data).unwrap());
    assert_eq!(again.to_bytes(), bytes);
    // Corrupt files are refused, not misread.
    for bad in [&bytes[..bytes.len() / 2], &bytes[..0], &[7u8; 16][..]] {
        assert!(matches!(
            MiniRocket::from_bytes(bad),
            Err(ModelError::Corrupt(_))
        ));
    }
    let mut trailing = bytes.clone();
    trailing.push(0);
    assert!(MiniRocket::from_bytes(&trailing).is_err());
}

fn fit_error(windows: &Windows, n_classes: usize) -> String {
    let data = TrainingSet {
        windows,
        n_classes,
        class_weight: None,
        seed: 0,
    };
    MiniRocket::params()
        .n_features(168)
        .check()
        .unwrap()
        .fit(&data)
        .err()
        .expect("an error")
        .to_string()
}

#[test]
fn bad_training_data_is_an_error_saying_what_to_fix() {
    // Shorter than the kernel span.
    let short = waves(2, 3, 8, 1, 0);
    let e = fit_error(&short, 2);
    assert!(
        e.contains("at least 9 time steps") && e.contains("--window"),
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
        e.contains("at least two classes") && e.contains("class 1"),
        "{e}"
    );
    // No windows.
    assert!(fit_error(&Windows::new(12, 1), 2).contains("no training windows"));
    // Bad hyper-parameters name themselves.
    let msg = |p: proprio_models::MiniRocketParams| p.check().unwrap_err().to_string();
    assert!(msg(MiniRocket::params().n_features(83)).contains("n_features"));
    assert!(msg(MiniRocket::params().max_dilations(0)).contains("max_dilations"));
    assert!(msg(MiniRocket::params().alphas(vec![1.0, -1.0])).contains("alphas"));
    assert!(msg(MiniRocket::params().alphas(vec![])).contains("alphas"));
}

#[test]
fn non_finite_windows_at_prediction_still_give_distributions() {
    let train = waves(2, 4, 16, 1, 5);
    let model = fit(&train, 2, 0);
    let mut test = waves(2, 1, 16, 1, 6);
    test.data[3] = f32::NAN;
    test.data[20] = f32::INFINITY;
    for row in model.predict_proba(&test).chunks(2) {
        assert!(row.iter().all(|p| p.is_finite()));
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn class_weights_weigh_the_ridge() {
    let train = waves(2, 6, 16, 1, 7);
    let fit_with = |cw: Option<&[f64]>| {
        let data = TrainingSet {
            windows: &train,
            n_classes: 2,
            class_weight: cw,
            seed: 0,
        };
        MiniRocket::params()
            .n_features(336)
            .check()
            .unwrap()
            .fit_minirocket(&data)
            .unwrap()
    };
    let plain = fit_with(None);
    let weighted = fit_with(Some(&[1.0, 3.0]));
    assert_ne!(plain.to_bytes(), weighted.to_bytes());
    // A zero weight leaves that class out; the other alone is an error.
    let data = TrainingSet {
        windows: &train,
        n_classes: 2,
        class_weight: Some(&[0.0, 1.0]),
        seed: 0,
    };
    let e = MiniRocket::params()
        .check()
        .unwrap()
        .fit(&data)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("at least two classes"), "{e}");
}
