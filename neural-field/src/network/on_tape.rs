//! The network on the autodiff tape: parameters as leaves, the forward pass with forward
//! tangents (Dv·T as ordinary differentiable ops), the input Jacobian, and the gradient read-out.

use super::spectral::sigma_hat;
use super::{LAYER_NORM_EPS, Layer, Network, weight_indices};
use crate::matrix::Matrix;
use crate::real::Real;
use crate::tape::{Gradients, Tape, Var};

impl Network {
    /// Puts the parameters on `tape` as leaves (one per tensor, rounded to `T`), with spectral
    /// normalisation applied on the tape when enabled.
    pub fn params_on_tape<T: Real>(&self, tape: &mut Tape<T>) -> NetParams {
        let leaves: Vec<Var> = self
            .tensors
            .iter()
            .map(|t| {
                tape.leaf(Matrix::from_f64_slice(
                    t.rows,
                    t.cols,
                    &self.params[t.offset..t.offset + t.len()],
                ))
            })
            .collect();
        let mut effective = leaves.clone();
        if let Some(sn) = self.spec.spectral_norm {
            for (k, i) in weight_indices(&self.layers).enumerate() {
                let t = self.tensors[i];
                let (u, v) = &self.sn_vectors[k];
                let w = &self.params[t.offset..t.offset + t.len()];
                if sigma_hat(w, u, v) > sn.coefficient {
                    let mut uv = Matrix::zeros(t.rows, t.cols);
                    for (r, ur) in u.iter().enumerate() {
                        for (x, vc) in uv.row_mut(r).iter_mut().zip(v) {
                            *x = T::from_f64(ur * vc);
                        }
                    }
                    let uv = tape.constant(uv);
                    let prod = tape.mul(leaves[i], uv);
                    let sigma = tape.sum(prod);
                    let inv = tape.powf_unchecked(sigma, -T::ONE);
                    let s = tape.affine(inv, T::from_f64(sn.coefficient), T::ZERO);
                    effective[i] = tape.scale_by(leaves[i], s);
                }
            }
        }
        NetParams { leaves, effective }
    }

    /// The field and its forward tangents on the tape.
    ///
    /// `x` is `B × d`; each tangent `Tᵢ` is `B × d`. Returns `v` (`B × p`, row b = v(t, x_b)) and
    /// `dv[i]` (`B × p`, row b = Dv(t, x_b) · `Tᵢ[b]`, the spatial Jacobian only). Primal and
    /// tangent rows are stacked so each layer is one matrix product; reverse mode through the
    /// result gives parameter gradients of losses containing Dv (reverse over forward).
    ///
    /// # Panics
    /// If the shapes do not match the network's dimension.
    #[track_caller]
    pub fn forward_tape<T: Real>(
        &self,
        tape: &mut Tape<T>,
        p: &NetParams,
        x: Var,
        t: f64,
        tangents: &[Var],
    ) -> (Var, Vec<Var>) {
        let d = self.spec.input_dim;
        let b = tape.value(x).rows();
        assert_eq!(tape.value(x).cols(), d, "forward_tape: x must be B×{d}");
        for tv in tangents {
            assert_eq!(
                tape.value(*tv).shape(),
                (b, d),
                "forward_tape: tangents must be B×d"
            );
        }
        let k = tangents.len();
        let time = self.spec.time_input;
        let mut s = if time {
            let tcol = tape.constant(Matrix::filled(b, 1, T::from_f64(t)));
            tape.stack_cols(&[x, tcol])
        } else {
            x
        };
        if k > 0 {
            let zcol = time.then(|| tape.constant(Matrix::zeros(b, 1)));
            let mut blocks = vec![s];
            for tv in tangents {
                blocks.push(match zcol {
                    Some(z) => tape.stack_cols(&[*tv, z]),
                    None => *tv,
                });
            }
            s = tape.stack_rows(&blocks);
        }
        let act = self.spec.activation;
        let e = &p.effective;
        for layer in &self.layers {
            match *layer {
                Layer::Dense {
                    w,
                    b: bias,
                    act: has_act,
                } => {
                    let z = tape.linear(s, e[w], e[bias], b);
                    s = if has_act {
                        tape.activation_jvp(z, act, b)
                    } else {
                        z
                    };
                }
                Layer::Residual { w, b: bias } => {
                    let z = tape.linear(s, e[w], e[bias], b);
                    let a = tape.activation_jvp(z, act, b);
                    s = tape.add(s, a);
                }
                Layer::ResidualLn {
                    gamma,
                    beta,
                    w,
                    b: bias,
                } => {
                    let n = layer_norm_jvp(tape, s, b, k);
                    let u = tape.mul_row(n, e[gamma]);
                    let u = tape.add_bias_rows(u, e[beta], 0..b);
                    let z = tape.linear(u, e[w], e[bias], b);
                    let a = tape.activation_jvp(z, act, b);
                    s = tape.add(s, a);
                }
            }
        }
        if k == 0 {
            return (s, Vec::new());
        }
        let v = tape.slice_rows(s, 0, b);
        let dv = (1..=k).map(|i| tape.slice_rows(s, i * b, b)).collect();
        (v, dv)
    }

    /// The field and its full input Jacobian on the tape: returns `v` (`B × d`) and `jac`
    /// (`B × d²`, row b = Dv(t, x_b) row-major), ready for the per-row d × d ops
    /// ([`Tape::rows_matvec`], [`Tape::rows_solve`], …). Uses the d unit tangents eᵢ (column i
    /// of Dv is Dv·eᵢ) and one per-row transpose.
    ///
    /// # Panics
    /// If `x` is not `B × d`, or the network's output dimension is not d.
    #[track_caller]
    pub fn jacobian_tape<T: Real>(
        &self,
        tape: &mut Tape<T>,
        p: &NetParams,
        x: Var,
        t: f64,
    ) -> (Var, Var) {
        let d = self.spec.input_dim;
        assert_eq!(
            self.spec.outputs(),
            d,
            "jacobian_tape: needs a square Jacobian (output dimension d)"
        );
        let b = tape.value(x).rows();
        let units: Vec<Var> = (0..d)
            .map(|i| {
                let mut e = Matrix::zeros(b, d);
                for r in 0..b {
                    e.set(r, i, T::ONE);
                }
                tape.constant(e)
            })
            .collect();
        let (v, cols) = self.forward_tape(tape, p, x, t, &units);
        // stack_cols gives row b = [Dv e₀, Dv e₁, …] = (Dv)ᵀ row-major.
        let jt = tape.stack_cols(&cols);
        (v, tape.rows_transpose(jt))
    }
}

/// Layer norm with forward tangents on a stack of `1 + k` blocks of `b` rows, from ordinary
/// differentiable ops: with c = h − μ(h), r = (mean(c²) + ε)^{−1/2}, n = c r, the tangent is
/// ṅ = r (ċ − n · mean(n ⊙ ċ)), ċ = ḣ − mean(ḣ).
fn layer_norm_jvp<T: Real>(tape: &mut Tape<T>, s: Var, b: usize, k: usize) -> Var {
    if k == 0 {
        return tape.layer_norm(s, T::from_f64(LAYER_NORM_EPS));
    }
    let center = |tape: &mut Tape<T>, h: Var| {
        let mu = tape.row_mean(h);
        let neg = tape.scale(mu, -T::ONE);
        tape.add_col(h, neg)
    };
    let h = tape.slice_rows(s, 0, b);
    let c = center(tape, h);
    let c2 = tape.square(c);
    let var = tape.row_mean(c2);
    let ve = tape.affine(var, T::ONE, T::from_f64(LAYER_NORM_EPS));
    let r = tape.powf_unchecked(ve, T::from_f64(-0.5));
    let n = tape.scale_rows(c, r);
    let mut blocks = vec![n];
    for i in 1..=k {
        let dh = tape.slice_rows(s, i * b, b);
        let dc = center(tape, dh);
        let ndc = tape.mul(n, dc);
        let m = tape.row_mean(ndc);
        let nm = tape.scale_rows(n, m);
        let diff = tape.sub(dc, nm);
        blocks.push(tape.scale_rows(diff, r));
    }
    tape.stack_rows(&blocks)
}

/// A network's parameters on a tape: one leaf per tensor (and the normalised weights).
#[derive(Clone, Debug)]
pub struct NetParams {
    leaves: Vec<Var>,
    effective: Vec<Var>,
}

impl NetParams {
    /// The leaf of each parameter tensor, in flat-parameter order.
    pub fn leaves(&self) -> &[Var] {
        &self.leaves
    }

    /// The flat parameter gradient (same order as [`Network::params`], in f64 whatever the
    /// tape's scalar); zeros where the seeds do not reach.
    pub fn gradient<T: Real>(&self, grads: &Gradients<T>) -> Vec<f64> {
        let mut out = Vec::new();
        for &l in &self.leaves {
            out.extend(grads.get_or_zeros(l).as_slice().iter().map(|x| x.to_f64()));
        }
        out
    }

    /// Adds the flat parameter gradient into `acc` (for accumulating over checkpointed steps).
    ///
    /// # Panics
    /// If `acc` has the wrong length.
    #[track_caller]
    pub fn accumulate_gradient<T: Real>(&self, grads: &Gradients<T>, acc: &mut [f64]) {
        let mut off = 0;
        for &l in &self.leaves {
            let g = grads.get_or_zeros(l);
            let dst = &mut acc[off..off + g.len()];
            dst.iter_mut()
                .zip(g.as_slice())
                .for_each(|(a, b)| *a += b.to_f64());
            off += g.len();
        }
        assert_eq!(off, acc.len(), "accumulate_gradient: wrong length");
    }
}
