//! A dense, row-major matrix of a [`Real`] (`f64` by default): the value type of every tape node.

use crate::pool::{pooled_buffer, recycle, zeroed_buffer};
use crate::real::Real;
use faer::{Accum, MatMut, MatRef, Par};
use serde::{Deserialize, Serialize};

/// A dense row-major matrix of `T` (`f64` unless named; `rows × cols`, element `(i, j)` at `data[i * cols + j]`).
///
/// A batch of `B` points in ℝⁿ is a `B × n` matrix; a batch of `B` small `d × d` matrices is a
/// `B × (d·d)` matrix whose row `b` holds matrix `b` in row-major order.
///
/// Large buffers (≥ 32 KiB) are recycled through a per-thread pool of at most 512 MiB, so
/// building a tape per training step does not page-fault its memory back in every step (one
/// pool per scalar type).
#[derive(Debug, PartialEq, Serialize, Deserialize)]
#[serde(
    try_from = "MatrixFields<T>",
    bound(serialize = "T: Real", deserialize = "T: Real")
)]
pub struct Matrix<T: Real = f64> {
    rows: usize,
    cols: usize,
    data: Vec<T>,
}

/// The serialised fields of a [`Matrix`], checked before they become one.
#[derive(Deserialize)]
#[serde(bound(deserialize = "T: Real"))]
struct MatrixFields<T> {
    rows: usize,
    cols: usize,
    data: Vec<T>,
}

impl<T: Real> TryFrom<MatrixFields<T>> for Matrix<T> {
    type Error = String;

    /// Rejects data whose length is not `rows × cols` (it would index out of bounds later).
    fn try_from(m: MatrixFields<T>) -> Result<Self, String> {
        if m.rows.checked_mul(m.cols) != Some(m.data.len()) {
            return Err(format!(
                "matrix of {} × {} with {} entries",
                m.rows,
                m.cols,
                m.data.len()
            ));
        }
        Ok(Self {
            rows: m.rows,
            cols: m.cols,
            data: m.data,
        })
    }
}

impl<T: Real> Clone for Matrix<T> {
    fn clone(&self) -> Self {
        let mut data = pooled_buffer(self.data.len());
        data.copy_from_slice(&self.data);
        Self {
            rows: self.rows,
            cols: self.cols,
            data,
        }
    }
}

impl<T: Real> Drop for Matrix<T> {
    fn drop(&mut self) {
        recycle(std::mem::take(&mut self.data));
    }
}

impl<T: Real> Matrix<T> {
    /// A `rows × cols` matrix of zeros.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: zeroed_buffer(rows * cols),
        }
    }

    /// A `rows × cols` matrix whose entries are unspecified (a recycled buffer's old values):
    /// for results that overwrite every entry, without paying for zeroing first.
    pub(crate) fn scratch(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: pooled_buffer(rows * cols),
        }
    }

    /// A `rows × cols` matrix with every entry equal to `value`.
    pub fn filled(rows: usize, cols: usize, value: T) -> Self {
        let mut m = Self::scratch(rows, cols);
        m.data.fill(value);
        m
    }

    /// Wraps a row-major buffer without copying.
    ///
    /// # Panics
    /// If `data.len() != rows * cols`.
    #[track_caller]
    pub fn from_vec(rows: usize, cols: usize, data: Vec<T>) -> Self {
        assert_eq!(
            data.len(),
            rows * cols,
            "Matrix::from_vec: {} values for a {rows}×{cols} matrix",
            data.len()
        );
        Self { rows, cols, data }
    }

    /// Copies a row-major slice.
    ///
    /// # Panics
    /// If `data.len() != rows * cols`.
    #[track_caller]
    pub fn from_slice(rows: usize, cols: usize, data: &[T]) -> Self {
        assert_eq!(
            data.len(),
            rows * cols,
            "Matrix::from_slice: {} values for a {rows}×{cols} matrix",
            data.len()
        );
        let mut m = Self::zeros(rows, cols);
        m.data.copy_from_slice(data);
        m
    }

    /// Builds a matrix from equal-length rows.
    ///
    /// # Panics
    /// If the rows have different lengths.
    #[track_caller]
    pub fn from_rows(rows: &[&[T]]) -> Self {
        let cols = rows.first().map_or(0, |r| r.len());
        let mut data = Vec::with_capacity(rows.len() * cols);
        for r in rows {
            assert_eq!(r.len(), cols, "Matrix::from_rows: ragged rows");
            data.extend_from_slice(r);
        }
        Self {
            rows: rows.len(),
            cols,
            data,
        }
    }

    /// The `n × n` identity.
    pub fn identity(n: usize) -> Self {
        let mut m = Self::zeros(n, n);
        for i in 0..n {
            m.data[i * n + i] = T::ONE;
        }
        m
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// `(rows, cols)`.
    pub fn shape(&self) -> (usize, usize) {
        (self.rows, self.cols)
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// True when the matrix has no entries.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The row-major entries.
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// The row-major entries, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// Consumes the matrix and returns its row-major buffer.
    pub fn into_vec(mut self) -> Vec<T> {
        std::mem::take(&mut self.data)
    }

    /// Row `i` as a slice.
    ///
    /// # Panics
    /// If `i >= rows`.
    #[track_caller]
    pub fn row(&self, i: usize) -> &[T] {
        assert!(i < self.rows, "row {i} out of range for {} rows", self.rows);
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// Row `i` as a mutable slice.
    ///
    /// # Panics
    /// If `i >= rows`.
    #[track_caller]
    pub fn row_mut(&mut self, i: usize) -> &mut [T] {
        assert!(i < self.rows, "row {i} out of range for {} rows", self.rows);
        &mut self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// Entry `(i, j)`.
    ///
    /// # Panics
    /// If out of range.
    #[track_caller]
    pub fn get(&self, i: usize, j: usize) -> T {
        assert!(
            i < self.rows && j < self.cols,
            "({i}, {j}) out of range for {}×{}",
            self.rows,
            self.cols
        );
        self.data[i * self.cols + j]
    }

    /// Sets entry `(i, j)`.
    ///
    /// # Panics
    /// If out of range.
    #[track_caller]
    pub fn set(&mut self, i: usize, j: usize, value: T) {
        assert!(
            i < self.rows && j < self.cols,
            "({i}, {j}) out of range for {}×{}",
            self.rows,
            self.cols
        );
        self.data[i * self.cols + j] = value;
    }

    /// The transpose (a copy).
    pub fn transpose(&self) -> Self {
        let mut t = Self::zeros(self.cols, self.rows);
        for i in 0..self.rows {
            for j in 0..self.cols {
                t.data[j * self.rows + i] = self.data[i * self.cols + j];
            }
        }
        t
    }

    /// The largest absolute entry (0 for an empty matrix).
    pub fn max_abs(&self) -> T {
        self.data.iter().fold(T::ZERO, |m, x| m.max(x.abs()))
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.data.iter().all(|x| x.is_finite())
    }

    /// A `rows × cols` matrix from f64 values, each rounded to `T` (a copy for f64).
    ///
    /// # Panics
    /// If `values.len() != rows * cols`.
    #[track_caller]
    pub fn from_f64_slice(rows: usize, cols: usize, values: &[f64]) -> Self {
        assert_eq!(
            values.len(),
            rows * cols,
            "from_f64_slice: {} values for {rows} × {cols}",
            values.len()
        );
        let mut m = Self::scratch(rows, cols);
        for (y, &x) in m.data.iter_mut().zip(values) {
            *y = T::from_f64(x);
        }
        m
    }

    /// The matrix in another scalar type, entry by entry through f64 (rounded to nearest when
    /// narrowing, exact when widening).
    pub fn cast<U: Real>(&self) -> Matrix<U> {
        let mut m = Matrix::scratch(self.rows, self.cols);
        for (y, x) in m.data.iter_mut().zip(&self.data) {
            *y = U::from_f64(x.to_f64());
        }
        m
    }

    /// A faer view of this matrix.
    pub fn as_faer(&self) -> MatRef<'_, T> {
        MatRef::from_row_major_slice(&self.data, self.rows, self.cols)
    }

    /// A mutable faer view of this matrix.
    pub fn as_faer_mut(&mut self) -> MatMut<'_, T> {
        MatMut::from_row_major_slice_mut(&mut self.data, self.rows, self.cols)
    }

    /// The matrix product `self · rhs` (through faer).
    ///
    /// # Panics
    /// If `self.cols() != rhs.rows()`.
    #[track_caller]
    pub fn matmul(&self, rhs: &Matrix<T>) -> Matrix<T> {
        assert_eq!(
            self.cols, rhs.rows,
            "matmul: {}×{} · {}×{}",
            self.rows, self.cols, rhs.rows, rhs.cols
        );
        let mut out = Self::zeros(self.rows, rhs.cols);
        gemm(
            &mut out,
            Accum::Replace,
            self,
            Transpose::No,
            rhs,
            Transpose::No,
        );
        out
    }
}

/// Whether an operand of [`gemm`] is used as is or transposed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Transpose {
    /// Use the operand as stored.
    No,
    /// Use the transpose of the operand.
    Yes,
}

/// `dst (=|+=) op(a) · op(b)` through faer, single-threaded.
#[track_caller]
pub(crate) fn gemm<T: Real>(
    dst: &mut Matrix<T>,
    accum: Accum,
    a: &Matrix<T>,
    ta: Transpose,
    b: &Matrix<T>,
    tb: Transpose,
) {
    let av = match ta {
        Transpose::No => a.as_faer(),
        Transpose::Yes => a.as_faer().transpose(),
    };
    let bv = match tb {
        Transpose::No => b.as_faer(),
        Transpose::Yes => b.as_faer().transpose(),
    };
    if av.ncols() == 0 {
        if matches!(accum, Accum::Replace) {
            dst.data.fill(T::ZERO);
        }
        return;
    }
    faer::linalg::matmul::matmul(dst.as_faer_mut(), accum, av, bv, T::ONE, Par::Seq);
    clear_upper_vector_state();
}

/// Issues `vzeroupper` (x86-64 with AVX; a no-op elsewhere).
///
/// faer's AVX-512 kernels can return with the upper halves of the vector registers dirty. On
/// the development machine that made every later libm call (tanh, exp) 35–75× slower — the
/// AVX–SSE transition penalty — until the state was cleared, so every faer call in this crate
/// is followed by this.
#[inline]
pub(crate) fn clear_upper_vector_state() {
    #[cfg(target_arch = "x86_64")]
    if let Some(avx) = pulp::core_arch::x86::Avx::try_new() {
        avx._mm256_zeroupper();
    }
}
