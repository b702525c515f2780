//! Activations: σ, σ′ (differentiable through σ″) and the fused forward-tangent layer σ / σ′ ⊙ Ż.

use super::*;

impl<T: Real> Tape<T> {
    /// Elementwise activation σ(a).
    pub fn activation(&mut self, a: Var, act: Activation) -> Var {
        let v = self.map(a, |x| act.value_in(x));
        self.push(Op::Act(a, act), v, &[a])
    }

    /// Elementwise σ′(a): the activation's derivative, itself differentiable (through σ″).
    pub fn activation_derivative(&mut self, a: Var, act: Activation) -> Var {
        let v = self.map(a, |x| act.d1_in(x));
        self.push(Op::ActDeriv(a, act), v, &[a])
    }

    /// Fused activation with forward tangents on a stack of blocks.
    ///
    /// `a` is `(1 + k)·rows × n`: block 0 (rows `0..rows`) holds pre-activations Z, block i the
    /// tangents Żᵢ. The result holds σ(Z) in block 0 and σ′(Z) ⊙ Żᵢ in block i — the forward
    /// tangent of an elementwise layer — as one node.
    ///
    /// # Panics
    /// If `rows` is 0 or does not divide the number of rows of `a`.
    #[track_caller]
    pub fn activation_jvp(&mut self, a: Var, act: Activation, rows: usize) -> Var {
        let am = &self.values[a.0];
        assert!(
            rows > 0 && am.rows().is_multiple_of(rows),
            "activation_jvp: {} rows are not blocks of {rows}",
            am.rows()
        );
        let bn = rows * am.cols();
        let blocks = am.rows() / rows;
        let src = am.as_slice();
        let mut v = Matrix::scratch(am.rows(), am.cols());
        let (head, tail) = v.as_mut_slice().split_at_mut(bn);
        let needs = self.needs_grad[a.0];
        // σ′ in the first half, σ″ in the second (only when a gradient is needed).
        let mut derivs = Matrix::scratch(1, if needs { 2 * bn } else { bn });
        let (d1s, d2s) = derivs.as_mut_slice().split_at_mut(bn);
        head.copy_from_slice(&src[..bn]);
        if needs {
            act.apply_d1_d2(head, d1s, d2s);
        } else {
            act.apply_d1(head, d1s);
        }
        for i in 1..blocks {
            let blk = &mut tail[(i - 1) * bn..i * bn];
            let zi = &src[i * bn..(i + 1) * bn];
            for ((o, z), d) in blk.iter_mut().zip(zi).zip(d1s.iter()) {
                *o = *d * *z;
            }
        }
        if !needs {
            derivs = Matrix::zeros(0, 0);
        }
        self.push(Op::ActJvp { a, rows, derivs }, v, &[a])
    }

    /// Elementwise tanh.
    pub fn tanh(&mut self, a: Var) -> Var {
        self.activation(a, Activation::Tanh)
    }

    /// Elementwise softplus ln(1 + eˣ).
    pub fn softplus(&mut self, a: Var) -> Var {
        self.activation(a, Activation::Softplus)
    }

    /// Elementwise logistic sigmoid.
    pub fn sigmoid(&mut self, a: Var) -> Var {
        self.activation(a, Activation::Sigmoid)
    }

    /// Elementwise ELU (α = 1).
    pub fn elu(&mut self, a: Var) -> Var {
        self.activation(a, Activation::Elu)
    }

    /// Elementwise sin.
    pub fn sin(&mut self, a: Var) -> Var {
        self.activation(a, Activation::Sin)
    }

    /// The reverse step of this family's ops: adds node `i`'s contributions to the
    /// gradients of its inputs, given its gradient `g`.
    pub(super) fn backprop_activation(
        &self,
        i: usize,
        g: &Matrix<T>,
        grads: &mut [Option<Matrix<T>>],
    ) {
        let val = &self.values;
        let out = &val[i];
        match &self.ops[i] {
            Op::Act(a, act) => {
                if let Some(ga) = self.slot(grads, *a) {
                    let act = *act;
                    match act {
                        Activation::Tanh => zip3(ga, g, out, |gg, y| gg * (T::ONE - y * y)),
                        Activation::Sigmoid => zip3(ga, g, out, |gg, y| gg * y * (T::ONE - y)),
                        _ => zip3(ga, g, &val[a.0], |gg, z| gg * act.d1_in(z)),
                    }
                }
            }
            Op::ActDeriv(a, act) => {
                if let Some(ga) = self.slot(grads, *a) {
                    let act = *act;
                    zip3(ga, g, &val[a.0], |gg, z| gg * act.d2_in(z));
                }
            }
            Op::ActJvp { a, rows, derivs } => {
                // Usually the first and only contribution to ḡ_Z (a pre-activation feeds one
                // activation): then the slot is written, not zeroed and accumulated into.
                if let Some((ga, accum)) = self.slot_whole(grads, *a) {
                    // ḡ_Z = ḡ₀ ⊙ σ′ + Σᵢ ḡᵢ ⊙ Żᵢ ⊙ σ″,  ḡ_Żᵢ = ḡᵢ ⊙ σ′.
                    let fresh = matches!(accum, Accum::Replace);
                    let src = val[a.0].as_slice();
                    let gs = g.as_slice();
                    let bn = rows * val[a.0].cols();
                    let blocks = src.len() / bn;
                    let ga = ga.as_mut_slice();
                    let (ga0, gat) = ga.split_at_mut(bn);
                    let (d1s, d2s) = derivs.as_slice().split_at(bn);
                    for ((o, gg), d1) in ga0.iter_mut().zip(&gs[..bn]).zip(d1s) {
                        *o = if fresh { *gg * *d1 } else { *o + *gg * *d1 };
                    }
                    for k in 1..blocks {
                        let gk = &gs[k * bn..(k + 1) * bn];
                        let zk = &src[k * bn..(k + 1) * bn];
                        let gak = &mut gat[(k - 1) * bn..k * bn];
                        for e in 0..bn {
                            ga0[e] += gk[e] * zk[e] * d2s[e];
                            gak[e] = if fresh {
                                gk[e] * d1s[e]
                            } else {
                                gak[e] + gk[e] * d1s[e]
                            };
                        }
                    }
                }
            }
            _ => unreachable!("not a activation op"),
        }
    }
}
