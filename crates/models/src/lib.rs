//! Classifiers `Γ_ψ` of the paper (eq. 3): each maps a window `S_w` to a probability
//! distribution over the `m` classes.
//!
//! Every classifier has a *parameter builder* that validates itself before fitting (as in
//! linfa), and a fitted model implementing [`Classifier`] (`predict_proba`, serialization).
//! Fitting goes through [`Trainer`], so that the recognition pipeline can train any of them,
//! including the neural networks of `proprio-neural`, without knowing which.

mod classifier;

pub use classifier::{
    argmax, balanced_class_weights, Classifier, ModelError, TrainingSet, Trainer,
};
