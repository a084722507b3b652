//! Hyper-parameters of the three networks, with the paper's values as defaults (§IV-B).

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use proprio_models::ModelError;
use serde::{Deserialize, Serialize};

/// Which of the paper's networks to train.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Network {
    /// Fully-connected network on the flattened window.
    Fcnn,
    /// Three stacked LSTM layers, last hidden state to softmax.
    Lstm,
    /// Temporal convolutional network of residual dilated causal blocks.
    Tcn,
}

impl Network {
    /// All networks, in a stable order.
    pub const ALL: [Network; 3] = [Network::Fcnn, Network::Lstm, Network::Tcn];

    /// Model kind stored in bundles: `fcnn`, `lstm` or `tcn`.
    pub fn kind(&self) -> &'static str {
        match self {
            Network::Fcnn => "fcnn",
            Network::Lstm => "lstm",
            Network::Tcn => "tcn",
        }
    }

    /// The network whose kind is `kind`.
    pub fn from_kind(kind: &str) -> Option<Network> {
        Network::ALL.into_iter().find(|n| n.kind() == kind)
    }
}

impl fmt::Display for Network {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.kind())
    }
}

impl FromStr for Network {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Network::from_kind(&s.trim().to_ascii_lowercase()).ok_or_else(|| {
            ModelError::InvalidParams(format!(
                "unknown network `{s}` (expected fcnn, lstm or tcn)"
            ))
        })
    }
}

/// Where training runs. Inference of a fitted model runs on the CPU backend unless moved with
/// [`crate::NeuralClassifier::on_device`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Device {
    /// burn's `flex` CPU backend.
    #[default]
    Cpu,
    /// Vulkan device N (needs the `vulkan` cargo feature): the N-th Vulkan adapter, discrete
    /// GPUs first, then integrated, virtual and CPU (software: Mesa's lavapipe) adapters.
    Vulkan(usize),
}

impl Device {
    /// Whether this build can train on Vulkan devices.
    pub const VULKAN_AVAILABLE: bool = cfg!(any(feature = "vulkan", feature = "wgpu"));

    fn check(&self) -> Result<(), ModelError> {
        match self {
            Device::Cpu => Ok(()),
            Device::Vulkan(_) if Self::VULKAN_AVAILABLE => Ok(()),
            Device::Vulkan(_) => Err(no_vulkan()),
        }
    }

    /// The Vulkan adapters this machine offers, in the order `vulkan:N` counts them (discrete
    /// GPUs, integrated, virtual, CPU). Empty where no Vulkan driver (or no `libvulkan.so.1`)
    /// is installed. Needs the `vulkan` or the `wgpu` feature.
    #[cfg(feature = "vulkan")]
    pub fn vulkan_devices() -> Vec<burn::tensor::Device> {
        burn::tensor::Device::enumerate(burn::tensor::DeviceType::Vulkan).to_vec()
    }

    /// The wgpu adapters (the `wgpu` feature without `vulkan`: WGSL kernels) on the graphics
    /// API wgpu picks, Vulkan first on Linux, in the order `vulkan:N` counts them.
    #[cfg(all(feature = "wgpu", not(feature = "vulkan")))]
    pub fn vulkan_devices() -> Vec<burn::tensor::Device> {
        burn::tensor::Device::enumerate(burn::tensor::DeviceType::Wgpu).to_vec()
    }

    /// The burn device (autodiff not enabled).
    pub(crate) fn burn(&self) -> Result<burn::tensor::Device, ModelError> {
        match *self {
            Device::Cpu => Ok(burn::tensor::Device::flex()),
            #[cfg(any(feature = "vulkan", feature = "wgpu"))]
            Device::Vulkan(i) => {
                let found = Self::vulkan_devices();
                let n = found.len();
                found.into_iter().nth(i).ok_or_else(|| {
                    ModelError::InvalidParams(format!(
                        "device: vulkan:{i} requested, but this machine has {n} Vulkan \
                         device(s){}",
                        if n == 0 {
                            " (install a Vulkan driver: the GPU vendor's, or Mesa's lavapipe, \
                             Debian `libvulkan1 mesa-vulkan-drivers`)"
                        } else {
                            ""
                        }
                    ))
                })
            }
            #[cfg(not(any(feature = "vulkan", feature = "wgpu")))]
            Device::Vulkan(_) => Err(no_vulkan()),
        }
    }
}

fn no_vulkan() -> ModelError {
    ModelError::InvalidParams(
        "device: Vulkan requested, but proprio-neural was built without its `vulkan` or `wgpu` \
         feature (rebuild with `--features vulkan` or `--features wgpu`, or \
         `--features proprio-neural/wgpu`)"
            .into(),
    )
}

impl fmt::Display for Device {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Device::Cpu => f.write_str("cpu"),
            Device::Vulkan(i) => write!(f, "vulkan:{i}"),
        }
    }
}

impl FromStr for Device {
    type Err = ModelError;
    /// `cpu`, `vulkan` (device 0) or `vulkan:N`; Vulkan is refused when the `vulkan` and `wgpu` features
    /// are off. `cuda` is refused with a pointer to `vulkan` (README, "Backends").
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim().to_ascii_lowercase();
        let dev = if s == "cpu" {
            Device::Cpu
        } else if s == "vulkan" {
            Device::Vulkan(0)
        } else if let Some(n) = s.strip_prefix("vulkan:") {
            Device::Vulkan(n.parse().map_err(|_| {
                ModelError::InvalidParams(format!("device: bad Vulkan index in `{s}`"))
            })?)
        } else if s == "cuda" || s.starts_with("cuda:") {
            return Err(ModelError::InvalidParams(format!(
                "device: `{s}`: the CUDA backend was dropped (burn's cuda feature downloads \
                 LLVM at build time); use `vulkan` (NVIDIA's driver ships Vulkan), built \
                 with the `vulkan` feature"
            )));
        } else {
            return Err(ModelError::InvalidParams(format!(
                "device: unknown device `{s}` (expected cpu, vulkan or vulkan:N)"
            )));
        };
        dev.check()?;
        Ok(dev)
    }
}

/// Which weights the L1 penalty `λ·Σ|w|` covers (biases never are).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum L1Scope {
    /// Every weight matrix and kernel (Keras `kernel_regularizer` on every layer).
    All,
    /// Only the softmax output layer.
    Head,
}

impl FromStr for L1Scope {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "all" => Ok(L1Scope::All),
            "head" => Ok(L1Scope::Head),
            _ => Err(ModelError::InvalidParams(format!(
                "l1 scope: unknown `{s}` (expected all or head)"
            ))),
        }
    }
}

/// Initialiser of the hidden layers' kernels (FC-NN Dense layers, TCN convolutions; the
/// LSTM keeps Keras' LSTM initialisers and the softmax layer is always Glorot-uniform).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum WeightInit {
    /// `U(±sqrt(6 / (fan_in + fan_out)))`, Keras' default for Dense and Conv1D.
    GlorotUniform,
    /// Normal of deviation `sqrt(2 / fan_in)` truncated at 2σ (Keras' `he_normal`), the
    /// default of keras-tcn's convolutions.
    HeNormal,
}

impl FromStr for WeightInit {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().replace('-', "_").as_str() {
            "glorot" | "glorot_uniform" => Ok(WeightInit::GlorotUniform),
            "he" | "he_normal" => Ok(WeightInit::HeNormal),
            _ => Err(ModelError::InvalidParams(format!(
                "init: unknown `{s}` (expected glorot_uniform or he_normal)"
            ))),
        }
    }
}

/// Augmentation of the training batches (never of validation, monitoring or inference).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Augment {
    /// The windows as they are.
    None,
    /// Each training window, each epoch, delayed by a random `k` steps, `k` uniform in
    /// `0..=w/2`, its first state held before it: `x'[t] = x[max(t − k, 0)]`. Where a window
    /// starts is arbitrary (windows are cut at every stride), so its class must not depend on
    /// where in it a motion falls; with few episodes a network otherwise learns the positions.
    /// Holding the first state, rather than rotating the window, adds no jump: a rotation put
    /// the end of a drifting angle next to its start and lowered the FC-NN's cross-validated
    /// accuracy on the OpenHand recordings (README, "Augmentation"). With `k ≤ w/2` the TCN's
    /// last step (29 steps of receptive field) still sees only recorded states when `w ≥ 58`.
    /// Only for windows whose rows are time steps: the trainer declares it
    /// ([`proprio_models::Trainer::needs_time_steps`]), so that windows of statistics, whose
    /// rows a delay would scramble, are refused; `proprio-zoo` defaults to `None` for them.
    Delay,
}

impl FromStr for Augment {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "none" => Ok(Augment::None),
            "delay" => Ok(Augment::Delay),
            _ => Err(ModelError::InvalidParams(format!(
                "augment: unknown `{s}` (expected none or delay)"
            ))),
        }
    }
}

/// Hyper-parameters of a neural classifier; [`NeuralParams::new`] gives the paper's values for
/// the network, each builder method overrides one. [`NeuralParams::check`] validates them.
#[derive(Debug, Clone, PartialEq)]
pub struct NeuralParams {
    pub network: Network,
    /// Maximum number of epochs.
    pub epochs: usize,
    pub batch_size: usize,
    /// Early stopping: epochs without a better validation loss before training stops.
    pub patience: usize,
    /// Initial learning rate of Adam.
    pub lr_start: f64,
    /// Floor of the learning rate (the paper's "terminating" rate).
    pub lr_end: f64,
    /// Reduce-on-plateau: the rate is multiplied by `lr_factor` after `lr_patience` epochs
    /// without a better validation loss, never below `lr_end`.
    pub lr_factor: f64,
    pub lr_patience: usize,
    /// Dropout probability.
    pub dropout: f64,
    /// L1 penalty factor `λ`.
    pub l1: f64,
    pub l1_scope: L1Scope,
    /// Initialiser of the hidden layers' kernels.
    pub hidden_init: WeightInit,
    /// Augmentation of the training batches.
    pub augment: Augment,
    /// Fraction of the episodes held out for validation (whole episodes, per class).
    pub val_fraction: f64,
    /// No validation split (train on everything, monitor the training loss) when some class
    /// would get fewer validation episodes than this.
    pub min_val_episodes: usize,
    /// Units (FC-NN, LSTM) or filters (TCN) of each hidden layer / residual block.
    pub layers: Vec<usize>,
    /// TCN: dilation of each residual block.
    pub dilations: Vec<usize>,
    /// TCN: kernel size of every convolution.
    pub kernel_size: usize,
    pub device: Device,
    /// Optional CSV of per-epoch figures.
    pub log: Option<PathBuf>,
    /// Show a progress bar (only when stderr is a terminal).
    pub progress: bool,
}

impl NeuralParams {
    /// The paper's hyper-parameters for `network` (§IV-B), with this crate's training defaults
    /// (see README): 100 epochs at most, batch 32, early-stopping patience 15, learning rate
    /// halved after 5 epochs without progress, 20 % of the episodes for validation when that
    /// gives every class at least 5 validation episodes (otherwise none).
    pub fn new(network: Network) -> Self {
        let (layers, dropout, l1, l1_scope, lr_start) = match network {
            Network::Fcnn => (vec![128, 64], 0.1, 1e-4, L1Scope::All, 1e-3),
            Network::Lstm => (vec![128, 64, 32], 0.05, 1e-2, L1Scope::Head, 1e-3),
            Network::Tcn => (vec![256, 256, 128], 0.1, 1e-3, L1Scope::Head, 1e-4),
        };
        // Delays keep the FC-NN and the TCN from learning where in the window a motion
        // falls; the LSTM, which reads the window step by step, did not need them and
        // stopped early with them (README, "Augmentation").
        let augment = match network {
            Network::Fcnn | Network::Tcn => Augment::Delay,
            Network::Lstm => Augment::None,
        };
        NeuralParams {
            network,
            epochs: 100,
            batch_size: 32,
            patience: 15,
            lr_start,
            lr_end: 1e-6,
            lr_factor: 0.5,
            lr_patience: 5,
            dropout,
            l1,
            l1_scope,
            hidden_init: WeightInit::GlorotUniform,
            augment,
            val_fraction: 0.2,
            min_val_episodes: 5,
            layers,
            dilations: if network == Network::Tcn {
                vec![1, 2, 4]
            } else {
                vec![]
            },
            kernel_size: 3,
            device: Device::Cpu,
            log: None,
            progress: true,
        }
    }

    pub fn epochs(mut self, epochs: usize) -> Self {
        self.epochs = epochs;
        self
    }
    pub fn batch_size(mut self, batch_size: usize) -> Self {
        self.batch_size = batch_size;
        self
    }
    pub fn patience(mut self, patience: usize) -> Self {
        self.patience = patience;
        self
    }
    /// Start and end (floor) learning rates.
    pub fn learning_rate(mut self, start: f64, end: f64) -> Self {
        self.lr_start = start;
        self.lr_end = end;
        self
    }
    /// Reduce-on-plateau factor and patience (epochs).
    pub fn lr_plateau(mut self, factor: f64, patience: usize) -> Self {
        self.lr_factor = factor;
        self.lr_patience = patience;
        self
    }
    pub fn dropout(mut self, dropout: f64) -> Self {
        self.dropout = dropout;
        self
    }
    pub fn l1(mut self, l1: f64) -> Self {
        self.l1 = l1;
        self
    }
    pub fn l1_scope(mut self, scope: L1Scope) -> Self {
        self.l1_scope = scope;
        self
    }
    /// Smallest number of validation episodes per class for which a validation split is
    /// made (0 or 1: always split).
    pub fn min_val_episodes(mut self, n: usize) -> Self {
        self.min_val_episodes = n;
        self
    }
    pub fn hidden_init(mut self, init: WeightInit) -> Self {
        self.hidden_init = init;
        self
    }
    pub fn augment(mut self, augment: Augment) -> Self {
        self.augment = augment;
        self
    }
    pub fn val_fraction(mut self, fraction: f64) -> Self {
        self.val_fraction = fraction;
        self
    }
    /// Hidden layer sizes (units, or TCN filters per block).
    pub fn layers(mut self, layers: Vec<usize>) -> Self {
        self.layers = layers;
        self
    }
    /// TCN dilations, one per block.
    pub fn dilations(mut self, dilations: Vec<usize>) -> Self {
        self.dilations = dilations;
        self
    }
    pub fn kernel_size(mut self, k: usize) -> Self {
        self.kernel_size = k;
        self
    }
    pub fn device(mut self, device: Device) -> Self {
        self.device = device;
        self
    }
    pub fn log(mut self, path: Option<PathBuf>) -> Self {
        self.log = path;
        self
    }
    pub fn progress(mut self, progress: bool) -> Self {
        self.progress = progress;
        self
    }

    /// Validates every range; the error names the bad parameter.
    pub fn check(self) -> Result<NeuralValidParams, ModelError> {
        let bad =
            |name: &str, msg: String| Err(ModelError::InvalidParams(format!("{name}: {msg}")));
        if self.epochs == 0 {
            return bad("epochs", "must be at least 1".into());
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be at least 1".into());
        }
        if self.patience == 0 {
            return bad("patience", "must be at least 1".into());
        }
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !pos(self.lr_start) {
            return bad(
                "learning_rate",
                format!("start {} must be finite and > 0", self.lr_start),
            );
        }
        if !pos(self.lr_end) || self.lr_end > self.lr_start {
            return bad(
                "learning_rate",
                format!(
                    "end {} must be > 0 and at most the start {}",
                    self.lr_end, self.lr_start
                ),
            );
        }
        if !(self.lr_factor > 0.0 && self.lr_factor < 1.0) {
            return bad("lr_factor", format!("{} must be in (0, 1)", self.lr_factor));
        }
        if self.lr_patience == 0 {
            return bad("lr_patience", "must be at least 1".into());
        }
        if !(self.dropout.is_finite() && (0.0..1.0).contains(&self.dropout)) {
            return bad("dropout", format!("{} must be in [0, 1)", self.dropout));
        }
        if !(self.l1.is_finite() && self.l1 >= 0.0) {
            return bad("l1", format!("{} must be finite and >= 0", self.l1));
        }
        if !(self.val_fraction.is_finite() && (0.0..=0.5).contains(&self.val_fraction)) {
            return bad(
                "val_fraction",
                format!("{} must be in [0, 0.5]", self.val_fraction),
            );
        }
        if self.layers.is_empty() || self.layers.contains(&0) {
            return bad(
                "layers",
                format!("{:?} must be non-empty sizes >= 1", self.layers),
            );
        }
        if self.network == Network::Tcn {
            if self.dilations.len() != self.layers.len() || self.dilations.contains(&0) {
                return bad(
                    "dilations",
                    format!(
                        "{:?} must give one dilation >= 1 per TCN block ({} blocks)",
                        self.dilations,
                        self.layers.len()
                    ),
                );
            }
            if self.kernel_size == 0 {
                return bad("kernel_size", "must be at least 1".into());
            }
        }
        self.device.check()?;
        Ok(NeuralValidParams(self))
    }
}

/// Checked [`NeuralParams`]: the [`proprio_models::Trainer`] of the networks.
#[derive(Debug, Clone, PartialEq)]
pub struct NeuralValidParams(pub(crate) NeuralParams);

impl NeuralValidParams {
    pub fn params(&self) -> &NeuralParams {
        &self.0
    }
}
