//! The tape: an arena of nodes in creation order, with one reverse sweep for gradients.

use crate::activation::Activation;
use crate::dense::{Lu, cofactor_matrix, square_dim, transpose_into};
use crate::matrix::{Matrix, Transpose, gemm};
use faer::Accum;
use std::sync::atomic::{AtomicU64, Ordering};
use thiserror::Error;

/// A handle to a node on a [`Tape`]: its index in the arena and the identity of the tape that
/// made it. Cheap to copy. Handing a `Var` to another tape panics (it would otherwise name an
/// unrelated node there).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Var(pub(crate) usize, TapeId);

impl Var {
    /// The node's position on its tape (creation order).
    pub fn index(self) -> usize {
        self.0
    }
}

/// The identity of a [`Tape`], unique within the process (clones share it: their nodes are
/// the same).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
struct TapeId(u64);

impl TapeId {
    fn fresh() -> Self {
        static NEXT: AtomicU64 = AtomicU64::new(1);
        TapeId(NEXT.fetch_add(1, Ordering::Relaxed))
    }
}

/// Panics unless `v` was made by the tape with identity `id`.
#[track_caller]
fn check_tape(id: TapeId, v: Var) {
    assert!(
        v.1 == id,
        "Var {} belongs to another tape (tape {} used with a Var of tape {})",
        v.0,
        id.0,
        (v.1).0
    );
}

/// Numerical failures of tape operations.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum TapeError {
    /// A per-row small matrix was singular (a zero pivot) or its result was not finite.
    #[error("{op}: matrix in row {row} is singular")]
    SingularMatrix {
        /// The operation.
        op: &'static str,
        /// The batch row whose matrix is singular.
        row: usize,
    },
    /// An input entry lies outside the operation's domain (e.g. log of a non-positive number).
    #[error("{op}: entry {index} = {value} is outside the domain")]
    Domain {
        /// The operation.
        op: &'static str,
        /// Row-major index of the offending entry.
        index: usize,
        /// Its value.
        value: f64,
    },
}

/// Elementwise functions without a network role.
#[derive(Clone, Copy, Debug)]
enum Unary {
    Cos,
    Exp,
    Log,
    Square,
    Powf(f64),
}

#[derive(Clone, Debug)]
enum Op {
    Input,
    MatMul(Var, Var),
    AddBias {
        a: Var,
        bias: Var,
        start: usize,
        end: usize,
    },
    Add(Var, Var),
    Sub(Var, Var),
    Mul(Var, Var),
    Affine {
        a: Var,
        scale: f64,
    },
    LinComb {
        base: Option<Var>,
        terms: Vec<(f64, Var)>,
    },
    Act(Var, Activation),
    ActDeriv(Var, Activation),
    /// `derivs` holds σ′(Z) of block 0, followed by σ″(Z) when a gradient is needed.
    ActJvp {
        a: Var,
        rows: usize,
        derivs: Matrix,
    },
    Linear {
        x: Var,
        w: Var,
        b: Var,
        rows: usize,
    },
    Unary(Var, Unary),
    Sum(Var),
    Mean(Var),
    RowSum(Var),
    RowMean(Var),
    SliceCols {
        a: Var,
        start: usize,
    },
    SliceRows {
        a: Var,
        start: usize,
    },
    StackCols(Vec<Var>),
    StackRows(Vec<Var>),
    ScaleRows(Var, Var),
    AddCol(Var, Var),
    MulRow(Var, Var),
    ScaleBy(Var, Var),
    LayerNorm {
        a: Var,
        eps: f64,
    },
    RowsMatVec(Var, Var),
    RowsSolve(Var, Var),
    RowsInverse(Var),
    RowsTranspose(Var),
    RowsDet(Var),
    RowsLogDet(Var),
}

/// A reverse-mode autodiff tape over row-major `f64` matrices.
///
/// Nodes are appended in creation order, so every node's inputs precede it and
/// [`Tape::backward`] is a single reverse sweep. Leaves come from [`Tape::constant`] (no
/// gradient) and [`Tape::leaf`] (gradient wanted); a node needs a gradient when any input does,
/// and the sweep never touches nodes that need none or that the seeds do not reach.
///
/// ```
/// use neural_field::{Matrix, Tape};
/// let mut tape = Tape::new();
/// let x = tape.leaf(Matrix::from_rows(&[&[1.0, 2.0], &[3.0, 4.0]]));
/// let y = tape.square(x);
/// let loss = tape.sum(y); // Σ x²
/// let grads = tape.backward(loss);
/// assert_eq!(grads.get(x).unwrap().as_slice(), &[2.0, 4.0, 6.0, 8.0]);
/// ```
pub struct Tape {
    id: TapeId,
    ops: Vec<Op>,
    values: Vec<Matrix>,
    needs_grad: Vec<bool>,
}

impl Default for Tape {
    fn default() -> Self {
        Self {
            id: TapeId::fresh(),
            ops: Vec::new(),
            values: Vec::new(),
            needs_grad: Vec::new(),
        }
    }
}

/// Gradients from one reverse sweep: ∂(seeded scalar)/∂node for every node the seeds reach.
#[derive(Debug, Clone)]
pub struct Gradients {
    tape: TapeId,
    grads: Vec<Option<Matrix>>,
    shapes: Vec<(usize, usize)>,
}

impl Gradients {
    /// The gradient with respect to `var` (a leaf or any intermediate node that needs one), or
    /// `None` when the seeds do not depend on it.
    ///
    /// # Panics
    /// If `var` is not a node of the tape these gradients came from.
    #[track_caller]
    pub fn get(&self, var: Var) -> Option<&Matrix> {
        check_tape(self.tape, var);
        self.grads.get(var.0).and_then(Option::as_ref)
    }

    /// The gradient with respect to `var`, zeros when the seeds do not depend on it.
    ///
    /// # Panics
    /// If `var` is not a node of the tape these gradients came from.
    #[track_caller]
    pub fn get_or_zeros(&self, var: Var) -> Matrix {
        match self.get(var) {
            Some(g) => g.clone(),
            None => {
                let (r, c) = self.shapes[var.0];
                Matrix::zeros(r, c)
            }
        }
    }

    /// Bytes held by the gradient buffers.
    pub fn memory_bytes(&self) -> usize {
        self.grads.iter().flatten().map(|g| g.len() * 8).sum()
    }
}

/// Factors each row of `a` (a d × d matrix) and writes `apply(lu, out_row)` into `out`'s row;
/// a zero pivot or a non-finite result is [`TapeError::SingularMatrix`] naming `op` and the row.
fn per_row_lu(
    a: &Matrix,
    d: usize,
    out: &mut Matrix,
    op: &'static str,
    apply: impl Fn(&Lu, &mut [f64]),
) -> Result<(), TapeError> {
    let mut lu = Lu::new(&vec![0.0; d * d], d);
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

fn same_shape(t: &Tape, a: Var, b: Var, op: &str) {
    let (sa, sb) = (t.values[a.0].shape(), t.values[b.0].shape());
    assert_eq!(sa, sb, "{op}: shapes {sa:?} and {sb:?} differ");
}

impl Tape {
    /// An empty tape.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.ops.len()
    }

    /// True when the tape holds no nodes.
    pub fn is_empty(&self) -> bool {
        self.ops.is_empty()
    }

    /// Bytes held by node values (the tape's memory; gradients come on top, see
    /// [`Gradients::memory_bytes`]).
    pub fn memory_bytes(&self) -> usize {
        self.values.iter().map(|v| v.len() * 8).sum()
    }

    /// The value of a node.
    ///
    /// # Panics
    /// If `v` is not a node of this tape.
    #[track_caller]
    pub fn value(&self, v: Var) -> &Matrix {
        check_tape(self.id, v);
        &self.values[v.0]
    }

    /// Whether gradients flow to `v` (it is a leaf or depends on one).
    ///
    /// # Panics
    /// If `v` is not a node of this tape.
    #[track_caller]
    pub fn needs_grad(&self, v: Var) -> bool {
        check_tape(self.id, v);
        self.needs_grad[v.0]
    }

    /// Records a node computed from `parents`. Every op reads its arguments before recording,
    /// so a `Var` of another tape is caught here before its result can be used (and earlier
    /// by an index out of range when that tape is longer).
    #[track_caller]
    fn push(&mut self, op: Op, value: Matrix, parents: &[Var]) -> Var {
        for &p in parents {
            check_tape(self.id, p);
        }
        let needs = parents.iter().any(|p| self.needs_grad[p.0]);
        self.push_flag(op, value, needs)
    }

    fn push_flag(&mut self, op: Op, value: Matrix, needs: bool) -> Var {
        self.ops.push(op);
        self.values.push(value);
        self.needs_grad.push(needs);
        Var(self.ops.len() - 1, self.id)
    }

    /// A constant input (no gradient).
    pub fn constant(&mut self, m: Matrix) -> Var {
        self.push_flag(Op::Input, m, false)
    }

    /// A leaf whose gradient is wanted (a parameter, or an input x for ∂/∂x).
    pub fn leaf(&mut self, m: Matrix) -> Var {
        self.push_flag(Op::Input, m, true)
    }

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
                .for_each(|(x, b)| *x += b);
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
                *x += b;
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

    fn zip_with(&self, a: Var, b: Var, f: impl Fn(f64, f64) -> f64) -> Matrix {
        let (am, bm) = (&self.values[a.0], &self.values[b.0]);
        let mut out = Matrix::scratch(am.rows(), am.cols());
        for ((o, &x), &y) in out
            .as_mut_slice()
            .iter_mut()
            .zip(am.as_slice())
            .zip(bm.as_slice())
        {
            *o = f(x, y);
        }
        out
    }

    fn map(&self, a: Var, f: impl Fn(f64) -> f64) -> Matrix {
        let am = &self.values[a.0];
        let mut out = Matrix::scratch(am.rows(), am.cols());
        for (o, &x) in out.as_mut_slice().iter_mut().zip(am.as_slice()) {
            *o = f(x);
        }
        out
    }

    /// Elementwise `a + b`.
    ///
    /// # Panics
    /// If the shapes differ.
    #[track_caller]
    pub fn add(&mut self, a: Var, b: Var) -> Var {
        same_shape(self, a, b, "add");
        let v = self.zip_with(a, b, |x, y| x + y);
        self.push(Op::Add(a, b), v, &[a, b])
    }

    /// Elementwise `a − b`.
    ///
    /// # Panics
    /// If the shapes differ.
    #[track_caller]
    pub fn sub(&mut self, a: Var, b: Var) -> Var {
        same_shape(self, a, b, "sub");
        let v = self.zip_with(a, b, |x, y| x - y);
        self.push(Op::Sub(a, b), v, &[a, b])
    }

    /// Elementwise (Hadamard) product `a ⊙ b`.
    ///
    /// # Panics
    /// If the shapes differ.
    #[track_caller]
    pub fn mul(&mut self, a: Var, b: Var) -> Var {
        same_shape(self, a, b, "mul");
        let v = self.zip_with(a, b, |x, y| x * y);
        self.push(Op::Mul(a, b), v, &[a, b])
    }

    /// `c · a` for a constant `c`.
    pub fn scale(&mut self, a: Var, c: f64) -> Var {
        let v = self.map(a, |x| c * x);
        self.push(Op::Affine { a, scale: c }, v, &[a])
    }

    /// `c · a + shift` elementwise for constants `c`, `shift`.
    pub fn affine(&mut self, a: Var, c: f64, shift: f64) -> Var {
        let v = self.map(a, |x| c * x + shift);
        self.push(Op::Affine { a, scale: c }, v, &[a])
    }

    /// One node for `base + Σᵢ cᵢ · vᵢ` (a Runge–Kutta stage combination); `base` may be absent.
    /// Terms with `cᵢ = 0` are dropped (all zero and no base: a constant zero of the terms' shape).
    ///
    /// # Panics
    /// If the shapes differ or there is neither a base nor a term.
    #[track_caller]
    pub fn lincomb(&mut self, base: Option<Var>, terms: &[(f64, Var)]) -> Var {
        let first = base
            .or_else(|| terms.first().map(|t| t.1))
            .expect("lincomb: no base and no terms");
        let terms: Vec<(f64, Var)> = terms.iter().copied().filter(|(c, _)| *c != 0.0).collect();
        let shape = self.values[first.0].shape();
        let mut v = match base {
            Some(b) => self.values[b.0].clone(),
            None => Matrix::zeros(shape.0, shape.1),
        };
        for &(c, t) in &terms {
            let tm = &self.values[t.0];
            assert_eq!(
                tm.shape(),
                shape,
                "lincomb: term shape {:?} differs from {shape:?}",
                tm.shape()
            );
            for (x, y) in v.as_mut_slice().iter_mut().zip(tm.as_slice()) {
                *x += c * y;
            }
        }
        let mut parents: Vec<Var> = terms.iter().map(|t| t.1).collect();
        parents.extend(base);
        self.push(Op::LinComb { base, terms }, v, &parents)
    }

    /// Elementwise activation σ(a).
    pub fn activation(&mut self, a: Var, act: Activation) -> Var {
        let v = self.map(a, |x| act.value(x));
        self.push(Op::Act(a, act), v, &[a])
    }

    /// Elementwise σ′(a): the activation's derivative, itself differentiable (through σ″).
    pub fn activation_derivative(&mut self, a: Var, act: Activation) -> Var {
        let v = self.map(a, |x| act.d1(x));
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
                *o = d * z;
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

    /// Elementwise cos.
    pub fn cos(&mut self, a: Var) -> Var {
        let v = self.map(a, f64::cos);
        self.push(Op::Unary(a, Unary::Cos), v, &[a])
    }

    /// Elementwise exp.
    pub fn exp(&mut self, a: Var) -> Var {
        let v = self.map(a, f64::exp);
        self.push(Op::Unary(a, Unary::Exp), v, &[a])
    }

    /// [`TapeError::Domain`] naming `op` at the first entry of `a` that is not positive and
    /// finite.
    fn check_positive(&self, a: Var, op: &'static str) -> Result<(), TapeError> {
        match self.values[a.0]
            .as_slice()
            .iter()
            .enumerate()
            .find(|(_, x)| !(**x > 0.0 && x.is_finite()))
        {
            Some((index, &value)) => Err(TapeError::Domain { op, index, value }),
            None => Ok(()),
        }
    }

    /// Elementwise natural log.
    ///
    /// # Errors
    /// [`TapeError::Domain`] if an entry is not positive (or not finite).
    pub fn log(&mut self, a: Var) -> Result<Var, TapeError> {
        self.check_positive(a, "log")?;
        let v = self.map(a, f64::ln);
        Ok(self.push(Op::Unary(a, Unary::Log), v, &[a]))
    }

    /// Elementwise `a²`.
    pub fn square(&mut self, a: Var) -> Var {
        let v = self.map(a, |x| x * x);
        self.push(Op::Unary(a, Unary::Square), v, &[a])
    }

    /// Elementwise `aᵖ` for positive entries.
    ///
    /// # Errors
    /// [`TapeError::Domain`] if an entry is not positive (or not finite).
    pub fn powf(&mut self, a: Var, p: f64) -> Result<Var, TapeError> {
        self.check_positive(a, "powf")?;
        let v = self.map(a, |x| x.powf(p));
        Ok(self.push(Op::Unary(a, Unary::Powf(p)), v, &[a]))
    }

    /// `aᵖ` without the domain check, for callers that guarantee positive entries.
    pub(crate) fn powf_unchecked(&mut self, a: Var, p: f64) -> Var {
        let v = self.map(a, |x| x.powf(p));
        self.push(Op::Unary(a, Unary::Powf(p)), v, &[a])
    }

    /// Σ of all entries, as a `1 × 1` node.
    pub fn sum(&mut self, a: Var) -> Var {
        let s: f64 = self.values[a.0].as_slice().iter().sum();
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
        let s: f64 = am.as_slice().iter().sum::<f64>() / am.len() as f64;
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
        let n = am.cols() as f64;
        let data = (0..am.rows())
            .map(|r| am.row(r).iter().sum::<f64>() / n)
            .collect();
        let v = Matrix::from_vec(am.rows(), 1, data);
        self.push(Op::RowMean(a), v, &[a])
    }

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
    fn col_broadcast(
        &mut self,
        a: Var,
        c: Var,
        op: Op,
        name: &str,
        f: impl Fn(&mut f64, f64),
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
                .for_each(|(x, y)| *x *= y);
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

    /// Row-wise layer normalisation without affine terms: y = (x − μ) / √(σ² + ε) with μ, σ² the
    /// mean and (biased) variance of each row.
    ///
    /// # Panics
    /// If `a` has no columns or `eps <= 0`.
    #[track_caller]
    pub fn layer_norm(&mut self, a: Var, eps: f64) -> Var {
        assert!(eps > 0.0, "layer_norm: eps must be positive");
        let am = &self.values[a.0];
        assert!(am.cols() > 0, "layer_norm: no columns");
        let mut v = am.clone();
        for r in 0..am.rows() {
            let (mu, inv) = row_stats(am.row(r), eps);
            v.row_mut(r).iter_mut().for_each(|x| *x = (*x - mu) * inv);
        }
        self.push(Op::LayerNorm { a, eps }, v, &[a])
    }

    fn small_dim(&self, a: Var, op: &str) -> usize {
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
        let mut lu = Lu::new(&vec![0.0; d * d], d);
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
        let mut lu = Lu::new(&vec![0.0; d * d], d);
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

    /// Reverse sweep from a scalar (`1 × 1`) loss: ∂loss/∂node for every node it depends on.
    ///
    /// # Panics
    /// If `loss` is not `1 × 1`.
    #[track_caller]
    pub fn backward(&self, loss: Var) -> Gradients {
        check_tape(self.id, loss);
        assert_eq!(
            self.values[loss.0].shape(),
            (1, 1),
            "backward: the loss must be 1×1 (use backward_seeded)"
        );
        self.backward_seeded(&[(loss, Matrix::filled(1, 1, 1.0))])
    }

    /// Seeded reverse sweep (a vector–Jacobian product): the gradients of Σ ⟨seedᵢ, varᵢ⟩.
    ///
    /// Used to checkpoint a solve: re-run one step on a fresh tape, seed its output with the
    /// incoming adjoint and read the adjoints of the step's input and parameters.
    ///
    /// # Panics
    /// If a seed's shape differs from its node's.
    #[track_caller]
    pub fn backward_seeded(&self, seeds: &[(Var, Matrix)]) -> Gradients {
        let n = self.ops.len();
        let mut grads: Vec<Option<Matrix>> = vec![None; n];
        let mut top = 0;
        for (v, s) in seeds {
            check_tape(self.id, *v);
            assert_eq!(
                self.values[v.0].shape(),
                s.shape(),
                "backward_seeded: seed shape differs from node {}",
                v.0
            );
            if !self.needs_grad[v.0] {
                continue;
            }
            match &mut grads[v.0] {
                Some(g) => add_into(g, s),
                slot @ None => *slot = Some(s.clone()),
            }
            top = top.max(v.0 + 1);
        }
        for i in (0..top).rev() {
            let Some(g) = grads[i].take() else { continue };
            self.backprop_node(i, &g, &mut grads);
            grads[i] = Some(g);
        }
        Gradients {
            tape: self.id,
            grads,
            shapes: self.values.iter().map(Matrix::shape).collect(),
        }
    }

    /// The gradient slot of `v` for an op that writes all of it: a fresh slot is left
    /// unzeroed and comes with `Accum::Replace` (no zeroing pass), an existing one with
    /// `Accum::Add`. `None` when `v` needs no gradient.
    fn slot_whole<'g>(
        &self,
        grads: &'g mut [Option<Matrix>],
        v: Var,
    ) -> Option<(&'g mut Matrix, Accum)> {
        if !self.needs_grad[v.0] {
            return None;
        }
        let slot = &mut grads[v.0];
        let accum = if slot.is_some() {
            Accum::Add
        } else {
            let (r, c) = self.values[v.0].shape();
            *slot = Some(Matrix::scratch(r, c));
            Accum::Replace
        };
        slot.as_mut().map(|m| (m, accum))
    }

    fn slot<'g>(&self, grads: &'g mut [Option<Matrix>], v: Var) -> Option<&'g mut Matrix> {
        if !self.needs_grad[v.0] {
            return None;
        }
        let (r, c) = self.values[v.0].shape();
        Some(grads[v.0].get_or_insert_with(|| Matrix::zeros(r, c)))
    }

    #[allow(clippy::too_many_lines)]
    fn backprop_node(&self, i: usize, g: &Matrix, grads: &mut [Option<Matrix>]) {
        let val = &self.values;
        let out = &val[i];
        match &self.ops[i] {
            Op::Input => {}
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
                        gb.iter_mut().zip(g.row(r)).for_each(|(x, y)| *x += y);
                    }
                }
            }
            Op::Add(a, b) => {
                if let Some((ga, acc)) = self.slot_whole(grads, *a) {
                    add_or_copy(ga, acc, g);
                }
                if let Some((gb, acc)) = self.slot_whole(grads, *b) {
                    add_or_copy(gb, acc, g);
                }
            }
            Op::Sub(a, b) => {
                if let Some(ga) = self.slot(grads, *a) {
                    add_into(ga, g);
                }
                if let Some(gb) = self.slot(grads, *b) {
                    axpy(gb, -1.0, g);
                }
            }
            Op::Mul(a, b) => {
                if let Some(ga) = self.slot(grads, *a) {
                    zip3(ga, g, &val[b.0], |x, y| x * y);
                }
                if let Some(gb) = self.slot(grads, *b) {
                    zip3(gb, g, &val[a.0], |x, y| x * y);
                }
            }
            Op::Affine { a, scale } => {
                if let Some(ga) = self.slot(grads, *a) {
                    axpy(ga, *scale, g);
                }
            }
            Op::LinComb { base, terms } => {
                if let Some(b) = base
                    && let Some((gb, acc)) = self.slot_whole(grads, *b)
                {
                    add_or_copy(gb, acc, g);
                }
                for (c, t) in terms {
                    if let Some(gt) = self.slot(grads, *t) {
                        axpy(gt, *c, g);
                    }
                }
            }
            Op::Act(a, act) => {
                if let Some(ga) = self.slot(grads, *a) {
                    let act = *act;
                    match act {
                        Activation::Tanh => zip3(ga, g, out, |gg, y| gg * (1.0 - y * y)),
                        Activation::Sigmoid => zip3(ga, g, out, |gg, y| gg * y * (1.0 - y)),
                        _ => zip3(ga, g, &val[a.0], |gg, z| gg * act.d1(z)),
                    }
                }
            }
            Op::ActDeriv(a, act) => {
                if let Some(ga) = self.slot(grads, *a) {
                    let act = *act;
                    zip3(ga, g, &val[a.0], |gg, z| gg * act.d1_d2(z).1);
                }
            }
            Op::ActJvp { a, rows, derivs } => {
                if let Some(ga) = self.slot(grads, *a) {
                    // ḡ_Z = ḡ₀ ⊙ σ′ + Σᵢ ḡᵢ ⊙ Żᵢ ⊙ σ″,  ḡ_Żᵢ = ḡᵢ ⊙ σ′.
                    let src = val[a.0].as_slice();
                    let gs = g.as_slice();
                    let bn = rows * val[a.0].cols();
                    let blocks = src.len() / bn;
                    let ga = ga.as_mut_slice();
                    let (ga0, gat) = ga.split_at_mut(bn);
                    let (d1s, d2s) = derivs.as_slice().split_at(bn);
                    for ((o, gg), d1) in ga0.iter_mut().zip(&gs[..bn]).zip(d1s) {
                        *o += gg * d1;
                    }
                    for k in 1..blocks {
                        let gk = &gs[k * bn..(k + 1) * bn];
                        let zk = &src[k * bn..(k + 1) * bn];
                        let gak = &mut gat[(k - 1) * bn..k * bn];
                        for e in 0..bn {
                            ga0[e] += gk[e] * zk[e] * d2s[e];
                            gak[e] += gk[e] * d1s[e];
                        }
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
                        gb.iter_mut().zip(g.row(r)).for_each(|(p, q)| *p += q);
                    }
                }
            }
            Op::Unary(a, u) => {
                if let Some(ga) = self.slot(grads, *a) {
                    let x = &val[a.0];
                    match *u {
                        Unary::Cos => zip3(ga, g, x, |gg, z| -gg * z.sin()),
                        Unary::Exp => zip3(ga, g, out, |gg, y| gg * y),
                        Unary::Log => zip3(ga, g, x, |gg, z| gg / z),
                        Unary::Square => zip3(ga, g, x, |gg, z| 2.0 * gg * z),
                        Unary::Powf(p) => zip3(ga, g, x, |gg, z| gg * p * z.powf(p - 1.0)),
                    }
                }
            }
            Op::Sum(a) | Op::Mean(a) => {
                if let Some(ga) = self.slot(grads, *a) {
                    let mut s = g.as_slice()[0];
                    if matches!(self.ops[i], Op::Mean(_)) {
                        s /= ga.len() as f64;
                    }
                    ga.as_mut_slice().iter_mut().for_each(|x| *x += s);
                }
            }
            Op::RowSum(a) | Op::RowMean(a) => {
                if let Some(ga) = self.slot(grads, *a) {
                    let n = if matches!(self.ops[i], Op::RowMean(_)) {
                        ga.cols() as f64
                    } else {
                        1.0
                    };
                    for r in 0..ga.rows() {
                        let s = g.as_slice()[r] / n;
                        ga.row_mut(r).iter_mut().for_each(|x| *x += s);
                    }
                }
            }
            Op::SliceCols { a, start } => {
                if let Some(ga) = self.slot(grads, *a) {
                    let len = g.cols();
                    for r in 0..g.rows() {
                        ga.row_mut(r)[*start..*start + len]
                            .iter_mut()
                            .zip(g.row(r))
                            .for_each(|(x, y)| *x += y);
                    }
                }
            }
            Op::SliceRows { a, start } => {
                if let Some(ga) = self.slot(grads, *a) {
                    let c = g.cols();
                    ga.as_mut_slice()[start * c..start * c + g.len()]
                        .iter_mut()
                        .zip(g.as_slice())
                        .for_each(|(x, y)| *x += y);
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
                                .for_each(|(x, y)| *x += y);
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
                            .for_each(|(x, y)| *x += y);
                    }
                    off += len;
                }
            }
            Op::ScaleRows(a, s) => {
                let (am, sm) = (&val[a.0], &val[s.0]);
                if let Some(ga) = self.slot(grads, *a) {
                    for r in 0..am.rows() {
                        let f = sm.as_slice()[r];
                        ga.row_mut(r)
                            .iter_mut()
                            .zip(g.row(r))
                            .for_each(|(x, y)| *x += f * y);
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
                        gc.as_mut_slice()[r] += g.row(r).iter().sum::<f64>();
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
                            .for_each(|((x, y), w)| *x += y * w);
                    }
                }
                if let Some(gr) = self.slot(grads, *rv) {
                    let gr = gr.as_mut_slice();
                    for r in 0..am.rows() {
                        gr.iter_mut()
                            .zip(g.row(r))
                            .zip(am.row(r))
                            .for_each(|((x, y), w)| *x += y * w);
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
            Op::LayerNorm { a, eps } => {
                if let Some(ga) = self.slot(grads, *a) {
                    // y = (x − μ) r,  ∂/∂x: r (g − mean(g) − y · mean(g ⊙ y)).
                    let n = out.cols() as f64;
                    for r in 0..out.rows() {
                        let (_, inv) = row_stats(val[a.0].row(r), *eps);
                        let (y, gr) = (out.row(r), g.row(r));
                        let mg = gr.iter().sum::<f64>() / n;
                        let mgy = dot(gr, y) / n;
                        ga.row_mut(r)
                            .iter_mut()
                            .zip(gr)
                            .zip(y)
                            .for_each(|((x, gg), yy)| *x += inv * (gg - mg - yy * mgy));
                    }
                }
            }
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
                            gxr[j] += (0..d).map(|i| ar[i * d + j] * gr[i]).sum::<f64>();
                        }
                    }
                }
            }
            Op::RowsSolve(a, bv) => {
                // x = A⁻¹ b:  ḡ_b = A⁻ᵀ ḡ_x,  ḡ_A = −ḡ_b xᵀ.
                let am = &val[a.0];
                let d = out.cols();
                let mut lam = Matrix::zeros(am.rows(), d);
                let mut lu = Lu::new(&vec![0.0; d * d], d);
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
            Op::RowsTranspose(a) => {
                if let Some(ga) = self.slot(grads, *a) {
                    let d = square_dim(g.cols()).unwrap_or(0);
                    let mut t = vec![0.0; d * d];
                    for r in 0..g.rows() {
                        transpose_into(g.row(r), d, &mut t);
                        ga.row_mut(r)
                            .iter_mut()
                            .zip(&t[..d * d])
                            .for_each(|(x, y)| *x += y);
                    }
                }
            }
            Op::RowsInverse(a) => {
                // Y = A⁻¹:  ḡ_A = −Yᵀ ḡ_Y Yᵀ.
                if let Some(ga) = self.slot(grads, *a) {
                    let d = square_dim(out.cols()).unwrap_or(0);
                    let mut tmp = vec![0.0; d * d];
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
                                    (0..d).map(|k| tmp[i * d + k] * y[j * d + k]).sum::<f64>();
                            }
                        }
                    }
                }
            }
            Op::RowsDet(a) | Op::RowsLogDet(a) => {
                // ∂ det A / ∂A = cof(A) = det A · A⁻ᵀ;  ∂ ln|det A| / ∂A = A⁻ᵀ.
                let is_log = matches!(self.ops[i], Op::RowsLogDet(_));
                if let Some(ga) = self.slot(grads, *a) {
                    let am = &val[a.0];
                    let d = square_dim(am.cols()).unwrap_or(0);
                    let mut m = vec![0.0; d * d];
                    let mut lu = Lu::new(&m, d);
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
                                .for_each(|(x, c)| *x += gr * c);
                        }
                    }
                }
            }
        }
    }
}

/// (mean, 1/√(biased variance + ε)) of a row.
fn row_stats(row: &[f64], eps: f64) -> (f64, f64) {
    let n = row.len() as f64;
    let mu = row.iter().sum::<f64>() / n;
    let var = row.iter().map(|x| (x - mu) * (x - mu)).sum::<f64>() / n;
    (mu, 1.0 / (var + eps).sqrt())
}

/// `dst ← src` for a fresh slot (`Accum::Replace`), `dst += src` otherwise.
fn add_or_copy(dst: &mut Matrix, accum: Accum, src: &Matrix) {
    match accum {
        Accum::Replace => dst.as_mut_slice().copy_from_slice(src.as_slice()),
        Accum::Add => add_into(dst, src),
    }
}

fn add_into(dst: &mut Matrix, src: &Matrix) {
    dst.as_mut_slice()
        .iter_mut()
        .zip(src.as_slice())
        .for_each(|(x, y)| *x += y);
}

fn axpy(dst: &mut Matrix, c: f64, src: &Matrix) {
    dst.as_mut_slice()
        .iter_mut()
        .zip(src.as_slice())
        .for_each(|(x, y)| *x += c * y);
}

fn zip3(dst: &mut Matrix, a: &Matrix, b: &Matrix, f: impl Fn(f64, f64) -> f64) {
    dst.as_mut_slice()
        .iter_mut()
        .zip(a.as_slice())
        .zip(b.as_slice())
        .for_each(|((x, y), z)| *x += f(*y, *z));
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
