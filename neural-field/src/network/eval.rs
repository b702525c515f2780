//! The tape-free f64 path: v and its tangents for one point or a stack of points into caller
//! buffers, with a reusable `Workspace` (few-row kernel for single queries, faer beyond).

use faer::Accum;

use super::{LAYER_NORM_EPS, Layer, Network, weight_indices};
use crate::activation::Activation;
use crate::few_rows::{self, FEW_ROWS, matmul_few_rows, on_worker};
use crate::matrix::Matrix;

impl Network {
    /// v(t, x) for one point into `v_out` (length p, the output dimension: d for a velocity
    /// field), no allocation after the workspace warms up.
    ///
    /// # Panics
    /// If `x` is not of length d or `v_out` not of length p.
    #[track_caller]
    pub fn eval(&self, x: &[f64], t: f64, v_out: &mut [f64], ws: &mut Workspace) {
        self.eval_with_tangents(x, t, &[], v_out, &mut [], ws);
    }

    /// v(t, x) and Dv(t, x)·Tᵢ for k tangents (`tangents` is k × d row-major, `tangents_out`
    /// k × p).
    ///
    /// # Panics
    /// If the buffer lengths do not match.
    #[track_caller]
    pub fn eval_with_tangents(
        &self,
        x: &[f64],
        t: f64,
        tangents: &[f64],
        v_out: &mut [f64],
        tangents_out: &mut [f64],
        ws: &mut Workspace,
    ) {
        let (d, p) = (self.spec.input_dim, self.spec.outputs());
        assert!(
            x.len() == d && v_out.len() == p,
            "eval: x must have length {d} and v_out length {p}"
        );
        assert!(
            tangents.len().is_multiple_of(d) && tangents_out.len() == tangents.len() / d * p,
            "eval: tangents must be k×{d} and their outputs k×{p}"
        );
        let k = tangents.len() / d;
        self.run(
            1,
            k,
            t,
            |blk, _, buf| {
                if blk == 0 {
                    buf[..d].copy_from_slice(x);
                } else {
                    buf[..d].copy_from_slice(&tangents[(blk - 1) * d..blk * d]);
                }
            },
            ws,
        );
        let out = &ws.cur[..(1 + k) * p];
        v_out.copy_from_slice(&out[..p]);
        tangents_out.copy_from_slice(&out[p..]);
    }

    /// v and tangents for `b` points at once on a block-major stack: `input` holds
    /// `[X; T₁; …; T_k]`, each block `b × d` row-major (for one point, `[x, t₁, …, t_k]`), and
    /// `output` receives `[V; Dv·T₁; …; Dv·T_k]` in the same layout with blocks `b × p`. One
    /// matrix product per layer for the whole stack; no allocation after the workspace warms up.
    ///
    /// # Panics
    /// If `input` is not `(1 + k)·b·d` long for some k, or `output` not `(1 + k)·b·p`.
    #[track_caller]
    pub fn eval_stacked(
        &self,
        b: usize,
        t: f64,
        input: &[f64],
        output: &mut [f64],
        ws: &mut Workspace,
    ) {
        let (d, p) = (self.spec.input_dim, self.spec.outputs());
        assert!(
            b > 0 && input.len().is_multiple_of(b * d) && output.len() == input.len() / d * p,
            "eval_stacked: input must be (1 + k)·{b}·{d} long and output (1 + k)·{b}·{p}"
        );
        let k = input.len() / (b * d) - 1;
        self.run(
            b,
            k,
            t,
            |blk, row, buf| {
                let at = (blk * b + row) * d;
                buf[..d].copy_from_slice(&input[at..at + d]);
            },
            ws,
        );
        output.copy_from_slice(&ws.cur[..output.len()]);
    }

    /// The input Jacobian Dv(t, x) (p × d row-major) into `jac_out`.
    ///
    /// # Panics
    /// If `x.len() != d` or `jac_out.len() != p·d`.
    #[track_caller]
    pub fn jacobian(&self, x: &[f64], t: f64, jac_out: &mut [f64], ws: &mut Workspace) {
        let (d, p) = (self.spec.input_dim, self.spec.outputs());
        assert!(
            x.len() == d && jac_out.len() == p * d,
            "jacobian: x must have length d and jac_out p·d"
        );
        self.run(
            1,
            d,
            t,
            |blk, _, buf| {
                if blk == 0 {
                    buf[..d].copy_from_slice(x);
                } else {
                    buf[..d].fill(0.0);
                    buf[blk - 1] = 1.0;
                }
            },
            ws,
        );
        // Row i of the tangent block is Dv eᵢ = column i of Dv.
        for i in 0..d {
            for r in 0..p {
                jac_out[r * d + i] = ws.cur[(1 + i) * p + r];
            }
        }
    }

    /// Batched tape-free evaluation: `x` is `B × d`; writes v into `v_out` (`B × p`) and
    /// Dv·Tᵢ into `tangents_out[i]` (`B × p`) for each `tangents[i]` (`B × d`). Products go
    /// through faer.
    ///
    /// # Panics
    /// On shape mismatches.
    #[track_caller]
    pub fn eval_batch(
        &self,
        x: &Matrix,
        t: f64,
        tangents: &[Matrix],
        v_out: &mut Matrix,
        tangents_out: &mut [Matrix],
        ws: &mut Workspace,
    ) {
        let (d, p) = (self.spec.input_dim, self.spec.outputs());
        let b = x.rows();
        assert_eq!(x.cols(), d, "eval_batch: x must be B×{d}");
        assert_eq!(v_out.shape(), (b, p), "eval_batch: v_out must be B×{p}");
        assert_eq!(
            tangents.len(),
            tangents_out.len(),
            "eval_batch: one output per tangent"
        );
        for (ti, to) in tangents.iter().zip(tangents_out.iter()) {
            assert!(
                ti.shape() == (b, d) && to.shape() == (b, p),
                "eval_batch: tangents must be B×d and their outputs B×p"
            );
        }
        let k = tangents.len();
        self.run(
            b,
            k,
            t,
            |blk, row, buf| {
                let src = if blk == 0 { x } else { &tangents[blk - 1] };
                buf[..d].copy_from_slice(src.row(row));
            },
            ws,
        );
        let out = &ws.cur[..(1 + k) * b * p];
        v_out.as_mut_slice().copy_from_slice(&out[..b * p]);
        for (i, to) in tangents_out.iter_mut().enumerate() {
            to.as_mut_slice()
                .copy_from_slice(&out[(i + 1) * b * p..(i + 2) * b * p]);
        }
    }

    /// The shared tape-free forward pass over `(1 + k)·b` stacked rows; `fill(block, row, buf)`
    /// writes the first d entries of input row `row` of `block` (the time column is added here).
    /// On return `ws.cur` holds the `(1 + k)·b × p` output.
    fn run(
        &self,
        b: usize,
        k: usize,
        t: f64,
        fill: impl Fn(usize, usize, &mut [f64]) + Sync,
        ws: &mut Workspace,
    ) {
        if (1 + k) * b <= FEW_ROWS && self.splits_layers() {
            on_worker(|| self.run_layers(b, k, t, &fill, ws));
        } else {
            self.run_layers(b, k, t, fill, ws);
        }
    }

    /// Whether evaluating one point (with up to two tangents) splits some layer over rayon's
    /// threads: true for layers of more than 2¹⁷ weights (ResNet 10 × 512), false for the
    /// small default networks. Such an evaluation runs on a rayon worker, moved there when
    /// called from another thread; a caller making many evaluations in a row (an ODE solve)
    /// should move the whole loop once with [`on_worker`], since each move
    /// blocks the calling thread on a wake-up.
    pub fn splits_layers(&self) -> bool {
        weight_indices(&self.layers)
            .any(|i| few_rows::splits(self.tensors[i].rows, self.tensors[i].cols))
    }

    /// [`Network::run`] on the current thread.
    fn run_layers(
        &self,
        b: usize,
        k: usize,
        t: f64,
        fill: impl Fn(usize, usize, &mut [f64]),
        ws: &mut Workspace,
    ) {
        let d = self.spec.input_dim;
        let m = (1 + k) * b;
        let mut width = self.spec.input_width();
        ws.reserve(m * self.max_width.max(width));
        let Workspace {
            cur,
            next,
            tmp,
            stats,
            derivs,
        } = ws;
        for blk in 0..=k {
            for row in 0..b {
                let r = &mut cur[(blk * b + row) * width..(blk * b + row + 1) * width];
                fill(blk, row, r);
                if self.spec.time_input {
                    r[d] = if blk == 0 { t } else { 0.0 };
                }
            }
        }
        let act = self.spec.activation;
        for layer in &self.layers {
            match *layer {
                Layer::Dense {
                    w,
                    b: bias,
                    act: has_act,
                } => {
                    let tw = self.tensors[w];
                    let out = &mut next[..m * tw.cols];
                    self.product_rows(&cur[..m * width], m, w, out);
                    if has_act {
                        bias_act_jvp(out, b, self.tensor(bias), act, derivs);
                    } else {
                        add_bias_rows(out, b, self.tensor(bias));
                    }
                    width = tw.cols;
                    std::mem::swap(cur, next);
                }
                Layer::Residual { w, b: bias } => {
                    let n = m * width;
                    self.product_rows(&cur[..n], m, w, &mut next[..n]);
                    bias_act_jvp(&mut next[..n], b, self.tensor(bias), act, derivs);
                    cur[..n]
                        .iter_mut()
                        .zip(&next[..n])
                        .for_each(|(h, a)| *h += a);
                }
                Layer::ResidualLn {
                    gamma,
                    beta,
                    w,
                    b: bias,
                } => {
                    let n = m * width;
                    layer_norm_jvp_f64(&cur[..n], b, k, width, &mut tmp[..n], stats);
                    let (g, be) = (self.tensor(gamma), self.tensor(beta));
                    for (ri, row) in tmp[..n].chunks_exact_mut(width).enumerate() {
                        row.iter_mut().zip(g).for_each(|(x, gg)| *x *= gg);
                        if ri < b {
                            row.iter_mut().zip(be).for_each(|(x, bb)| *x += bb);
                        }
                    }
                    self.product_rows(&tmp[..n], m, w, &mut next[..n]);
                    bias_act_jvp(&mut next[..n], b, self.tensor(bias), act, derivs);
                    cur[..n]
                        .iter_mut()
                        .zip(&next[..n])
                        .for_each(|(h, a)| *h += a);
                }
            }
        }
    }

    /// `out = inp · W` (m rows), the bias left to the caller (fused with the activation).
    fn product_rows(&self, inp: &[f64], m: usize, w: usize, out: &mut [f64]) {
        let tw = self.tensors[w];
        if m <= FEW_ROWS {
            let panels = &self.panels[tw.offset..tw.offset + tw.len()];
            matmul_few_rows(inp, m, tw.rows, panels, tw.cols, out);
        } else {
            let a = faer::MatRef::from_row_major_slice(inp, m, tw.rows);
            let wm = faer::MatRef::from_row_major_slice(self.tensor(w), tw.rows, tw.cols);
            let o = faer::MatMut::from_row_major_slice_mut(out, m, tw.cols);
            faer::linalg::matmul::matmul(o, Accum::Replace, a, wm, 1.0, faer::Par::Seq);
            crate::matrix::clear_upper_vector_state();
        }
    }
}

/// Adds `bias` (n entries) to each of the first `b` rows of `buf` (rows of n).
fn add_bias_rows(buf: &mut [f64], b: usize, bias: &[f64]) {
    for row in buf[..b * bias.len()].chunks_exact_mut(bias.len()) {
        row.iter_mut().zip(bias).for_each(|(x, y)| *x += y);
    }
}

/// One pass per primal row over a `(1 + k)` × b-row stack of pre-activations (rows of n =
/// `bias.len()`): the bias and σ on primal row r, then σ′ of that row on row r of each tangent
/// block (block 0 ← σ(Z + bias), block i ← σ′(Z + bias) ⊙ Żᵢ). The same arithmetic as adding the
/// bias, then σ, then the tangents in separate sweeps, with each row's σ′ still in cache.
fn bias_act_jvp(buf: &mut [f64], b: usize, bias: &[f64], act: Activation, d1: &mut Vec<f64>) {
    let n = bias.len();
    let (head, tail) = buf.split_at_mut(b * n);
    if tail.is_empty() {
        for row in head.chunks_exact_mut(n) {
            row.iter_mut().zip(bias).for_each(|(x, y)| *x += y);
            act.apply(row);
        }
        return;
    }
    d1.resize(n, 0.0);
    for (r, row) in head.chunks_exact_mut(n).enumerate() {
        row.iter_mut().zip(bias).for_each(|(x, y)| *x += y);
        act.apply_d1(row, &mut d1[..n]);
        for blk in tail.chunks_exact_mut(b * n) {
            blk[r * n..(r + 1) * n]
                .iter_mut()
                .zip(d1.iter())
                .for_each(|(a, d)| *a *= d);
        }
    }
}

/// Tape-free layer norm with tangents (see [`layer_norm_jvp`]); `stats` is scratch.
fn layer_norm_jvp_f64(
    src: &[f64],
    b: usize,
    k: usize,
    width: usize,
    out: &mut [f64],
    stats: &mut Vec<f64>,
) {
    let n = width as f64;
    stats.clear();
    for row in 0..b {
        let h = &src[row * width..(row + 1) * width];
        let mu = h.iter().sum::<f64>() / n;
        let var = h.iter().map(|x| (x - mu) * (x - mu)).sum::<f64>() / n;
        let r = (var + LAYER_NORM_EPS).powf(-0.5);
        stats.push(r);
        out[row * width..(row + 1) * width]
            .iter_mut()
            .zip(h)
            .for_each(|(o, x)| *o = (x - mu) * r);
    }
    for blk in 1..=k {
        for row in 0..b {
            let r = stats[row];
            let (nh, rest) = out.split_at_mut(blk * b * width);
            let nh = &nh[row * width..(row + 1) * width];
            let o = &mut rest[row * width..(row + 1) * width];
            let dh = &src[(blk * b + row) * width..(blk * b + row + 1) * width];
            let mdh = dh.iter().sum::<f64>() / n;
            let m = nh.iter().zip(dh).map(|(a, x)| a * (x - mdh)).sum::<f64>() / n;
            o.iter_mut()
                .zip(dh)
                .zip(nh)
                .for_each(|((o, x), a)| *o = ((x - mdh) - a * m) * r);
        }
    }
}

/// Reusable scratch buffers for the tape-free path (grown on first use, then reused).
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    cur: Vec<f64>,
    next: Vec<f64>,
    tmp: Vec<f64>,
    stats: Vec<f64>,
    /// σ′ of the primal rows of the current layer.
    derivs: Vec<f64>,
}

impl Workspace {
    /// Buffers sized for single-point evaluation with up to d tangents.
    pub fn new(net: &Network) -> Self {
        let mut ws = Self::default();
        ws.reserve((1 + net.dim()) * net.max_width.max(net.dim() + 1));
        ws.stats.reserve(1);
        ws
    }

    fn reserve(&mut self, n: usize) {
        for b in [&mut self.cur, &mut self.next, &mut self.tmp] {
            if b.len() < n {
                b.resize(n, 0.0);
            }
        }
    }
}
