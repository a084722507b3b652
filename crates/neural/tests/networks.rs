//! Each network learns a small synthetic sequence task; bundles round-trip bit-identically;
//! fits are reproducible; the TCN is causal; hyper-parameters are checked.

use std::str::FromStr;

use proprio_data::Windows;
use proprio_models::{Classifier, ModelError, Trainer, TrainingSet};
use proprio_neural::{decode, Augment, Device, Network, NeuralParams, WeightInit};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;
use common::{fit, task, C, M, W};

fn small(network: Network) -> NeuralParams {
    let p = NeuralParams::new(network).progress(false).batch_size(16);
    match network {
        Network::Fcnn => p.layers(vec![32, 16]).epochs(60),
        Network::Lstm => p.layers(vec![24, 16]).epochs(60).learning_rate(1e-2, 1e-5),
        Network::Tcn => p
            .layers(vec![16, 16])
            .dilations(vec![1, 4])
            .epochs(40)
            .learning_rate(3e-3, 1e-6),
    }
}

fn learns(network: Network) {
    let train = task(40, 1);
    let test = task(20, 2);
    let t0 = std::time::Instant::now();
    let model = fit(small(network), &train, 3);
    let acc = model.score(&test);
    eprintln!(
        "{network}: test accuracy {acc:.3} after {:?} epochs in {:.1?}",
        model.best_epoch(),
        t0.elapsed()
    );
    assert!(acc > 0.9, "{network} reached only {acc}");
    let p = model.predict_proba(&test);
    assert_eq!(p.len(), test.len() * M);
    for row in p.chunks(M) {
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn fcnn_learns_the_synthetic_task() {
    learns(Network::Fcnn);
}

#[test]
fn lstm_learns_the_synthetic_task() {
    learns(Network::Lstm);
}

#[test]
fn tcn_learns_the_synthetic_task() {
    learns(Network::Tcn);
}

#[test]
fn bundles_round_trip_bit_identical_and_fits_are_reproducible() {
    let train = task(8, 4);
    let test = task(5, 5);
    for network in Network::ALL {
        let p = small(network).epochs(3);
        let a = fit(p.clone(), &train, 11);
        let bytes = a.to_bytes();
        let b = decode(network.kind(), &bytes).expect("known kind").unwrap();
        assert_eq!(b.kind(), network.kind());
        assert_eq!(b.input_shape(), (W, C));
        assert_eq!(b.n_classes(), M);
        let pa = a.predict_proba(&test);
        let pb = b.predict_proba(&test);
        assert!(
            pa.iter().zip(&pb).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{network}: probabilities differ after load"
        );
        // Same seed and data: the same model.
        let again = fit(p.clone(), &train, 11);
        assert_eq!(again.to_bytes(), bytes, "{network}: refit differs");
        // Another seed: another model.
        let other = fit(p, &train, 12);
        assert_ne!(other.to_bytes(), bytes);
        // Wrong kind or corrupt bytes.
        let wrong = Network::ALL.into_iter().find(|n| *n != network).unwrap();
        assert!(matches!(
            decode(wrong.kind(), &bytes),
            Some(Err(ModelError::Corrupt(_)))
        ));
        assert!(matches!(
            decode(network.kind(), &bytes[..bytes.len() / 2]),
            Some(Err(_))
        ));
    }
    assert!(decode("rf", &[]).is_none());
}

#[test]
fn predictions_from_several_threads_agree() {
    let train = task(6, 6);
    let test = task(30, 7);
    let model = fit(small(Network::Tcn).epochs(2), &train, 1);
    let reference = model.predict_proba(&test);
    let model: &dyn Classifier = &model;
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..4)
            .map(|_| s.spawn(|| model.predict_proba(&test)))
            .collect();
        for h in handles {
            assert_eq!(h.join().unwrap(), reference);
        }
    });
    // Any number of windows, including more than one inference batch.
    let mut many = Windows::new(W, C);
    for _ in 0..3 {
        many.append(&task(100, 8));
    }
    assert_eq!(model.predict_proba(&many).len(), many.len() * M);
    assert!(model.predict_proba(&Windows::new(W, C)).is_empty());
}

#[test]
fn tcn_is_causal() {
    let train = task(6, 9);
    let model = fit(small(Network::Tcn).epochs(2), &train, 2);
    let x = task(2, 10);
    let base = model.tcn_features(&x).unwrap();
    let filters = base.len() / (x.len() * W);
    for t in [0, 5, 11, W - 2] {
        let mut y = x.clone();
        for i in 0..y.len() {
            for s in t + 1..W {
                for c in 0..C {
                    y.data[i * W * C + s * C + c] += 3.0;
                }
            }
        }
        let pert = model.tcn_features(&y).unwrap();
        for i in 0..x.len() {
            for f in 0..filters {
                for s in 0..W {
                    let k = (i * filters + f) * W + s;
                    if s <= t {
                        assert_eq!(
                            base[k].to_bits(),
                            pert[k].to_bits(),
                            "step {s} saw step > {t}"
                        );
                    }
                }
            }
        }
        // And the perturbation is visible after t.
        let after = (0..x.len() * filters).any(|r| base[r * W + W - 1] != pert[r * W + W - 1]);
        assert!(after);
    }
    assert!(fit(small(Network::Fcnn).epochs(1), &train, 2)
        .tcn_features(&x)
        .is_none());
}

#[test]
fn class_weights_and_log_are_used() {
    let train = task(10, 12);
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("fit.csv");
    let cw = [1.0, 2.0, 0.5];
    let data = TrainingSet {
        windows: &train,
        n_classes: M,
        class_weight: Some(&cw),
        seed: 5,
    };
    let p = small(Network::Fcnn)
        .epochs(4)
        .min_val_episodes(1)
        .log(Some(log.clone()))
        .check()
        .unwrap();
    let weighted = p.fit_neural(&data).unwrap();
    let plain = p
        .fit_neural(&TrainingSet {
            class_weight: None,
            ..data
        })
        .unwrap();
    assert_ne!(weighted.to_bytes(), plain.to_bytes());
    let text = std::fs::read_to_string(&log).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "epoch,train_loss,train_acc,val_loss,val_acc,lr,seconds"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), plain.report().history.len());
    assert!(rows[0].starts_with("1,"));
    assert_eq!(rows[0].split(',').count(), 7);
    // Validation holds whole episodes.
    let r = plain.report();
    assert_eq!(r.train_windows + r.val_windows, train.len());
    assert!(r.val_windows > 0);
}

/// 20 % of 10 episodes per class is 2 validation episodes, fewer than the default minimum of
/// 5: everything trains and the training loss is monitored. 25 per class give 5: a split.
#[test]
fn small_data_sets_train_without_validation() {
    let fit_small = |n_per_class: usize| {
        let train = task(n_per_class, 13);
        let data = TrainingSet {
            windows: &train,
            n_classes: M,
            class_weight: None,
            seed: 2,
        };
        let p = small(Network::Fcnn).epochs(2).check().unwrap();
        let r = p.fit_neural(&data).unwrap().report().clone();
        (train.len(), r)
    };
    let (n, r) = fit_small(10);
    assert_eq!((r.train_windows, r.val_windows), (n, 0));
    assert!(r.history.iter().all(|e| e.val_loss.is_nan()));
    let (n, r) = fit_small(25);
    assert_eq!((r.train_windows, r.val_windows), (n - 3 * 5, 3 * 5));
}

#[test]
fn defaults_are_the_papers() {
    let f = NeuralParams::new(Network::Fcnn);
    assert_eq!(
        (f.layers.clone(), f.dropout, f.l1, f.lr_start, f.lr_end),
        (vec![128, 64], 0.1, 1e-4, 1e-3, 1e-6)
    );
    let l = NeuralParams::new(Network::Lstm);
    assert_eq!(
        (l.layers.clone(), l.dropout, l.l1, l.lr_start, l.lr_end),
        (vec![128, 64, 32], 0.05, 1e-2, 1e-3, 1e-6)
    );
    let t = NeuralParams::new(Network::Tcn);
    assert_eq!(
        (
            t.layers.clone(),
            t.dilations.clone(),
            t.kernel_size,
            t.dropout,
            t.l1,
            t.lr_start,
            t.lr_end
        ),
        (vec![256, 256, 128], vec![1, 2, 4], 3, 0.1, 1e-3, 1e-4, 1e-6)
    );
    assert_eq!(f.augment, Augment::Delay);
    assert_eq!(l.augment, Augment::None);
    assert_eq!(t.augment, Augment::Delay);
    for n in Network::ALL {
        assert_eq!(NeuralParams::new(n).hidden_init, WeightInit::GlorotUniform);
        assert_eq!(
            (
                NeuralParams::new(n).val_fraction,
                NeuralParams::new(n).min_val_episodes
            ),
            (0.2, 5)
        );
        assert!(NeuralParams::new(n).check().is_ok());
        assert_eq!(Network::from_str(n.kind()).unwrap(), n);
        assert_eq!(NeuralParams::new(n).check().unwrap().kind(), n.kind());
    }
}

#[test]
fn bad_parameters_are_named() {
    let named = |p: NeuralParams, name: &str| match p.check() {
        Err(ModelError::InvalidParams(m)) => assert!(m.starts_with(name), "{m}"),
        other => panic!("expected an error naming {name}, got {other:?}"),
    };
    let t = || NeuralParams::new(Network::Tcn);
    named(t().epochs(0), "epochs");
    named(t().batch_size(0), "batch_size");
    named(t().patience(0), "patience");
    named(t().learning_rate(0.0, 1e-6), "learning_rate");
    named(t().learning_rate(1e-4, 1e-3), "learning_rate");
    named(t().dropout(1.0), "dropout");
    named(t().l1(-1.0), "l1");
    named(t().val_fraction(0.9), "val_fraction");
    named(t().layers(vec![]), "layers");
    named(t().dilations(vec![1, 2]), "dilations");
    named(t().kernel_size(0), "kernel_size");
    assert!(Network::from_str("cnn").is_err());
    assert_eq!(
        WeightInit::from_str("he_normal").unwrap(),
        WeightInit::HeNormal
    );
    assert_eq!(
        WeightInit::from_str("Glorot-Uniform").unwrap(),
        WeightInit::GlorotUniform
    );
    assert!(WeightInit::from_str("orthogonal").is_err());
    assert_eq!(Augment::from_str("delay").unwrap(), Augment::Delay);
    assert_eq!(Augment::from_str("None").unwrap(), Augment::None);
    let e = Augment::from_str("mixup").unwrap_err().to_string();
    assert!(e.contains("mixup") && e.contains("delay"), "{e}");
    assert_eq!(Network::from_str("TCN").unwrap(), Network::Tcn);
    assert_eq!(Device::from_str("cpu").unwrap(), Device::Cpu);
    assert!(Device::from_str("gpu").is_err());
    assert_eq!(Device::Vulkan(2).to_string(), "vulkan:2");
    assert!(Device::from_str("vulkan:x").is_err());
    // CUDA was dropped (README, "Backends"): refused, pointing to Vulkan.
    let e = Device::from_str("cuda:0").unwrap_err().to_string();
    assert!(e.contains("CUDA") && e.contains("vulkan"), "{e}");
    if Device::VULKAN_AVAILABLE {
        assert_eq!(Device::from_str("vulkan:1").unwrap(), Device::Vulkan(1));
        assert_eq!(Device::from_str(" Vulkan ").unwrap(), Device::Vulkan(0));
    } else {
        let e = Device::from_str("vulkan").unwrap_err().to_string();
        assert!(
            e.contains("`vulkan`") && e.contains("`wgpu`") && e.contains("feature"),
            "{e}"
        );
        named(t().device(Device::Vulkan(0)), "device");
    }
}

#[test]
fn bad_data_is_refused() {
    let p = small(Network::Fcnn).check().unwrap();
    let empty = Windows::new(W, C);
    let data = TrainingSet {
        windows: &empty,
        n_classes: M,
        class_weight: None,
        seed: 0,
    };
    assert!(matches!(p.fit(&data), Err(ModelError::Data(_))));
}

/// Where the LSTM's single-window latency goes: the same 3 × 100 recurrent steps with tiny
/// layers cost almost as much as the paper's widths, i.e. per-operation dispatch dominates.
/// `cargo test -p proprio-neural --test networks -- --ignored --nocapture lstm_latency`
#[test]
#[ignore = "timing probe"]
fn lstm_latency_breakdown() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut train = Windows::new(100, 4);
    for i in 0..8 {
        let v: Vec<f32> = (0..400).map(|_| rng.random::<f32>()).collect();
        train.push(&v, i % 2, i, 0);
    }
    let one = train.select(&[0]);
    for layers in [vec![128, 64, 32], vec![2, 2, 2], vec![2]] {
        let data = TrainingSet {
            windows: &train,
            n_classes: 2,
            class_weight: None,
            seed: 0,
        };
        let model = NeuralParams::new(Network::Lstm)
            .layers(layers.clone())
            .epochs(1)
            .progress(false)
            .check()
            .unwrap()
            .fit_neural(&data)
            .unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let ms = pool.install(|| {
            for _ in 0..5 {
                model.predict_proba(&one);
            }
            let t0 = std::time::Instant::now();
            for _ in 0..50 {
                model.predict_proba(&one);
            }
            t0.elapsed().as_secs_f64() * 1e3 / 50.0
        });
        eprintln!("LSTM {layers:?}: {ms:.3} ms per window (batch 1, 1 thread)");
    }
}

#[test]
fn concurrent_fits_are_reproducible() {
    let train = task(6, 13);
    let p = small(Network::Lstm).epochs(2);
    let reference = fit(p.clone(), &train, 21).to_bytes();
    std::thread::scope(|s| {
        let hs: Vec<_> = (0..3)
            .map(|_| s.spawn(|| fit(p.clone(), &train, 21).to_bytes()))
            .collect();
        for h in hs {
            assert_eq!(h.join().unwrap(), reference);
        }
    });
}

/// `try_predict_proba` refuses what `predict_proba` would panic on (another shape, an
/// inconsistent batch) and NaN or infinite values, for every network; it predicts the rest.
#[test]
fn try_predict_proba_refuses_bad_windows_of_every_network() {
    let train = task(4, 21);
    for network in [Network::Fcnn, Network::Lstm, Network::Tcn] {
        let model = fit(small(network).epochs(1), &train, 3);
        let kind = network.kind();
        let err = |w: &Windows| match model.try_predict_proba(w) {
            Err(ModelError::Input(m)) => m,
            other => panic!("{kind}: expected an input error, got {other:?}"),
        };
        let m = err(&Windows::new(W + 1, C));
        assert!(
            m.contains(&format!("{} × {C}", W + 1)) && m.contains(kind),
            "{m}"
        );
        assert!(err(&Windows::new(W, C + 1)).contains(&format!("fitted on {W} × {C}")));
        let mut short = train.clone();
        short.data.pop();
        assert!(err(&short).contains("values, expected"));
        let mut nan = train.clone();
        nan.data[W * C + 3] = f32::NAN;
        assert!(err(&nan).contains("window 1"), "{kind}");
        assert_eq!(
            model.try_predict_proba(&train).unwrap(),
            model.predict_proba(&train)
        );
        assert!(model
            .try_predict_proba(&Windows::new(W, C))
            .unwrap()
            .is_empty());
    }
}
