//! Affine maps: products, the fused x W + b of a layer, and biases on a range of rows.

use super::*;

impl<T: Real> Tape<T> {
    /// Matrix product `a · b` (`m × k` times `k × n`), through faer.
    ///
    /// # Panics
    /// If the inner dimensions differ.
    #[track_caller]
    pub fn matmul(&mut self, a: Var, b: Var) -> Var {
        let v = self.values[a.0].matmul(&self.values[b.0]);
        self.push(Op::MatMul(a, b), v, &[a, b])
    }

    /// Affine layer `x W + b` as one node, the `1 × n` bias added to the first `rows_with_bias`
    /// rows only (all rows for a plain batch; the primal block of a primal/tangent stack).
    ///
    /// # Panics
    /// On a shape mismatch.
    #[track_caller]
    pub fn linear(&mut self, x: Var, w: Var, b: Var, rows_with_bias: usize) -> Var {
        let (xm, wm, bm) = (&self.values[x.0], &self.values[w.0], &self.values[b.0]);
        assert_eq!(
            xm.cols(),
            wm.rows(),
            "linear: x {:?} · W {:?}",
            xm.shape(),
            wm.shape()
        );
        assert!(
            bm.rows() == 1 && bm.cols() == wm.cols(),
            "linear: bias {:?} for W {:?}",
            bm.shape(),
            wm.shape()
        );
        assert!(
            rows_with_bias <= xm.rows(),
            "linear: {rows_with_bias} bias rows > {}",
            xm.rows()
        );
        let mut v = Matrix::scratch(xm.rows(), wm.cols());
        gemm(&mut v, Accum::Replace, xm, Transpose::No, wm, Transpose::No);
        for r in 0..rows_with_bias {
            v.row_mut(r)
                .iter_mut()
                .zip(bm.as_slice())
                .for_each(|(x, b)| *x += *b);
        }
        self.push(
            Op::Linear {
                x,
                w,
                b,
                rows: rows_with_bias,
            },
            v,
            &[x, w, b],
        )
    }

    /// Adds the `1 × n` row `bias` to every row of `a` (`B × n`).
    ///
    /// # Panics
    /// On a shape mismatch.
    #[track_caller]
    pub fn add_bias(&mut self, a: Var, bias: Var) -> Var {
        let rows = self.values[a.0].rows();
        self.add_bias_rows(a, bias, 0..rows)
    }

    /// Adds the `1 × n` row `bias` to rows `range` of `a` only (the others pass through):
    /// used on a stack of primal and tangent blocks, where only the primal block gets a bias.
    ///
    /// # Panics
    /// On a shape mismatch or a range beyond the rows of `a`.
    #[track_caller]
    pub fn add_bias_rows(&mut self, a: Var, bias: Var, range: std::ops::Range<usize>) -> Var {
        let (am, bm) = (&self.values[a.0], &self.values[bias.0]);
        assert!(
            bm.rows() == 1 && bm.cols() == am.cols(),
            "add_bias: bias {:?} for a {:?}",
            bm.shape(),
            am.shape()
        );
        assert!(
            range.start <= range.end && range.end <= am.rows(),
            "add_bias_rows: range {range:?} for {} rows",
            am.rows()
        );
        let mut v = am.clone();
        for r in range.clone() {
            for (x, b) in v.row_mut(r).iter_mut().zip(bm.as_slice()) {
                *x += *b;
            }
        }
        self.push(
            Op::AddBias {
                a,
                bias,
                start: range.start,
                end: range.end,
            },
            v,
            &[a, bias],
        )
    }

    /// The reverse step of this family's ops: adds node `i`'s contributions to the
    /// gradients of its inputs, given its gradient `g`.
    pub(super) fn backprop_linear(&self, i: usize, g: &Matrix<T>, grads: &mut [Option<Matrix<T>>]) {
        let val = &self.values;
        match &self.ops[i] {
            Op::MatMul(a, b) => {
                if let Some((ga, acc)) = self.slot_whole(grads, *a) {
                    gemm(ga, acc, g, Transpose::No, &val[b.0], Transpose::Yes);
                }
                if let Some((gb, acc)) = self.slot_whole(grads, *b) {
                    gemm(gb, acc, &val[a.0], Transpose::Yes, g, Transpose::No);
                }
            }
            Op::AddBias {
                a,
                bias,
                start,
                end,
            } => {
                if let Some(ga) = self.slot(grads, *a) {
                    add_into(ga, g);
                }
                if let Some(gb) = self.slot(grads, *bias) {
                    let gb = gb.as_mut_slice();
                    for r in *start..*end {
                        gb.iter_mut().zip(g.row(r)).for_each(|(x, y)| *x += *y);
                    }
                }
            }
            Op::Linear { x, w, b, rows } => {
                if let Some((gx, acc)) = self.slot_whole(grads, *x) {
                    gemm(gx, acc, g, Transpose::No, &val[w.0], Transpose::Yes);
                }
                if let Some((gw, acc)) = self.slot_whole(grads, *w) {
                    gemm(gw, acc, &val[x.0], Transpose::Yes, g, Transpose::No);
                }
                if let Some(gb) = self.slot(grads, *b) {
                    let gb = gb.as_mut_slice();
                    for r in 0..*rows {
                        gb.iter_mut().zip(g.row(r)).for_each(|(p, q)| *p += *q);
                    }
                }
            }
            _ => unreachable!("not a linear op"),
        }
    }
}
