//! The classifiers this build knows: how to make a trainer from the command line, and how to
//! read each kind back from a model file.

use clap::{Args, ValueEnum};
use proprio_models::{Gamma, MaxFeatures, RandomForest, Svm, Trainer};
use proprio_recognition::Decoder;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModelKind {
    /// Random Forest (100 trees, Gini, sqrt features, bootstrap)
    Rf,
    /// RBF support vector machine (C=1, gamma scale, Platt probabilities)
    Svm,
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
    #[arg(long = "svm-gamma", default_value = "scale", value_name = "scale|auto|G")]
    pub svm_gamma: String,
}

impl ModelArgs {
    pub fn trainer(&self) -> anyhow::Result<Box<dyn Trainer>> {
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
                        anyhow::anyhow!("--svm-gamma `{g}`: expected scale, auto or a positive number")
                    })?),
                };
                Box::new(Svm::params().c(self.svm_c).gamma(gamma).check()?)
            }
        })
    }
}

/// Decoders of every model kind this build can read.
pub fn decoders() -> Vec<Decoder> {
    vec![proprio_models::decode]
}
