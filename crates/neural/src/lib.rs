//! Neural classifiers (FC-NN, LSTM, TCN) on burn, behind [`proprio_models::Classifier`].
//!
//! ```no_run
//! use proprio_models::{Trainer, TrainingSet};
//! use proprio_neural::{Network, NeuralParams};
//! # fn demo(windows: &proprio_data::Windows) -> Result<(), proprio_models::ModelError> {
//! let trainer = NeuralParams::new(Network::Tcn).epochs(30).progress(false).check()?;
//! let data = TrainingSet { windows, n_classes: 8, class_weight: None, seed: 7 };
//! let model = trainer.fit(&data)?;
//! let bytes = model.to_bytes();
//! let again = proprio_neural::decode("tcn", &bytes).unwrap()?;
//! # Ok(()) }
//! ```
//!
//! See the crate README for how the paper's architectures were read, the learning-rate
//! schedule and benchmarks.

#[doc(hidden)]
pub mod lstm;
mod model;
mod nets;
mod params;
mod train;

pub use model::NeuralClassifier;
pub use params::{Augment, Device, L1Scope, Network, NeuralParams, NeuralValidParams, WeightInit};
pub use train::{EpochStats, TrainReport};

use proprio_models::{Classifier, ModelError, TimeSteps, Trainer, TrainingSet};

use crate::nets::{Arch, Fcnn, Init, LstmNet, Tcn};

impl NeuralValidParams {
    /// Fits and returns the concrete classifier (with its training report).
    pub fn fit_neural(&self, data: &TrainingSet<'_>) -> Result<NeuralClassifier, ModelError> {
        data.validate()?;
        let p = &self.0;
        let w = data.windows;
        if w.w == 0 || w.c == 0 {
            return Err(ModelError::Data(
                "windows have no steps or no channels".into(),
            ));
        }
        if data.n_classes == 0 {
            return Err(ModelError::Data("no classes".into()));
        }
        let arch = Arch {
            network: p.network,
            w: w.w,
            c: w.c,
            n_classes: data.n_classes,
            layers: p.layers.clone(),
            dilations: if p.network == Network::Tcn {
                p.dilations.clone()
            } else {
                Vec::new()
            },
            kernel_size: if p.network == Network::Tcn {
                p.kernel_size
            } else {
                0
            },
        };
        let dev = p.device.burn()?.autodiff();
        let mut init = Init {
            rng: train::rng(data.seed, train::STREAM_INIT),
            hidden: p.hidden_init,
        };
        let (weights, report) = match p.network {
            Network::Fcnn => train::fit(Fcnn::new(&arch, &mut init, &dev), p, data, &dev)?,
            Network::Lstm => train::fit(LstmNet::new(&arch, &mut init, &dev), p, data, &dev)?,
            Network::Tcn => train::fit(Tcn::new(&arch, &mut init, &dev), p, data, &dev)?,
        };
        let epochs_run = report.history.len();
        NeuralClassifier::new(arch, weights, report, epochs_run)
    }
}

impl Trainer for NeuralValidParams {
    fn kind(&self) -> &'static str {
        self.0.network.kind()
    }

    fn fit(&self, data: &TrainingSet<'_>) -> Result<Box<dyn Classifier>, ModelError> {
        Ok(Box::new(self.fit_neural(data)?))
    }

    fn needs_time_steps(&self) -> Option<TimeSteps> {
        let p = &self.0;
        if p.network != Network::Fcnn {
            Some(TimeSteps {
                reason: format!(
                    "{} reads a window as a sequence of states",
                    p.network.kind()
                ),
                unless: None,
            })
        } else if p.augment == Augment::Delay {
            Some(TimeSteps {
                reason: "the delay augmentation shifts windows in time".into(),
                unless: Some(("augment", "none")),
            })
        } else {
            None
        }
    }
}

/// Reads a bundle written by [`Classifier::to_bytes`] of a network of `kind`; `None` when
/// `kind` is not one of this crate's.
pub fn decode(kind: &str, bytes: &[u8]) -> Option<Result<Box<dyn Classifier>, ModelError>> {
    let network = Network::from_kind(kind)?;
    Some(NeuralClassifier::from_bytes(bytes).and_then(|m| {
        if m.network() == network {
            Ok(Box::new(m) as Box<dyn Classifier>)
        } else {
            Err(ModelError::Corrupt(format!(
                "bundle holds a {} but was stored as {kind}",
                m.network()
            )))
        }
    }))
}
