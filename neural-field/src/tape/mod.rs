//! The tape: an arena of nodes in creation order, with one reverse sweep for gradients.

use crate::activation::Activation;
use crate::dense::{Lu, cofactor_matrix, square_dim, transpose_into};
use crate::matrix::{Matrix, Transpose, gemm};
use crate::real::Real;
use faer::Accum;
use std::sync::atomic::{AtomicU64, Ordering};
use thiserror::Error;

mod activation;
mod broadcast;
mod elementwise;
mod hidden;
mod linear;
mod per_row;
mod reduce;
mod shape;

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
enum Unary<T> {
    Cos,
    Exp,
    Log,
    Square,
    Powf(T),
}

#[derive(Clone, Debug)]
enum Op<T: Real> {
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
        scale: T,
    },
    LinComb {
        base: Option<Var>,
        terms: Vec<(T, Var)>,
    },
    Act(Var, Activation),
    ActDeriv(Var, Activation),
    /// `derivs` holds σ′(Z) of block 0, followed by σ″(Z) when a gradient is needed.
    ActJvp {
        a: Var,
        rows: usize,
        derivs: Matrix<T>,
    },
    Linear {
        x: Var,
        w: Var,
        b: Var,
        rows: usize,
    },
    /// `zs` holds the pre-activations of the primal rows (`rows × h`) when a gradient is needed.
    HiddenJvp {
        u: Var,
        a: Var,
        b: Var,
        w: Var,
        act: Activation,
        rows: usize,
        zs: Matrix<T>,
    },
    Unary(Var, Unary<T>),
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
        eps: T,
    },
    RowsMatVec(Var, Var),
    RowsSolve(Var, Var),
    RowsInverse(Var),
    RowsTranspose(Var),
    RowsDet(Var),
    RowsLogDet(Var),
}

/// A reverse-mode autodiff tape over row-major matrices of `T` (`f64` unless named; `f32`
/// for half the memory traffic and twice the SIMD lanes, with its own tanh kernel).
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
pub struct Tape<T: Real = f64> {
    id: TapeId,
    ops: Vec<Op<T>>,
    values: Vec<Matrix<T>>,
    needs_grad: Vec<bool>,
}

impl<T: Real> Default for Tape<T> {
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
pub struct Gradients<T: Real = f64> {
    tape: TapeId,
    grads: Vec<Option<Matrix<T>>>,
    shapes: Vec<(usize, usize)>,
}

impl<T: Real> Gradients<T> {
    /// The gradient with respect to `var` (a leaf or any intermediate node that needs one), or
    /// `None` when the seeds do not depend on it.
    ///
    /// # Panics
    /// If `var` is not a node of the tape these gradients came from.
    #[track_caller]
    pub fn get(&self, var: Var) -> Option<&Matrix<T>> {
        check_tape(self.tape, var);
        self.grads.get(var.0).and_then(Option::as_ref)
    }

    /// The gradient with respect to `var`, zeros when the seeds do not depend on it.
    ///
    /// # Panics
    /// If `var` is not a node of the tape these gradients came from.
    #[track_caller]
    pub fn get_or_zeros(&self, var: Var) -> Matrix<T> {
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
        self.grads
            .iter()
            .flatten()
            .map(|g| g.len() * T::BYTES)
            .sum()
    }
}

fn same_shape<T: Real>(t: &Tape<T>, a: Var, b: Var, op: &str) {
    let (sa, sb) = (t.values[a.0].shape(), t.values[b.0].shape());
    assert_eq!(sa, sb, "{op}: shapes {sa:?} and {sb:?} differ");
}

impl Tape {
    /// An empty `f64` tape (`Tape::<f32>::default()` for an `f32` one; `new` is `f64`-only so
    /// that `Tape::new()` needs no annotation).
    pub fn new() -> Self {
        Self::default()
    }
}

impl<T: Real> Tape<T> {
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
        self.values.iter().map(|v| v.len() * T::BYTES).sum()
    }

    /// The value of a node.
    ///
    /// # Panics
    /// If `v` is not a node of this tape.
    #[track_caller]
    pub fn value(&self, v: Var) -> &Matrix<T> {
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
    fn push(&mut self, op: Op<T>, value: Matrix<T>, parents: &[Var]) -> Var {
        for &p in parents {
            check_tape(self.id, p);
        }
        let needs = parents.iter().any(|p| self.needs_grad[p.0]);
        self.push_flag(op, value, needs)
    }

    fn push_flag(&mut self, op: Op<T>, value: Matrix<T>, needs: bool) -> Var {
        self.ops.push(op);
        self.values.push(value);
        self.needs_grad.push(needs);
        Var(self.ops.len() - 1, self.id)
    }

    /// A constant input (no gradient).
    pub fn constant(&mut self, m: Matrix<T>) -> Var {
        self.push_flag(Op::Input, m, false)
    }

    /// A leaf whose gradient is wanted (a parameter, or an input x for ∂/∂x).
    pub fn leaf(&mut self, m: Matrix<T>) -> Var {
        self.push_flag(Op::Input, m, true)
    }

    /// Reverse sweep from a scalar (`1 × 1`) loss: ∂loss/∂node for every node it depends on.
    ///
    /// # Panics
    /// If `loss` is not `1 × 1`.
    #[track_caller]
    pub fn backward(&self, loss: Var) -> Gradients<T> {
        check_tape(self.id, loss);
        assert_eq!(
            self.values[loss.0].shape(),
            (1, 1),
            "backward: the loss must be 1×1 (use backward_seeded)"
        );
        self.backward_seeded(&[(loss, Matrix::filled(1, 1, T::ONE))])
    }

    /// Seeded reverse sweep (a vector–Jacobian product): the gradients of Σ ⟨seedᵢ, varᵢ⟩.
    ///
    /// Used to checkpoint a solve: re-run one step on a fresh tape, seed its output with the
    /// incoming adjoint and read the adjoints of the step's input and parameters.
    ///
    /// # Panics
    /// If a seed's shape differs from its node's.
    #[track_caller]
    pub fn backward_seeded(&self, seeds: &[(Var, Matrix<T>)]) -> Gradients<T> {
        let n = self.ops.len();
        let mut grads: Vec<Option<Matrix<T>>> = vec![None; n];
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
        grads: &'g mut [Option<Matrix<T>>],
        v: Var,
    ) -> Option<(&'g mut Matrix<T>, Accum)> {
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

    fn slot<'g>(&self, grads: &'g mut [Option<Matrix<T>>], v: Var) -> Option<&'g mut Matrix<T>> {
        if !self.needs_grad[v.0] {
            return None;
        }
        let (r, c) = self.values[v.0].shape();
        Some(grads[v.0].get_or_insert_with(|| Matrix::zeros(r, c)))
    }

    /// The reverse step of node `i` (gradient `g`), by op family (each family's file holds
    /// its ops' forward and reverse steps side by side).
    fn backprop_node(&self, i: usize, g: &Matrix<T>, grads: &mut [Option<Matrix<T>>]) {
        match &self.ops[i] {
            Op::Input => {}
            Op::MatMul(..) | Op::AddBias { .. } | Op::Linear { .. } => {
                self.backprop_linear(i, g, grads)
            }
            Op::Add(..)
            | Op::Sub(..)
            | Op::Mul(..)
            | Op::Affine { .. }
            | Op::LinComb { .. }
            | Op::Unary(..) => self.backprop_elementwise(i, g, grads),
            Op::Act(..) | Op::ActDeriv(..) | Op::ActJvp { .. } => {
                self.backprop_activation(i, g, grads)
            }
            Op::HiddenJvp { .. } => self.backprop_hidden(i, g, grads),
            Op::Sum(..)
            | Op::Mean(..)
            | Op::RowSum(..)
            | Op::RowMean(..)
            | Op::LayerNorm { .. } => self.backprop_reduce(i, g, grads),
            Op::SliceCols { .. } | Op::SliceRows { .. } | Op::StackCols(..) | Op::StackRows(..) => {
                self.backprop_shape(i, g, grads)
            }
            Op::ScaleRows(..) | Op::AddCol(..) | Op::MulRow(..) | Op::ScaleBy(..) => {
                self.backprop_broadcast(i, g, grads)
            }
            Op::RowsMatVec(..)
            | Op::RowsSolve(..)
            | Op::RowsInverse(..)
            | Op::RowsTranspose(..)
            | Op::RowsDet(..)
            | Op::RowsLogDet(..) => self.backprop_per_row(i, g, grads),
        }
    }
}

/// `dst ← src` for a fresh slot (`Accum::Replace`), `dst += src` otherwise.
fn add_or_copy<T: Real>(dst: &mut Matrix<T>, accum: Accum, src: &Matrix<T>) {
    match accum {
        Accum::Replace => dst.as_mut_slice().copy_from_slice(src.as_slice()),
        Accum::Add => add_into(dst, src),
    }
}

fn add_into<T: Real>(dst: &mut Matrix<T>, src: &Matrix<T>) {
    dst.as_mut_slice()
        .iter_mut()
        .zip(src.as_slice())
        .for_each(|(x, y)| *x += *y);
}

fn axpy<T: Real>(dst: &mut Matrix<T>, c: T, src: &Matrix<T>) {
    dst.as_mut_slice()
        .iter_mut()
        .zip(src.as_slice())
        .for_each(|(x, y)| *x += c * *y);
}

fn zip3<T: Real>(dst: &mut Matrix<T>, a: &Matrix<T>, b: &Matrix<T>, f: impl Fn(T, T) -> T) {
    dst.as_mut_slice()
        .iter_mut()
        .zip(a.as_slice())
        .zip(b.as_slice())
        .for_each(|((x, y), z)| *x += f(*y, *z));
}

fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    a.iter().zip(b).map(|(x, y)| *x * *y).sum()
}
