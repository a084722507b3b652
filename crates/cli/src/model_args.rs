//! The classifiers on the command line: their flags, mapped onto the registry's
//! [`ModelSpec`] (`proprio-zoo` owns the kinds, their defaults and the decoders).

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;
use proprio_models::{Gamma, MaxFeatures, MiniRocket, MultiRocketHydra, RandomForest, Svm};
use proprio_neural::Augment;
use proprio_zoo::{ModelKind, ModelSpec, Runtime};

use crate::args::DeviceArgs;

/// Classifier hyper-parameters (defaults: the paper's and scikit-learn's).
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Classifier")]
pub struct ModelArgs {
    /// Classifier
    #[arg(long, value_enum, ignore_case = true, default_value = "rf")]
    pub model: ModelKind,
    /// RF: number of trees
    #[arg(long, default_value_t = RandomForest::params().get_n_trees(), value_name = "N")]
    pub trees: usize,
    /// RF: maximum tree depth (default: unlimited)
    #[arg(long, value_name = "D")]
    pub max_depth: Option<usize>,
    /// RF: minimum samples in a leaf
    #[arg(long, default_value_t = RandomForest::params().get_min_samples_leaf(), value_name = "N")]
    pub min_samples_leaf: usize,
    /// RF: features tried per split: sqrt, log2, all, a count or a fraction
    #[arg(long, default_value_t = RandomForest::params().get_max_features(), value_name = "sqrt|log2|all|N")]
    pub max_features: MaxFeatures,
    /// SVM: regularization C
    #[arg(long = "svm-c", default_value_t = Svm::params().get_c(), value_name = "C")]
    pub svm_c: f64,
    /// SVM: RBF gamma: scale, auto, or a value
    #[arg(long = "svm-gamma", default_value_t = Svm::params().get_gamma(), value_name = "scale|auto|G")]
    pub svm_gamma: Gamma,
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
    /// fcnn and tcn, none for lstm and for windows of statistics)
    #[arg(long, value_name = "delay|none")]
    pub augment: Option<Augment>,
    /// MiniRocket: number of features (rounded down to a multiple of 84)
    #[arg(long, default_value_t = MiniRocket::params().get_n_features(), value_name = "N")]
    pub minirocket_features: usize,
    /// MiniRocket: most dilations per kernel
    #[arg(long, default_value_t = MiniRocket::params().get_max_dilations(), value_name = "N")]
    pub minirocket_max_dilations: usize,
    /// MultiRocket-Hydra: MultiRocket's features per representation (rounded down to a multiple of 84)
    #[arg(long, default_value_t = MultiRocketHydra::params().get_n_kernels(), value_name = "N")]
    pub multirocket_kernels: usize,
    /// MultiRocket-Hydra: Hydra's kernels per group
    #[arg(long, default_value_t = MultiRocketHydra::params().get_hydra_kernels(), value_name = "K")]
    pub hydra_kernels: usize,
    /// MultiRocket-Hydra: Hydra's groups per dilation
    #[arg(long, default_value_t = MultiRocketHydra::params().get_hydra_groups(), value_name = "G")]
    pub hydra_groups: usize,
    #[command(flatten)]
    pub device: DeviceArgs,
    /// Networks: write per-epoch loss and accuracy as CSV
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
}

impl ModelArgs {
    /// The registry's spec of these flags.
    pub fn spec(&self) -> ModelSpec {
        ModelSpec {
            kind: self.model,
            trees: Some(self.trees),
            max_depth: self.max_depth,
            min_samples_leaf: Some(self.min_samples_leaf),
            max_features: Some(self.max_features),
            svm_c: Some(self.svm_c),
            svm_gamma: Some(self.svm_gamma),
            epochs: self.epochs,
            batch_size: self.batch_size,
            patience: self.patience,
            learning_rate: match self.lr[..] {
                [start, end] => Some((start, end)),
                _ => None,
            },
            dropout: self.dropout,
            l1: self.l1,
            augment: self.augment,
            minirocket_features: Some(self.minirocket_features),
            minirocket_max_dilations: Some(self.minirocket_max_dilations),
            multirocket_kernels: Some(self.multirocket_kernels),
            hydra_kernels: Some(self.hydra_kernels),
            hydra_groups: Some(self.hydra_groups),
        }
        .own()
    }

    /// Where and how networks train.
    pub fn runtime(&self) -> anyhow::Result<Runtime> {
        Ok(Runtime {
            device: self.device.device.parse()?,
            log: self.log.clone(),
            progress: std::io::stderr().is_terminal(),
        })
    }
}
