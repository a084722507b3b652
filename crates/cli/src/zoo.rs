//! The classifiers on the command line: their flags and how to make a trainer from them. The
//! kinds themselves, their paper defaults and the decoders of model files are
//! `proprio_experiments::zoo`'s.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::{Args, ValueEnum};
pub use proprio_experiments::zoo::decoders;
use proprio_models::{Gamma, MaxFeatures, RandomForest, Svm, Trainer};
use proprio_neural::{Augment, Network, NeuralParams};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModelKind {
    /// Random Forest (100 trees, Gini, sqrt features, bootstrap)
    Rf,
    /// RBF support vector machine (C=1, gamma scale, Platt probabilities)
    Svm,
    /// Fully-connected network: flattened window -> 128 -> 64 -> softmax
    Fcnn,
    /// LSTM: 128, 64, 32 units, last hidden state -> softmax
    Lstm,
    /// Temporal convolutional network: residual blocks of 256, 256, 128 filters, dilations 1, 2, 4
    Tcn,
}

/// Classifier hyper-parameters (defaults: the paper's and scikit-learn's).
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Classifier")]
pub struct ModelArgs {
    /// Classifier
    #[arg(long, value_enum, default_value = "rf")]
    pub model: ModelKind,
    /// RF: number of trees
    #[arg(long, default_value_t = 100, value_name = "N")]
    pub trees: usize,
    /// RF: maximum tree depth (default: unlimited)
    #[arg(long, value_name = "D")]
    pub max_depth: Option<usize>,
    /// RF: minimum samples in a leaf
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub min_samples_leaf: usize,
    /// RF: features tried per split: sqrt, log2, all, or a count
    #[arg(long, default_value = "sqrt", value_name = "sqrt|log2|all|N")]
    pub max_features: String,
    /// SVM: regularization C
    #[arg(long = "svm-c", default_value_t = 1.0, value_name = "C")]
    pub svm_c: f64,
    /// SVM: RBF gamma: scale, auto, or a value
    #[arg(
        long = "svm-gamma",
        default_value = "scale",
        value_name = "scale|auto|G"
    )]
    pub svm_gamma: String,
    /// Networks: maximum epochs (default 100)
    #[arg(long, value_name = "N")]
    pub epochs: Option<usize>,
    /// Networks: batch size (default 32)
    #[arg(long, value_name = "N")]
    pub batch_size: Option<usize>,
    /// Networks: early-stopping patience in epochs on validation loss (default 15)
    #[arg(long, value_name = "N")]
    pub patience: Option<usize>,
    /// Networks: learning rate at the start and its floor, e.g. `1e-3,1e-6` (default: the paper's)
    #[arg(long, value_name = "START,END", value_delimiter = ',', num_args = 2)]
    pub lr: Vec<f64>,
    /// Networks: dropout rate (default: the paper's per network)
    #[arg(long, value_name = "P")]
    pub dropout: Option<f64>,
    /// Networks: L1 penalty factor (default: the paper's per network)
    #[arg(long, value_name = "L")]
    pub l1: Option<f64>,
    /// Networks: augmentation of the training windows: delay (each shifted later by a random
    /// 0..=w/2 steps every epoch, its first state held before it) or none (default: delay for
    /// fcnn and tcn, none for lstm)
    #[arg(long, value_name = "delay|none")]
    pub augment: Option<String>,
    /// Networks: device to train on: cpu, cuda, cuda:N (cuda needs the `cuda` build feature)
    #[arg(long, default_value = "cpu", value_name = "DEV")]
    pub device: String,
    /// Networks: write per-epoch loss and accuracy as CSV
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
}

impl From<ModelKind> for proprio_experiments::ModelKind {
    fn from(k: ModelKind) -> Self {
        match k {
            ModelKind::Rf => Self::Rf,
            ModelKind::Svm => Self::Svm,
            ModelKind::Fcnn => Self::Fcnn,
            ModelKind::Lstm => Self::Lstm,
            ModelKind::Tcn => Self::Tcn,
        }
    }
}

impl ModelArgs {
    /// Sequence models read a window in time order: statistics are no sequence.
    pub fn check_pipeline(&self, cfg: &proprio_recognition::PipelineConfig) -> anyhow::Result<()> {
        let kind = proprio_experiments::ModelKind::from(self.model);
        if kind.reads_sequences() && !cfg.window_features.is_sequence() {
            anyhow::bail!(
                "--model {kind} reads windows as sequences: use --window-features raw (statistics suit rf, svm and fcnn)"
            );
        }
        Ok(())
    }

    /// The trainer of these flags for windows made by `cfg`.
    pub fn trainer(
        &self,
        cfg: &proprio_recognition::PipelineConfig,
    ) -> anyhow::Result<Box<dyn Trainer>> {
        Ok(match self.model {
            ModelKind::Rf => {
                let mf = match self.max_features.as_str() {
                    "sqrt" => MaxFeatures::Sqrt,
                    "log2" => MaxFeatures::Log2,
                    "all" => MaxFeatures::All,
                    n => MaxFeatures::Count(n.parse().map_err(|_| {
                        anyhow::anyhow!("--max-features `{n}`: expected sqrt, log2, all or a count")
                    })?),
                };
                Box::new(
                    RandomForest::params()
                        .n_trees(self.trees)
                        .max_depth(self.max_depth)
                        .min_samples_leaf(self.min_samples_leaf)
                        .max_features(mf)
                        .check()?,
                )
            }
            ModelKind::Svm => {
                let gamma = match self.svm_gamma.as_str() {
                    "scale" => Gamma::Scale,
                    "auto" => Gamma::Auto,
                    g => Gamma::Value(g.parse().map_err(|_| {
                        anyhow::anyhow!(
                            "--svm-gamma `{g}`: expected scale, auto or a positive number"
                        )
                    })?),
                };
                Box::new(Svm::params().c(self.svm_c).gamma(gamma).check()?)
            }
            ModelKind::Fcnn | ModelKind::Lstm | ModelKind::Tcn => {
                let net = match self.model {
                    ModelKind::Fcnn => Network::Fcnn,
                    ModelKind::Lstm => Network::Lstm,
                    _ => Network::Tcn,
                };
                let mut p = NeuralParams::new(net)
                    .device(self.device.parse()?)
                    .log(self.log.clone())
                    .progress(std::io::stderr().is_terminal());
                if let Some(e) = self.epochs {
                    p = p.epochs(e);
                }
                if let Some(b) = self.batch_size {
                    p = p.batch_size(b);
                }
                if let Some(n) = self.patience {
                    p = p.patience(n);
                }
                if let [start, end] = self.lr[..] {
                    p = p.learning_rate(start, end);
                }
                if let Some(d) = self.dropout {
                    p = p.dropout(d);
                }
                if let Some(l) = self.l1 {
                    p = p.l1(l);
                }
                if let Some(a) = &self.augment {
                    p = p.augment(a.parse()?);
                }
                // A delay shifts rows in time; rows of statistics are no time steps.
                if !cfg.window_features.is_sequence() {
                    if p.augment != Augment::None && self.augment.is_some() {
                        anyhow::bail!(
                            "--augment {}: the delay shifts windows in time, but --window-features {} gives statistics, not time steps: use --augment none",
                            self.augment.as_deref().unwrap_or(""),
                            cfg.window_features
                        );
                    }
                    p = p.augment(Augment::None);
                }
                Box::new(p.check()?)
            }
        })
    }
}
