//! A wide hidden layer between two narrow products, σ(U A + b) W with forward tangents, as one
//! node: nothing of the hidden width is stored but σ, σ′ and σ″ of the primal rows.

use super::*;
use crate::few_rows::dot;

impl<T: Real> Tape<T> {
    /// `linear`, `activation_jvp` and `matmul` fused, for a hidden width h much larger than the
    /// input width m and the output width p (random Fourier features: SDS-EF's coupling nets
    /// have m = p = d = 2 and h = 200, where general products of width 2 are dominated by
    /// packing and the unfused nodes store (1 + k)·rows × h values three times).
    ///
    /// `u` is `(1 + k)·rows × m`: block 0 holds inputs U, block i the tangents U̇ᵢ. With
    /// Z = U A + b (A `m × h`, b `1 × h`), the result is `(1 + k)·rows × p` with σ(Z) W in
    /// block 0 and (σ′(Z) ⊙ U̇ᵢ A) W in block i (W `h × p`). Gradients flow to all four inputs;
    /// the reverse step recomputes U̇ᵢ A from the inputs.
    ///
    /// ```
    /// use neural_field::{Activation, Matrix, Tape};
    /// let mut tape = Tape::new();
    /// // One point u = 0.3 and its tangent 1 through sin(2u + 0.1) · 3.
    /// let u = tape.constant(Matrix::from_rows(&[&[0.3], &[1.0]]));
    /// let a = tape.constant(Matrix::from_rows(&[&[2.0]]));
    /// let b = tape.constant(Matrix::from_rows(&[&[0.1]]));
    /// let w = tape.leaf(Matrix::from_rows(&[&[3.0]]));
    /// let out = tape.hidden_layer_jvp(u, a, b, Activation::Sin, w, 1);
    /// let v = tape.value(out);
    /// assert!((v.get(0, 0) - 3.0 * 0.7_f64.sin()).abs() < 1e-15);
    /// assert!((v.get(1, 0) - 6.0 * 0.7_f64.cos()).abs() < 1e-15);
    /// ```
    ///
    /// # Panics
    /// On a shape mismatch, or if `rows` is 0 or does not divide the rows of `u`.
    #[track_caller]
    pub fn hidden_layer_jvp(
        &mut self,
        u: Var,
        a: Var,
        b: Var,
        act: Activation,
        w: Var,
        rows: usize,
    ) -> Var {
        for v in [u, a, b, w] {
            check_tape(self.id, v);
        }
        let (um, am, bm, wm) = (
            &self.values[u.0],
            &self.values[a.0],
            &self.values[b.0],
            &self.values[w.0],
        );
        let (m, h, p) = (am.rows(), am.cols(), wm.cols());
        assert!(
            um.cols() == m && bm.shape() == (1, h) && wm.rows() == h,
            "hidden_layer_jvp: U {:?}, A {:?}, b {:?}, W {:?}",
            um.shape(),
            am.shape(),
            bm.shape(),
            wm.shape()
        );
        assert!(
            rows > 0 && um.rows().is_multiple_of(rows),
            "hidden_layer_jvp: {} rows are not blocks of {rows}",
            um.rows()
        );
        let blocks = um.rows() / rows;
        let needs = [u, a, b, w].iter().any(|v| self.needs_grad[v.0]);
        let wt = wm.transpose();
        let mut out = Matrix::scratch(um.rows(), p);
        // Row r: the pre-activations Z of primal row r, kept for the reverse step (which
        // recomputes σ, σ′ and σ″ from them: a third of the memory traffic of keeping those).
        let mut zs = Matrix::scratch(if needs { rows } else { 0 }, h);
        let (mut sig, mut d1, mut zdot) = (vec![T::ZERO; h], vec![T::ZERO; h], vec![T::ZERO; h]);
        for r in 0..rows {
            pre_activation(um.row(r), am, Some(bm.as_slice()), &mut sig);
            if needs {
                zs.row_mut(r).copy_from_slice(&sig);
            }
            act.apply_d1(&mut sig, &mut d1);
            for (c, o) in out.row_mut(r).iter_mut().enumerate() {
                *o = dot(&sig, wt.row(c));
            }
            for blk in 1..blocks {
                pre_activation(um.row(blk * rows + r), am, None, &mut zdot);
                zdot.iter_mut().zip(d1.iter()).for_each(|(z, d)| *z *= *d);
                for (c, o) in out.row_mut(blk * rows + r).iter_mut().enumerate() {
                    *o = dot(&zdot, wt.row(c));
                }
            }
        }
        self.push(
            Op::HiddenJvp {
                u,
                a,
                b,
                w,
                act,
                rows,
                zs,
            },
            out,
            &[u, a, b, w],
        )
    }

    /// The reverse step of [`Tape::hidden_layer_jvp`]: adds node `i`'s contributions to the
    /// gradients of its inputs, given its gradient `g`.
    pub(super) fn backprop_hidden(&self, i: usize, g: &Matrix<T>, grads: &mut [Option<Matrix<T>>]) {
        let Op::HiddenJvp {
            u,
            a,
            b,
            w,
            act,
            rows,
            zs,
        } = &self.ops[i]
        else {
            unreachable!("not a hidden-layer op")
        };
        let (u, a, b, w, rows) = (*u, *a, *b, *w, *rows);
        let (um, am, wm) = (&self.values[u.0], &self.values[a.0], &self.values[w.0]);
        let (m, h, p) = (am.rows(), am.cols(), wm.cols());
        let blocks = um.rows() / rows;
        let wt = wm.transpose();
        let (need_u, need_a, need_b, need_w) = (
            self.needs_grad[u.0],
            self.needs_grad[a.0],
            self.needs_grad[b.0],
            self.needs_grad[w.0],
        );
        // Accumulated here, added to the slots at the end: W's transposed (rows of h entries).
        let mut gwt = vec![T::ZERO; if need_w { p * h } else { 0 }];
        let mut ga = vec![T::ZERO; if need_a { m * h } else { 0 }];
        let mut gb = vec![T::ZERO; if need_b { h } else { 0 }];
        let mut gu = need_u.then(|| Matrix::zeros(um.rows(), m));
        let zeros = || vec![T::ZERO; h];
        let (mut zbar, mut zdot, mut hbar) = (zeros(), zeros(), zeros());
        let (mut sig, mut d1, mut d2) = (zeros(), zeros(), zeros());
        for r in 0..rows {
            sig.copy_from_slice(zs.row(r));
            act.apply_d1_d2(&mut sig, &mut d1, &mut d2);
            let (sig, d1, d2) = (&sig[..], &d1[..], &d2[..]);
            // Primal block: ḡ_h = W ḡ₀, ḡ_Z = ḡ_h ⊙ σ′, ḡ_W += σ ḡ₀ᵀ.
            let g0 = g.row(r);
            hidden_adjoint(&wt, g0, &mut hbar);
            zbar.iter_mut()
                .zip(&hbar)
                .zip(d1)
                .for_each(|((z, hb), d)| *z = *hb * *d);
            if need_w {
                for (c, gc) in g0.iter().enumerate() {
                    axpy_slice(&mut gwt[c * h..(c + 1) * h], *gc, sig);
                }
            }
            for blk in 1..blocks {
                // Tangent block: ḣᵢ = σ′ ⊙ Żᵢ, Żᵢ = U̇ᵢ A. ḡ_Z += (W ḡᵢ) ⊙ Żᵢ ⊙ σ″,
                // ḡ_Żᵢ = (W ḡᵢ) ⊙ σ′, ḡ_W += ḣᵢ ḡᵢᵀ.
                let row = blk * rows + r;
                let gi = g.row(row);
                pre_activation(um.row(row), am, None, &mut zdot);
                hidden_adjoint(&wt, gi, &mut hbar);
                if need_w {
                    for (c, gc) in gi.iter().enumerate() {
                        let dst = &mut gwt[c * h..(c + 1) * h];
                        for ((x, zd), d) in dst.iter_mut().zip(&zdot).zip(d1) {
                            *x += *gc * (*d * *zd);
                        }
                    }
                }
                for (((zb, hb), zd), dd) in zbar.iter_mut().zip(&hbar).zip(&zdot).zip(d2) {
                    *zb += *hb * *zd * *dd;
                }
                // ḡ_Żᵢ overwrites Żᵢ's buffer once Żᵢ has been used.
                zdot.iter_mut()
                    .zip(&hbar)
                    .zip(d1)
                    .for_each(|((z, hb), d)| *z = *hb * *d);
                if let Some(gu) = gu.as_mut() {
                    input_adjoint(am, &zdot, gu.row_mut(row));
                }
                if need_a {
                    for (j, uj) in um.row(row).iter().enumerate() {
                        axpy_slice(&mut ga[j * h..(j + 1) * h], *uj, &zdot);
                    }
                }
            }
            if let Some(gu) = gu.as_mut() {
                input_adjoint(am, &zbar, gu.row_mut(r));
            }
            if need_a {
                for (j, uj) in um.row(r).iter().enumerate() {
                    axpy_slice(&mut ga[j * h..(j + 1) * h], *uj, &zbar);
                }
            }
            if need_b {
                gb.iter_mut().zip(&zbar).for_each(|(x, z)| *x += *z);
            }
        }
        if let (Some(gu), Some(slot)) = (gu, self.slot(grads, u)) {
            add_into(slot, &gu);
        }
        if let Some(slot) = self.slot(grads, a) {
            slot.as_mut_slice()
                .iter_mut()
                .zip(&ga)
                .for_each(|(x, y)| *x += *y);
        }
        if let Some(slot) = self.slot(grads, b) {
            slot.as_mut_slice()
                .iter_mut()
                .zip(&gb)
                .for_each(|(x, y)| *x += *y);
        }
        if let Some(slot) = self.slot(grads, w) {
            let s = slot.as_mut_slice();
            for q in 0..h {
                for c in 0..p {
                    s[q * p + c] += gwt[c * h + q];
                }
            }
        }
    }
}

/// `z ← x A (+ bias)` for one input row x (m entries), A `m × h`: h-wide axpys, one per
/// input entry, in order.
fn pre_activation<T: Real>(x: &[T], a: &Matrix<T>, bias: Option<&[T]>, z: &mut [T]) {
    match bias {
        Some(b) => z.copy_from_slice(b),
        None => z.fill(T::ZERO),
    }
    for (j, xj) in x.iter().enumerate() {
        axpy_slice(z, *xj, a.row(j));
    }
}

/// `hbar ← W g` for one output-gradient row g (p entries), from Wᵀ (`p × h`).
fn hidden_adjoint<T: Real>(wt: &Matrix<T>, g: &[T], hbar: &mut [T]) {
    hbar.fill(T::ZERO);
    for (c, gc) in g.iter().enumerate() {
        axpy_slice(hbar, *gc, wt.row(c));
    }
}

/// `gx += A zbar` for one row: the input adjoint from the pre-activation adjoint.
fn input_adjoint<T: Real>(a: &Matrix<T>, zbar: &[T], gx: &mut [T]) {
    for (j, x) in gx.iter_mut().enumerate() {
        *x += dot(a.row(j), zbar);
    }
}

/// `dst += c · src` entry by entry.
fn axpy_slice<T: Real>(dst: &mut [T], c: T, src: &[T]) {
    dst.iter_mut().zip(src).for_each(|(x, y)| *x += c * *y);
}
