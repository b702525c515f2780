//! Per-row d × d operations on `B × d²` batches (any d): matrix–vector products, solves,
//! inverses, transposes, determinants and log-determinants, with `dense::Lu` for the factors.

use super::*;

impl<T: Real> Tape<T> {
    pub(super) fn small_dim(&self, a: Var, op: &str) -> usize {
        let c = self.values[a.0].cols();
        square_dim(c).unwrap_or_else(|| panic!("{op}: {c} columns are not d·d"))
    }

    /// Per-row matrix–vector product: row b of the result is A_b x_b, where row b of `a`
    /// (`B × d²`) holds A_b row-major and `x` is `B × d`.
    ///
    /// # Panics
    /// On a shape mismatch or columns that are not a square d².
    #[track_caller]
    pub fn rows_matvec(&mut self, a: Var, x: Var) -> Var {
        let d = self.small_dim(a, "rows_matvec");
        let (am, xm) = (&self.values[a.0], &self.values[x.0]);
        assert!(
            xm.rows() == am.rows() && xm.cols() == d,
            "rows_matvec: {:?} with {:?}",
            am.shape(),
            xm.shape()
        );
        let mut v = Matrix::zeros(am.rows(), d);
        for b in 0..am.rows() {
            let (ar, xr) = (am.row(b), xm.row(b));
            for (i, out) in v.row_mut(b).iter_mut().enumerate() {
                *out = (0..d).map(|j| ar[i * d + j] * xr[j]).sum();
            }
        }
        self.push(Op::RowsMatVec(a, x), v, &[a, x])
    }

    /// Per-row linear solve: row b of the result is A_b⁻¹ b_b (`a` is `B × d²`, `b` is `B × d`).
    ///
    /// # Errors
    /// [`TapeError::SingularMatrix`] if some A_b has a zero pivot or the solution is not finite.
    ///
    /// # Panics
    /// On a shape mismatch or columns that are not a square d².
    #[track_caller]
    pub fn rows_solve(&mut self, a: Var, b: Var) -> Result<Var, TapeError> {
        let d = self.small_dim(a, "rows_solve");
        let (am, bm) = (&self.values[a.0], &self.values[b.0]);
        assert!(
            bm.rows() == am.rows() && bm.cols() == d,
            "rows_solve: {:?} with {:?}",
            am.shape(),
            bm.shape()
        );
        let mut v = bm.clone();
        per_row_lu(am, d, &mut v, "rows_solve", |lu, row| {
            lu.solve_in_place(row)
        })?;
        Ok(self.push(Op::RowsSolve(a, b), v, &[a, b]))
    }

    /// Per-row inverse: row b of the result is A_b⁻¹ (row-major, `B × d²`).
    ///
    /// # Errors
    /// [`TapeError::SingularMatrix`] if some A_b has a zero pivot or a non-finite inverse.
    ///
    /// # Panics
    /// If the columns are not a square d².
    #[track_caller]
    pub fn rows_inverse(&mut self, a: Var) -> Result<Var, TapeError> {
        let d = self.small_dim(a, "rows_inverse");
        let am = &self.values[a.0];
        let mut v = Matrix::zeros(am.rows(), d * d);
        per_row_lu(am, d, &mut v, "rows_inverse", |lu, row| {
            lu.inverse_into(row)
        })?;
        Ok(self.push(Op::RowsInverse(a), v, &[a]))
    }

    /// Per-row transpose: row b of the result holds A_bᵀ (row-major, `B × d²`).
    ///
    /// # Panics
    /// If the columns are not d² with d ≤ 7.
    #[track_caller]
    pub fn rows_transpose(&mut self, a: Var) -> Var {
        let d = self.small_dim(a, "rows_transpose");
        let am = &self.values[a.0];
        let mut v = Matrix::zeros(am.rows(), d * d);
        for r in 0..am.rows() {
            transpose_into(am.row(r), d, v.row_mut(r));
        }
        self.push(Op::RowsTranspose(a), v, &[a])
    }

    /// Per-row determinant (`B × d² → B × 1`). Defined for singular matrices too (value 0,
    /// gradient the cofactor matrix).
    ///
    /// # Panics
    /// If d > 7.
    #[track_caller]
    pub fn rows_det(&mut self, a: Var) -> Var {
        let d = self.small_dim(a, "rows_det");
        let am = &self.values[a.0];
        let mut lu = Lu::with_dim(d);
        let data = (0..am.rows())
            .map(|r| {
                lu.factor(am.row(r));
                lu.det()
            })
            .collect();
        let v = Matrix::from_vec(am.rows(), 1, data);
        self.push(Op::RowsDet(a), v, &[a])
    }

    /// Per-row log-absolute-determinant ln |det A_b| (`B × d² → B × 1`).
    ///
    /// # Errors
    /// [`TapeError::SingularMatrix`] if some A_b is singular (ln 0 = −∞).
    ///
    /// # Panics
    /// If d > 7.
    #[track_caller]
    pub fn rows_logdet(&mut self, a: Var) -> Result<Var, TapeError> {
        let d = self.small_dim(a, "rows_logdet");
        let am = &self.values[a.0];
        let mut data = Vec::with_capacity(am.rows());
        let mut lu = Lu::with_dim(d);
        for r in 0..am.rows() {
            lu.factor(am.row(r));
            let l = lu.log_abs_det();
            if !l.is_finite() {
                return Err(TapeError::SingularMatrix {
                    op: "rows_logdet",
                    row: r,
                });
            }
            data.push(l);
        }
        let v = Matrix::from_vec(am.rows(), 1, data);
        Ok(self.push(Op::RowsLogDet(a), v, &[a]))
    }

    /// The reverse step of this family's ops: adds node `i`'s contributions to the
    /// gradients of its inputs, given its gradient `g`.
    pub(super) fn backprop_per_row(
        &self,
        i: usize,
        g: &Matrix<T>,
        grads: &mut [Option<Matrix<T>>],
    ) {
        let val = &self.values;
        let out = &val[i];
        match &self.ops[i] {
            Op::RowsMatVec(a, x) => {
                let (am, xm) = (&val[a.0], &val[x.0]);
                let d = xm.cols();
                if let Some(ga) = self.slot(grads, *a) {
                    for b in 0..am.rows() {
                        let (gr, xr) = (g.row(b), xm.row(b));
                        let gar = ga.row_mut(b);
                        for i in 0..d {
                            for j in 0..d {
                                gar[i * d + j] += gr[i] * xr[j];
                            }
                        }
                    }
                }
                if let Some(gx) = self.slot(grads, *x) {
                    for b in 0..am.rows() {
                        let (gr, ar) = (g.row(b), am.row(b));
                        let gxr = gx.row_mut(b);
                        for j in 0..d {
                            gxr[j] += (0..d).map(|i| ar[i * d + j] * gr[i]).sum::<T>();
                        }
                    }
                }
            }
            Op::RowsSolve(a, bv) => {
                // x = A⁻¹ b:  ḡ_b = A⁻ᵀ ḡ_x,  ḡ_A = −ḡ_b xᵀ.
                let am = &val[a.0];
                let d = out.cols();
                let mut lam = Matrix::zeros(am.rows(), d);
                let mut lu = Lu::with_dim(d);
                for r in 0..am.rows() {
                    lu.factor(am.row(r));
                    lam.row_mut(r).copy_from_slice(g.row(r));
                    lu.solve_transpose_in_place(lam.row_mut(r));
                }
                if let Some(gb) = self.slot(grads, *bv) {
                    add_into(gb, &lam);
                }
                if let Some(ga) = self.slot(grads, *a) {
                    for r in 0..am.rows() {
                        let (lr, xr) = (lam.row(r), out.row(r));
                        let gar = ga.row_mut(r);
                        for i in 0..d {
                            for j in 0..d {
                                gar[i * d + j] -= lr[i] * xr[j];
                            }
                        }
                    }
                }
            }
            Op::RowsInverse(a) => {
                // Y = A⁻¹:  ḡ_A = −Yᵀ ḡ_Y Yᵀ.
                if let Some(ga) = self.slot(grads, *a) {
                    let d = square_dim(out.cols()).unwrap_or(0);
                    let mut tmp = vec![T::ZERO; d * d];
                    for r in 0..out.rows() {
                        let (y, gr) = (out.row(r), g.row(r));
                        // tmp = Yᵀ G
                        for i in 0..d {
                            for j in 0..d {
                                tmp[i * d + j] = (0..d).map(|k| y[k * d + i] * gr[k * d + j]).sum();
                            }
                        }
                        let gar = ga.row_mut(r);
                        for i in 0..d {
                            for j in 0..d {
                                gar[i * d + j] -=
                                    (0..d).map(|k| tmp[i * d + k] * y[j * d + k]).sum::<T>();
                            }
                        }
                    }
                }
            }
            Op::RowsTranspose(a) => {
                if let Some(ga) = self.slot(grads, *a) {
                    let d = square_dim(g.cols()).unwrap_or(0);
                    let mut t = vec![T::ZERO; d * d];
                    for r in 0..g.rows() {
                        transpose_into(g.row(r), d, &mut t);
                        ga.row_mut(r)
                            .iter_mut()
                            .zip(&t[..d * d])
                            .for_each(|(x, y)| *x += *y);
                    }
                }
            }
            Op::RowsDet(a) | Op::RowsLogDet(a) => {
                // ∂ det A / ∂A = cof(A) = det A · A⁻ᵀ;  ∂ ln|det A| / ∂A = A⁻ᵀ.
                let is_log = matches!(self.ops[i], Op::RowsLogDet(_));
                if let Some(ga) = self.slot(grads, *a) {
                    let am = &val[a.0];
                    let d = square_dim(am.cols()).unwrap_or(0);
                    let mut m = vec![T::ZERO; d * d];
                    let mut lu = Lu::with_dim(d);
                    for r in 0..am.rows() {
                        lu.factor(am.row(r));
                        let gr = g.as_slice()[r];
                        let scale = if is_log { gr } else { gr * lu.det() };
                        if lu.is_nonsingular() {
                            lu.inverse_into(&mut m[..d * d]);
                            let gar = ga.row_mut(r);
                            for i in 0..d {
                                for j in 0..d {
                                    gar[i * d + j] += scale * m[j * d + i];
                                }
                            }
                        } else if !is_log {
                            cofactor_matrix(am.row(r), d, &mut m[..d * d]);
                            ga.row_mut(r)
                                .iter_mut()
                                .zip(&m[..d * d])
                                .for_each(|(x, c)| *x += gr * *c);
                        }
                    }
                }
            }
            _ => unreachable!("not a per_row op"),
        }
    }
}

/// Factors each row of `a` (a d × d matrix) and writes `apply(lu, out_row)` into `out`'s row;
/// a zero pivot or a non-finite result is [`TapeError::SingularMatrix`] naming `op` and the row.
fn per_row_lu<T: Real>(
    a: &Matrix<T>,
    d: usize,
    out: &mut Matrix<T>,
    op: &'static str,
    apply: impl Fn(&Lu<T>, &mut [T]),
) -> Result<(), TapeError> {
    let mut lu = Lu::with_dim(d);
    for r in 0..a.rows() {
        lu.factor(a.row(r));
        if !lu.is_nonsingular() {
            return Err(TapeError::SingularMatrix { op, row: r });
        }
        apply(&lu, out.row_mut(r));
        if out.row(r).iter().any(|x| !x.is_finite()) {
            return Err(TapeError::SingularMatrix { op, row: r });
        }
    }
    Ok(())
}
