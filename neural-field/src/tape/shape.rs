//! Shape ops: slicing and stacking columns and rows.

use super::*;

impl<T: Real> Tape<T> {
    /// Columns `start..start + len` of `a`.
    ///
    /// # Panics
    /// If the range exceeds the columns of `a`.
    #[track_caller]
    pub fn slice_cols(&mut self, a: Var, start: usize, len: usize) -> Var {
        let am = &self.values[a.0];
        assert!(
            start + len <= am.cols(),
            "slice_cols: {start}+{len} > {}",
            am.cols()
        );
        let mut v = Matrix::scratch(am.rows(), len);
        for r in 0..am.rows() {
            v.row_mut(r).copy_from_slice(&am.row(r)[start..start + len]);
        }
        self.push(Op::SliceCols { a, start }, v, &[a])
    }

    /// Rows `start..start + len` of `a`.
    ///
    /// # Panics
    /// If the range exceeds the rows of `a`.
    #[track_caller]
    pub fn slice_rows(&mut self, a: Var, start: usize, len: usize) -> Var {
        let am = &self.values[a.0];
        assert!(
            start + len <= am.rows(),
            "slice_rows: {start}+{len} > {}",
            am.rows()
        );
        let c = am.cols();
        let v = Matrix::from_slice(len, c, &am.as_slice()[start * c..(start + len) * c]);
        self.push(Op::SliceRows { a, start }, v, &[a])
    }

    /// Horizontal concatenation `[a₁ a₂ …]` (equal row counts).
    ///
    /// # Panics
    /// If `parts` is empty or the row counts differ.
    #[track_caller]
    pub fn stack_cols(&mut self, parts: &[Var]) -> Var {
        assert!(!parts.is_empty(), "stack_cols: nothing to stack");
        let rows = self.values[parts[0].0].rows();
        let cols: usize = parts.iter().map(|p| self.values[p.0].cols()).sum();
        let mut v = Matrix::scratch(rows, cols);
        let mut off = 0;
        for p in parts {
            let pm = &self.values[p.0];
            assert_eq!(pm.rows(), rows, "stack_cols: row counts differ");
            for r in 0..rows {
                v.row_mut(r)[off..off + pm.cols()].copy_from_slice(pm.row(r));
            }
            off += pm.cols();
        }
        self.push(Op::StackCols(parts.to_vec()), v, parts)
    }

    /// Vertical concatenation (equal column counts).
    ///
    /// # Panics
    /// If `parts` is empty or the column counts differ.
    #[track_caller]
    pub fn stack_rows(&mut self, parts: &[Var]) -> Var {
        assert!(!parts.is_empty(), "stack_rows: nothing to stack");
        let cols = self.values[parts[0].0].cols();
        let mut data = Vec::new();
        let mut rows = 0;
        for p in parts {
            let pm = &self.values[p.0];
            assert_eq!(pm.cols(), cols, "stack_rows: column counts differ");
            data.extend_from_slice(pm.as_slice());
            rows += pm.rows();
        }
        self.push(
            Op::StackRows(parts.to_vec()),
            Matrix::from_vec(rows, cols, data),
            parts,
        )
    }

    /// The reverse step of this family's ops: adds node `i`'s contributions to the
    /// gradients of its inputs, given its gradient `g`.
    pub(super) fn backprop_shape(&self, i: usize, g: &Matrix<T>, grads: &mut [Option<Matrix<T>>]) {
        let val = &self.values;
        match &self.ops[i] {
            Op::SliceCols { a, start } => {
                if let Some(ga) = self.slot(grads, *a) {
                    let len = g.cols();
                    for r in 0..g.rows() {
                        ga.row_mut(r)[*start..*start + len]
                            .iter_mut()
                            .zip(g.row(r))
                            .for_each(|(x, y)| *x += *y);
                    }
                }
            }
            Op::SliceRows { a, start } => {
                if let Some(ga) = self.slot(grads, *a) {
                    let c = g.cols();
                    ga.as_mut_slice()[start * c..start * c + g.len()]
                        .iter_mut()
                        .zip(g.as_slice())
                        .for_each(|(x, y)| *x += *y);
                }
            }
            Op::StackCols(parts) => {
                let mut off = 0;
                for p in parts {
                    let w = val[p.0].cols();
                    if let Some(gp) = self.slot(grads, *p) {
                        for r in 0..g.rows() {
                            gp.row_mut(r)
                                .iter_mut()
                                .zip(&g.row(r)[off..off + w])
                                .for_each(|(x, y)| *x += *y);
                        }
                    }
                    off += w;
                }
            }
            Op::StackRows(parts) => {
                let mut off = 0;
                for p in parts {
                    let len = val[p.0].len();
                    if let Some(gp) = self.slot(grads, *p) {
                        gp.as_mut_slice()
                            .iter_mut()
                            .zip(&g.as_slice()[off..off + len])
                            .for_each(|(x, y)| *x += *y);
                    }
                    off += len;
                }
            }
            _ => unreachable!("not a shape op"),
        }
    }
}
