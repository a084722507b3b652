//! The fused LSTM layer: a whole layer over all `t` steps as one operation on flex's f32
//! buffers, with a hand-written backward through time registered as one custom autodiff step.
//!
//! burn's step-by-step layer (`reference`) costs ~17 tensor operations per step, each with
//! burn's dispatch and, in training, autodiff bookkeeping (3 layers × 100 steps × 17 nodes
//! per batch). Here one layer is one node: the forward pass computes the input projection of
//! every step in one matrix product (`[t·b, c] × [c, 4h]`), then per step one recurrent product
//! (`[b, h] × [h, 4h]`, all four gates at once) and the cell's element-wise part, keeping the
//! gates, the cell states and the hidden states for the backward pass; the backward pass runs
//! the recurrence backwards (one `[b, 4h] × [4h, h]` product per step) and computes the weight
//! gradients as three products over all steps at once. Matrix products are gemm's (the
//! kernels flex uses; `whᵀ` is copied once per backward pass so that gemm does not repack `wh`
//! at every step), except the recurrent product of a single row (one window at inference),
//! which has its own matrix-vector loop; that loop and the element-wise ones (the gates'
//! sigmoid and tanh from a branch-free `exp`) are compiled for AVX-512 and for AVX2/FMA and
//! chosen at run time. The batch is cut into fixed chunks of [`CHUNK`] rows that run in
//! parallel (the recurrence of one row never reads another's), so the result does not depend
//! on the number of threads.
//!
//! Same mathematics as `reference` (gates input, forget, output, cell in this order along the
//! `4h` axis; `c₀ = h₀ = 0`); `tests/lstm.rs` checks the outputs and the gradients of input,
//! kernels and bias against it and against finite differences. Tensors on another backend
//! (Vulkan) or an autodiff context other than burn's default (gradient checkpointing) get
//! `None` from [`fused`], and the caller runs `reference`.
//!
//! Public but hidden: the integration tests compare the two paths.

use std::borrow::Cow;
use std::sync::Arc;

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, Flex};
use burn::tensor::activation::{sigmoid, tanh};
use burn::tensor::{DType, Tensor, TensorData};
use rayon::prelude::*;

/// Batch rows per chunk of the recurrence (chunks run in parallel; fixed, so that results do
/// not depend on the thread count).
pub const CHUNK: usize = 16;

type Ad = Autodiff<Flex, NoCheckpointing>;

/// Whether [`fused`] runs on tensors where `x` lives (flex, plain or with burn's default
/// autodiff, f32).
pub fn supported(x: &Tensor<3>) -> bool {
    let t = x.clone();
    if let Ok(p) = t.clone().try_into_primitive::<Flex>() {
        return p.dtype() == DType::F32;
    }
    match t.try_into_primitive::<Ad>() {
        Ok(p) => p.primitive().dtype() == DType::F32,
        Err(_) => false,
    }
}

/// One LSTM layer over a batch of sequences: `x` `[b, t, c]`, kernels `wx` `[c, 4h]` and `wh`
/// `[h, 4h]`, bias `[4h]` → hidden states `[b, t, h]`, or `[b, 1, h]` (the last step) when
/// `last_only`. `None` when the tensors are not f32 on flex (see the module's text).
pub fn fused(
    x: Tensor<3>,
    wx: Tensor<2>,
    wh: Tensor<2>,
    b: Tensor<1>,
    last_only: bool,
) -> Option<Tensor<3>> {
    if !supported(&x) {
        return None;
    }
    // Plain flex: inference, no graph.
    if let Ok(xp) = x.clone().try_into_primitive::<Flex>() {
        let wxp = wx.try_into_primitive::<Flex>().ok()?;
        let whp = wh.try_into_primitive::<Flex>().ok()?;
        let bp = b.try_into_primitive::<Flex>().ok()?;
        let dims = Dims::of(&xp, &whp, last_only);
        let out = forward_untracked(&xp, &wxp, &whp, &bp, dims);
        return Some(Tensor::from_primitive::<Flex>(out));
    }
    let xa = x.try_into_primitive::<Ad>().ok()?;
    let wxa = wx.try_into_primitive::<Ad>().ok()?;
    let wha = wh.try_into_primitive::<Ad>().ok()?;
    let ba = b.try_into_primitive::<Ad>().ok()?;
    let dims = Dims::of(xa.primitive(), wha.primitive(), last_only);
    let nodes = [xa.node(), wxa.node(), wha.node(), ba.node()];
    let (xp, wxp, whp, bp) = (
        xa.into_primitive(),
        wxa.into_primitive(),
        wha.into_primitive(),
        ba.into_primitive(),
    );
    let out = match LstmBackward
        .prepare::<NoCheckpointing>(nodes)
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => {
            let (out, saved) =
                forward(&f32s(&xp), &f32s(&wxp), &f32s(&whp), &f32s(&bp), dims, true);
            let state = Arc::new(Saved {
                dims,
                chunks: saved,
                wx: f32s(&wxp).into_owned(),
                wh_t: transpose(&f32s(&whp), dims.h, 4 * dims.h),
            });
            prep.finish(state, dims.output(out))
        }
        OpsKind::UnTracked(prep) => prep.finish(forward_untracked(&xp, &wxp, &whp, &bp, dims)),
    };
    Some(Tensor::from_primitive::<Ad>(out))
}

/// The layer's output, nothing saved for a backward pass.
fn forward_untracked(
    x: &FlexTensor,
    wx: &FlexTensor,
    wh: &FlexTensor,
    b: &FlexTensor,
    dims: Dims,
) -> FlexTensor {
    let (out, _) = forward(&f32s(x), &f32s(wx), &f32s(wh), &f32s(b), dims, false);
    dims.output(out)
}

/// The same layer from burn's tensor operations, step by step (the reference of the tests,
/// and the layer on backends where [`fused`] does not run): `[b, t, c]` → `[b, t, h]` or
/// `[b, 1, h]`.
pub fn reference(
    x: Tensor<3>,
    wx: Tensor<2>,
    wh: Tensor<2>,
    b: Tensor<1>,
    last_only: bool,
) -> Tensor<3> {
    let [n, t, c] = x.dims();
    let xs = (0..t)
        .map(|s| x.clone().narrow(1, s, 1).reshape([n, c]))
        .collect();
    let outs = reference_steps(xs, wx, wh, b, last_only);
    Tensor::stack(outs, 1)
}

/// burn's step-by-step layer on per-step inputs `[b, c]` → per-step hidden states `[b, h]`
/// (only the last one when `last_only`). Steps stay separate tensors: slicing one `[b, t, ·]`
/// tensor per step would cost a full-size zero tensor per step in the backward pass.
pub(crate) fn reference_steps(
    xs: Vec<Tensor<2>>,
    wx: Tensor<2>,
    wh: Tensor<2>,
    b: Tensor<1>,
    last_only: bool,
) -> Vec<Tensor<2>> {
    let h = wh.dims()[0];
    let bias = b.unsqueeze::<2>();
    let mut hs: Option<Tensor<2>> = None;
    let mut cs: Option<Tensor<2>> = None;
    let mut outs = Vec::with_capacity(if last_only { 1 } else { xs.len() });
    for x in xs {
        let mut g = x.matmul(wx.clone()) + bias.clone();
        if let Some(hp) = &hs {
            g = g + hp.clone().matmul(wh.clone());
        }
        let sig = sigmoid(g.clone().narrow(1, 0, 3 * h));
        let cand = tanh(g.narrow(1, 3 * h, h));
        let i = sig.clone().narrow(1, 0, h);
        let o = sig.clone().narrow(1, 2 * h, h);
        let c_new = match cs {
            Some(cp) => sig.narrow(1, h, h) * cp + i * cand,
            None => i * cand,
        };
        let h_new = o * tanh(c_new.clone());
        if !last_only {
            outs.push(h_new.clone());
        }
        cs = Some(c_new);
        hs = Some(h_new);
    }
    if last_only {
        outs.push(hs.expect("window of at least one step"));
    }
    outs
}

// ---------------------------------------------------------------- shapes and buffers

#[derive(Debug, Clone, Copy)]
struct Dims {
    b: usize,
    t: usize,
    c: usize,
    h: usize,
    last_only: bool,
}

impl Dims {
    fn of(x: &FlexTensor, wh: &FlexTensor, last_only: bool) -> Self {
        let xs = x.layout().shape();
        let hs = wh.layout().shape();
        assert_eq!(xs.num_dims(), 3, "LSTM input [b, t, c]");
        let (b, t, c, h) = (xs[0], xs[1], xs[2], hs[0]);
        assert!(t > 0, "window of at least one step");
        Dims {
            b,
            t,
            c,
            h,
            last_only,
        }
    }
    fn t_out(&self) -> usize {
        if self.last_only {
            1
        } else {
            self.t
        }
    }
    fn output(&self, values: Vec<f32>) -> FlexTensor {
        FlexTensor::from_data(TensorData::new(values, [self.b, self.t_out(), self.h]))
    }
    /// The chunks of the batch: `(first row, rows)`.
    fn chunks(&self) -> Vec<(usize, usize)> {
        (0..self.b)
            .step_by(CHUNK)
            .map(|r0| (r0, CHUNK.min(self.b - r0)))
            .collect()
    }
}

/// A tensor's f32 values in row-major order (borrowed when contiguous).
fn f32s(t: &FlexTensor) -> Cow<'_, [f32]> {
    match t.as_slice::<f32>() {
        Some(s) => Cow::Borrowed(s),
        None => Cow::Owned(
            t.to_contiguous()
                .as_slice::<f32>()
                .expect("contiguous f32 tensor")
                .to_vec(),
        ),
    }
}

fn flex(values: Vec<f32>, shape: &[usize]) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(values, shape.to_vec()))
}

/// What one chunk of `n` rows keeps for the backward pass, step-major (`[t, n, ·]`).
struct ChunkSaved {
    r0: usize,
    n: usize,
    /// Inputs `[t, n, c]`.
    x: Vec<f32>,
    /// Gate activations `[t, n, 4h]` (input, forget, output: sigmoid; cell: tanh).
    act: Vec<f32>,
    /// Cell states, their tanh, hidden states: `[t, n, h]` each.
    c: Vec<f32>,
    tc: Vec<f32>,
    hs: Vec<f32>,
}

/// The backward step's state: the forward pass's buffers and the kernels.
struct Saved {
    dims: Dims,
    chunks: Vec<ChunkSaved>,
    wx: Vec<f32>,
    /// `whᵀ`, `[4h, h]`.
    wh_t: Vec<f32>,
}

impl std::fmt::Debug for Saved {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "LstmSaved({:?})", self.dims)
    }
}

// ---------------------------------------------------------------- forward

/// Runs the layer; the output `[b, t_out, h]` and, when `save`, every chunk's buffers.
fn forward(
    x: &[f32],
    wx: &[f32],
    wh: &[f32],
    bias: &[f32],
    d: Dims,
    save: bool,
) -> (Vec<f32>, Vec<ChunkSaved>) {
    let chunks = d.chunks();
    let run = |&(r0, n): &(usize, usize)| forward_chunk(x, wx, wh, bias, d, r0, n);
    let saved: Vec<ChunkSaved> = if chunks.len() == 1 {
        vec![run(&chunks[0])]
    } else {
        chunks.par_iter().map(run).collect()
    };
    let (t, h, t_out) = (d.t, d.h, d.t_out());
    let mut out = vec![0.0; d.b * t_out * h];
    for ch in &saved {
        for r in 0..ch.n {
            for so in 0..t_out {
                let s = if d.last_only { t - 1 } else { so };
                let src = &ch.hs[(s * ch.n + r) * h..][..h];
                out[((ch.r0 + r) * t_out + so) * h..][..h].copy_from_slice(src);
            }
        }
    }
    (out, if save { saved } else { Vec::new() })
}

fn forward_chunk(
    x: &[f32],
    wx: &[f32],
    wh: &[f32],
    bias: &[f32],
    d: Dims,
    r0: usize,
    n: usize,
) -> ChunkSaved {
    let Dims { t, c, h, .. } = d;
    let g4 = 4 * h;
    // Inputs step-major.
    let mut xs = vec![0.0; t * n * c];
    for r in 0..n {
        for s in 0..t {
            xs[(s * n + r) * c..][..c].copy_from_slice(&x[((r0 + r) * t + s) * c..][..c]);
        }
    }
    // Every step's input projection plus bias, in one product.
    let mut act = Vec::with_capacity(t * n * g4);
    for _ in 0..t * n {
        act.extend_from_slice(bias);
    }
    matmul(t * n, g4, c, &mut act, g4, true, (&xs, c, 1), (wx, g4, 1));
    let mut cs = vec![0.0; t * n * h];
    let mut tcs = vec![0.0; t * n * h];
    let mut hs = vec![0.0; t * n * h];
    let step = n * h;
    for s in 0..t {
        let (hs_done, hs_rest) = hs.split_at_mut(s * step);
        let g = &mut act[s * n * g4..][..n * g4];
        if s > 0 && n == 1 {
            // One row (a single window): gemm's matrix-vector path spends most of the
            // latency re-reading the gates; this one keeps them in registers.
            gemv_acc(g, &hs_done[(s - 1) * step..][..h], wh);
        } else if s > 0 {
            matmul(
                n,
                g4,
                h,
                g,
                g4,
                true,
                (&hs_done[(s - 1) * step..], h, 1),
                (wh, g4, 1),
            );
        }
        let (cs_done, cs_rest) = cs.split_at_mut(s * step);
        let c_prev = (s > 0).then(|| &cs_done[(s - 1) * step..]);
        cell_forward(
            g,
            c_prev,
            &mut cs_rest[..step],
            &mut tcs[s * step..][..step],
            &mut hs_rest[..step],
            h,
        );
    }
    ChunkSaved {
        r0,
        n,
        x: xs,
        act,
        c: cs,
        tc: tcs,
        hs,
    }
}

// ---------------------------------------------------------------- backward

#[derive(Debug)]
struct LstmBackward;

impl Backward<Flex, 4> for LstmBackward {
    type State = Arc<Saved>;

    fn backward(
        self,
        ops: Ops<Self::State, 4>,
        grads: &mut Gradients,
        _checkpointer: &mut Checkpointer,
    ) {
        let [px, pwx, pwh, pb] = ops.parents;
        let dy = grads.consume::<Flex>(&ops.node);
        let saved = ops.state;
        let d = saved.dims;
        let g = backward(&saved, &f32s(&dy), px.is_some());
        if let (Some(node), Some(dx)) = (px, g.dx) {
            grads.register::<Flex>(node.id, flex(dx, &[d.b, d.t, d.c]));
        }
        if let Some(node) = pwx {
            grads.register::<Flex>(node.id, flex(g.dwx, &[d.c, 4 * d.h]));
        }
        if let Some(node) = pwh {
            grads.register::<Flex>(node.id, flex(g.dwh, &[d.h, 4 * d.h]));
        }
        if let Some(node) = pb {
            grads.register::<Flex>(node.id, flex(g.db, &[4 * d.h]));
        }
    }
}

struct Grads {
    dx: Option<Vec<f32>>,
    dwx: Vec<f32>,
    dwh: Vec<f32>,
    db: Vec<f32>,
}

/// Backward through time from the output's gradient `dy` (`[b, t_out, h]`).
fn backward(saved: &Saved, dy: &[f32], want_dx: bool) -> Grads {
    let d = saved.dims;
    let run = |ch: &ChunkSaved| backward_chunk(saved, ch, dy, want_dx);
    let parts: Vec<Grads> = if saved.chunks.len() == 1 {
        vec![run(&saved.chunks[0])]
    } else {
        saved.chunks.par_iter().map(run).collect()
    };
    // Chunk sums in chunk order (deterministic).
    let g4 = 4 * d.h;
    let mut dwx = vec![0.0; d.c * g4];
    let mut dwh = vec![0.0; d.h * g4];
    let mut db = vec![0.0; g4];
    let mut dx = want_dx.then(|| vec![0.0; d.b * d.t * d.c]);
    for (ch, p) in saved.chunks.iter().zip(parts) {
        add(&mut dwx, &p.dwx);
        add(&mut dwh, &p.dwh);
        add(&mut db, &p.db);
        if let (Some(dx), Some(px)) = (dx.as_mut(), p.dx) {
            // Step-major chunk → batch-major rows.
            for r in 0..ch.n {
                for s in 0..d.t {
                    dx[((ch.r0 + r) * d.t + s) * d.c..][..d.c]
                        .copy_from_slice(&px[(s * ch.n + r) * d.c..][..d.c]);
                }
            }
        }
    }
    Grads { dx, dwx, dwh, db }
}

/// `[rows, cols]` row-major → `[cols, rows]` row-major.
fn transpose(a: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut t = vec![0.0; rows * cols];
    for (i, row) in a.chunks_exact(cols).enumerate() {
        for (j, &v) in row.iter().enumerate() {
            t[j * rows + i] = v;
        }
    }
    t
}

fn add(acc: &mut [f32], v: &[f32]) {
    acc.iter_mut().zip(v).for_each(|(a, b)| *a += b);
}

fn backward_chunk(saved: &Saved, ch: &ChunkSaved, dy: &[f32], want_dx: bool) -> Grads {
    let d = saved.dims;
    let Dims { t, c, h, .. } = d;
    let n = ch.n;
    let g4 = 4 * h;
    let step = n * h;
    let t_out = d.t_out();
    // Pre-activation gate gradients, [t, n, 4h].
    let mut da = vec![0.0; t * n * g4];
    // Gradient reaching h_s from step s + 1 (then plus the output's), and c_s's from s + 1.
    let mut dh = vec![0.0; step];
    let mut dc = vec![0.0; step];
    for s in (0..t).rev() {
        let so = if d.last_only {
            (s == t - 1).then_some(0)
        } else {
            Some(s)
        };
        if let Some(so) = so {
            for r in 0..n {
                let src = &dy[((ch.r0 + r) * t_out + so) * h..][..h];
                add(&mut dh[r * h..][..h], src);
            }
        }
        let c_prev = (s > 0).then(|| &ch.c[(s - 1) * step..][..step]);
        let das = &mut da[s * n * g4..][..n * g4];
        cell_backward(
            &ch.act[s * n * g4..][..n * g4],
            c_prev,
            &ch.tc[s * step..][..step],
            &dh,
            &mut dc,
            das,
            h,
        );
        if s > 0 {
            // dh = da_s · whᵀ, whᵀ stored row-major so that gemm does not pack wh per step.
            matmul(
                n,
                h,
                g4,
                &mut dh,
                h,
                false,
                (das, g4, 1),
                (&saved.wh_t, h, 1),
            );
        }
    }
    // Weight gradients over all steps at once.
    let mut dwx = vec![0.0; c * g4];
    matmul(
        c,
        g4,
        t * n,
        &mut dwx,
        g4,
        false,
        (&ch.x, 1, c),
        (&da, g4, 1),
    );
    let mut dwh = vec![0.0; h * g4];
    if t > 1 {
        // Σ_s h_{s−1}ᵀ · da_s.
        matmul(
            h,
            g4,
            (t - 1) * n,
            &mut dwh,
            g4,
            false,
            (&ch.hs, 1, h),
            (&da[n * g4..], g4, 1),
        );
    }
    let mut db = vec![0.0; g4];
    for row in da.chunks_exact(g4) {
        add(&mut db, row);
    }
    let dx = want_dx.then(|| {
        let mut dx = vec![0.0; t * n * c];
        matmul(
            t * n,
            c,
            g4,
            &mut dx,
            c,
            false,
            (&da, g4, 1),
            (&saved.wx, 1, g4),
        );
        dx
    });
    Grads { dx, dwx, dwh, db }
}

// ---------------------------------------------------------------- kernels

/// `dst (+)= A · B` for `dst` row-major `[m, n]` with row stride `dst_rs`; `A(i, k)` at
/// `a[i·a_rs + k·a_cs]`, `B(k, j)` at `b[k·b_rs + j·b_cs]`; `acc` adds to `dst`.
#[allow(clippy::too_many_arguments)]
fn matmul(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    dst_rs: usize,
    acc: bool,
    (a, a_rs, a_cs): (&[f32], usize, usize),
    (b, b_rs, b_cs): (&[f32], usize, usize),
) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(
        dst.len() > (m - 1) * dst_rs + n - 1,
        "matmul: dst too short"
    );
    if k == 0 {
        if !acc {
            for i in 0..m {
                dst[i * dst_rs..][..n].fill(0.0);
            }
        }
        return;
    }
    assert!(
        a.len() > (m - 1) * a_rs + (k - 1) * a_cs,
        "matmul: A too short"
    );
    assert!(
        b.len() > (k - 1) * b_rs + (n - 1) * b_cs,
        "matmul: B too short"
    );
    // SAFETY: every index gemm reads or writes lies inside the slices (asserted above).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            dst_rs as isize,
            acc,
            a.as_ptr(),
            a_cs as isize,
            a_rs as isize,
            b.as_ptr(),
            b_cs as isize,
            b_rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// `eˣ`, branch-free so that loops of it vectorise (Cephes' `expf`: `2ⁿ·p(r)`, relative error
/// ~1e-7); arguments clamped to where the result is a normal f32.
#[inline(always)]
fn exp(x: f32) -> f32 {
    const MAGIC: f32 = 12_582_912.0; // 1.5·2²³: adding it rounds to an integer in the low bits
    let x = x.clamp(-87.0, 88.0);
    let kf = x * std::f32::consts::LOG2_E + MAGIC;
    let nf = kf - MAGIC;
    let r = x - nf * 0.693_359_4 - nf * -2.121_944_4e-4;
    let z = r * r;
    let p = (((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2)
        * r
        + 1.666_666_5e-1)
        * r
        + 0.5)
        * z
        + r
        + 1.0;
    let n = (kf.to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32);
    p * f32::from_bits(((n + 127) as u32) << 23)
}

#[inline(always)]
fn sigmoid_f(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

#[inline(always)]
fn tanh_f(x: f32) -> f32 {
    1.0 - 2.0 / (exp(2.0 * x) + 1.0)
}

/// The cell's element-wise part for one step: gates `g` `[n, 4h]` (pre-activations in,
/// activations out), previous cell state (none at the first step) → cell state, its tanh and
/// the hidden state, `[n, h]` each.
#[inline(always)]
fn cell_forward_impl(
    g: &mut [f32],
    c_prev: Option<&[f32]>,
    c: &mut [f32],
    tc: &mut [f32],
    hs: &mut [f32],
    h: usize,
) {
    for (r, row) in g.chunks_exact_mut(4 * h).enumerate() {
        let (sig, cand) = row.split_at_mut(3 * h);
        sig.iter_mut().for_each(|v| *v = sigmoid_f(*v));
        cand.iter_mut().for_each(|v| *v = tanh_f(*v));
        let (i, rest) = sig.split_at(h);
        let (f, o) = rest.split_at(h);
        let c = &mut c[r * h..][..h];
        let tc = &mut tc[r * h..][..h];
        let hs = &mut hs[r * h..][..h];
        match c_prev {
            Some(cp) => {
                let cp = &cp[r * h..][..h];
                for j in 0..h {
                    c[j] = f[j] * cp[j] + i[j] * cand[j];
                }
            }
            None => {
                for j in 0..h {
                    c[j] = i[j] * cand[j];
                }
            }
        }
        for j in 0..h {
            tc[j] = tanh_f(c[j]);
            hs[j] = o[j] * tc[j];
        }
    }
}

/// One step back: activations `act` `[n, 4h]`, previous cell state, `tanh(c)`, the gradient
/// reaching `h` → pre-activation gradients `da` `[n, 4h]`; `dc` goes from `∂L/∂c_s` (what
/// step `s + 1` sent) to `∂L/∂c_{s−1}`.
#[inline(always)]
fn cell_backward_impl(
    act: &[f32],
    c_prev: Option<&[f32]>,
    tc: &[f32],
    dh: &[f32],
    dc: &mut [f32],
    da: &mut [f32],
    h: usize,
) {
    for (r, (arow, darow)) in act
        .chunks_exact(4 * h)
        .zip(da.chunks_exact_mut(4 * h))
        .enumerate()
    {
        let (i, rest) = arow.split_at(h);
        let (f, rest) = rest.split_at(h);
        let (o, g) = rest.split_at(h);
        let (di, rest) = darow.split_at_mut(h);
        let (df, rest) = rest.split_at_mut(h);
        let (d_o, dg) = rest.split_at_mut(h);
        let tc = &tc[r * h..][..h];
        let dh = &dh[r * h..][..h];
        let dc = &mut dc[r * h..][..h];
        let g = &g[..h];
        let dg = &mut dg[..h];
        for j in 0..h {
            let dcv = dc[j] + dh[j] * o[j] * (1.0 - tc[j] * tc[j]);
            d_o[j] = dh[j] * tc[j] * o[j] * (1.0 - o[j]);
            di[j] = dcv * g[j] * i[j] * (1.0 - i[j]);
            dg[j] = dcv * i[j] * (1.0 - g[j] * g[j]);
            dc[j] = dcv * f[j];
        }
        match c_prev {
            Some(cp) => {
                let cp = &cp[r * h..][..h];
                for j in 0..h {
                    // dc now holds dcv·f; df = dcv·c_prev·f(1 − f).
                    df[j] = dc[j] * cp[j] * (1.0 - f[j]);
                }
            }
            None => df.fill(0.0),
        }
    }
}

/// `dst[n] += Σ_k x[k]·w[k, ·]`, `w` row-major `[k, n]`: blocks of 128 outputs stay in
/// registers while the rows of `w` stream past.
#[inline(always)]
fn gemv_acc_impl(dst: &mut [f32], x: &[f32], w: &[f32]) {
    const B: usize = 128;
    let n = dst.len();
    assert_eq!(w.len(), x.len() * n, "gemv: w is [k, n]");
    let mut j0 = 0;
    while j0 + B <= n {
        let mut acc = [0f32; B];
        acc.copy_from_slice(&dst[j0..j0 + B]);
        for (k, &xk) in x.iter().enumerate() {
            let row: &[f32; B] = w[k * n + j0..][..B].try_into().unwrap();
            for j in 0..B {
                acc[j] = xk.mul_add(row[j], acc[j]);
            }
        }
        dst[j0..j0 + B].copy_from_slice(&acc);
        j0 += B;
    }
    if j0 < n {
        let d = &mut dst[j0..];
        for (k, &xk) in x.iter().enumerate() {
            let row = &w[k * n + j0..][..n - j0];
            for (a, &r) in d.iter_mut().zip(row) {
                *a = xk.mul_add(r, *a);
            }
        }
    }
}

macro_rules! dispatch {
    ($name:ident, $impl:ident, ($($arg:ident: $ty:ty),*)) => {
        fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx2,fma")]
                fn avx512($($arg: $ty),*) {
                    $impl($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                fn avx2($($arg: $ty),*) {
                    $impl($($arg),*)
                }
                if std::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has the features (checked at run time).
                    return unsafe { avx512($($arg),*) };
                }
                if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                    // SAFETY: as above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            $impl($($arg),*)
        }
    };
}

dispatch!(gemv_acc, gemv_acc_impl, (dst: &mut [f32], x: &[f32], w: &[f32]));
dispatch!(cell_forward, cell_forward_impl, (g: &mut [f32], c_prev: Option<&[f32]>, c: &mut [f32], tc: &mut [f32], hs: &mut [f32], h: usize));
dispatch!(cell_backward, cell_backward_impl, (act: &[f32], c_prev: Option<&[f32]>, tc: &[f32], dh: &[f32], dc: &mut [f32], da: &mut [f32], h: usize));

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_exp_sigmoid_tanh_are_accurate() {
        let mut worst = (0f64, 0f64, 0f64);
        let mut x = -30.0f32;
        while x < 30.0 {
            let e = (x as f64).exp();
            worst.0 = worst.0.max(((exp(x) as f64 - e) / e).abs());
            worst.1 = worst
                .1
                .max((sigmoid_f(x) as f64 - 1.0 / (1.0 + (-x as f64).exp())).abs());
            worst.2 = worst.2.max((tanh_f(x) as f64 - (x as f64).tanh()).abs());
            x += 0.001_37;
        }
        assert!(worst.0 < 5e-7, "exp relative error {}", worst.0);
        assert!(worst.1 < 3e-7, "sigmoid error {}", worst.1);
        assert!(worst.2 < 5e-7, "tanh error {}", worst.2);
        assert!(sigmoid_f(-200.0) >= 0.0 && sigmoid_f(200.0) == 1.0);
        assert_eq!(tanh_f(100.0), 1.0);
        assert_eq!(tanh_f(-100.0), -1.0);
    }
}
