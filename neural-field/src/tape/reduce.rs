//! Reductions: sums and means over a whole matrix or per row, and the row-wise layer norm.

use super::*;

impl<T: Real> Tape<T> {
    /// Σ of all entries, as a `1 × 1` node.
    pub fn sum(&mut self, a: Var) -> Var {
        let s: T = self.values[a.0].as_slice().iter().sum();
        self.push(Op::Sum(a), Matrix::filled(1, 1, s), &[a])
    }

    /// Mean of all entries, as a `1 × 1` node.
    ///
    /// # Panics
    /// If `a` is empty.
    #[track_caller]
    pub fn mean(&mut self, a: Var) -> Var {
        let am = &self.values[a.0];
        assert!(!am.is_empty(), "mean of an empty matrix");
        let s: T = am.as_slice().iter().sum::<T>() / T::from_f64(am.len() as f64);
        self.push(Op::Mean(a), Matrix::filled(1, 1, s), &[a])
    }

    /// Per-row sums: `B × n → B × 1`.
    pub fn row_sum(&mut self, a: Var) -> Var {
        let am = &self.values[a.0];
        let data = (0..am.rows()).map(|r| am.row(r).iter().sum()).collect();
        let v = Matrix::from_vec(am.rows(), 1, data);
        self.push(Op::RowSum(a), v, &[a])
    }

    /// Per-row means: `B × n → B × 1`.
    ///
    /// # Panics
    /// If `a` has no columns.
    #[track_caller]
    pub fn row_mean(&mut self, a: Var) -> Var {
        let am = &self.values[a.0];
        assert!(am.cols() > 0, "row_mean: no columns");
        let n = T::from_f64(am.cols() as f64);
        let data = (0..am.rows())
            .map(|r| am.row(r).iter().sum::<T>() / n)
            .collect();
        let v = Matrix::from_vec(am.rows(), 1, data);
        self.push(Op::RowMean(a), v, &[a])
    }

    /// Row-wise layer normalisation without affine terms: y = (x − μ) / √(σ² + ε) with μ, σ² the
    /// mean and (biased) variance of each row.
    ///
    /// # Panics
    /// If `a` has no columns or `eps <= 0`.
    #[track_caller]
    pub fn layer_norm(&mut self, a: Var, eps: T) -> Var {
        assert!(eps > T::ZERO, "layer_norm: eps must be positive");
        let am = &self.values[a.0];
        assert!(am.cols() > 0, "layer_norm: no columns");
        let mut v = am.clone();
        for r in 0..am.rows() {
            let (mu, inv) = row_stats(am.row(r), eps);
            v.row_mut(r).iter_mut().for_each(|x| *x = (*x - mu) * inv);
        }
        self.push(Op::LayerNorm { a, eps }, v, &[a])
    }

    /// The reverse step of this family's ops: adds node `i`'s contributions to the
    /// gradients of its inputs, given its gradient `g`.
    pub(super) fn backprop_reduce(&self, i: usize, g: &Matrix<T>, grads: &mut [Option<Matrix<T>>]) {
        let val = &self.values;
        let out = &val[i];
        match &self.ops[i] {
            Op::Sum(a) | Op::Mean(a) => {
                if let Some(ga) = self.slot(grads, *a) {
                    let mut s = g.as_slice()[0];
                    if matches!(self.ops[i], Op::Mean(_)) {
                        s /= T::from_f64(ga.len() as f64);
                    }
                    ga.as_mut_slice().iter_mut().for_each(|x| *x += s);
                }
            }
            Op::RowSum(a) | Op::RowMean(a) => {
                if let Some(ga) = self.slot(grads, *a) {
                    let n = if matches!(self.ops[i], Op::RowMean(_)) {
                        T::from_f64(ga.cols() as f64)
                    } else {
                        T::ONE
                    };
                    for r in 0..ga.rows() {
                        let s = g.as_slice()[r] / n;
                        ga.row_mut(r).iter_mut().for_each(|x| *x += s);
                    }
                }
            }
            Op::LayerNorm { a, eps } => {
                if let Some(ga) = self.slot(grads, *a) {
                    // y = (x − μ) r,  ∂/∂x: r (g − mean(g) − y · mean(g ⊙ y)).
                    let n = T::from_f64(out.cols() as f64);
                    for r in 0..out.rows() {
                        let (_, inv) = row_stats(val[a.0].row(r), *eps);
                        let (y, gr) = (out.row(r), g.row(r));
                        let mg = gr.iter().sum::<T>() / n;
                        let mgy = dot(gr, y) / n;
                        ga.row_mut(r)
                            .iter_mut()
                            .zip(gr)
                            .zip(y)
                            .for_each(|((x, gg), yy)| *x += inv * (*gg - mg - *yy * mgy));
                    }
                }
            }
            _ => unreachable!("not a reduce op"),
        }
    }
}

/// (mean, 1/√(biased variance + ε)) of a row.
fn row_stats<T: Real>(row: &[T], eps: T) -> (T, T) {
    let n = T::from_f64(row.len() as f64);
    let mu = row.iter().sum::<T>() / n;
    let var = row.iter().map(|x| (*x - mu) * (*x - mu)).sum::<T>() / n;
    (mu, T::ONE / (var + eps).sqrt())
}
