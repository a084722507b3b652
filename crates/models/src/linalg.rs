//! Dense linear algebra of the ridge head ([`crate::ridge`]), in `f64`, row-major:
//!
//! * [`matmul`]: products through the `gemm` crate (AVX2/AVX-512 kernels), in blocks of rows
//!   on rayon;
//! * [`tridiagonalize`]: Householder reduction of a symmetric matrix to `Q T Qᵀ`, `T`
//!   tridiagonal (Golub and Van Loan, *Matrix Computations*, §8.3.1), with `Q` accumulated;
//! * [`TriFactor`]: `(T + αI)⁻¹` applied in `O(m)` by an `LDLᵀ` factorisation;
//! * [`cholesky_solve`]: small dense systems.
//!
//! `(A + αI)⁻¹ = Q (T + αI)⁻¹ Qᵀ` for every `α` from one reduction: this is all the ridge's
//! leave-one-out needs, without the eigenvectors of `T`.

#![cfg_attr(feature = "faer", allow(dead_code))]

use rayon::prelude::*;

/// A strided view of a row-major or transposed matrix: element `(i, j)` is
/// `data[i * rs + j * cs]`.
#[derive(Clone, Copy)]
pub(crate) struct View<'a> {
    pub data: &'a [f64],
    pub rows: usize,
    pub cols: usize,
    pub rs: usize,
    pub cs: usize,
}

impl<'a> View<'a> {
    /// `rows × cols`, row-major.
    pub fn new(data: &'a [f64], rows: usize, cols: usize) -> Self {
        View {
            data,
            rows,
            cols,
            rs: cols,
            cs: 1,
        }
    }

    /// The transpose (no copy).
    pub fn t(self) -> Self {
        View {
            data: self.data,
            rows: self.cols,
            cols: self.rows,
            rs: self.cs,
            cs: self.rs,
        }
    }

    fn check(&self) {
        if self.rows > 0 && self.cols > 0 {
            let last = (self.rows - 1) * self.rs + (self.cols - 1) * self.cs;
            assert!(last < self.data.len(), "matrix view out of bounds");
        }
    }
}

/// Rows per block of the matrix products.
const ROW_BLOCK: usize = 128;

/// `a · b`, row-major `a.rows × b.cols`.
pub(crate) fn matmul(a: View<'_>, b: View<'_>) -> Vec<f64> {
    assert_eq!(a.cols, b.rows, "matrix product of mismatched shapes");
    a.check();
    b.check();
    let (m, n, k) = (a.rows, b.cols, a.cols);
    let mut out = vec![0.0; m * n];
    if m == 0 || n == 0 {
        return out;
    }
    if k == 0 {
        return out;
    }
    // Blocks of rows, one gemm each, of a fixed size (so that results do not depend on the
    // number of threads), large enough that gemm's packing pays off.
    let block = ROW_BLOCK.min(m);
    out.par_chunks_mut(block * n)
        .enumerate()
        .for_each(|(bi, dst)| {
            let r0 = bi * block;
            let rows = dst.len() / n;
            // SAFETY: `dst` is `rows × n` row-major; the lhs rows `r0..r0 + rows` and every
            // element of `b` lie inside their slices (checked above); gemm reads `lhs` and
            // `rhs` and writes `dst` only.
            unsafe {
                gemm::gemm(
                    rows,
                    n,
                    k,
                    dst.as_mut_ptr(),
                    1,
                    n as isize,
                    false,
                    a.data.as_ptr().add(r0 * a.rs),
                    a.cs as isize,
                    a.rs as isize,
                    b.data.as_ptr(),
                    b.cs as isize,
                    b.rs as isize,
                    0.0,
                    1.0,
                    false,
                    false,
                    false,
                    gemm::Parallelism::None,
                );
            }
        });
    out
}

/// `X Xᵀ` of `n` rows of `p` values (row-major): the lower triangle by blocks of rows (each
/// a product against the rows before it, on rayon), mirrored; half the work of
/// [`matmul`].
pub(crate) fn gram(x: &[f64], n: usize, p: usize) -> Vec<f64> {
    assert_eq!(x.len(), n * p, "gram: wrong shape");
    let mut out = vec![0.0; n * n];
    if n == 0 || p == 0 {
        return out;
    }
    let block = 128.min(n);
    out.par_chunks_mut(block * n)
        .enumerate()
        .for_each(|(bi, dst)| {
            let r0 = bi * block;
            let rows = dst.len() / n;
            let cols = r0 + rows;
            // SAFETY: `dst` holds rows `r0..r0 + rows` of the `n × n` output and we write its
            // first `cols ≤ n` columns; lhs rows `r0..r0 + rows` and rhs rows `0..cols` of
            // `x` (read transposed) lie inside `x`.
            unsafe {
                gemm::gemm(
                    rows,
                    cols,
                    p,
                    dst.as_mut_ptr(),
                    1,
                    n as isize,
                    false,
                    x.as_ptr().add(r0 * p),
                    1,
                    p as isize,
                    x.as_ptr(),
                    p as isize,
                    1,
                    0.0,
                    1.0,
                    false,
                    false,
                    false,
                    gemm::Parallelism::None,
                );
            }
        });
    for i in 0..n {
        for j in i + 1..n {
            out[i * n + j] = out[j * n + i];
        }
    }
    out
}

/// `x · y` in 4 independent lanes so that it vectorises.
#[inline]
pub(crate) fn dot(x: &[f64], y: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (xc, yc) = (x.chunks_exact(4), y.chunks_exact(4));
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (a, b) in xc.zip(yc) {
        for l in 0..4 {
            acc[l] += a[l] * b[l];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (a, b) in xr.iter().zip(yr) {
        s += a * b;
    }
    s
}

/// The Householder vector of `x`: `(v, β, α)` with `(I - β v vᵀ) x = α e₁`; `β = 0` when
/// `x` is already a multiple of `e₁`.
fn householder(x: &[f64]) -> (Vec<f64>, f64, f64) {
    let mut v = x.to_vec();
    let tail: f64 = x[1..].iter().map(|t| t * t).sum();
    if tail == 0.0 {
        return (v, 0.0, x[0]);
    }
    let norm = (x[0] * x[0] + tail).sqrt();
    let alpha = if x[0] > 0.0 { -norm } else { norm };
    v[0] -= alpha;
    let vv = v[0] * v[0] + tail;
    (v, 2.0 / vv, alpha)
}

/// Rows at or above which the passes over the trailing matrix run on rayon.
const PARALLEL_ROWS: usize = 96;

/// `A - v wᵀ - w vᵀ` on the trailing `m × m` block of `a` (row-major, stride `n`, starting at
/// row and column `k0`); returns, for every row `r ≥ 1` of the block, the updated row's
/// `[1..m]` part dotted with `next` (the next step's `A v`, fused into the same pass), or
/// nothing when `next` is `None`.
#[cfg(test)]
fn rank2_update(
    a: &mut [f64],
    n: usize,
    k0: usize,
    v: &[f64],
    w: &[f64],
    next: Option<&[f64]>,
) -> Vec<f64> {
    let m = v.len();
    let update_row = |r: usize, row: &mut [f64]| -> f64 {
        let seg = &mut row[k0..k0 + m];
        let (vr, wr) = (v[r], w[r]);
        for c in 0..m {
            seg[c] -= vr * w[c] + wr * v[c];
        }
        match next {
            Some(nv) if r >= 1 => dot(&seg[1..], nv),
            _ => 0.0,
        }
    };
    let rows = &mut a[k0 * n..(k0 + m) * n];
    if m >= PARALLEL_ROWS {
        rows.par_chunks_mut(n)
            .enumerate()
            .with_min_len(16)
            .map(|(r, x)| update_row(r, x))
            .collect()
    } else {
        rows.chunks_mut(n)
            .enumerate()
            .map(|(r, x)| update_row(r, x))
            .collect()
    }
}

/// `y = A v` for the trailing `m × m` block of `a` (row-major, stride `n`) at `k0`, reading
/// both triangles.
#[cfg(test)]
fn block_matvec(a: &[f64], n: usize, k0: usize, v: &[f64]) -> Vec<f64> {
    let m = v.len();
    let rows = &a[k0 * n..(k0 + m) * n];
    if m >= PARALLEL_ROWS {
        rows.par_chunks(n)
            .with_min_len(16)
            .map(|x| dot(&x[k0..k0 + m], v))
            .collect()
    } else {
        rows.chunks(n).map(|x| dot(&x[k0..k0 + m], v)).collect()
    }
}

/// `y = A v` for the symmetric trailing `m × m` block of `a` at `k0` (row-major, stride `n`),
/// reading its lower triangle only (half the memory of a full-storage product): row `r` gives
/// `y_r += A[r, ..=r] · v[..=r]` and `y[..r] += A[r, ..r] v_r`. Rows go in fixed blocks on
/// rayon, each with its own partial `y`, summed in block order (the same on any number of
/// threads).
fn sym_matvec_lower(a: &[f64], n: usize, k0: usize, v: &[f64]) -> Vec<f64> {
    let m = v.len();
    let rows_of = |r0: usize, r1: usize, y: &mut [f64]| sym_rows(a, n, k0, v, r0, r1, y);
    if m < PARALLEL_ROWS {
        let mut y = vec![0.0; m];
        rows_of(0, m, &mut y);
        return y;
    }
    // Blocks of about equal work (row r costs r + 1): boundaries at m √(i / B).
    const BLOCKS: usize = 16;
    let bounds: Vec<usize> = (0..=BLOCKS)
        .map(|i| ((m as f64) * (i as f64 / BLOCKS as f64).sqrt()).round() as usize)
        .collect();
    let parts: Vec<Vec<f64>> = (0..BLOCKS)
        .into_par_iter()
        .map(|b| {
            let (r0, r1) = (bounds[b], bounds[b + 1].min(m));
            let mut y = vec![0.0; r1];
            rows_of(r0, r1, &mut y);
            y
        })
        .collect();
    let mut y = vec![0.0; m];
    for part in &parts {
        for (a, b) in y.iter_mut().zip(part) {
            *a += b;
        }
    }
    y
}

/// Rows `r0..r1` of [`sym_matvec_lower`] into `y` (at least `r1` long), in AVX2 where the
/// processor has it (the same operations in wider registers: the same numbers).
fn sym_rows(a: &[f64], n: usize, k0: usize, v: &[f64], r0: usize, r1: usize, y: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2.
        return unsafe { sym_rows_avx2(a, n, k0, v, r0, r1, y) };
    }
    sym_rows_any(a, n, k0, v, r0, r1, y)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sym_rows_avx2(
    a: &[f64],
    n: usize,
    k0: usize,
    v: &[f64],
    r0: usize,
    r1: usize,
    y: &mut [f64],
) {
    sym_rows_any(a, n, k0, v, r0, r1, y)
}

/// Four rows at a time: over their common columns `..r` one pass reads `v` and `y` once for
/// four rows (the product is bound by memory traffic, not arithmetic), in four lanes.
#[inline(always)]
fn sym_rows_any(a: &[f64], n: usize, k0: usize, v: &[f64], r0: usize, r1: usize, y: &mut [f64]) {
    let row = |r: usize| &a[(k0 + r) * n + k0..(k0 + r) * n + k0 + r + 1];
    let mut r = r0;
    while r + 4 <= r1 {
        let rows = [row(r), row(r + 1), row(r + 2), row(r + 3)];
        let vr = [v[r], v[r + 1], v[r + 2], v[r + 3]];
        let mut acc = [[0.0f64; 4]; 4];
        let full = r / 4 * 4;
        let lanes = |x: &[f64], j: usize| -> [f64; 4] { [x[j], x[j + 1], x[j + 2], x[j + 3]] };
        for j in (0..full).step_by(4) {
            let vj = lanes(v, j);
            let x = [
                lanes(rows[0], j),
                lanes(rows[1], j),
                lanes(rows[2], j),
                lanes(rows[3], j),
            ];
            let yj = &mut y[j..j + 4];
            for l in 0..4 {
                for q in 0..4 {
                    acc[q][l] += x[q][l] * vj[l];
                }
                yj[l] += (x[0][l] * vr[0] + x[1][l] * vr[1]) + (x[2][l] * vr[2] + x[3][l] * vr[3]);
            }
        }
        let mut sums = [0.0f64; 4];
        for q in 0..4 {
            sums[q] = (acc[q][0] + acc[q][1]) + (acc[q][2] + acc[q][3]);
        }
        // The columns past the common lanes, then each row's own triangle and diagonal.
        for q in 0..4 {
            let rq = r + q;
            for j in full..rq {
                sums[q] += rows[q][j] * v[j];
                y[j] += rows[q][j] * vr[q];
            }
            sums[q] += rows[q][rq] * vr[q];
        }
        for q in 0..4 {
            y[r + q] += sums[q];
        }
        r += 4;
    }
    for r in r..r1 {
        let (low, diag) = row(r).split_at(r);
        let vr = v[r];
        let mut acc = diag[0] * vr;
        acc += dot(low, &v[..r]);
        for (yj, &x) in y[..r].iter_mut().zip(low) {
            *yj += x * vr;
        }
        y[r] += acc;
    }
}

/// A symmetric tridiagonal matrix and the orthogonal `Q` of `A = Q T Qᵀ`.
pub(crate) struct Tridiagonal {
    /// Diagonal of `T` (`m`).
    pub d: Vec<f64>,
    /// Sub-diagonal of `T` (`m - 1`, empty for `m ≤ 1`).
    pub e: Vec<f64>,
    /// `Q`, `m × m` row-major.
    pub q: Vec<f64>,
}

/// The decomposition the ridge uses: `A = Q T Qᵀ` with `T` tridiagonal. With the `faer`
/// feature, faer's self-adjoint eigendecomposition `A = V Λ Vᵀ` (`T = Λ`, no sub-diagonal, `Q
/// = V`); without it our [`tridiagonalize`].
pub(crate) fn decompose_symmetric(a: Vec<f64>, m: usize) -> Tridiagonal {
    #[cfg(feature = "faer")]
    {
        eigen_faer(a, m)
    }
    #[cfg(not(feature = "faer"))]
    {
        tridiagonalize(a, m)
    }
}

/// faer's self-adjoint eigendecomposition of the symmetric `m × m` matrix `a` (row-major; its
/// lower triangle is read), on rayon's threads.
#[cfg(feature = "faer")]
fn eigen_faer(a: Vec<f64>, m: usize) -> Tridiagonal {
    use faer::diag::Diag;
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{
        self_adjoint_evd, self_adjoint_evd_scratch, ComputeEigenvectors, SelfAdjointEvdParams,
    };
    use faer::{Mat, MatRef, Par, Spec};
    assert_eq!(a.len(), m * m, "eigen: not a square matrix");
    if m == 0 {
        return Tridiagonal {
            d: vec![],
            e: vec![],
            q: vec![],
        };
    }
    let par = Par::rayon(rayon::current_num_threads());
    let params: Spec<SelfAdjointEvdParams, f64> = Default::default();
    // Row-major symmetric = column-major symmetric.
    let am = MatRef::from_column_major_slice(&a, m, m);
    let mut s = Diag::<f64>::zeros(m);
    let mut u = Mat::<f64>::zeros(m, m);
    let mut buf = MemBuffer::new(self_adjoint_evd_scratch::<f64>(
        m,
        ComputeEigenvectors::Yes,
        par,
        params,
    ));
    self_adjoint_evd(
        am,
        s.as_mut(),
        Some(u.as_mut()),
        par,
        MemStack::new(&mut buf),
        params,
    )
    .expect("the eigendecomposition of a finite symmetric matrix");
    drop(a);
    let d: Vec<f64> = (0..m).map(|i| s[i]).collect();
    let mut q = vec![0.0; m * m];
    for j in 0..m {
        for (i, &v) in u.col(j).iter().enumerate() {
            q[i * m + j] = v;
        }
    }
    Tridiagonal {
        d,
        e: vec![0.0; m - 1],
        q,
    }
}

/// Householder tridiagonalisation of the symmetric `m × m` matrix `a` (row-major, both
/// triangles stored; consumed as workspace), blocked as LAPACK's `dsytrd`/`dlatrd`: within a
/// panel of [`WY_BLOCK`] columns each reflector needs one matrix-vector product with the
/// trailing matrix as it was before the panel (one pass over memory, on rayon), corrected by
/// the panel's earlier reflectors; the panel's two-sided update is then two matrix products
/// (`A -= V Wᵀ + W Vᵀ`).
pub(crate) fn tridiagonalize(mut a: Vec<f64>, m: usize) -> Tridiagonal {
    assert_eq!(a.len(), m * m, "tridiagonalize: not a square matrix");
    let mut d = vec![0.0; m];
    let mut e = vec![0.0; m.saturating_sub(1)];
    let r = m.saturating_sub(2);
    let mut vs: Vec<(Vec<f64>, f64)> = Vec::with_capacity(r);
    let mut j0 = 0;
    while j0 < r {
        let nb = WY_BLOCK.min(r - j0);
        // The panel's reflectors v_i and w_i, as full-length vectors (zero above k + 1).
        let mut vv: Vec<Vec<f64>> = Vec::with_capacity(nb);
        let mut ww: Vec<Vec<f64>> = Vec::with_capacity(nb);
        for i in 0..nb {
            let k = j0 + i;
            // Column k (rows k..m) brought up to date with the panel's earlier reflectors.
            let mut col: Vec<f64> = (k..m).map(|row| a[row * m + k]).collect();
            for c in 0..i {
                let (vc, wc) = (&vv[c], &ww[c]);
                let (vk, wk) = (vc[k], wc[k]);
                for (t, x) in col.iter_mut().enumerate() {
                    *x -= vc[k + t] * wk + wc[k + t] * vk;
                }
            }
            d[k] = col[0];
            let (v, beta, alpha) = householder(&col[1..]);
            e[k] = alpha;
            let len = m - k - 1;
            let mut vfull = vec![0.0; m];
            vfull[k + 1..].copy_from_slice(&v);
            let mut w = vec![0.0; m];
            if beta != 0.0 {
                // w = β (A v - V (Wᵀ v) - W (Vᵀ v)), then w -= (β/2)(wᵀ v) v.
                let av = sym_matvec_lower(&a, m, k + 1, &v);
                let mut wt = av;
                for c in 0..i {
                    let (vc, wc) = (&vv[c][k + 1..], &ww[c][k + 1..]);
                    let t1 = dot(wc, &v);
                    let t2 = dot(vc, &v);
                    for (x, (a1, a2)) in wt.iter_mut().zip(vc.iter().zip(wc)) {
                        *x -= a1 * t1 + a2 * t2;
                    }
                }
                wt.iter_mut().for_each(|x| *x *= beta);
                let half = -0.5 * beta * dot(&wt, &v);
                for (x, vi) in wt.iter_mut().zip(&v) {
                    *x += half * vi;
                }
                w[k + 1..].copy_from_slice(&wt);
            }
            debug_assert_eq!(v.len(), len);
            vs.push((v, beta));
            vv.push(vfull);
            ww.push(w);
        }
        // Trailing block (rows and columns j0 + nb..): A -= V Wᵀ + W Vᵀ.
        let t0 = j0 + nb;
        let mt = m - t0;
        if mt > 0 {
            let pack = |first: &[Vec<f64>], second: &[Vec<f64>]| -> Vec<f64> {
                let cols = first.len() + second.len();
                let mut out = vec![0.0; mt * cols];
                for (c, x) in first.iter().chain(second).enumerate() {
                    for row in 0..mt {
                        out[row * cols + c] = x[t0 + row];
                    }
                }
                out
            };
            // One product of inner size 2 nb: [V W] [W V]ᵀ = V Wᵀ + W Vᵀ.
            let (vw, wv) = (pack(&vv, &ww), pack(&ww, &vv));
            let dst = &mut a[t0 * m + t0..];
            matmul_sub_into(
                dst,
                m,
                View::new(&vw, mt, 2 * nb),
                View::new(&wv, mt, 2 * nb).t(),
                true,
            );
        }
        j0 += nb;
    }
    if m >= 2 {
        d[m - 2] = a[(m - 2) * m + m - 2];
        e[m - 2] = a[(m - 1) * m + m - 2];
    }
    if m >= 1 {
        d[m - 1] = a[(m - 1) * m + m - 1];
    }
    drop(a);
    let q = accumulate_q(&vs, m);
    Tridiagonal { d, e, q }
}

/// The unblocked reduction (each step's two-sided update fused with the next step's
/// matrix-vector product): the reference of the tests.
#[cfg(test)]
fn tridiagonalize_unblocked(mut a: Vec<f64>, m: usize) -> Tridiagonal {
    assert_eq!(a.len(), m * m, "tridiagonalize: not a square matrix");
    let mut d = vec![0.0; m];
    let mut e = vec![0.0; m.saturating_sub(1)];
    // Householder vectors: step k's (length m - k - 1) and its β.
    let mut vs: Vec<(Vec<f64>, f64)> = Vec::with_capacity(m.saturating_sub(2));
    if m >= 3 {
        let col = |a: &[f64], k: usize| -> Vec<f64> { (k + 1..m).map(|i| a[i * m + k]).collect() };
        let (mut v, mut beta, mut alpha) = householder(&col(&a, 0));
        let mut p = if beta != 0.0 {
            block_matvec(&a, m, 1, &v)
        } else {
            Vec::new()
        };
        for k in 0..m - 2 {
            d[k] = a[k * m + k];
            e[k] = alpha;
            let len = m - k - 1;
            let k0 = k + 1;
            if beta == 0.0 {
                vs.push((std::mem::take(&mut v), 0.0));
                if k + 1 < m - 2 {
                    let next = householder(&col(&a, k + 1));
                    (v, beta, alpha) = next;
                    p = if beta != 0.0 {
                        block_matvec(&a, m, k + 2, &v)
                    } else {
                        Vec::new()
                    };
                }
                continue;
            }
            // p = β A v; w = p - (β/2)(pᵀv) v.
            p.iter_mut().for_each(|x| *x *= beta);
            let kk = 0.5 * beta * dot(&p, &v);
            let w: Vec<f64> = p.iter().zip(&v).map(|(pi, vi)| pi - kk * vi).collect();
            if k + 1 < m - 2 {
                // The next column (local column 0, rows 1..len) after this update, its
                // Householder vector, then the fused update-and-product pass.
                let next_col: Vec<f64> = (1..len)
                    .map(|r| a[(k0 + r) * m + k0] - v[r] * w[0] - w[r] * v[0])
                    .collect();
                let (nv, nbeta, nalpha) = householder(&next_col);
                let prod = rank2_update(&mut a, m, k0, &v, &w, (nbeta != 0.0).then_some(&nv[..]));
                vs.push((std::mem::take(&mut v), beta));
                (v, beta, alpha) = (nv, nbeta, nalpha);
                p = if beta != 0.0 {
                    prod[1..].to_vec()
                } else {
                    Vec::new()
                };
            } else {
                rank2_update(&mut a, m, k0, &v, &w, None);
                vs.push((std::mem::take(&mut v), beta));
            }
        }
    }
    if m >= 2 {
        d[m - 2] = a[(m - 2) * m + m - 2];
        e[m - 2] = a[(m - 1) * m + m - 2];
    }
    if m >= 1 {
        d[m - 1] = a[(m - 1) * m + m - 1];
    }
    drop(a);
    let q = accumulate_q(&vs, m);
    Tridiagonal { d, e, q }
}

/// Reflectors per block of [`accumulate_q`].
const WY_BLOCK: usize = 32;

/// `Q = H_0 H_1 ... H_{r-1}` of the reflectors `H_k = I - β_k v_k v_kᵀ` (`v_k` on indices
/// `k+1..m`), accumulated backwards by blocks in the compact WY form (Schreiber and Van Loan
/// 1989; LAPACK's `dlarft`/`dlarfb`): `H_b ... H_{b+nb-1} = I - V T Vᵀ`, applied to the
/// trailing block of `Q` with two matrix products. Each block touches rows and columns
/// `b+1..` only, where the product of the later blocks differs from the identity.
fn accumulate_q(vs: &[(Vec<f64>, f64)], m: usize) -> Vec<f64> {
    let mut q = vec![0.0; m * m];
    for i in 0..m {
        q[i * m + i] = 1.0;
    }
    let r = vs.len();
    let mut end = r;
    while end > 0 {
        let b0 = end.saturating_sub(WY_BLOCK);
        let nb = end - b0;
        let k0 = b0 + 1;
        let mb = m - k0;
        // V: mb × nb, column i is reflector b0 + i below its i leading zeros.
        let mut v = vec![0.0; mb * nb];
        for (i, (vk, _)) in vs[b0..end].iter().enumerate() {
            for (t, &x) in vk.iter().enumerate() {
                v[(i + t) * nb + i] = x;
            }
        }
        // T: upper triangular, T_ii = β_i, T[..i, i] = -β_i T[..i, ..i] V[:, ..i]ᵀ v_i.
        let mut tm = vec![0.0; nb * nb];
        for i in 0..nb {
            let beta = vs[b0 + i].1;
            tm[i * nb + i] = beta;
            if beta == 0.0 || i == 0 {
                continue;
            }
            let mut y = vec![0.0; i];
            for row in 0..mb {
                let vi = v[row * nb + i];
                if vi != 0.0 {
                    for (j, yj) in y.iter_mut().enumerate() {
                        *yj += v[row * nb + j] * vi;
                    }
                }
            }
            for a in 0..i {
                let s: f64 = (a..i).map(|c| tm[a * nb + c] * y[c]).sum();
                tm[a * nb + i] = -beta * s;
            }
        }
        // Q_sub -= V (T (Vᵀ Q_sub)).
        let sub = View {
            data: &q[k0 * m + k0..],
            rows: mb,
            cols: mb,
            rs: m,
            cs: 1,
        };
        // Transposed (`Q_subᵀ V`, `mb × nb`) so that the product splits into blocks of its
        // `mb` rows on rayon: `Vᵀ Q_sub` has only `nb` rows, one block, one core.
        let wt = matmul(sub.t(), View::new(&v, mb, nb));
        let twt = matmul(View::new(&wt, mb, nb), View::new(&tm, nb, nb).t());
        matmul_sub_into(
            &mut q[k0 * m + k0..],
            m,
            View::new(&v, mb, nb),
            View::new(&twt, mb, nb).t(),
            false,
        );
        end = b0;
    }
    q
}

/// `dst -= a · b` for `dst` of `a.rows × b.cols` with row stride `dst_rs` (a block inside a
/// larger row-major matrix), in fixed blocks of rows on rayon. With `lower_only` (a symmetric
/// result of which only the lower triangle is read), each block of rows `r0..r1` is updated
/// in its columns `..r1` only: half the work, and the upper triangle off the diagonal blocks
/// goes stale.
fn matmul_sub_into(dst: &mut [f64], dst_rs: usize, a: View<'_>, b: View<'_>, lower_only: bool) {
    assert_eq!(a.cols, b.rows, "matrix product of mismatched shapes");
    a.check();
    b.check();
    let (m, n, k) = (a.rows, b.cols, a.cols);
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    assert!(
        (m - 1) * dst_rs + n <= dst.len(),
        "destination out of bounds"
    );
    const BLOCK: usize = 64;
    dst.par_chunks_mut(BLOCK * dst_rs)
        .enumerate()
        .filter(|(bi, _)| bi * BLOCK < m)
        .for_each(|(bi, chunk)| {
            let r0 = bi * BLOCK;
            let rows = BLOCK.min(m - r0);
            let cols = if lower_only { (r0 + rows).min(n) } else { n };
            assert!((rows - 1) * dst_rs + cols <= chunk.len());
            // SAFETY: `chunk` holds rows `r0..r0 + rows` of the destination and we write its
            // first `cols ≤ n` columns (checked above); the lhs rows and the first `cols`
            // columns of `b` lie inside their slices; gemm reads `lhs`, `rhs` and updates
            // `dst` only.
            unsafe {
                gemm::gemm(
                    rows,
                    cols,
                    k,
                    chunk.as_mut_ptr(),
                    1,
                    dst_rs as isize,
                    true,
                    a.data.as_ptr().add(r0 * a.rs),
                    a.cs as isize,
                    a.rs as isize,
                    b.data.as_ptr(),
                    b.cs as isize,
                    b.rs as isize,
                    1.0,
                    -1.0,
                    false,
                    false,
                    false,
                    gemm::Parallelism::None,
                );
            }
        });
}

/// `(T + αI) = L D Lᵀ` of a symmetric tridiagonal `T` (positive definite for `α > 0` when `T`
/// is positive semi-definite), to solve `(T + αI) x = b` in `O(m)`.
pub(crate) struct TriFactor {
    /// `D`.
    diag: Vec<f64>,
    /// Sub-diagonal of `L`.
    low: Vec<f64>,
}

impl TriFactor {
    pub fn new(d: &[f64], e: &[f64], alpha: f64) -> TriFactor {
        let m = d.len();
        let mut diag = vec![0.0; m];
        let mut low = vec![0.0; m.saturating_sub(1)];
        if m > 0 {
            diag[0] = d[0] + alpha;
        }
        for i in 1..m {
            low[i - 1] = e[i - 1] / diag[i - 1];
            diag[i] = d[i] + alpha - low[i - 1] * e[i - 1];
        }
        TriFactor { diag, low }
    }

    /// Solves `(T + αI) x = b` in place.
    pub fn solve(&self, b: &mut [f64]) {
        let m = self.diag.len();
        for i in 1..m {
            b[i] -= self.low[i - 1] * b[i - 1];
        }
        for (x, d) in b.iter_mut().zip(&self.diag) {
            *x /= d;
        }
        for i in (0..m.saturating_sub(1)).rev() {
            b[i] -= self.low[i] * b[i + 1];
        }
    }
}

/// Solves `A X = B` for a symmetric positive definite `g × g` matrix `a` (row-major,
/// overwritten by its Cholesky factor) and `B` of `k` columns (`g × k` row-major, overwritten
/// by `X`); `None` when `A` is not numerically positive definite.
pub(crate) fn cholesky_solve(a: &mut [f64], g: usize, b: &mut [f64], k: usize) -> Option<()> {
    for j in 0..g {
        let mut s = a[j * g + j];
        for t in 0..j {
            s -= a[j * g + t] * a[j * g + t];
        }
        if !(s > 0.0 && s.is_finite()) {
            return None;
        }
        let l = s.sqrt();
        a[j * g + j] = l;
        for i in j + 1..g {
            let mut s = a[i * g + j];
            for t in 0..j {
                s -= a[i * g + t] * a[j * g + t];
            }
            a[i * g + j] = s / l;
        }
    }
    for c in 0..k {
        for i in 0..g {
            let mut s = b[i * k + c];
            for t in 0..i {
                s -= a[i * g + t] * b[t * k + c];
            }
            b[i * k + c] = s / a[i * g + i];
        }
        for i in (0..g).rev() {
            let mut s = b[i * k + c];
            for t in i + 1..g {
                s -= a[t * g + i] * b[t * k + c];
            }
            b[i * k + c] = s / a[i * g + i];
        }
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(n: usize, m: usize, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n * m).map(|_| rng.random::<f64>() - 0.5).collect()
    }

    fn naive(a: &[f64], b: &[f64], m: usize, k: usize, n: usize) -> Vec<f64> {
        let mut out = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                out[i * n + j] = (0..k).map(|t| a[i * k + t] * b[t * n + j]).sum();
            }
        }
        out
    }

    #[test]
    fn gram_is_the_product_with_the_transpose() {
        for (n, p) in [(1usize, 3usize), (130, 17), (300, 5)] {
            let x = random(n, p, 9);
            let want = naive(
                &x,
                &(0..p * n)
                    .map(|i| x[(i % n) * p + i / n])
                    .collect::<Vec<_>>(),
                n,
                p,
                n,
            );
            let got = gram(&x, n, p);
            for (a, b) in got.iter().zip(&want) {
                assert!((a - b).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn matmul_matches_the_naive_product_with_transposes() {
        let (m, k, n) = (150, 37, 71);
        let a = random(m, k, 1);
        let b = random(k, n, 2);
        let want = naive(&a, &b, m, k, n);
        let got = matmul(View::new(&a, m, k), View::new(&b, k, n));
        for (x, y) in got.iter().zip(&want) {
            assert!((x - y).abs() < 1e-12);
        }
        // aᵀ stored as its transpose.
        let at: Vec<f64> = (0..k * m).map(|i| a[(i % m) * k + i / m]).collect();
        let got = matmul(View::new(&at, k, m).t(), View::new(&b, k, n));
        for (x, y) in got.iter().zip(&want) {
            assert!((x - y).abs() < 1e-12);
        }
    }

    /// Q T Qᵀ = A and QᵀQ = I, on both sides of the parallel threshold.
    #[test]
    fn tridiagonalization_reconstructs_the_matrix() {
        for m in [0usize, 1, 2, 3, 4, 7, 40, 130] {
            let x = random(m, m + 3, m as u64);
            // A = X Xᵀ (positive semi-definite, as the ridge's Gram matrices).
            let mut a = vec![0.0; m * m];
            for i in 0..m {
                for j in 0..m {
                    a[i * m + j] = dot(
                        &x[i * (m + 3)..(i + 1) * (m + 3)],
                        &x[j * (m + 3)..(j + 1) * (m + 3)],
                    );
                }
            }
            let t = tridiagonalize(a.clone(), m);
            let mut tt = vec![0.0; m * m];
            for i in 0..m {
                tt[i * m + i] = t.d[i];
                if i + 1 < m {
                    tt[i * m + i + 1] = t.e[i];
                    tt[(i + 1) * m + i] = t.e[i];
                }
            }
            let qt: Vec<f64> = (0..m * m).map(|i| t.q[(i % m) * m + i / m]).collect();
            let back = naive(&naive(&t.q, &tt, m, m, m), &qt, m, m, m);
            let scale = a.iter().fold(1.0f64, |s, v| s.max(v.abs()));
            for (x, y) in back.iter().zip(&a) {
                assert!((x - y).abs() < 1e-10 * scale, "m = {m}: {x} vs {y}");
            }
            let qtq = naive(&qt, &t.q, m, m, m);
            for i in 0..m {
                for j in 0..m {
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((qtq[i * m + j] - want).abs() < 1e-10);
                }
            }
        }
    }

    /// The blocked reduction is the unblocked one up to rounding.
    #[test]
    fn blocked_and_unblocked_reductions_agree() {
        for m in [5usize, 33, 70, 200] {
            let x = random(m, m, 40 + m as u64);
            let a = naive(
                &x,
                &(0..m * m)
                    .map(|i| x[(i % m) * m + i / m])
                    .collect::<Vec<_>>(),
                m,
                m,
                m,
            );
            let b = tridiagonalize(a.clone(), m);
            let u = tridiagonalize_unblocked(a, m);
            for (p, q) in
                b.d.iter()
                    .zip(&u.d)
                    .chain(b.e.iter().zip(&u.e))
                    .chain(b.q.iter().zip(&u.q))
            {
                assert!((p - q).abs() < 1e-9 * (1.0 + q.abs()), "m {m}: {p} vs {q}");
            }
        }
    }

    #[test]
    fn lower_triangle_matvec_is_the_full_one() {
        for m in [3usize, 50, 300] {
            let x = random(m + 2, m + 2, 77);
            let n = m + 2;
            let a: Vec<f64> = (0..n * n).map(|i| x[i] + x[(i % n) * n + i / n]).collect();
            let v = random(m, 1, 5);
            let full = block_matvec(&a, n, 2, &v);
            let low = sym_matvec_lower(&a, n, 2, &v);
            for (p, q) in full.iter().zip(&low) {
                assert!((p - q).abs() < 1e-12 * (1.0 + q.abs()), "m {m}: {p} vs {q}");
            }
        }
    }

    #[test]
    fn tridiagonal_and_cholesky_solves_invert() {
        let d = [2.0, 3.0, 1.5, 4.0];
        let e = [0.5, -1.0, 0.25];
        let alpha = 0.1;
        let f = TriFactor::new(&d, &e, alpha);
        let x = [1.0, -2.0, 0.5, 3.0];
        let mut b = [0.0; 4];
        for i in 0..4 {
            b[i] = (d[i] + alpha) * x[i];
            if i > 0 {
                b[i] += e[i - 1] * x[i - 1];
            }
            if i < 3 {
                b[i] += e[i] * x[i + 1];
            }
        }
        let mut y = b;
        f.solve(&mut y);
        for (u, v) in y.iter().zip(&x) {
            assert!((u - v).abs() < 1e-12);
        }
        let mut a = [4.0, 1.0, 1.0, 3.0];
        let mut rhs = [1.0, 2.0, 0.0, 1.0]; // two columns
        cholesky_solve(&mut a, 2, &mut rhs, 2).unwrap();
        // [4 1; 1 3]⁻¹ [1 2; 0 1] = [3 -1; -1 4]/11 · [1 2; 0 1]
        let want = [3.0 / 11.0, 5.0 / 11.0, -1.0 / 11.0, 2.0 / 11.0];
        for (u, v) in rhs.iter().zip(&want) {
            assert!((u - v).abs() < 1e-12);
        }
        let mut singular = [1.0, 1.0, 1.0, 1.0];
        assert!(cholesky_solve(&mut singular, 2, &mut [1.0, 1.0], 1).is_none());
    }
}
