//! Classifiers `Γ_ψ` of the paper (eq. 3): each maps a window `S_w` to a probability
//! distribution over the `m` classes.
//!
//! Every classifier has a *parameter builder* that validates itself before fitting (as in
//! linfa), and a fitted model implementing [`Classifier`] (`predict_proba`, serialization).
//! Fitting goes through [`Trainer`], so that the recognition pipeline can train any of them,
//! including the neural networks of `proprio-neural`, without knowing which.
//!
//! * [`RandomForest`] (kind `rf`): scikit-learn's `RandomForestClassifier` defaults.
//! * [`Svm`] (kind `svm`): RBF C-SVC with Platt probabilities, scikit-learn's `SVC` defaults.
//! * [`MiniRocket`] (kind `minirocket`, not in the paper): the MiniRocket transform (84 fixed
//!   kernels, PPV features) and a ridge classifier with leave-one-out regularisation, aeon's
//!   `MiniRocketClassifier`; it reads windows as time steps.
//! * [`MultiRocketHydra`] (kind `multirocket-hydra`, not in the paper): MultiRocket's four
//!   pooling operators on the windows and their differences ([`MultiRocketTransform`]) beside
//!   Hydra's competing kernels ([`HydraTransform`]), with MiniRocket's head; aeon's
//!   `MultiRocketHydraClassifier`.
//!
//! [`decode`] reads back the bytes of [`Classifier::to_bytes`] given the kind.

mod classifier;
mod forest;
mod head;
mod hydra;
mod linalg;
mod minirocket;
mod multirocket;
mod multirocket_hydra;
mod ridge;
mod svm;
#[cfg(test)]
mod testutil;

pub use classifier::{
    argmax, assert_input_shape, balanced_class_weights, check_input_shape, Classifier, ModelError,
    TimeSteps, Trainer, TrainingSet,
};
pub use forest::{MaxFeatures, RandomForest, RandomForestParams, RandomForestValidParams};
pub use hydra::{HydraTransform, SparseScaler};
pub use minirocket::{
    fit_dilations as minirocket_dilations, MiniRocket, MiniRocketParams, MiniRocketTransform,
    MiniRocketValidParams,
};
pub use multirocket::MultiRocketTransform;
pub use multirocket_hydra::{
    MultiRocketHydra, MultiRocketHydraParams, MultiRocketHydraValidParams,
};
pub use ridge::{default_alphas as ridge_alphas, ridge_classifier_cv, RidgeFit, Standardizer};
pub use svm::{Gamma, Svm, SvmParams, SvmValidParams};

/// Reads a model of this crate from its kind (`"rf"`, `"svm"`, `"minirocket"`,
/// `"multirocket-hydra"`) and the bytes of
/// [`Classifier::to_bytes`]; `None` for a kind this crate does not know (e.g. a neural network,
/// which its own crate decodes).
pub fn decode(kind: &str, bytes: &[u8]) -> Option<Result<Box<dyn Classifier>, ModelError>> {
    match kind {
        "rf" => Some(RandomForest::from_bytes(bytes).map(|m| Box::new(m) as Box<dyn Classifier>)),
        "svm" => Some(Svm::from_bytes(bytes).map(|m| Box::new(m) as Box<dyn Classifier>)),
        "minirocket" => {
            Some(MiniRocket::from_bytes(bytes).map(|m| Box::new(m) as Box<dyn Classifier>))
        }
        "multirocket-hydra" => {
            Some(MultiRocketHydra::from_bytes(bytes).map(|m| Box::new(m) as Box<dyn Classifier>))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn decode_knows_its_kinds_only() {
        assert!(super::decode("tcn", &[1, 2, 3]).is_none());
        assert!(matches!(
            super::decode("rf", &[1, 2, 3]),
            Some(Err(super::ModelError::Corrupt(_)))
        ));
        assert!(matches!(
            super::decode("svm", &[]),
            Some(Err(super::ModelError::Corrupt(_)))
        ));
        assert!(matches!(
            super::decode("minirocket", &[0]),
            Some(Err(super::ModelError::Corrupt(_)))
        ));
        assert!(matches!(
            super::decode("multirocket-hydra", &[1, 0]),
            Some(Err(super::ModelError::Corrupt(_)))
        ));
    }
}
