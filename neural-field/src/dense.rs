//! Dense d × d linear algebra for the small matrices of the method, for any d: the flow's
//! Jacobians, the tape's per-row operations, SDS-EF's solves and the 2 × 2 eigen-analysis of
//! the Jacobian ablation. One LU factorisation with partial pivoting serves solve, inverse,
//! determinant and log-determinant; every matrix is row-major.
//!
//! ```
//! use neural_field::dense::Lu;
//! // [[0, 2], [3, 1]] x = [4, 5]  →  x = (1, 2), det = −6.
//! let lu = Lu::new(&[0.0, 2.0, 3.0, 1.0], 2);
//! let mut x = [4.0, 5.0];
//! lu.solve_in_place(&mut x);
//! assert!((x[0] - 1.0).abs() < 1e-15 && (x[1] - 2.0).abs() < 1e-15);
//! assert!((lu.det() + 6.0).abs() < 1e-15);
//! ```

// Triangular solves read most clearly with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::real::Real;

/// P A = L U with partial pivoting of a d × d matrix (L unit lower triangular, stored below
/// the diagonal of U), in `f64` unless named.
#[derive(Clone, Debug)]
pub struct Lu<T: Real = f64> {
    d: usize,
    lu: Vec<T>,
    /// At step k, row k was exchanged with row `swaps[k]` ≥ k.
    swaps: Vec<usize>,
    /// +1 or −1: the sign of the row permutation.
    sign: T,
    nonsingular: bool,
}

impl Lu {
    /// Factorises the d × d `f64` matrix `a` (`f64`-only, so that literals need no
    /// annotation; [`Lu::with_dim`] and [`Lu::factor`] for another scalar type).
    ///
    /// # Panics
    /// If `a` has fewer than d² entries.
    pub fn new(a: &[f64], d: usize) -> Self {
        let mut lu = Self::with_dim(d);
        lu.factor(a);
        lu
    }
}

impl<T: Real> Lu<T> {
    /// Buffers for factorising d × d matrices with [`Lu::factor`], holding no factors yet
    /// (singular until the first `factor`).
    pub fn with_dim(d: usize) -> Self {
        Self {
            d,
            lu: vec![T::ZERO; d * d],
            swaps: vec![0; d],
            sign: T::ONE,
            nonsingular: false,
        }
    }

    /// Factorises another d × d matrix into the same buffers (no allocation).
    ///
    /// # Panics
    /// If `a` has fewer than d² entries.
    pub fn factor(&mut self, a: &[T]) {
        let d = self.d;
        assert!(
            a.len() >= d * d,
            "Lu::factor: {} entries for d = {d}",
            a.len()
        );
        let lu = &mut self.lu;
        lu.copy_from_slice(&a[..d * d]);
        self.sign = T::ONE;
        self.nonsingular = true;
        for k in 0..d {
            let mut piv = k;
            let mut best = lu[k * d + k].abs();
            for i in k + 1..d {
                let v = lu[i * d + k].abs();
                if v > best {
                    best = v;
                    piv = i;
                }
            }
            self.swaps[k] = piv;
            if best == T::ZERO || !best.is_finite() {
                self.nonsingular = false;
                continue;
            }
            if piv != k {
                for j in 0..d {
                    lu.swap(k * d + j, piv * d + j);
                }
                self.sign = -self.sign;
            }
            let pivot = lu[k * d + k];
            for i in k + 1..d {
                let f = lu[i * d + k] / pivot;
                lu[i * d + k] = f;
                for j in k + 1..d {
                    let u = f * lu[k * d + j];
                    lu[i * d + j] -= u;
                }
            }
        }
    }

    /// The dimension d.
    pub fn dim(&self) -> usize {
        self.d
    }

    /// False when a pivot was zero or not finite: A is singular (or not finite) and the solves
    /// are meaningless.
    pub fn is_nonsingular(&self) -> bool {
        self.nonsingular
    }

    /// det A = sign · Π U_kk (0 when a pivot vanished).
    pub fn det(&self) -> T {
        if !self.nonsingular {
            return T::ZERO;
        }
        let d = self.d;
        (0..d).fold(self.sign, |p, k| p * self.lu[k * d + k])
    }

    /// ln |det A| (−∞ when singular).
    pub fn log_abs_det(&self) -> T {
        if !self.nonsingular {
            return T::from_f64(f64::NEG_INFINITY);
        }
        let d = self.d;
        (0..d).map(|k| self.lu[k * d + k].abs().ln()).sum()
    }

    /// Solves A x = b in place (`b` of length d). Meaningful only when
    /// [`Lu::is_nonsingular`].
    pub fn solve_in_place(&self, b: &mut [T]) {
        let d = self.d;
        for k in 0..d {
            b.swap(k, self.swaps[k]);
        }
        for i in 0..d {
            let s: T = (0..i).map(|j| self.lu[i * d + j] * b[j]).sum();
            b[i] -= s;
        }
        for i in (0..d).rev() {
            let s: T = (i + 1..d).map(|j| self.lu[i * d + j] * b[j]).sum();
            b[i] = (b[i] - s) / self.lu[i * d + i];
        }
    }

    /// Solves A x = b in place when A is nonsingular: det A, or `None` when A is singular or
    /// the solution is not finite.
    pub fn solve_checked(&self, b: &mut [T]) -> Option<T> {
        if !self.nonsingular {
            return None;
        }
        self.solve_in_place(b);
        let det = self.det();
        (det != T::ZERO && det.is_finite() && b[..self.d].iter().all(|v| v.is_finite()))
            .then_some(det)
    }

    /// Solves Aᵀ x = b in place. Meaningful only when [`Lu::is_nonsingular`].
    pub fn solve_transpose_in_place(&self, b: &mut [T]) {
        // Aᵀ = Uᵀ Lᵀ P: solve Uᵀ z = b, then Lᵀ w = z, then x = Pᵀ w.
        let d = self.d;
        for i in 0..d {
            let s: T = (0..i).map(|j| self.lu[j * d + i] * b[j]).sum();
            b[i] = (b[i] - s) / self.lu[i * d + i];
        }
        for i in (0..d).rev() {
            let s: T = (i + 1..d).map(|j| self.lu[j * d + i] * b[j]).sum();
            b[i] -= s;
        }
        for k in (0..d).rev() {
            b.swap(k, self.swaps[k]);
        }
    }

    /// Writes A⁻¹ into `out` (d² entries). Row i of A⁻¹ solves Aᵀ x = eᵢ, so each row is
    /// solved in place. Meaningful only when [`Lu::is_nonsingular`].
    pub fn inverse_into(&self, out: &mut [T]) {
        let d = self.d;
        for (i, row) in out[..d * d].chunks_exact_mut(d).enumerate() {
            row.fill(T::ZERO);
            row[i] = T::ONE;
            self.solve_transpose_in_place(row);
        }
    }
}

/// Solves A x = b in place for a d × d matrix A: its determinant, or `None` when A is singular
/// or the solution is not finite (`b` is then not meaningful).
pub fn solve(a: &[f64], b: &mut [f64], d: usize) -> Option<f64> {
    let lu = Lu::new(a, d);
    lu.solve_checked(b)
}

/// The determinant of a d × d matrix.
pub fn det(a: &[f64], d: usize) -> f64 {
    Lu::new(a, d).det()
}

/// `out ← a · b` for d × d matrices.
pub fn matmul_into(a: &[f64], b: &[f64], d: usize, out: &mut [f64]) {
    for i in 0..d {
        for j in 0..d {
            out[i * d + j] = (0..d).map(|k| a[i * d + k] * b[k * d + j]).sum();
        }
    }
}

/// `out ← aᵀ` for a d × d matrix.
pub fn transpose_into<T: Real>(a: &[T], d: usize, out: &mut [T]) {
    for i in 0..d {
        for j in 0..d {
            out[j * d + i] = a[i * d + j];
        }
    }
}

/// The cofactor matrix C of `a`: C_ij = (−1)^{i+j} det(minor_ij), so that ∂ det A / ∂A = C,
/// also for singular A.
pub fn cofactor_matrix<T: Real>(a: &[T], d: usize, out: &mut [T]) {
    if d == 1 {
        out[0] = T::ONE;
        return;
    }
    let m = d - 1;
    let mut minor = vec![T::ZERO; m * m];
    let mut lu = Lu::with_dim(m);
    for i in 0..d {
        for j in 0..d {
            let mut idx = 0;
            for r in (0..d).filter(|&r| r != i) {
                for c in (0..d).filter(|&c| c != j) {
                    minor[idx] = a[r * d + c];
                    idx += 1;
                }
            }
            lu.factor(&minor);
            let sign = if (i + j) % 2 == 0 { T::ONE } else { -T::ONE };
            out[i * d + j] = sign * lu.det();
        }
    }
}

/// The dimension d of a row of `cols = d²` entries, if it is a perfect square.
pub fn square_dim(cols: usize) -> Option<usize> {
    let d = (cols as f64).sqrt().round() as usize;
    (d > 0 && d * d == cols).then_some(d)
}

/// A complex number as (re, im).
pub type Complex = (f64, f64);

/// Eigenvalues of a 2 × 2 matrix [a b; c d], larger real part first (complex pairs with the
/// positive imaginary part first).
pub fn eigenvalues2(m: &[f64]) -> [Complex; 2] {
    let (a, d) = (m[0], m[3]);
    let tr = a + d;
    let det = a * d - m[1] * m[2];
    let disc = tr * tr / 4.0 - det;
    if disc >= 0.0 {
        let s = disc.sqrt();
        [(tr / 2.0 + s, 0.0), (tr / 2.0 - s, 0.0)]
    } else {
        let s = (-disc).sqrt();
        [(tr / 2.0, s), (tr / 2.0, -s)]
    }
}

/// A unit eigenvector of the 2 × 2 matrix [a b; c d] for its eigenvalue λ.
pub fn eigenvector2(m: &[f64], l: Complex) -> [Complex; 2] {
    // (A − λI) v = 0: v = (b, λ − a) or (λ − d, c), whichever is longer.
    let v1 = [(m[1], 0.0), (l.0 - m[0], l.1)];
    let v2 = [(l.0 - m[3], l.1), (m[2], 0.0)];
    let norm = |v: &[Complex; 2]| {
        (v[0].0.powi(2) + v[0].1.powi(2) + v[1].0.powi(2) + v[1].1.powi(2)).sqrt()
    };
    let (v, n) = if norm(&v1) >= norm(&v2) {
        (v1, norm(&v1))
    } else {
        (v2, norm(&v2))
    };
    if n == 0.0 {
        return [(1.0, 0.0), (0.0, 0.0)];
    }
    [(v[0].0 / n, v[0].1 / n), (v[1].0 / n, v[1].1 / n)]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A well-conditioned test matrix of dimension d that needs pivoting (zero top-left for d > 1).
    fn matrix(d: usize) -> Vec<f64> {
        let mut a: Vec<f64> = (0..d * d)
            .map(|i| ((i * 7 + 3) % 11) as f64 / 11.0 - 0.5)
            .collect();
        for i in 0..d {
            a[i * d + i] += 2.0;
        }
        if d > 1 {
            a[0] = 0.0;
        }
        a
    }

    #[test]
    fn solve_inverse_and_det_agree_for_any_dimension() {
        for d in [1, 2, 3, 7, 8, 12] {
            let a = matrix(d);
            let lu = Lu::new(&a, d);
            assert!(lu.is_nonsingular());
            let x_true: Vec<f64> = (0..d).map(|i| i as f64 - 1.5).collect();
            let mut b = vec![0.0; d];
            for i in 0..d {
                b[i] = (0..d).map(|j| a[i * d + j] * x_true[j]).sum();
            }
            let mut bt = vec![0.0; d];
            for i in 0..d {
                bt[i] = (0..d).map(|j| a[j * d + i] * x_true[j]).sum();
            }
            lu.solve_in_place(&mut b);
            lu.solve_transpose_in_place(&mut bt);
            for i in 0..d {
                assert!((b[i] - x_true[i]).abs() < 1e-12, "d = {d}: {b:?}");
                assert!((bt[i] - x_true[i]).abs() < 1e-12, "d = {d}: {bt:?}");
            }
            let mut inv = vec![0.0; d * d];
            lu.inverse_into(&mut inv);
            let mut id = vec![0.0; d * d];
            matmul_into(&a, &inv, d, &mut id);
            for i in 0..d {
                for j in 0..d {
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((id[i * d + j] - want).abs() < 1e-12, "d = {d}");
                }
            }
            // det A · (A⁻¹)ᵀ is the cofactor matrix, and ln |det| matches det.
            let mut cof = vec![0.0; d * d];
            cofactor_matrix(&a, d, &mut cof);
            for i in 0..d {
                for j in 0..d {
                    let want = lu.det() * inv[j * d + i];
                    assert!((cof[i * d + j] - want).abs() < 1e-10 * (1.0 + want.abs()));
                }
            }
            assert!((lu.log_abs_det() - lu.det().abs().ln()).abs() < 1e-12);
        }
    }

    #[test]
    fn hand_computed_cases() {
        // [[0, 2], [3, 1]]: det −6, inverse [[−1/6, 1/3], [1/2, 0]].
        let lu = Lu::new(&[0.0, 2.0, 3.0, 1.0], 2);
        assert!((lu.det() + 6.0).abs() < 1e-15);
        let mut inv = [0.0; 4];
        lu.inverse_into(&mut inv);
        for (g, w) in inv.iter().zip([-1.0 / 6.0, 1.0 / 3.0, 0.5, 0.0]) {
            assert!((g - w).abs() < 1e-15, "{inv:?}");
        }
        let singular = Lu::new(&[1.0, 2.0, 2.0, 4.0], 2);
        assert!(!singular.is_nonsingular() || singular.det().abs() < 1e-15);
        let zero = Lu::new(&[0.0; 4], 2);
        assert!(!zero.is_nonsingular() && zero.det().to_bits() == 0.0_f64.to_bits());
        assert!(
            zero.log_abs_det() == f64::NEG_INFINITY
                && zero.solve_checked(&mut [1.0, 1.0]).is_none()
        );
        assert_eq!(square_dim(49), Some(7));
        assert_eq!(square_dim(64), Some(8));
        assert_eq!(square_dim(50), None);
        assert_eq!(square_dim(0), None);
        // [[0, −1], [1, 0]] has eigenvalues ±i; [[2, 1], [0, 1]] has 2 and 1.
        assert_eq!(
            eigenvalues2(&[0.0, -1.0, 1.0, 0.0]),
            [(0.0, 1.0), (0.0, -1.0)]
        );
        assert_eq!(
            eigenvalues2(&[2.0, 1.0, 0.0, 1.0]),
            [(2.0, 0.0), (1.0, 0.0)]
        );
        let v = eigenvector2(&[2.0, 1.0, 0.0, 1.0], (2.0, 0.0));
        assert!((v[0].0.abs() - 1.0).abs() < 1e-15 && v[1].0.abs() < 1e-15);
    }
}
