//! Broadcasts: a column or a row applied to every row or column, and scaling by a 1 × 1 node.

use super::*;

impl<T: Real> Tape<T> {
    /// Row-broadcast scale: row b of `a` (`B × n`) times `s[b]` (`s` is `B × 1`).
    ///
    /// # Panics
    /// On a shape mismatch.
    #[track_caller]
    pub fn scale_rows(&mut self, a: Var, s: Var) -> Var {
        self.col_broadcast(a, s, Op::ScaleRows(a, s), "scale_rows", |x, f| *x *= f)
    }

    /// `a[b, j] ∘ c[b]` for a `B × 1` column `c`, recorded as `op`.
    #[track_caller]
    pub(super) fn col_broadcast(
        &mut self,
        a: Var,
        c: Var,
        op: Op<T>,
        name: &str,
        f: impl Fn(&mut T, T),
    ) -> Var {
        let (am, cm) = (&self.values[a.0], &self.values[c.0]);
        assert!(
            cm.cols() == 1 && cm.rows() == am.rows(),
            "{name}: {:?} with {:?}",
            am.shape(),
            cm.shape()
        );
        let mut v = am.clone();
        for r in 0..am.rows() {
            let s = cm.as_slice()[r];
            v.row_mut(r).iter_mut().for_each(|x| f(x, s));
        }
        self.push(op, v, &[a, c])
    }

    /// Column broadcast add: `a[b, j] + c[b]` (`c` is `B × 1`).
    ///
    /// # Panics
    /// On a shape mismatch.
    #[track_caller]
    pub fn add_col(&mut self, a: Var, c: Var) -> Var {
        self.col_broadcast(a, c, Op::AddCol(a, c), "add_col", |x, f| *x += f)
    }

    /// Row broadcast product: `a[b, j] · r[j]` (`r` is `1 × n`).
    ///
    /// # Panics
    /// On a shape mismatch.
    #[track_caller]
    pub fn mul_row(&mut self, a: Var, r: Var) -> Var {
        let (am, rm) = (&self.values[a.0], &self.values[r.0]);
        assert!(
            rm.rows() == 1 && rm.cols() == am.cols(),
            "mul_row: {:?} times {:?}",
            am.shape(),
            rm.shape()
        );
        let mut v = am.clone();
        for i in 0..am.rows() {
            v.row_mut(i)
                .iter_mut()
                .zip(rm.as_slice())
                .for_each(|(x, y)| *x *= *y);
        }
        self.push(Op::MulRow(a, r), v, &[a, r])
    }

    /// `s · a` for a `1 × 1` node `s`.
    ///
    /// # Panics
    /// If `s` is not `1 × 1`.
    #[track_caller]
    pub fn scale_by(&mut self, a: Var, s: Var) -> Var {
        let sm = &self.values[s.0];
        assert_eq!(sm.shape(), (1, 1), "scale_by: scalar expected");
        let f = sm.as_slice()[0];
        let v = self.map(a, |x| f * x);
        self.push(Op::ScaleBy(a, s), v, &[a, s])
    }

    /// The reverse step of this family's ops: adds node `i`'s contributions to the
    /// gradients of its inputs, given its gradient `g`.
    pub(super) fn backprop_broadcast(
        &self,
        i: usize,
        g: &Matrix<T>,
        grads: &mut [Option<Matrix<T>>],
    ) {
        let val = &self.values;
        match &self.ops[i] {
            Op::ScaleRows(a, s) => {
                let (am, sm) = (&val[a.0], &val[s.0]);
                if let Some(ga) = self.slot(grads, *a) {
                    for r in 0..am.rows() {
                        let f = sm.as_slice()[r];
                        ga.row_mut(r)
                            .iter_mut()
                            .zip(g.row(r))
                            .for_each(|(x, y)| *x += f * *y);
                    }
                }
                if let Some(gs) = self.slot(grads, *s) {
                    for r in 0..am.rows() {
                        gs.as_mut_slice()[r] += dot(am.row(r), g.row(r));
                    }
                }
            }
            Op::AddCol(a, c) => {
                if let Some(ga) = self.slot(grads, *a) {
                    add_into(ga, g);
                }
                if let Some(gc) = self.slot(grads, *c) {
                    for r in 0..g.rows() {
                        gc.as_mut_slice()[r] += g.row(r).iter().sum::<T>();
                    }
                }
            }
            Op::MulRow(a, rv) => {
                let (am, rm) = (&val[a.0], &val[rv.0]);
                if let Some(ga) = self.slot(grads, *a) {
                    for r in 0..am.rows() {
                        ga.row_mut(r)
                            .iter_mut()
                            .zip(g.row(r))
                            .zip(rm.as_slice())
                            .for_each(|((x, y), w)| *x += *y * *w);
                    }
                }
                if let Some(gr) = self.slot(grads, *rv) {
                    let gr = gr.as_mut_slice();
                    for r in 0..am.rows() {
                        gr.iter_mut()
                            .zip(g.row(r))
                            .zip(am.row(r))
                            .for_each(|((x, y), w)| *x += *y * *w);
                    }
                }
            }
            Op::ScaleBy(a, s) => {
                let f = val[s.0].as_slice()[0];
                if let Some(ga) = self.slot(grads, *a) {
                    axpy(ga, f, g);
                }
                if let Some(gs) = self.slot(grads, *s) {
                    gs.as_mut_slice()[0] += dot(val[a.0].as_slice(), g.as_slice());
                }
            }
            _ => unreachable!("not a broadcast op"),
        }
    }
}
