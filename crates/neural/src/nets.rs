//! The three networks as burn modules, written from tensor operations so that weight
//! initialisation and dropout masks come from this crate's seeded generators (burn's own
//! generators are process-global, which would make concurrent fits irreproducible).

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::activation::relu;
#[cfg(test)]
use burn::tensor::module::conv1d;
#[cfg(test)]
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, RngCore};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::params::{L1Scope, Network, WeightInit};

/// Everything needed to rebuild a network before loading its weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Arch {
    pub network: Network,
    /// Window length and channels.
    pub w: usize,
    pub c: usize,
    pub n_classes: usize,
    pub layers: Vec<usize>,
    pub dilations: Vec<usize>,
    pub kernel_size: usize,
}

/// Seeded initialiser: Glorot-uniform (Keras' default for kernels) or He-normal (keras-tcn's
/// default for its convolutions) for the hidden layers' kernels as `hidden` says, Glorot-uniform
/// for the softmax layer; biases start at zero.
pub(crate) struct Init {
    pub rng: ChaCha8Rng,
    pub hidden: WeightInit,
}

impl Init {
    /// Keras' `he_normal`: a normal of deviation `sqrt(2 / fan_in)` truncated at two
    /// deviations (the deviation corrected for the truncation, as Keras does).
    fn he_normal(&mut self, n: usize, fan_in: usize) -> Vec<f32> {
        let sd = (2.0 / fan_in as f64).sqrt() / 0.879_625_661_034_239_8;
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            // Box-Muller, both values; rejection outside ±2.
            let u1 = 1.0 - self.rng.random::<f64>();
            let u2 = self.rng.random::<f64>();
            let r = (-2.0 * u1.ln()).sqrt();
            let a = std::f64::consts::TAU * u2;
            for z in [r * a.cos(), r * a.sin()] {
                if z.abs() <= 2.0 && out.len() < n {
                    out.push((z * sd) as f32);
                }
            }
        }
        out
    }
    /// A hidden layer's kernel, initialised as `self.hidden` says.
    fn kernel(&mut self, n: usize, fan_in: usize, fan_out: usize) -> Vec<f32> {
        match self.hidden {
            WeightInit::GlorotUniform => self.glorot(n, fan_in, fan_out),
            WeightInit::HeNormal => self.he_normal(n, fan_in),
        }
    }
    fn uniform(&mut self, n: usize, limit: f64) -> Vec<f32> {
        (0..n)
            .map(|_| (self.rng.random::<f64>() * 2.0 - 1.0) as f32 * limit as f32)
            .collect()
    }
    fn glorot(&mut self, n: usize, fan_in: usize, fan_out: usize) -> Vec<f32> {
        self.uniform(n, (6.0 / (fan_in + fan_out) as f64).sqrt())
    }
}

fn param<const D: usize>(values: Vec<f32>, shape: [usize; D], dev: &Device) -> Param<Tensor<D>> {
    Param::from_data(TensorData::new(values, shape), dev)
}

/// Inverted dropout with masks drawn from a seeded generator; `None` at inference.
pub(crate) struct Dropper {
    pub rng: ChaCha8Rng,
    pub p: f64,
}

impl Dropper {
    /// An inverted-dropout mask of `shape` (`None` when `p` is 0).
    fn mask<const D: usize>(&mut self, shape: [usize; D], dev: &Device) -> Option<Tensor<D>> {
        if self.p <= 0.0 {
            return None;
        }
        let n: usize = shape.iter().product();
        let threshold = (self.p * 4294967296.0) as u64;
        let keep = (1.0 / (1.0 - self.p)) as f32;
        let mask: Vec<f32> = (0..n)
            .map(|_| {
                if (self.rng.next_u32() as u64) < threshold {
                    0.0
                } else {
                    keep
                }
            })
            .collect();
        Some(Tensor::<D>::from_data(TensorData::new(mask, shape), dev))
    }

    /// `x * mask`, the mask of shape `mask_shape` (broadcast over dimensions of size 1).
    fn apply<const D: usize>(&mut self, x: Tensor<D>, mask_shape: [usize; D]) -> Tensor<D> {
        match self.mask(mask_shape, &x.device()) {
            Some(m) => x * m,
            None => x,
        }
    }
}

fn drop_opt<const D: usize>(
    drop: &mut Option<&mut Dropper>,
    x: Tensor<D>,
    mask_shape: [usize; D],
) -> Tensor<D> {
    match drop {
        Some(d) => d.apply(x, mask_shape),
        None => x,
    }
}

/// Fully-connected layer `x·W + b`, `W` of shape `[in, out]`.
#[derive(Module, Debug)]
pub(crate) struct Dense {
    pub w: Param<Tensor<2>>,
    pub b: Param<Tensor<1>>,
}

impl Dense {
    /// The softmax layer (always Glorot-uniform).
    fn new(n_in: usize, n_out: usize, init: &mut Init, dev: &Device) -> Self {
        Dense {
            w: param(init.glorot(n_in * n_out, n_in, n_out), [n_in, n_out], dev),
            b: param(vec![0.0; n_out], [n_out], dev),
        }
    }
    /// A hidden layer (initialised as `init.hidden` says).
    fn hidden(n_in: usize, n_out: usize, init: &mut Init, dev: &Device) -> Self {
        Dense {
            w: param(init.kernel(n_in * n_out, n_in, n_out), [n_in, n_out], dev),
            b: param(vec![0.0; n_out], [n_out], dev),
        }
    }
    fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        x.matmul(self.w.val()) + self.b.val().unsqueeze::<2>()
    }
    fn l1(&self) -> Tensor<1> {
        self.w.val().abs().sum()
    }
}

/// A network: window batch `[batch, w, c]` to class logits `[batch, m]`.
pub(crate) trait Net: Module {
    fn forward(&self, x: Tensor<3>, drop: Option<&mut Dropper>) -> Tensor<2>;
    /// `Σ|w|` over the weights the scope covers.
    fn l1(&self, scope: L1Scope) -> Tensor<1>;
}

// ---------------------------------------------------------------- FC-NN

#[derive(Module, Debug)]
pub(crate) struct Fcnn {
    pub hidden: Vec<Dense>,
    pub head: Dense,
}

impl Fcnn {
    pub fn new(arch: &Arch, init: &mut Init, dev: &Device) -> Self {
        let mut n_in = arch.w * arch.c;
        let mut hidden = Vec::new();
        for &n in &arch.layers {
            hidden.push(Dense::hidden(n_in, n, init, dev));
            n_in = n;
        }
        let head = Dense::new(n_in, arch.n_classes, init, dev);
        Fcnn { hidden, head }
    }
}

impl Net for Fcnn {
    fn forward(&self, x: Tensor<3>, mut drop: Option<&mut Dropper>) -> Tensor<2> {
        let [b, w, c] = x.dims();
        let mut h = x.reshape([b, w * c]);
        for layer in &self.hidden {
            h = relu(layer.forward(h));
            let shape = h.dims();
            h = drop_opt(&mut drop, h, shape);
        }
        self.head.forward(h)
    }
    fn l1(&self, scope: L1Scope) -> Tensor<1> {
        let mut s = self.head.l1();
        if scope == L1Scope::All {
            for l in &self.hidden {
                s = s + l.l1();
            }
        }
        s
    }
}

// ---------------------------------------------------------------- LSTM

/// One LSTM layer; the four gates (input, forget, output, cell) are fused in one matrix each
/// for the input (`wx`, `[c, 4h]`) and the recurrent state (`wh`, `[h, 4h]`).
#[derive(Module, Debug)]
pub(crate) struct LstmLayer {
    pub wx: Param<Tensor<2>>,
    pub wh: Param<Tensor<2>>,
    pub b: Param<Tensor<1>>,
    pub hidden: usize,
}

impl LstmLayer {
    fn new(n_in: usize, h: usize, init: &mut Init, dev: &Device) -> Self {
        let mut bias = vec![0.0; 4 * h];
        // Keras' unit_forget_bias: the forget gate starts open.
        bias[h..2 * h].iter_mut().for_each(|v| *v = 1.0);
        LstmLayer {
            wx: param(init.glorot(n_in * 4 * h, n_in, 4 * h), [n_in, 4 * h], dev),
            wh: param(
                init.uniform(h * 4 * h, 1.0 / (h as f64).sqrt()),
                [h, 4 * h],
                dev,
            ),
            b: param(bias, [4 * h], dev),
            hidden: h,
        }
    }

    /// Per-step inputs `[b, c]` to per-step hidden states `[b, h]` (only the last one when
    /// `last_only`), from burn's tensor operations step by step: the layer on backends where
    /// the fused layer (`crate::lstm`) does not run, and the reference of its tests.
    fn forward_steps(&self, xs: Vec<Tensor<2>>, last_only: bool) -> Vec<Tensor<2>> {
        crate::lstm::reference_steps(xs, self.wx.val(), self.wh.val(), self.b.val(), last_only)
    }

    /// The fused layer (`crate::lstm::fused`): `[b, t, c]` → `[b, t, h]` (`[b, 1, h]` when
    /// `last_only`); `None` on backends it does not run on.
    fn forward_fused(&self, x: Tensor<3>, last_only: bool) -> Option<Tensor<3>> {
        crate::lstm::fused(x, self.wx.val(), self.wh.val(), self.b.val(), last_only)
    }
}

#[derive(Module, Debug)]
pub(crate) struct LstmNet {
    pub layers: Vec<LstmLayer>,
    pub head: Dense,
}

impl LstmNet {
    pub fn new(arch: &Arch, init: &mut Init, dev: &Device) -> Self {
        let mut n_in = arch.c;
        let mut layers = Vec::new();
        for &h in &arch.layers {
            layers.push(LstmLayer::new(n_in, h, init, dev));
            n_in = h;
        }
        let head = Dense::new(n_in, arch.n_classes, init, dev);
        LstmNet { layers, head }
    }
}

impl LstmNet {
    /// Logits from windows `[b, t, c]`, on fused layers (`fused`, where `crate::lstm::fused`
    /// runs) or step by step from burn's tensor operations; the dropout masks are drawn in the
    /// same order either way.
    fn forward_with(&self, x: Tensor<3>, mut drop: Option<&mut Dropper>, fused: bool) -> Tensor<2> {
        let n = self.layers.len();
        let [b, t, c] = x.dims();
        // Keras' LSTM `dropout`: one mask per sequence on each layer's inputs.
        let x = drop_opt(&mut drop, x, [b, 1, c]);
        if fused && n > 0 {
            // Fused layers (flex): one operation per layer, `[b, t, ·]` between them.
            let mut x = x;
            for (k, layer) in self.layers.iter().enumerate() {
                if k > 0 {
                    let width = x.dims()[2];
                    x = drop_opt(&mut drop, x, [b, 1, width]);
                }
                x = layer
                    .forward_fused(x, k + 1 == n)
                    .expect("fused LSTM on the backend it was checked for");
            }
            let [_, _, h] = x.dims();
            return self.head.forward(x.reshape([b, h]));
        }
        let mut xs: Vec<Tensor<2>> = (0..t)
            .map(|s| x.clone().narrow(1, s, 1).reshape([b, c]))
            .collect();
        for (k, layer) in self.layers.iter().enumerate() {
            if k > 0 {
                if let Some(mask) = drop
                    .as_deref_mut()
                    .and_then(|d| d.mask([b, xs[0].dims()[1]], &xs[0].device()))
                {
                    xs = xs.into_iter().map(|x| x * mask.clone()).collect();
                }
            }
            xs = layer.forward_steps(xs, k + 1 == n);
        }
        self.head.forward(xs.pop().expect("last hidden state"))
    }
}

impl Net for LstmNet {
    fn forward(&self, x: Tensor<3>, drop: Option<&mut Dropper>) -> Tensor<2> {
        let fused = crate::lstm::supported(&x);
        self.forward_with(x, drop, fused)
    }
    fn l1(&self, scope: L1Scope) -> Tensor<1> {
        let mut s = self.head.l1();
        if scope == L1Scope::All {
            for l in &self.layers {
                s = s + l.wx.val().abs().sum() + l.wh.val().abs().sum();
            }
        }
        s
    }
}

// ---------------------------------------------------------------- TCN

/// Causal dilated 1-D convolution: `(k - 1)·d` zeros on the left, none on the right, so the
/// output at step `t` depends on inputs `≤ t` only. Weight `[k·in, out]`: row `j·in + i`
/// holds input channel `i` of tap `j` (tap `j` reads the input `(k − 1 − j)·d` steps back),
/// so that the forward pass is one matrix product with no copy of the kernel.
#[derive(Module, Debug)]
pub(crate) struct CausalConv {
    pub w: Param<Tensor<2>>,
    pub b: Param<Tensor<1>>,
    pub kernel: usize,
    pub dilation: usize,
}

impl CausalConv {
    fn new(n_in: usize, n_out: usize, k: usize, d: usize, init: &mut Init, dev: &Device) -> Self {
        CausalConv {
            w: param(
                init.kernel(n_out * n_in * k, n_in * k, n_out * k),
                [k * n_in, n_out],
                dev,
            ),
            b: param(vec![0.0; n_out], [n_out], dev),
            kernel: k,
            dilation: d,
        }
    }
    /// Channels-last `[b, t, in]` → `[b, t, out]`, as one matrix product: the `k` taps
    /// (the input shifted by `j·d` steps, zeros before the window) side by side,
    /// `[b·t, k·in]`, times the kernel `[k·in, out]`. gemm does the work in the
    /// forward and the backward pass, several times faster on the CPU than burn's direct
    /// `conv1d` (`benches/networks.rs`); a unit test checks it against `conv1d`.
    fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let [b, t, c] = x.dims();
        let (k, d) = (self.kernel, self.dilation);
        let out = self.w.dims()[1];
        let pad = (k - 1) * d;
        let cols = if k == 1 {
            x
        } else {
            let padded = Tensor::cat(vec![Tensor::zeros([b, pad, c], &x.device()), x], 1);
            Tensor::cat(
                (0..k).map(|j| padded.clone().narrow(1, j * d, t)).collect(),
                2,
            )
        };
        let y = cols.reshape([b * t, k * c]).matmul(self.w.val()) + self.b.val().unsqueeze_dim(0);
        y.reshape([b, t, out])
    }
    /// burn's direct convolution, channels-first `[b, in, t]` (the reference of the test).
    #[cfg(test)]
    fn forward_conv1d(&self, x: Tensor<3>) -> Tensor<3> {
        let pad = (self.kernel - 1) * self.dilation;
        let opts = ConvOptions::new_with_padding([1], [(pad, 0)], [self.dilation], 1);
        let [kc, out] = self.w.dims();
        let w = self.w.val().reshape([self.kernel, kc / self.kernel, out]);
        conv1d(x, w.permute([2, 1, 0]), Some(self.b.val()), opts)
    }
    fn l1(&self) -> Tensor<1> {
        self.w.val().abs().sum()
    }
}

/// Residual block: two causal convolutions (ReLU, spatial dropout after each), a 1×1
/// convolution on the shortcut where the channel count changes, ReLU after the sum.
#[derive(Module, Debug)]
pub(crate) struct TcnBlock {
    pub conv1: CausalConv,
    pub conv2: CausalConv,
    pub shortcut: Option<CausalConv>,
}

#[derive(Module, Debug)]
pub(crate) struct Tcn {
    pub blocks: Vec<TcnBlock>,
    pub head: Dense,
}

impl Tcn {
    pub fn new(arch: &Arch, init: &mut Init, dev: &Device) -> Self {
        let k = arch.kernel_size;
        let mut n_in = arch.c;
        let mut blocks = Vec::new();
        for (&f, &d) in arch.layers.iter().zip(&arch.dilations) {
            let conv1 = CausalConv::new(n_in, f, k, d, init, dev);
            let conv2 = CausalConv::new(f, f, k, d, init, dev);
            let shortcut = (n_in != f).then(|| CausalConv::new(n_in, f, 1, 1, init, dev));
            blocks.push(TcnBlock {
                conv1,
                conv2,
                shortcut,
            });
            n_in = f;
        }
        let head = Dense::new(n_in, arch.n_classes, init, dev);
        Tcn { blocks, head }
    }

    /// Features of every step, `[b, filters, t]`, from windows `[b, t, c]`.
    pub fn features(&self, x: Tensor<3>, drop: Option<&mut Dropper>) -> Tensor<3> {
        self.features_last(x, drop).swap_dims(1, 2)
    }

    /// Features of every step, channels last, `[b, t, filters]`.
    fn features_last(&self, x: Tensor<3>, mut drop: Option<&mut Dropper>) -> Tensor<3> {
        let mut h = x;
        for blk in &self.blocks {
            let mut y = relu(blk.conv1.forward(h.clone()));
            let [b, _, f] = y.dims();
            y = drop_opt(&mut drop, y, [b, 1, f]);
            y = relu(blk.conv2.forward(y));
            y = drop_opt(&mut drop, y, [b, 1, f]);
            let res = match &blk.shortcut {
                Some(conv) => conv.forward(h),
                None => h,
            };
            h = relu(y + res);
        }
        h
    }
}

impl Tcn {
    /// Steps the last output depends on: `1 + Σ (k − 1)·d` over every causal convolution
    /// (two per block; the 1×1 shortcuts add none).
    pub fn receptive_field(&self) -> usize {
        1 + self
            .blocks
            .iter()
            .map(|b| {
                (b.conv1.kernel - 1) * b.conv1.dilation + (b.conv2.kernel - 1) * b.conv2.dilation
            })
            .sum::<usize>()
    }

    /// Logits from the channels-last features of the last step, `[b, m]`.
    fn head_of_last(&self, h: Tensor<3>) -> Tensor<2> {
        let [b, t, f] = h.dims();
        self.head.forward(h.narrow(1, t - 1, 1).reshape([b, f]))
    }
}

impl Net for Tcn {
    /// Only the last step is classified, so only the last `receptive_field()` steps are run:
    /// every value the last step depends on lies inside them (no padding reaches it), the
    /// dropout masks are per channel whatever the length, so the logits and the gradients
    /// are those of the whole window, at `receptive_field / w` of the work (29 of 100 steps
    /// with the paper's TCN).
    fn forward(&self, x: Tensor<3>, drop: Option<&mut Dropper>) -> Tensor<2> {
        let [_, t, _] = x.dims();
        let rf = self.receptive_field();
        let x = if t > rf { x.narrow(1, t - rf, rf) } else { x };
        self.head_of_last(self.features_last(x, drop))
    }
    fn l1(&self, scope: L1Scope) -> Tensor<1> {
        let mut s = self.head.l1();
        if scope == L1Scope::All {
            for blk in &self.blocks {
                s = s + blk.conv1.l1() + blk.conv2.l1();
                if let Some(sc) = &blk.shortcut {
                    s = s + sc.l1();
                }
            }
        }
        s
    }
}

// ---------------------------------------------------------------- weights in and out

/// All float parameters, in the module's visiting order.
pub(crate) fn export_weights<M: Module>(m: &M) -> Vec<Vec<f32>> {
    struct V(Vec<Vec<f32>>);
    impl ModuleVisitor for V {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let data = param.val().into_data();
            self.0.push(
                data.convert::<f32>()
                    .try_into_vec::<f32>()
                    .expect("f32 parameter"),
            );
        }
    }
    let mut v = V(Vec::new());
    m.visit(&mut v);
    v.0
}

/// Replaces the parameters, in visiting order, by `weights`; errors on a count or size
/// mismatch.
pub(crate) fn import_weights<M: Module>(
    m: M,
    weights: &[Vec<f32>],
    dev: &Device,
) -> Result<M, String> {
    struct Mp<'a> {
        weights: &'a [Vec<f32>],
        next: usize,
        dev: Device,
        error: Option<String>,
    }
    impl ModuleMapper for Mp<'_> {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let k = self.next;
            self.next += 1;
            let Some(values) = self.weights.get(k) else {
                self.error.get_or_insert(format!("missing parameter {k}"));
                return param;
            };
            let dev = self.dev.clone();
            let shape = param.lazy_shape();
            if shape.num_elements() != values.len() {
                self.error.get_or_insert(format!(
                    "parameter {k} has {} values, the architecture needs {}",
                    values.len(),
                    shape.num_elements()
                ));
                return param;
            }
            let values = values.clone();
            param.map(move |_| Tensor::from_data(TensorData::new(values, shape), &dev))
        }
    }
    let mut mp = Mp {
        weights,
        next: 0,
        dev: dev.clone(),
        error: None,
    };
    let m = m.map(&mut mp);
    if mp.next != weights.len() {
        mp.error.get_or_insert(format!(
            "{} parameters stored, the architecture has {}",
            weights.len(),
            mp.next
        ));
    }
    match mp.error {
        Some(e) => Err(e),
        None => Ok(m),
    }
}

/// One of the three networks, for inference.
#[derive(Debug)]
pub(crate) enum AnyNet {
    Fcnn(Fcnn),
    Lstm(LstmNet),
    Tcn(Tcn),
}

impl AnyNet {
    pub fn new(arch: &Arch, init: &mut Init, dev: &Device) -> Self {
        match arch.network {
            Network::Fcnn => AnyNet::Fcnn(Fcnn::new(arch, init, dev)),
            Network::Lstm => AnyNet::Lstm(LstmNet::new(arch, init, dev)),
            Network::Tcn => AnyNet::Tcn(Tcn::new(arch, init, dev)),
        }
    }

    /// The network of `arch` with the given weights, on `dev`, in inference mode.
    pub fn load(arch: &Arch, weights: &[Vec<f32>], dev: &Device) -> Result<Self, String> {
        use rand::SeedableRng;
        let mut init = Init {
            rng: ChaCha8Rng::seed_from_u64(0),
            hidden: WeightInit::GlorotUniform,
        };
        Ok(match AnyNet::new(arch, &mut init, dev) {
            AnyNet::Fcnn(m) => AnyNet::Fcnn(import_weights(m, weights, dev)?.no_grad()),
            AnyNet::Lstm(m) => AnyNet::Lstm(import_weights(m, weights, dev)?.no_grad()),
            AnyNet::Tcn(m) => AnyNet::Tcn(import_weights(m, weights, dev)?.no_grad()),
        })
    }

    pub fn forward(&self, x: Tensor<3>) -> Tensor<2> {
        match self {
            AnyNet::Fcnn(m) => m.forward(x, None),
            AnyNet::Lstm(m) => m.forward(x, None),
            AnyNet::Tcn(m) => m.forward(x, None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn rand_vec(n: usize, seed: u64) -> Vec<f32> {
        let mut init = Init {
            rng: ChaCha8Rng::seed_from_u64(seed),
            hidden: WeightInit::GlorotUniform,
        };
        init.uniform(n, 1.0)
    }

    /// The TCN run on its receptive field only gives the logits of the whole window (and
    /// its receptive field is exact: one more step would not change them, one fewer would).
    #[test]
    fn tcn_on_its_receptive_field_equals_the_whole_window() {
        let dev = Device::flex();
        let arch = Arch {
            network: Network::Tcn,
            w: 40,
            c: 3,
            n_classes: 4,
            layers: vec![8, 8, 6],
            dilations: vec![1, 2, 4],
            kernel_size: 3,
        };
        let mut init = Init {
            rng: ChaCha8Rng::seed_from_u64(9),
            hidden: WeightInit::GlorotUniform,
        };
        let tcn = Tcn::new(&arch, &mut init, &dev);
        assert_eq!(tcn.receptive_field(), 29);
        let x = Tensor::<3>::from_data(TensorData::new(rand_vec(5 * 40 * 3, 4), [5, 40, 3]), &dev);
        let vec = |t: Tensor<2>| t.into_data().try_into_vec::<f32>().unwrap();
        let full = vec(tcn.head_of_last(tcn.features_last(x.clone(), None)));
        let cropped = vec(tcn.forward(x.clone(), None));
        let max_diff = full
            .iter()
            .zip(&cropped)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(max_diff <= 1e-5, "{max_diff}");
        // Steps before the receptive field do not matter; the first step of it does.
        let perturb = |step: usize| {
            let mut v = rand_vec(5 * 40 * 3, 4);
            for b in 0..5 {
                v[(b * 40 + step) * 3] += 10.0;
            }
            let x = Tensor::<3>::from_data(TensorData::new(v, [5, 40, 3]), &dev);
            vec(tcn.head_of_last(tcn.features_last(x, None)))
        };
        assert_eq!(perturb(40 - 29 - 1), full);
        assert_ne!(perturb(40 - 29), full);
    }

    /// The LSTM network on fused layers gives the logits of the step-by-step network, at
    /// inference and in training with dropout (the same masks, drawn in the same order), and
    /// the same gradients for every parameter: the same model, whichever path runs it.
    #[test]
    fn fused_lstm_net_equals_the_step_by_step_net() {
        let arch = Arch {
            network: Network::Lstm,
            w: 12,
            c: 3,
            n_classes: 4,
            layers: vec![6, 5, 4],
            dilations: Vec::new(),
            kernel_size: 0,
        };
        let (b, w, c) = (19, arch.w, arch.c);
        let vec2 = |t: Tensor<2>| t.into_data().try_into_vec::<f32>().unwrap();
        let close = |p: &[f32], q: &[f32], what: &str| {
            assert_eq!(p.len(), q.len());
            for (x, y) in p.iter().zip(q) {
                assert!((x - y).abs() <= 1e-5, "{what}: {x} vs {y}");
            }
        };
        // Inference (flex without autodiff).
        let dev = Device::flex();
        let mut init = Init {
            rng: ChaCha8Rng::seed_from_u64(2),
            hidden: WeightInit::GlorotUniform,
        };
        let net = LstmNet::new(&arch, &mut init, &dev);
        let x = Tensor::<3>::from_data(TensorData::new(rand_vec(b * w * c, 5), [b, w, c]), &dev);
        assert!(crate::lstm::supported(&x));
        let fused = vec2(net.forward_with(x.clone(), None, true));
        let steps = vec2(net.forward_with(x, None, false));
        close(&fused, &steps, "inference logits");
        // Training: dropout on, gradients of every parameter.
        let dev = Device::flex().autodiff();
        let mut init = Init {
            rng: ChaCha8Rng::seed_from_u64(2),
            hidden: WeightInit::GlorotUniform,
        };
        let net = LstmNet::new(&arch, &mut init, &dev);
        let x = Tensor::<3>::from_data(TensorData::new(rand_vec(b * w * c, 5), [b, w, c]), &dev);
        let g = Tensor::<2>::from_data(TensorData::new(rand_vec(b * 4, 6), [b, 4]), &dev);
        let run = |fused: bool| {
            let mut drop = Dropper {
                rng: ChaCha8Rng::seed_from_u64(1),
                p: 0.3,
            };
            let logits = net.forward_with(x.clone(), Some(&mut drop), fused);
            let grads = (logits.clone() * g.clone()).sum().backward();
            let mut out = vec![vec2(logits)];
            fn grad<const D: usize>(
                p: &Param<Tensor<D>>,
                grads: &burn::tensor::Gradients,
            ) -> Vec<f32> {
                p.val()
                    .grad(grads)
                    .unwrap()
                    .into_data()
                    .try_into_vec::<f32>()
                    .unwrap()
            }
            let grad2 = |p: &Param<Tensor<2>>| grad(p, &grads);
            let grad1 = |p: &Param<Tensor<1>>| grad(p, &grads);
            for l in &net.layers {
                out.extend([grad2(&l.wx), grad2(&l.wh), grad1(&l.b)]);
            }
            out.extend([grad2(&net.head.w), grad1(&net.head.b)]);
            out
        };
        let (fused, steps) = (run(true), run(false));
        for (k, (p, q)) in fused.iter().zip(&steps).enumerate() {
            close(
                p,
                q,
                &format!("training output {k} (logits, then gradients)"),
            );
        }
    }

    /// He-normal kernels: zero mean, deviation `sqrt(2 / fan_in)`, nothing beyond the
    /// truncation at two (uncorrected) deviations.
    #[test]
    fn he_normal_has_the_keras_moments() {
        let mut init = Init {
            rng: ChaCha8Rng::seed_from_u64(5),
            hidden: WeightInit::HeNormal,
        };
        let fan_in = 50;
        let v = init.kernel(200_000, fan_in, 7);
        let n = v.len() as f64;
        let mean = v.iter().map(|&x| x as f64).sum::<f64>() / n;
        let sd = (v.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / n).sqrt();
        let target = (2.0 / fan_in as f64).sqrt();
        assert!(mean.abs() < 1e-3, "mean {mean}");
        assert!((sd / target - 1.0).abs() < 0.01, "sd {sd} vs {target}");
        let bound = 2.0 * target / 0.879_625_661_034_239_8;
        assert!(v.iter().all(|&x| (x as f64).abs() <= bound + 1e-6));
        let mut glorot = Init {
            rng: ChaCha8Rng::seed_from_u64(5),
            hidden: WeightInit::GlorotUniform,
        };
        let limit = (6.0f64 / 57.0).sqrt() as f32;
        assert!(glorot.kernel(1000, 50, 7).iter().all(|x| x.abs() <= limit));
    }

    /// The causal convolution as one matrix product (channels last) equals burn's `conv1d`
    /// with causal padding (channels first), in the outputs and in the gradients of input,
    /// kernel and bias, for 1×1 and dilated kernels.
    #[test]
    fn matmul_convolution_equals_conv1d() {
        let dev = Device::flex().autodiff();
        for (c, o, k, d) in [(3, 4, 3, 2), (5, 2, 1, 1), (2, 3, 3, 4), (4, 4, 2, 1)] {
            let (b, t) = (2, 11);
            let mut init = Init {
                rng: ChaCha8Rng::seed_from_u64(7),
                hidden: WeightInit::GlorotUniform,
            };
            let mut conv = CausalConv::new(c, o, k, d, &mut init, &dev);
            // A non-zero bias, so that its gradient and its broadcast are checked too.
            conv.b = param(rand_vec(o, 8), [o], &dev);
            let xv = rand_vec(b * t * c, 1);
            let gv = rand_vec(b * t * o, 3);
            let vec = |t: Tensor<3>| t.into_data().try_into_vec::<f32>().unwrap();
            let run = |direct: bool| {
                let x = Tensor::<3>::from_data(TensorData::new(xv.clone(), [b, t, c]), &dev)
                    .require_grad();
                let g = Tensor::<3>::from_data(TensorData::new(gv.clone(), [b, t, o]), &dev);
                let y = if direct {
                    conv.forward_conv1d(x.clone().swap_dims(1, 2))
                        .swap_dims(1, 2)
                } else {
                    conv.forward(x.clone())
                };
                let grads = (y.clone() * g).sum().backward();
                let gw = conv.w.val().grad(&grads).unwrap().into_data();
                let gb = conv.b.val().grad(&grads).unwrap().into_data();
                (
                    vec(y),
                    vec(x.grad(&grads).unwrap()),
                    gw.try_into_vec::<f32>().unwrap(),
                    gb.try_into_vec::<f32>().unwrap(),
                )
            };
            let (a, e) = (run(false), run(true));
            let close = |p: &[f32], q: &[f32], what: &str| {
                assert_eq!(p.len(), q.len());
                for (x, y) in p.iter().zip(q) {
                    assert!(
                        (x - y).abs() <= 1e-5,
                        "{what} (c {c} o {o} k {k} d {d}): {x} vs {y}"
                    );
                }
            };
            close(&a.0, &e.0, "output");
            close(&a.1, &e.1, "input gradient");
            close(&a.2, &e.2, "kernel gradient");
            close(&a.3, &e.3, "bias gradient");
        }
    }

    /// Gradients through a convolution with asymmetric (causal) padding equal those through
    /// explicit left zero-padding and a valid convolution.
    #[test]
    fn backward_through_causal_padding() {
        let dev = Device::flex().autodiff();
        let (b, c, t, o, k, d) = (2, 3, 9, 4, 3, 2);
        let pad = (k - 1) * d;
        let xv = rand_vec(b * c * t, 1);
        let wv = rand_vec(o * c * k, 2);
        let gv = rand_vec(b * o * t, 3);
        let run = |explicit: bool| {
            let x =
                Tensor::<3>::from_data(TensorData::new(xv.clone(), [b, c, t]), &dev).require_grad();
            let w =
                Tensor::<3>::from_data(TensorData::new(wv.clone(), [o, c, k]), &dev).require_grad();
            let y = if explicit {
                let z = Tensor::<3>::zeros([b, c, pad], &dev);
                let xp = Tensor::cat(vec![z, x.clone()], 2);
                conv1d(xp, w.clone(), None, ConvOptions::new([1], [0], [d], 1))
            } else {
                let opts = ConvOptions::new_with_padding([1], [(pad, 0)], [d], 1);
                conv1d(x.clone(), w.clone(), None, opts)
            };
            assert_eq!(y.dims(), [b, o, t]);
            let g = Tensor::<3>::from_data(TensorData::new(gv.clone(), [b, o, t]), &dev);
            let grads = (y.clone() * g).sum().backward();
            let gx = x
                .grad(&grads)
                .unwrap()
                .into_data()
                .try_into_vec::<f32>()
                .unwrap();
            let gw = w
                .grad(&grads)
                .unwrap()
                .into_data()
                .try_into_vec::<f32>()
                .unwrap();
            (y.into_data().try_into_vec::<f32>().unwrap(), gx, gw)
        };
        let (ya, gxa, gwa) = run(false);
        let (yb, gxb, gwb) = run(true);
        let close = |a: &[f32], b: &[f32]| {
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() < 1e-5, "{x} vs {y}");
            }
        };
        close(&ya, &yb);
        close(&gxa, &gxb);
        close(&gwa, &gwb);
        // The gradient reaches every input step.
        assert!(gxa.iter().all(|v| v.is_finite()));
        assert!(gxa.iter().any(|v| *v != 0.0));
    }
}
