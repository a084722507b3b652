//! The model registry: the one list of the paper's classifiers (§IV-B) and of the extra
//! models beside them (MiniRocket and MultiRocket-Hydra, not in the paper), their hyper-parameters, how to make a
//! trainer of each, and how to read each back from a model file. The CLI and the experiments
//! go through it; nothing else lists model kinds.
//!
//! ```
//! use proprio_recognition::PipelineConfig;
//! use proprio_zoo::{trainer, ModelKind, ModelSpec, Runtime};
//!
//! let kind: ModelKind = "FC-NN".parse().unwrap();
//! let spec = ModelSpec::new(ModelKind::Rf).trees(50);
//! let t = trainer(&spec, &PipelineConfig::default(), &Runtime::default()).unwrap();
//! assert_eq!((kind, t.kind()), (ModelKind::Fcnn, "rf"));
//! ```
//!
//! | kind | model | defaults (the paper's and scikit-learn's) |
//! | --- | --- | --- |
//! | `rf` | [`RandomForest`] | 100 trees, Gini, `sqrt` features, bootstrap |
//! | `svm` | [`Svm`] | RBF, C = 1, gamma `scale`, Platt probabilities |
//! | `fcnn` | FC-NN ([`NeuralParams`]) | flattened window → 128 → 64 → softmax |
//! | `lstm` | LSTM | 128, 64, 32 units, last hidden state → softmax |
//! | `tcn` | TCN | residual blocks of 256, 256, 128 filters, dilations 1, 2, 4 |
//! | `minirocket` | [`MiniRocket`] (not in the paper) | 84 kernels, 10,000 features, ridge with leave-one-out alpha |
//! | `multirocket-hydra` | [`MultiRocketHydra`] (not in the paper) | MultiRocket (6,250 kernels, 4 pooling operators, series and differences) + Hydra (8 kernels, 64 groups), the same ridge |
//!
//! [`ModelKind::ALL`] is the paper's five (Table I's columns); [`ModelKind::EXTRA`] the models
//! beyond the paper; [`ModelKind::EVERY`] both, what the command line accepts.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use proprio_models::{
    Classifier, Gamma, MaxFeatures, MiniRocket, ModelError, MultiRocketHydra, RandomForest, Svm,
    Trainer,
};
use proprio_neural::{Augment, Device, Network, NeuralClassifier, NeuralParams};
use proprio_recognition::{Decoder, PipelineConfig};
use serde::{Deserialize, Serialize};

/// The classifiers of the paper (§IV-B), and MiniRocket and MultiRocket-Hydra beside them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    Rf,
    Svm,
    Fcnn,
    Lstm,
    Tcn,
    /// MiniRocket with a ridge classifier (Dempster et al. 2021): not in the paper.
    MiniRocket,
    /// MultiRocket (Tan et al. 2022) and Hydra (Dempster et al. 2023) with MiniRocket's ridge:
    /// not in the paper.
    #[serde(rename = "multirocket-hydra")]
    MultiRocketHydra,
}

impl ModelKind {
    /// The paper's classifiers, in the column order of its Table I.
    pub const ALL: [ModelKind; 5] = [
        ModelKind::Lstm,
        ModelKind::Tcn,
        ModelKind::Fcnn,
        ModelKind::Rf,
        ModelKind::Svm,
    ];

    /// Models beyond the paper (no column of its tables).
    pub const EXTRA: [ModelKind; 2] = [ModelKind::MiniRocket, ModelKind::MultiRocketHydra];

    /// Every kind: the paper's ([`ModelKind::ALL`]) then the extra ones.
    pub const EVERY: [ModelKind; ModelKind::ALL.len() + ModelKind::EXTRA.len()] = {
        let mut every = [ModelKind::Rf; ModelKind::ALL.len() + ModelKind::EXTRA.len()];
        let mut i = 0;
        while i < every.len() {
            every[i] = if i < ModelKind::ALL.len() {
                ModelKind::ALL[i]
            } else {
                ModelKind::EXTRA[i - ModelKind::ALL.len()]
            };
            i += 1;
        }
        every
    };

    /// The command-line name (`rf`, `svm`, `fcnn`, `lstm`, `tcn`, `minirocket`,
    /// `multirocket-hydra`), also the kind of the model file.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Rf => "rf",
            ModelKind::Svm => "svm",
            ModelKind::Fcnn => "fcnn",
            ModelKind::Lstm => "lstm",
            ModelKind::Tcn => "tcn",
            ModelKind::MiniRocket => "minirocket",
            ModelKind::MultiRocketHydra => "multirocket-hydra",
        }
    }

    /// The paper's name (`RF`, `SVM`, `FC-NN`, `LSTM`, `TCN`; `MiniRocket` and
    /// `MultiRocket-Hydra` for the extra ones).
    pub fn label(self) -> &'static str {
        match self {
            ModelKind::Rf => "RF",
            ModelKind::Svm => "SVM",
            ModelKind::Fcnn => "FC-NN",
            ModelKind::Lstm => "LSTM",
            ModelKind::Tcn => "TCN",
            ModelKind::MiniRocket => "MiniRocket",
            ModelKind::MultiRocketHydra => "MultiRocket-Hydra",
        }
    }

    /// Whether the paper has this classifier (MiniRocket and MultiRocket-Hydra are extras).
    pub fn in_paper(self) -> bool {
        ModelKind::ALL.contains(&self)
    }

    /// One line on the model and its defaults (the CLI's help).
    pub fn help(self) -> &'static str {
        match self {
            ModelKind::Rf => "Random Forest (100 trees, Gini, sqrt features, bootstrap)",
            ModelKind::Svm => "RBF support vector machine (C=1, gamma scale, Platt probabilities)",
            ModelKind::Fcnn => "Fully-connected network: flattened window -> 128 -> 64 -> softmax",
            ModelKind::Lstm => "LSTM: 128, 64, 32 units, last hidden state -> softmax",
            ModelKind::Tcn => {
                "Temporal convolutional network: residual blocks of 256, 256, 128 filters, dilations 1, 2, 4"
            }
            ModelKind::MiniRocket => {
                "MiniRocket (not in the paper): 84 fixed kernels, ~10,000 PPV features, ridge classifier with leave-one-out alpha"
            }
            ModelKind::MultiRocketHydra => {
                "MultiRocket-Hydra (not in the paper): MultiRocket's ~50,000 pooled features of the window and its differences and Hydra's competing kernels, ridge classifier with leave-one-out alpha"
            }
        }
    }

    /// Sequence models read a window in time order (statistics of a window are no sequence).
    pub fn reads_sequences(self) -> bool {
        matches!(self, ModelKind::MiniRocket | ModelKind::MultiRocketHydra)
            || self.network().is_some_and(|n| n != Network::Fcnn)
    }

    /// Networks train by epochs (and draw their own progress bar).
    pub fn is_network(self) -> bool {
        self.network().is_some()
    }

    fn network(self) -> Option<Network> {
        match self {
            ModelKind::Rf
            | ModelKind::Svm
            | ModelKind::MiniRocket
            | ModelKind::MultiRocketHydra => None,
            ModelKind::Fcnn => Some(Network::Fcnn),
            ModelKind::Lstm => Some(Network::Lstm),
            ModelKind::Tcn => Some(Network::Tcn),
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ModelKind {
    type Err = String;
    /// The command-line names and the paper's (`FC-NN`), in any case.
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        ModelKind::EVERY
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(s) || k.label().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                format!(
                    "unknown model `{s}`: expected rf, svm, fcnn, lstm, tcn, minirocket or multirocket-hydra"
                )
            })
    }
}

#[cfg(feature = "clap")]
impl clap::ValueEnum for ModelKind {
    fn value_variants<'a>() -> &'a [Self] {
        &ModelKind::EVERY
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        let mut v = clap::builder::PossibleValue::new(self.name()).help(self.help());
        if !self.label().eq_ignore_ascii_case(self.name()) {
            v = v.alias(self.label());
        }
        Some(v)
    }
}

/// The hyper-parameters of a classifier: its kind and what differs from the kind's defaults
/// (`None`: the paper's value, as the model's own builder gives it). Serialized into every
/// model file ([`proprio_recognition::Bundle::model`]). Settings of other kinds are ignored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    pub kind: ModelKind,
    /// RF: number of trees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trees: Option<usize>,
    /// RF: maximum depth (`None`: unlimited).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_depth: Option<usize>,
    /// RF: minimum samples in a leaf.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_samples_leaf: Option<usize>,
    /// RF: features tried per split.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_features: Option<MaxFeatures>,
    /// SVM: regularization C.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub svm_c: Option<f64>,
    /// SVM: RBF gamma.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub svm_gamma: Option<Gamma>,
    /// Networks: maximum epochs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epochs: Option<usize>,
    /// Networks: batch size.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub batch_size: Option<usize>,
    /// Networks: early-stopping patience in epochs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub patience: Option<usize>,
    /// Networks: learning rate at the start and its floor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learning_rate: Option<(f64, f64)>,
    /// Networks: dropout rate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dropout: Option<f64>,
    /// Networks: L1 penalty factor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub l1: Option<f64>,
    /// Networks: augmentation of the training windows (default: the network's, and none for
    /// windows of statistics, which have no time to shift).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub augment: Option<Augment>,
    /// MiniRocket: number of features asked for (10,000; a multiple of 84 is used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub minirocket_features: Option<usize>,
    /// MiniRocket: most dilations per kernel (32).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub minirocket_max_dilations: Option<usize>,
    /// MultiRocket-Hydra: MultiRocket's features asked per representation (6,250; a multiple
    /// of 84 is used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub multirocket_kernels: Option<usize>,
    /// MultiRocket-Hydra: Hydra's kernels per group (8).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hydra_kernels: Option<usize>,
    /// MultiRocket-Hydra: Hydra's groups per dilation (64).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hydra_groups: Option<usize>,
}

impl ModelSpec {
    /// `kind` with every default.
    pub fn new(kind: ModelKind) -> Self {
        ModelSpec {
            kind,
            trees: None,
            max_depth: None,
            min_samples_leaf: None,
            max_features: None,
            svm_c: None,
            svm_gamma: None,
            epochs: None,
            batch_size: None,
            patience: None,
            learning_rate: None,
            dropout: None,
            l1: None,
            augment: None,
            minirocket_features: None,
            minirocket_max_dilations: None,
            multirocket_kernels: None,
            hydra_kernels: None,
            hydra_groups: None,
        }
    }

    /// RF: number of trees.
    pub fn trees(mut self, n: usize) -> Self {
        self.trees = Some(n);
        self
    }

    /// Networks: maximum epochs.
    pub fn epochs(mut self, n: usize) -> Self {
        self.epochs = Some(n);
        self
    }

    /// Networks: early-stopping patience.
    pub fn patience(mut self, n: usize) -> Self {
        self.patience = Some(n);
        self
    }

    /// The spec without the settings its kind does not read (a forest has no epochs).
    pub fn own(self) -> Self {
        let kind = self.kind;
        let mut s = ModelSpec::new(kind);
        match kind {
            ModelKind::Rf => {
                s.trees = self.trees;
                s.max_depth = self.max_depth;
                s.min_samples_leaf = self.min_samples_leaf;
                s.max_features = self.max_features;
            }
            ModelKind::Svm => {
                s.svm_c = self.svm_c;
                s.svm_gamma = self.svm_gamma;
            }
            ModelKind::MiniRocket => {
                s.minirocket_features = self.minirocket_features;
                s.minirocket_max_dilations = self.minirocket_max_dilations;
            }
            ModelKind::MultiRocketHydra => {
                s.multirocket_kernels = self.multirocket_kernels;
                s.hydra_kernels = self.hydra_kernels;
                s.hydra_groups = self.hydra_groups;
            }
            ModelKind::Fcnn | ModelKind::Lstm | ModelKind::Tcn => {
                s = ModelSpec {
                    kind,
                    epochs: self.epochs,
                    batch_size: self.batch_size,
                    patience: self.patience,
                    learning_rate: self.learning_rate,
                    dropout: self.dropout,
                    l1: self.l1,
                    augment: self.augment,
                    ..s
                };
            }
        }
        s
    }

    /// The spec as stored in a model file: the kind and its own settings.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self.clone().own()).expect("a model spec serializes")
    }

    /// The spec of a model file (`None` when the file has none or another registry's).
    pub fn from_json(v: &serde_json::Value) -> Option<Self> {
        serde_json::from_value(v.clone()).ok()
    }
}

/// How training runs, which is no property of the model: the device, the per-epoch log and
/// the progress bar of networks.
#[derive(Debug, Clone, Default)]
pub struct Runtime {
    pub device: Device,
    /// Per-epoch loss and accuracy as CSV.
    pub log: Option<PathBuf>,
    /// Draw the per-epoch progress bar.
    pub progress: bool,
}

/// A checked trainer of `spec` for the windows of `pipeline`. Whether the pair fits (a
/// sequence model on statistics) is checked when training, by
/// [`PipelineConfig::check_trainer`].
pub fn trainer(
    spec: &ModelSpec,
    pipeline: &PipelineConfig,
    runtime: &Runtime,
) -> Result<Box<dyn Trainer>, ModelError> {
    let Some(network) = spec.kind.network() else {
        return Ok(match spec.kind {
            ModelKind::Rf => {
                let mut p = RandomForest::params();
                if let Some(n) = spec.trees {
                    p = p.n_trees(n);
                }
                if spec.max_depth.is_some() {
                    p = p.max_depth(spec.max_depth);
                }
                if let Some(n) = spec.min_samples_leaf {
                    p = p.min_samples_leaf(n);
                }
                if let Some(m) = spec.max_features {
                    p = p.max_features(m);
                }
                Box::new(p.check()?)
            }
            ModelKind::MiniRocket => {
                let mut p = MiniRocket::params();
                if let Some(n) = spec.minirocket_features {
                    p = p.n_features(n);
                }
                if let Some(n) = spec.minirocket_max_dilations {
                    p = p.max_dilations(n);
                }
                Box::new(p.check()?)
            }
            ModelKind::MultiRocketHydra => {
                let mut p = MultiRocketHydra::params();
                if let Some(n) = spec.multirocket_kernels {
                    p = p.n_kernels(n);
                }
                if let Some(n) = spec.hydra_kernels {
                    p = p.hydra_kernels(n);
                }
                if let Some(n) = spec.hydra_groups {
                    p = p.hydra_groups(n);
                }
                Box::new(p.check()?)
            }
            _ => {
                let mut p = Svm::params();
                if let Some(c) = spec.svm_c {
                    p = p.c(c);
                }
                if let Some(g) = spec.svm_gamma {
                    p = p.gamma(g);
                }
                Box::new(p.check()?)
            }
        });
    };
    let mut p = NeuralParams::new(network)
        .device(runtime.device)
        .log(runtime.log.clone())
        .progress(runtime.progress);
    if let Some(e) = spec.epochs {
        p = p.epochs(e);
    }
    if let Some(b) = spec.batch_size {
        p = p.batch_size(b);
    }
    if let Some(n) = spec.patience {
        p = p.patience(n);
    }
    if let Some((start, end)) = spec.learning_rate {
        p = p.learning_rate(start, end);
    }
    if let Some(d) = spec.dropout {
        p = p.dropout(d);
    }
    if let Some(l) = spec.l1 {
        p = p.l1(l);
    }
    match spec.augment {
        Some(a) => p = p.augment(a),
        // A delay shifts rows in time; rows of statistics are no time steps.
        None if !pipeline.window_features.is_sequence() => p = p.augment(Augment::None),
        None => {}
    }
    Ok(Box::new(p.check()?))
}

/// Decoders of every model kind this build can read.
pub fn decoders() -> Vec<Decoder> {
    vec![proprio_models::decode, proprio_neural::decode]
}

/// A copy of a loaded classifier for inference on `device`, decoded again from its own bytes
/// (the weights, and so the model file, are unchanged): any model on the CPU; a network with
/// its inference copy on the device; any other model refused on a GPU, since only the networks
/// run there.
pub fn on_device(
    classifier: &dyn Classifier,
    device: Device,
) -> Result<Box<dyn Classifier>, ModelError> {
    let kind = classifier.kind();
    let bytes = classifier.to_bytes();
    if device == Device::Cpu {
        let decoded = decoders().iter().find_map(|d| d(kind, &bytes));
        return decoded
            .unwrap_or_else(|| Err(ModelError::Corrupt(format!("no decoder for `{kind}`"))));
    }
    if !kind.parse::<ModelKind>().is_ok_and(ModelKind::is_network) {
        return Err(ModelError::InvalidParams(format!(
            "only the networks ({}) run on {device}; this model is `{kind}`, which runs on the cpu",
            ModelKind::EVERY
                .iter()
                .filter(|k| k.is_network())
                .map(|k| k.name())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let net = NeuralClassifier::from_bytes(&bytes)?.on_device(device)?;
    Ok(Box::new(net))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proprio_recognition::WindowFeatures;

    #[test]
    fn names_round_trip_and_unknown_names_are_refused() {
        for k in ModelKind::EVERY {
            assert_eq!(k.name().parse::<ModelKind>().unwrap(), k);
            assert_eq!(k.label().parse::<ModelKind>().unwrap(), k);
        }
        assert_eq!("fc-nn".parse::<ModelKind>().unwrap(), ModelKind::Fcnn);
        assert_eq!(
            "MiniRocket".parse::<ModelKind>().unwrap(),
            ModelKind::MiniRocket
        );
        assert_eq!(
            serde_json::to_value(ModelKind::MiniRocket).unwrap(),
            serde_json::json!("minirocket")
        );
        assert!("knn"
            .parse::<ModelKind>()
            .unwrap_err()
            .contains("expected rf"));
    }

    /// `on_device`: the CPU keeps the classifier as it is; a model that is not a network is
    /// refused on a GPU with what runs there; a network on a device this build lacks is
    /// refused by the network (without the feature, or with no such adapter).
    #[test]
    fn only_networks_move_to_a_gpu() {
        use proprio_data::Windows;
        use proprio_models::TrainingSet;
        // Two classes of 10 × 2 windows: a rising and a falling ramp, with a little jitter.
        let mut windows = Windows::new(10, 2);
        for i in 0..24 {
            let label = i % 2;
            let v: Vec<f32> = (0..20)
                .map(|j| {
                    let t = (j / 2) as f32;
                    let ramp = if label == 0 { t } else { 9.0 - t };
                    ramp + ((i * 31 + j * 7) % 5) as f32 * 0.1
                })
                .collect();
            windows.push(&v, label, i, 0);
        }
        let data = TrainingSet {
            windows: &windows,
            n_classes: 2,
            class_weight: None,
            seed: 0,
        };
        let cfg = PipelineConfig::default();
        let rf = trainer(
            &ModelSpec::new(ModelKind::Rf).trees(3),
            &cfg,
            &Runtime::default(),
        )
        .unwrap()
        .fit(&data)
        .unwrap();
        let p = rf.predict_proba(&windows);
        let same = on_device(rf.as_ref(), Device::Cpu).unwrap();
        assert_eq!(same.predict_proba(&windows), p);
        let err = on_device(rf.as_ref(), Device::Vulkan(0))
            .err()
            .expect("a forest refused on a GPU")
            .to_string();
        assert!(
            err.contains("(lstm, tcn, fcnn)") && err.contains("`rf`"),
            "{err}"
        );
        let spec = ModelSpec::new(ModelKind::Fcnn).epochs(1);
        let runtime = Runtime {
            progress: false,
            ..Runtime::default()
        };
        let net = trainer(&spec, &cfg, &runtime).unwrap().fit(&data).unwrap();
        let p = net.predict_proba(&windows);
        let same = on_device(net.as_ref(), Device::Cpu).unwrap();
        assert_eq!(same.predict_proba(&windows), p);
        // A network on a GPU this build cannot reach (built without Vulkan here; with it, an
        // index past any machine's adapters): refused, not a panic.
        let unreachable = if Device::VULKAN_AVAILABLE {
            Device::Vulkan(1_000)
        } else {
            Device::Vulkan(0)
        };
        assert!(on_device(net.as_ref(), unreachable).is_err());
    }

    /// The registry's names are the kinds the trainers write into model files, and the
    /// decoders read them back.
    #[test]
    fn every_kind_trains_under_its_own_name_and_is_decodable() {
        let cfg = PipelineConfig::default();
        for k in ModelKind::EVERY {
            let t = trainer(&ModelSpec::new(k), &cfg, &Runtime::default()).unwrap();
            assert_eq!(t.kind(), k.name());
            assert_eq!(
                t.needs_time_steps().is_some() && k != ModelKind::Fcnn,
                k.reads_sequences(),
                "{k}"
            );
            let known = decoders().iter().any(|d| d(k.name(), &[]).is_some());
            assert!(known, "no decoder for {k}");
        }
    }

    #[test]
    fn statistics_drop_the_default_delay_but_not_an_asked_one() {
        let stats = PipelineConfig {
            window_features: WindowFeatures::Stats,
            ..Default::default()
        };
        let rt = Runtime::default();
        let fcnn = ModelSpec::new(ModelKind::Fcnn);
        assert!(trainer(&fcnn, &PipelineConfig::default(), &rt)
            .unwrap()
            .needs_time_steps()
            .is_some());
        let t = trainer(&fcnn, &stats, &rt).unwrap();
        assert!(t.needs_time_steps().is_none());
        assert!(stats.check_trainer(t.as_ref()).is_ok());
        let asked = ModelSpec {
            augment: Some(Augment::Delay),
            ..fcnn
        };
        let t = trainer(&asked, &stats, &rt).unwrap();
        let e = stats.check_trainer(t.as_ref()).unwrap_err().to_string();
        assert!(e.contains("augment = none"), "{e}");
        let lstm = trainer(&ModelSpec::new(ModelKind::Lstm), &stats, &rt).unwrap();
        let e = stats.check_trainer(lstm.as_ref()).unwrap_err().to_string();
        assert!(e.contains("window_features = raw"), "{e}");
    }

    #[test]
    fn specs_round_trip_and_invalid_values_are_refused() {
        let rf = ModelSpec {
            max_features: Some(MaxFeatures::Count(3)),
            ..ModelSpec::new(ModelKind::Rf).trees(7)
        };
        let svm = ModelSpec {
            svm_gamma: Some(Gamma::Value(0.5)),
            ..ModelSpec::new(ModelKind::Svm)
        };
        let tcn = ModelSpec {
            learning_rate: Some((1e-3, 1e-5)),
            augment: Some(Augment::None),
            ..ModelSpec::new(ModelKind::Tcn).epochs(3)
        };
        for spec in [rf, svm, tcn] {
            assert_eq!(ModelSpec::from_json(&spec.to_json()), Some(spec));
        }
        let json = ModelSpec::new(ModelKind::Svm).trees(3).to_json();
        assert_eq!(
            json,
            serde_json::json!({"kind": "svm"}),
            "no forest setting on an SVM"
        );
        let bad = ModelSpec::new(ModelKind::Rf).trees(0);
        assert!(trainer(&bad, &PipelineConfig::default(), &Runtime::default()).is_err());
    }

    /// The paper's list (Table I's columns, what the experiments iterate) stays the paper's
    /// five; MiniRocket is an extra, marked so in its help.
    #[test]
    fn the_paper_keeps_its_five_classifiers_and_extras_are_marked() {
        assert_eq!(ModelKind::ALL.len(), 5);
        assert!(ModelKind::ALL.iter().all(|k| k.in_paper()));
        assert!(!ModelKind::ALL.contains(&ModelKind::MiniRocket));
        for k in ModelKind::EXTRA {
            assert!(!k.in_paper());
            assert!(k.help().contains("not in the paper"), "{k}");
        }
        let every: Vec<ModelKind> = ModelKind::ALL
            .iter()
            .chain(&ModelKind::EXTRA)
            .copied()
            .collect();
        assert_eq!(every, ModelKind::EVERY.to_vec());
        assert!(ModelKind::MiniRocket.reads_sequences());
        assert!(!ModelKind::MiniRocket.is_network());
        assert!(!ModelKind::ALL.contains(&ModelKind::MultiRocketHydra));
        assert!(ModelKind::MultiRocketHydra.reads_sequences());
        assert!(!ModelKind::MultiRocketHydra.is_network());
    }

    #[test]
    fn multirocket_hydra_specs_round_trip_and_refuse_bad_values() {
        assert_eq!(
            "multirocket-hydra".parse::<ModelKind>().unwrap(),
            ModelKind::MultiRocketHydra
        );
        assert_eq!(
            serde_json::to_value(ModelKind::MultiRocketHydra).unwrap(),
            serde_json::json!("multirocket-hydra")
        );
        let spec = ModelSpec {
            multirocket_kernels: Some(840),
            hydra_groups: Some(16),
            minirocket_features: Some(840),
            ..ModelSpec::new(ModelKind::MultiRocketHydra)
        };
        let json = spec.to_json();
        assert_eq!(
            json,
            serde_json::json!({"kind": "multirocket-hydra", "multirocket_kernels": 840, "hydra_groups": 16}),
            "no MiniRocket setting on MultiRocket-Hydra"
        );
        assert_eq!(ModelSpec::from_json(&json), Some(spec.clone().own()));
        let rt = Runtime::default();
        let t = trainer(&spec, &PipelineConfig::default(), &rt).unwrap();
        assert_eq!(t.kind(), "multirocket-hydra");
        let stats = PipelineConfig {
            window_features: WindowFeatures::Stats,
            ..Default::default()
        };
        let e = stats.check_trainer(t.as_ref()).unwrap_err().to_string();
        assert!(e.contains("window_features = raw"), "{e}");
        for bad in [
            ModelSpec {
                hydra_kernels: Some(0),
                ..ModelSpec::new(ModelKind::MultiRocketHydra)
            },
            ModelSpec {
                multirocket_kernels: Some(10),
                ..ModelSpec::new(ModelKind::MultiRocketHydra)
            },
        ] {
            let e = trainer(&bad, &PipelineConfig::default(), &rt)
                .err()
                .unwrap()
                .to_string();
            assert!(e.contains("kernels"), "{e}");
        }
    }

    #[test]
    fn minirocket_specs_round_trip_refuse_statistics_and_bad_values() {
        let spec = ModelSpec {
            minirocket_features: Some(840),
            minirocket_max_dilations: Some(8),
            trees: Some(3),
            ..ModelSpec::new(ModelKind::MiniRocket)
        };
        let json = spec.to_json();
        assert_eq!(
            json,
            serde_json::json!({"kind": "minirocket", "minirocket_features": 840, "minirocket_max_dilations": 8}),
            "no forest setting on MiniRocket"
        );
        assert_eq!(ModelSpec::from_json(&json), Some(spec.clone().own()));
        let rt = Runtime::default();
        let t = trainer(&spec, &PipelineConfig::default(), &rt).unwrap();
        assert_eq!(t.kind(), "minirocket");
        let stats = PipelineConfig {
            window_features: WindowFeatures::Stats,
            ..Default::default()
        };
        let e = stats.check_trainer(t.as_ref()).unwrap_err().to_string();
        assert!(e.contains("window_features = raw"), "{e}");
        let bad = ModelSpec {
            minirocket_features: Some(50),
            ..ModelSpec::new(ModelKind::MiniRocket)
        };
        let e = trainer(&bad, &PipelineConfig::default(), &rt)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("n_features"), "{e}");
        let bad = ModelSpec {
            minirocket_max_dilations: Some(0),
            ..ModelSpec::new(ModelKind::MiniRocket)
        };
        assert!(trainer(&bad, &PipelineConfig::default(), &rt).is_err());
    }
}
