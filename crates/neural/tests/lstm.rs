//! The fused LSTM layer (`src/lstm.rs`) against burn's step-by-step layer (outputs, and
//! gradients through burn's autodiff), against central finite differences of an f64 LSTM,
//! and in a tiny training run.

use burn::module::Param;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Gradients, Tensor, TensorData};
use proprio_neural::lstm::{fused, reference, supported, CHUNK};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rand_vec(n: usize, scale: f32, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..n)
        .map(|_| (rng.random::<f32>() * 2.0 - 1.0) * scale)
        .collect()
}

/// Values of a layer: input `[b, t, c]`, kernels `[c, 4h]`, `[h, 4h]`, bias `[4h]`.
struct Case {
    b: usize,
    t: usize,
    c: usize,
    h: usize,
    x: Vec<f32>,
    wx: Vec<f32>,
    wh: Vec<f32>,
    bias: Vec<f32>,
}

impl Case {
    fn new(b: usize, t: usize, c: usize, h: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Case {
            b,
            t,
            c,
            h,
            x: rand_vec(b * t * c, 1.5, &mut rng),
            wx: rand_vec(c * 4 * h, 0.8, &mut rng),
            wh: rand_vec(h * 4 * h, 0.8, &mut rng),
            bias: rand_vec(4 * h, 0.5, &mut rng),
        }
    }
    fn tensors(&self, dev: &Device, grad: bool) -> [TensorAny; 4] {
        let g = |t: TensorAny| if grad { t.require_grad() } else { t };
        [
            g(TensorAny::D3(Tensor::from_data(
                TensorData::new(self.x.clone(), [self.b, self.t, self.c]),
                dev,
            ))),
            g(TensorAny::D2(Tensor::from_data(
                TensorData::new(self.wx.clone(), [self.c, 4 * self.h]),
                dev,
            ))),
            g(TensorAny::D2(Tensor::from_data(
                TensorData::new(self.wh.clone(), [self.h, 4 * self.h]),
                dev,
            ))),
            g(TensorAny::D1(Tensor::from_data(
                TensorData::new(self.bias.clone(), [4 * self.h]),
                dev,
            ))),
        ]
    }
}

#[derive(Clone)]
enum TensorAny {
    D1(Tensor<1>),
    D2(Tensor<2>),
    D3(Tensor<3>),
}

impl TensorAny {
    fn require_grad(self) -> Self {
        match self {
            TensorAny::D1(t) => TensorAny::D1(t.require_grad()),
            TensorAny::D2(t) => TensorAny::D2(t.require_grad()),
            TensorAny::D3(t) => TensorAny::D3(t.require_grad()),
        }
    }
    fn d1(&self) -> Tensor<1> {
        match self {
            TensorAny::D1(t) => t.clone(),
            _ => panic!("rank"),
        }
    }
    fn d2(&self) -> Tensor<2> {
        match self {
            TensorAny::D2(t) => t.clone(),
            _ => panic!("rank"),
        }
    }
    fn d3(&self) -> Tensor<3> {
        match self {
            TensorAny::D3(t) => t.clone(),
            _ => panic!("rank"),
        }
    }
    /// The gradient, zeros where burn has none (the reference never reads `wh` over one step).
    fn grad(&self, grads: &Gradients) -> Vec<f32> {
        let v = |d: TensorData| d.convert::<f32>().try_into_vec::<f32>().unwrap();
        let (g, n) = match self {
            TensorAny::D1(t) => (
                t.grad(grads).map(|g| v(g.into_data())),
                t.shape().num_elements(),
            ),
            TensorAny::D2(t) => (
                t.grad(grads).map(|g| v(g.into_data())),
                t.shape().num_elements(),
            ),
            TensorAny::D3(t) => (
                t.grad(grads).map(|g| v(g.into_data())),
                t.shape().num_elements(),
            ),
        };
        g.unwrap_or_else(|| vec![0.0; n])
    }
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .unwrap()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

type LayerFn = fn(Tensor<3>, Tensor<2>, Tensor<2>, Tensor<1>, bool) -> Tensor<3>;

fn run_fused(x: Tensor<3>, wx: Tensor<2>, wh: Tensor<2>, b: Tensor<1>, last: bool) -> Tensor<3> {
    fused(x, wx, wh, b, last).expect("fused layer runs on flex")
}

/// Sizes `(b, t, c, h)`: one partial chunk, several chunks with a partial last one, one step,
/// single rows (the one-window path, with and without a full block of 128 gate outputs), a
/// last chunk of one row.
const SIZES: [(usize, usize, usize, usize); 7] = [
    (3, 6, 4, 5),
    (CHUNK * 2 + 5, 9, 3, 8),
    (2, 1, 2, 3),
    (1, 12, 4, 16),
    (1, 5, 3, 40),
    (CHUNK + 1, 4, 2, 33),
    (CHUNK, 4, 6, 2),
];

#[test]
fn fused_forward_equals_burn_reference() {
    let dev = Device::flex();
    for (k, &(b, t, c, h)) in SIZES.iter().enumerate() {
        let case = Case::new(b, t, c, h, k as u64);
        for last in [false, true] {
            let [x, wx, wh, bias] = case.tensors(&dev, false);
            assert!(supported(&x.d3()));
            let run = |f: LayerFn| values(f(x.d3(), wx.d2(), wh.d2(), bias.d1(), last));
            let (a, r) = (run(run_fused), run(reference));
            assert_eq!(a.len(), b * if last { 1 } else { t } * h);
            let d = max_diff(&a, &r);
            assert!(d <= 1e-5, "forward {b}x{t}x{c}, h {h}, last {last}: {d}");
        }
    }
    // On the autodiff device too (the training path), before any backward pass.
    let dev = Device::flex().autodiff();
    let case = Case::new(5, 7, 3, 4, 11);
    let [x, wx, wh, bias] = case.tensors(&dev, true);
    let a = values(run_fused(x.d3(), wx.d2(), wh.d2(), bias.d1(), false));
    let r = values(reference(x.d3(), wx.d2(), wh.d2(), bias.d1(), false));
    assert!(max_diff(&a, &r) <= 1e-5);
}

/// `L = Σ y ⊙ G` for fixed random `G`, and its gradients w.r.t. input, kernels and bias
/// through burn's autodiff.
fn loss_and_grads(case: &Case, f: LayerFn, last: bool) -> (f32, [Vec<f32>; 4]) {
    let dev = Device::flex().autodiff();
    let ts = case.tensors(&dev, true);
    let [x, wx, wh, bias] = &ts;
    let y = f(x.d3(), wx.d2(), wh.d2(), bias.d1(), last);
    let dims = y.dims();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let g = Tensor::<3>::from_data(
        TensorData::new(rand_vec(dims.iter().product(), 1.0, &mut rng), dims),
        &dev,
    );
    let loss = (y * g).sum();
    let value = values(loss.clone())[0];
    let grads = loss.backward();
    (value, ts.each_ref().map(|t| t.grad(&grads)))
}

#[test]
fn fused_gradients_equal_burn_autodiff_of_the_reference() {
    for (k, &(b, t, c, h)) in SIZES.iter().enumerate() {
        let case = Case::new(b, t, c, h, 20 + k as u64);
        for last in [false, true] {
            let (la, ga) = loss_and_grads(&case, run_fused, last);
            let (lr, gr) = loss_and_grads(&case, reference, last);
            assert!(
                (la - lr).abs() <= 1e-4 * lr.abs().max(1.0),
                "loss {la} vs {lr}"
            );
            for (name, (a, r)) in ["x", "wx", "wh", "b"].iter().zip(ga.iter().zip(&gr)) {
                let scale = r.iter().fold(1.0f32, |m, v| m.max(v.abs()));
                let d = max_diff(a, r);
                assert!(
                    d <= 2e-5 * scale,
                    "d{name} {b}x{t}x{c}, h {h}, last {last}: {d} (scale {scale})"
                );
            }
        }
    }
}

/// A plain f64 LSTM (gates i, f, o, g along 4h), the loss `Σ y ⊙ G` as above.
fn loss_f64(
    case: &Case,
    x: &[f64],
    wx: &[f64],
    wh: &[f64],
    bias: &[f64],
    gw: &[f64],
    last: bool,
) -> f64 {
    let (b, t, c, h) = (case.b, case.t, case.c, case.h);
    let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
    let mut loss = 0.0;
    for r in 0..b {
        let mut hs = vec![0.0; h];
        let mut cs = vec![0.0; h];
        for s in 0..t {
            let mut g = bias.to_vec();
            for (q, gq) in g.iter_mut().enumerate() {
                for k in 0..c {
                    *gq += x[(r * t + s) * c + k] * wx[k * 4 * h + q];
                }
                for k in 0..h {
                    *gq += hs[k] * wh[k * 4 * h + q];
                }
            }
            for j in 0..h {
                let (i, f, o, gg) = (
                    sig(g[j]),
                    sig(g[h + j]),
                    sig(g[2 * h + j]),
                    g[3 * h + j].tanh(),
                );
                cs[j] = f * cs[j] + i * gg;
                hs[j] = o * cs[j].tanh();
            }
            let so = if last {
                (s == t - 1).then_some(0)
            } else {
                Some(s)
            };
            if let Some(so) = so {
                let t_out = if last { 1 } else { t };
                for j in 0..h {
                    loss += hs[j] * gw[(r * t_out + so) * h + j];
                }
            }
        }
    }
    loss
}

#[test]
fn fused_gradients_match_finite_differences() {
    for (k, &(b, t, c, h)) in [(3, 5, 3, 4), (CHUNK + 2, 3, 2, 3), (1, 6, 2, 2)]
        .iter()
        .enumerate()
    {
        let case = Case::new(b, t, c, h, 40 + k as u64);
        for last in [false, true] {
            let (_, grads) = loss_and_grads(&case, run_fused, last);
            let t_out = if last { 1 } else { t };
            let mut rng = ChaCha8Rng::seed_from_u64(99);
            let gw: Vec<f64> = rand_vec(b * t_out * h, 1.0, &mut rng)
                .into_iter()
                .map(f64::from)
                .collect();
            let f64s = |v: &[f32]| v.iter().map(|&x| x as f64).collect::<Vec<f64>>();
            let mut params = [
                f64s(&case.x),
                f64s(&case.wx),
                f64s(&case.wh),
                f64s(&case.bias),
            ];
            let eps = 1e-5;
            for (p, name) in ["x", "wx", "wh", "b"].iter().enumerate() {
                let mut worst = 0f64;
                for q in 0..params[p].len() {
                    let v = params[p][q];
                    let eval = |dv: f64, params: &mut [Vec<f64>; 4]| {
                        params[p][q] = v + dv;
                        let [x, wx, wh, bias] = &*params;
                        loss_f64(&case, x, wx, wh, bias, &gw, last)
                    };
                    let numeric = (eval(eps, &mut params) - eval(-eps, &mut params)) / (2.0 * eps);
                    params[p][q] = v;
                    let err = (grads[p][q] as f64 - numeric).abs() / numeric.abs().max(1.0);
                    worst = worst.max(err);
                }
                assert!(
                    worst < 1e-4,
                    "d{name} {b}x{t}x{c}, h {h}, last {last}: relative error {worst}"
                );
            }
        }
    }
}

/// Two fused layers and a linear read-out fitted by Adam to a target of the input: the loss
/// falls by more than half in 60 steps.
#[test]
fn tiny_training_run_decreases_the_loss() {
    #[derive(burn::module::Module, Debug)]
    struct Tiny {
        wx1: Param<Tensor<2>>,
        wh1: Param<Tensor<2>>,
        b1: Param<Tensor<1>>,
        wx2: Param<Tensor<2>>,
        wh2: Param<Tensor<2>>,
        b2: Param<Tensor<1>>,
        out: Param<Tensor<2>>,
    }
    let dev = Device::flex().autodiff();
    let (b, t, c, h1, h2) = (CHUNK + 4, 8, 3, 6, 5);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    fn p<const D: usize>(
        shape: [usize; D],
        scale: f32,
        rng: &mut ChaCha8Rng,
        dev: &Device,
    ) -> Param<Tensor<D>> {
        let n = shape.iter().product();
        Param::from_data(TensorData::new(rand_vec(n, scale, rng), shape), dev)
    }
    let r = &mut rng;
    let mut model = Tiny {
        wx1: p([c, 4 * h1], 0.5, r, &dev),
        wh1: p([h1, 4 * h1], 0.3, r, &dev),
        b1: p([4 * h1], 0.0, r, &dev),
        wx2: p([h1, 4 * h2], 0.5, r, &dev),
        wh2: p([h2, 4 * h2], 0.3, r, &dev),
        b2: p([4 * h2], 0.0, r, &dev),
        out: p([h2, 1], 0.5, r, &dev),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let xv = rand_vec(b * t * c, 1.0, &mut rng);
    // Target: the sign of the sum of the first channel over the window.
    let yv: Vec<f32> = (0..b)
        .map(|r| {
            let s: f32 = (0..t).map(|s| xv[(r * t + s) * c]).sum();
            if s > 0.0 {
                0.5
            } else {
                -0.5
            }
        })
        .collect();
    let x = Tensor::<3>::from_data(TensorData::new(xv, [b, t, c]), &dev);
    let y = Tensor::<2>::from_data(TensorData::new(yv, [b, 1]), &dev);
    let mut opt = AdamConfig::new().init();
    let mut losses = Vec::new();
    for _ in 0..60 {
        let h = run_fused(
            x.clone(),
            model.wx1.val(),
            model.wh1.val(),
            model.b1.val(),
            false,
        );
        let h = run_fused(h, model.wx2.val(), model.wh2.val(), model.b2.val(), true);
        let pred = h.reshape([b, h2]).matmul(model.out.val());
        let loss = (pred - y.clone()).powi_scalar(2).mean();
        losses.push(values(loss.clone())[0]);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = opt.step(2e-2, model, grads);
    }
    let (first, last) = (losses[0], *losses.last().unwrap());
    assert!(last < 0.5 * first, "loss {first} -> {last}");
}
