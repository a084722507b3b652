//! The Vulkan backend (feature `vulkan`): small networks on the first Vulkan device (Mesa's
//! lavapipe where there is no GPU) give the flex backend's probabilities for the same weights,
//! within [`TOL`], and training there decreases the loss; bundles move between the devices.
//!
//! `cargo test -p proprio-neural --features wgpu --test vulkan` (or `--features vulkan`; CI
//! runs the first on lavapipe). Without a Vulkan device the tests fail when `CI` is set and
//! are skipped, with a note, otherwise.
#![cfg(any(feature = "vulkan", feature = "wgpu"))]

use proprio_models::{Classifier, TrainingSet};
use proprio_neural::{Device, Network, NeuralClassifier, NeuralParams};

mod common;
use common::{fit, task, M};
/// Largest difference allowed between a probability on Vulkan and on flex, same weights.
/// Both compute in f32 (softmax in f64 from the f32 logits), with other summation orders.
const TOL: f64 = 1e-4;

/// Whether a Vulkan device is there; panics without one when `CI` is set.
fn vulkan_present() -> bool {
    let found = Device::vulkan_devices();
    if !found.is_empty() {
        return true;
    }
    let hint = "no Vulkan device found (install `libvulkan1` and a driver: the GPU vendor's, \
                or Mesa's lavapipe, Debian `mesa-vulkan-drivers`)";
    if std::env::var_os("CI").is_some() {
        panic!("{hint}; CI is set, so the Vulkan tests must run");
    }
    eprintln!("note: {hint}; skipping this Vulkan test (set CI to make this a failure)");
    false
}

fn small(network: Network, epochs: usize) -> NeuralParams {
    let p = NeuralParams::new(network)
        .progress(false)
        .batch_size(16)
        .epochs(epochs);
    match network {
        Network::Fcnn => p.layers(vec![32, 16]),
        Network::Lstm => p.layers(vec![16, 8]).learning_rate(1e-2, 1e-5),
        Network::Tcn => p
            .layers(vec![16, 16])
            .dilations(vec![1, 4])
            .learning_rate(3e-3, 1e-6),
    }
}

/// Weights trained on flex, loaded on both devices: the same probabilities within `TOL`.
#[test]
fn vulkan_predicts_as_flex_for_the_same_weights() {
    if !vulkan_present() {
        return;
    }
    let train = task(20, 1);
    let test = task(10, 2);
    for (network, epochs) in [(Network::Fcnn, 20), (Network::Lstm, 8), (Network::Tcn, 8)] {
        let cpu = fit(small(network, epochs), &train, 3);
        let p_cpu = cpu.predict_proba(&test);
        // Not a trivial comparison: the fitted network is far from uniform.
        let spread = p_cpu
            .iter()
            .map(|p| (p - 1.0 / M as f64).abs())
            .fold(0.0, f64::max);
        assert!(
            spread > 0.2,
            "{network}: probabilities near uniform ({spread})"
        );
        let t0 = std::time::Instant::now();
        let gpu = NeuralClassifier::from_bytes(&cpu.to_bytes())
            .unwrap()
            .on_device(Device::Vulkan(0))
            .unwrap();
        let p_gpu = gpu.predict_proba(&test);
        assert_eq!(p_gpu.len(), p_cpu.len());
        let diff = p_cpu
            .iter()
            .zip(&p_gpu)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let logit_diff = cpu
            .logits(&test)
            .iter()
            .zip(&gpu.logits(&test))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        eprintln!(
            "{network}: max |p_vulkan - p_flex| = {diff:.3e}, max logit difference \
             {logit_diff:.3e} ({} windows, Vulkan inference {:.1?})",
            test.len(),
            t0.elapsed()
        );
        assert!(
            diff <= TOL,
            "{network}: probabilities differ by {diff} > {TOL}"
        );
        for row in p_gpu.chunks(M) {
            assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        }
        // Back on the CPU it is the flex classifier again, bit for bit.
        let back = gpu.on_device(Device::Cpu).unwrap();
        assert_eq!(back.predict_proba(&test), p_cpu);
    }
}

/// Training on Vulkan decreases the loss and gives a model that flex loads and that classifies:
/// the FC-NN (about 30 s on lavapipe, so CI runs it).
#[test]
fn training_on_vulkan_decreases_the_loss() {
    if !vulkan_present() {
        return;
    }
    trains_on_vulkan(Network::Fcnn, 15);
}

/// The same for the sequence networks, which lavapipe, a CPU driver dispatching every small
/// kernel, takes 16 (LSTM) and 9 (TCN) minutes to train (17 Dec 2026): run on a GPU with
/// `-- --ignored`.
#[test]
#[ignore = "16 + 9 minutes on lavapipe; run on a GPU with --ignored"]
fn sequence_networks_train_on_vulkan() {
    if !vulkan_present() {
        return;
    }
    trains_on_vulkan(Network::Lstm, 6);
    trains_on_vulkan(Network::Tcn, 6);
}

fn trains_on_vulkan(network: Network, epochs: usize) {
    let train = task(20, 1);
    let test = task(10, 2);
    let t0 = std::time::Instant::now();
    let model = fit(
        small(network, epochs)
            .patience(epochs)
            .device(Device::Vulkan(0)),
        &train,
        3,
    );
    let h = &model.report().history;
    assert_eq!(h.len(), epochs, "{network}: stopped early");
    let (first, last) = (h[0].train_loss, h[h.len() - 1].train_loss);
    assert!(
        first.is_finite() && last.is_finite(),
        "{network}: {first}, {last}"
    );
    // A bundle trained on Vulkan decodes on flex (its weights came back to the host).
    let bytes = model.to_bytes();
    let on_cpu = proprio_neural::decode(network.kind(), &bytes)
        .unwrap()
        .unwrap();
    let acc = on_cpu.score(&test);
    eprintln!(
        "{network} on Vulkan: train loss {first:.4} -> {last:.4} in {epochs} epochs, \
         test accuracy {acc:.3} on flex ({:.1?})",
        t0.elapsed()
    );
    // 0.9: the TCN's six epochs take its loss from 1.2148 to 1.0019 (0.82), on lavapipe
    // and on flex alike (17 Dec 2026); the FC-NN and the LSTM fall below 0.6
    assert!(
        last < 0.9 * first,
        "{network}: training loss {first} -> {last}, no clear decrease"
    );
    assert!(acc > 0.5, "{network}: test accuracy {acc} (chance 1/3)");
    assert_eq!(on_cpu.predict_proba(&test), model.predict_proba(&test));
}

/// A Vulkan index past the adapters found is refused with the count, not a panic.
#[test]
fn missing_vulkan_device_is_refused() {
    let n = Device::vulkan_devices().len();
    let train = task(4, 1);
    let data = TrainingSet {
        windows: &train,
        n_classes: M,
        class_weight: None,
        seed: 0,
    };
    let err = small(Network::Fcnn, 1)
        .device(Device::Vulkan(n))
        .check()
        .unwrap()
        .fit_neural(&data)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(&format!("vulkan:{n}")) && err.contains(&format!("{n} Vulkan device")),
        "{err}"
    );
}
