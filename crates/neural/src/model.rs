//! The fitted classifier: architecture + weights, inference on the CPU backend (or, moved
//! with [`NeuralClassifier::on_device`], on another).

use burn::tensor::{Device, Tensor};
use proprio_data::Windows;
use proprio_models::{assert_input_shape, Classifier, ModelError};
use serde::{Deserialize, Serialize};

use crate::nets::{AnyNet, Arch};
use crate::params::Network;
use crate::train::{batch_tensor, TrainReport};

/// Windows per inference batch.
const PREDICT_BATCH: usize = 256;
/// 2: TCN kernels stored `[k·in, out]` (version 1: `[out, in, k]`).
const BUNDLE_VERSION: u32 = 2;

#[derive(Serialize, Deserialize)]
struct Bundle {
    version: u32,
    arch: Arch,
    best_epoch: usize,
    epochs_run: usize,
    weights: Vec<Vec<f32>>,
}

/// A fitted FC-NN, LSTM or TCN.
///
/// Holds the architecture and the weights (`f32`, as trained) and an inference copy of the
/// network on burn's CPU backend; the network's tensors are immutable and shared, so
/// `predict_proba` runs concurrently from several threads without a lock.
#[derive(Debug)]
pub struct NeuralClassifier {
    arch: Arch,
    weights: Vec<Vec<f32>>,
    report: TrainReport,
    epochs_run: usize,
    net: AnyNet,
    dev: Device,
}

impl NeuralClassifier {
    pub(crate) fn new(
        arch: Arch,
        weights: Vec<Vec<f32>>,
        report: TrainReport,
        epochs_run: usize,
    ) -> Result<Self, ModelError> {
        let dev = Device::flex();
        let net = AnyNet::load(&arch, &weights, &dev).map_err(ModelError::Corrupt)?;
        Ok(NeuralClassifier {
            arch,
            weights,
            report,
            epochs_run,
            net,
            dev,
        })
    }

    pub fn network(&self) -> Network {
        self.arch.network
    }

    /// The same classifier with its inference copy of the network on `device` (the weights,
    /// kept on the host, are unchanged, and so are `to_bytes`); `Device::Cpu` is where
    /// fitting and decoding put it. Inference then runs through the same code on that
    /// device: with the `vulkan` or `wgpu` feature, `on_device(Device::Vulkan(0))` predicts on the GPU.
    /// Fails as training there would (feature off, no such device).
    pub fn on_device(self, device: crate::Device) -> Result<Self, ModelError> {
        let dev = device.burn()?;
        let net = AnyNet::load(&self.arch, &self.weights, &dev).map_err(ModelError::Corrupt)?;
        Ok(NeuralClassifier { net, dev, ..self })
    }

    /// Per-epoch figures of the fit (empty for a model loaded from bytes).
    pub fn report(&self) -> &TrainReport {
        &self.report
    }

    /// Epoch whose weights were kept, and the number of epochs run.
    pub fn best_epoch(&self) -> (usize, usize) {
        (self.report.best_epoch, self.epochs_run)
    }

    /// Number of trainable parameters.
    pub fn n_params(&self) -> usize {
        self.weights.iter().map(Vec::len).sum()
    }

    /// Raw logits `[n, m]` of the windows (row-major).
    ///
    /// Panics if the windows are not of the fitted shape ([`assert_input_shape`]); check them
    /// first with [`Classifier::check_input`].
    pub fn logits(&self, windows: &Windows) -> Vec<f32> {
        assert_input_shape(self.kind(), self.input_shape(), windows);
        let idx: Vec<usize> = (0..windows.len()).collect();
        let mut out = Vec::with_capacity(windows.len() * self.arch.n_classes);
        for chunk in idx.chunks(PREDICT_BATCH) {
            let x = batch_tensor(windows, chunk, &self.dev);
            let logits = self.net.forward(x);
            out.extend(
                logits
                    .into_data()
                    .try_into_vec::<f32>()
                    .expect("f32 logits"),
            );
        }
        out
    }

    /// Features of every time step of the TCN's last block, `[n, filters, w]` (row-major);
    /// `None` for other networks. Panics as [`NeuralClassifier::logits`] does.
    pub fn tcn_features(&self, windows: &Windows) -> Option<Vec<f32>> {
        let AnyNet::Tcn(tcn) = &self.net else {
            return None;
        };
        assert_input_shape(self.kind(), self.input_shape(), windows);
        let idx: Vec<usize> = (0..windows.len()).collect();
        let x: Tensor<3> = batch_tensor(windows, &idx, &self.dev);
        Some(
            tcn.features(x, None)
                .into_data()
                .try_into_vec::<f32>()
                .expect("f32"),
        )
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        let b: Bundle =
            postcard::from_bytes(bytes).map_err(|e| ModelError::Corrupt(format!("neural: {e}")))?;
        if b.version != BUNDLE_VERSION {
            return Err(ModelError::Corrupt(format!(
                "neural bundle version {} (this build reads {BUNDLE_VERSION}): retrain the model with this build",
                b.version
            )));
        }
        let report = TrainReport {
            best_epoch: b.best_epoch,
            ..Default::default()
        };
        NeuralClassifier::new(b.arch, b.weights, report, b.epochs_run)
    }
}

impl Classifier for NeuralClassifier {
    fn kind(&self) -> &'static str {
        self.arch.network.kind()
    }

    fn n_classes(&self) -> usize {
        self.arch.n_classes
    }

    fn input_shape(&self) -> (usize, usize) {
        (self.arch.w, self.arch.c)
    }

    fn predict_proba(&self, windows: &Windows) -> Vec<f64> {
        let m = self.arch.n_classes;
        let logits = self.logits(windows);
        let mut out = Vec::with_capacity(logits.len());
        for row in logits.chunks(m) {
            let max = row.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b as f64));
            let e: Vec<f64> = row.iter().map(|&x| (x as f64 - max).exp()).collect();
            let s: f64 = e.iter().sum();
            out.extend(e.iter().map(|v| v / s));
        }
        out
    }

    fn to_bytes(&self) -> Vec<u8> {
        postcard::to_stdvec(&Bundle {
            version: BUNDLE_VERSION,
            arch: self.arch.clone(),
            best_epoch: self.report.best_epoch,
            epochs_run: self.epochs_run,
            weights: self.weights.clone(),
        })
        .expect("serialize neural bundle")
    }
}
