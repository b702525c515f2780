//! A dense, row-major `f64` matrix: the value type of every tape node.

use faer::{Accum, MatMut, MatRef, Par};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::collections::HashMap;

/// Buffers at least this long (32 KiB) are recycled through a per-thread pool.
const POOL_MIN_LEN: usize = 1 << 12;
/// The pool keeps at most this many bytes per thread: enough for every buffer of one training
/// step's tapes at 700 points (≈ 430 MiB on one thread), so a steady training loop reuses them
/// all. (1 GiB raised the peak at 7 000 points from 0.73 to 1.0 GB; 512 MiB: 0.77 GB.)
const POOL_MAX_BYTES: usize = 512 << 20;

/// Per-thread free lists of large buffers, by capacity. A training loop builds a fresh tape
/// every step; without recycling, the allocator returned those megabytes to the OS and every
/// step page-faulted all of them back in (measured ~13 000 page faults per forward + backward
/// at width 64, batch 1000). Each step asks for the same sizes as the last, so a request takes
/// a buffer of exactly its length when there is one (a first fit within 2× left ~50 requests
/// per step unserved), else the smallest one up to twice its length.
#[derive(Default)]
struct BufferPool {
    free: HashMap<usize, Vec<Vec<f64>>>,
    bytes: usize,
}

thread_local! {
    static POOL: RefCell<BufferPool> = RefCell::new(BufferPool::default());
}

/// A buffer of `len` whose contents are unspecified: a recycled one when large (holding the
/// values of its last use), else fresh zeros. Callers overwrite every entry.
fn pooled_buffer(len: usize) -> Vec<f64> {
    if len >= POOL_MIN_LEN {
        let reused = POOL
            .try_with(|p| {
                let mut p = p.borrow_mut();
                let cap = if p.free.get(&len).is_some_and(|v| !v.is_empty()) {
                    len
                } else {
                    // No exact match: the smallest pooled capacity up to 2 × len.
                    p.free
                        .iter()
                        .filter(|(c, v)| **c > len && **c <= 2 * len && !v.is_empty())
                        .map(|(c, _)| *c)
                        .min()?
                };
                let b = p.free.get_mut(&cap)?.pop()?;
                p.bytes -= b.capacity() * 8;
                Some(b)
            })
            .ok()
            .flatten();
        if let Some(mut b) = reused {
            // Within capacity: shrinking keeps the old values, growing fills with zeros.
            b.resize(len, 0.0);
            return b;
        }
    }
    vec![0.0; len]
}

/// A zeroed buffer of `len`, recycled when large.
fn zeroed_buffer(len: usize) -> Vec<f64> {
    let mut b = pooled_buffer(len);
    if len >= POOL_MIN_LEN {
        b.fill(0.0);
    }
    b
}

fn recycle(buf: Vec<f64>) {
    let bytes = buf.capacity() * 8;
    if buf.capacity() >= POOL_MIN_LEN {
        let _ = POOL.try_with(|p| {
            let mut p = p.borrow_mut();
            if p.bytes + bytes <= POOL_MAX_BYTES {
                p.bytes += bytes;
                p.free.entry(buf.capacity()).or_default().push(buf);
            }
        });
    }
}

/// A dense row-major matrix of `f64` (`rows × cols`, element `(i, j)` at `data[i * cols + j]`).
///
/// A batch of `B` points in ℝⁿ is a `B × n` matrix; a batch of `B` small `d × d` matrices is a
/// `B × (d·d)` matrix whose row `b` holds matrix `b` in row-major order.
///
/// Large buffers (≥ 32 KiB) are recycled through a per-thread pool of at most 512 MiB, so
/// building a tape per training step does not page-fault its memory back in every step.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MatrixFields")]
pub struct Matrix {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

/// The serialised fields of a [`Matrix`], checked before they become one.
#[derive(Deserialize)]
struct MatrixFields {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl TryFrom<MatrixFields> for Matrix {
    type Error = String;

    /// Rejects data whose length is not `rows × cols` (it would index out of bounds later).
    fn try_from(m: MatrixFields) -> Result<Self, String> {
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

impl Clone for Matrix {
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

impl Drop for Matrix {
    fn drop(&mut self) {
        recycle(std::mem::take(&mut self.data));
    }
}

impl Matrix {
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
    pub fn filled(rows: usize, cols: usize, value: f64) -> Self {
        let mut m = Self::scratch(rows, cols);
        m.data.fill(value);
        m
    }

    /// Wraps a row-major buffer without copying.
    ///
    /// # Panics
    /// If `data.len() != rows * cols`.
    #[track_caller]
    pub fn from_vec(rows: usize, cols: usize, data: Vec<f64>) -> Self {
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
    pub fn from_slice(rows: usize, cols: usize, data: &[f64]) -> Self {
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
    pub fn from_rows(rows: &[&[f64]]) -> Self {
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
            m.data[i * n + i] = 1.0;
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
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// The row-major entries, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.data
    }

    /// Consumes the matrix and returns its row-major buffer.
    pub fn into_vec(mut self) -> Vec<f64> {
        std::mem::take(&mut self.data)
    }

    /// Row `i` as a slice.
    ///
    /// # Panics
    /// If `i >= rows`.
    #[track_caller]
    pub fn row(&self, i: usize) -> &[f64] {
        assert!(i < self.rows, "row {i} out of range for {} rows", self.rows);
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// Row `i` as a mutable slice.
    ///
    /// # Panics
    /// If `i >= rows`.
    #[track_caller]
    pub fn row_mut(&mut self, i: usize) -> &mut [f64] {
        assert!(i < self.rows, "row {i} out of range for {} rows", self.rows);
        &mut self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// Entry `(i, j)`.
    ///
    /// # Panics
    /// If out of range.
    #[track_caller]
    pub fn get(&self, i: usize, j: usize) -> f64 {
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
    pub fn set(&mut self, i: usize, j: usize, value: f64) {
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
    pub fn max_abs(&self) -> f64 {
        self.data.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.data.iter().all(|x| x.is_finite())
    }

    /// A faer view of this matrix.
    pub fn as_faer(&self) -> MatRef<'_, f64> {
        MatRef::from_row_major_slice(&self.data, self.rows, self.cols)
    }

    /// A mutable faer view of this matrix.
    pub fn as_faer_mut(&mut self) -> MatMut<'_, f64> {
        MatMut::from_row_major_slice_mut(&mut self.data, self.rows, self.cols)
    }

    /// The matrix product `self · rhs` (through faer).
    ///
    /// # Panics
    /// If `self.cols() != rhs.rows()`.
    #[track_caller]
    pub fn matmul(&self, rhs: &Matrix) -> Matrix {
        assert_eq!(
            self.cols, rhs.rows,
            "matmul: {}×{} · {}×{}",
            self.rows, self.cols, rhs.rows, rhs.cols
        );
        let mut out = Matrix::zeros(self.rows, rhs.cols);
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
pub(crate) fn gemm(
    dst: &mut Matrix,
    accum: Accum,
    a: &Matrix,
    ta: Transpose,
    b: &Matrix,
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
            dst.data.fill(0.0);
        }
        return;
    }
    faer::linalg::matmul::matmul(dst.as_faer_mut(), accum, av, bv, 1.0, Par::Seq);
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
