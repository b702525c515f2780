//! The state abstraction: what a Runge–Kutta method needs from the thing it integrates.
//!
//! An explicit Runge–Kutta step only ever forms linear combinations
//! `y + h·Σ aᵢⱼ·kⱼ` of the state and the stage derivatives, so [`State`] asks for exactly one
//! operation, [`State::add_scaled`], that forms `self + Σ cᵢ·xᵢ` in one go. A reverse-mode
//! autodiff tape can implement it as a single node per stage combination. Time `t`, the step
//! `h` and every accept/reject decision stay plain `f64`; only the state is generic.
//!
//! Adaptive stepping additionally needs an `f64` size of the local error estimate:
//! [`ErrorNorm::scaled_error_norm`] (Hairer's mixed RMS norm).
//!
//! Implemented here for `f64`, `Vec<f64>`, `[f64; N]`, nalgebra's owned matrices (feature
//! `nalgebra`), faer's `Mat<f64>` (feature `faer`), ndarray's `Array<f64, D>` (feature `ndarray`), and any `T: Clone + Add + Mul<f64>` through
//! the [`VectorSpace`] wrapper (ndarray arrays, user types). There is deliberately no blanket
//! impl, so a downstream crate can implement [`State`] for its own newtype (e.g. a tape variable).

use std::ops::{Add, Mul};

/// A state that explicit Runge–Kutta methods can integrate.
pub trait State: Clone {
    /// `self + Σ cᵢ·xᵢ` in one operation (Runge–Kutta stage and step combinations).
    ///
    /// Implementations should accumulate left to right starting from `self`, so that
    /// `y.add_scaled(&[])` is `y` and `y.add_scaled(&[(-1.0, &y), ..])` starts from an exact zero.
    fn add_scaled(&self, terms: &[(f64, &Self)]) -> Self;

    /// False if any component is NaN or infinite (used for [`crate::SolveError::NonFinite`]).
    fn is_finite(&self) -> bool;
}

/// Extra bound for adaptive stepping: the mixed-tolerance RMS norm of an error estimate,
///
/// ```text
/// ‖err‖ = sqrt( (1/n) Σᵢ ( errᵢ / (atol + rtol·max(|y0ᵢ|, |y1ᵢ|)) )² )
/// ```
///
/// A step is accepted when this is ≤ 1 (Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.4).
pub trait ErrorNorm: State {
    /// RMS of `errᵢ / (atol + rtol·max(|y0ᵢ|, |y1ᵢ|))`.
    fn scaled_error_norm(err: &Self, y0: &Self, y1: &Self, rtol: f64, atol: f64) -> f64;
}

/// The norm of [`ErrorNorm`] over three equally long component iterators.
///
/// Returns 0 for an empty state.
pub fn rms_scaled_norm<'a>(
    err: impl IntoIterator<Item = &'a f64>,
    y0: impl IntoIterator<Item = &'a f64>,
    y1: impl IntoIterator<Item = &'a f64>,
    rtol: f64,
    atol: f64,
) -> f64 {
    let mut sum = 0.0;
    let mut n = 0usize;
    for ((e, a), b) in err.into_iter().zip(y0).zip(y1) {
        let sk = atol + rtol * a.abs().max(b.abs());
        let r = e / sk;
        sum += r * r;
        n += 1;
    }
    if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
}

/// `out ← base + Σ cᵢ·xᵢ` on slices, accumulating left to right.
///
/// # Panics
/// If the slices differ in length.
#[track_caller]
pub(crate) fn combine_into(out: &mut [f64], base: &[f64], terms: &[(f64, &[f64])]) {
    assert_eq!(out.len(), base.len(), "state length mismatch");
    out.copy_from_slice(base);
    for (c, x) in terms {
        assert_eq!(x.len(), out.len(), "state length mismatch");
        for (o, xi) in out.iter_mut().zip(x.iter()) {
            *o += c * xi;
        }
    }
}

impl State for f64 {
    fn add_scaled(&self, terms: &[(f64, &Self)]) -> Self {
        terms.iter().fold(*self, |acc, (c, x)| acc + c * **x)
    }
    fn is_finite(&self) -> bool {
        f64::is_finite(*self)
    }
}

impl ErrorNorm for f64 {
    fn scaled_error_norm(err: &Self, y0: &Self, y1: &Self, rtol: f64, atol: f64) -> f64 {
        (err / (atol + rtol * y0.abs().max(y1.abs()))).abs()
    }
}

impl State for Vec<f64> {
    /// # Panics
    /// If a term's length differs from `self.len()`.
    #[track_caller]
    fn add_scaled(&self, terms: &[(f64, &Self)]) -> Self {
        let mut out = self.clone();
        for (c, x) in terms {
            assert_eq!(x.len(), out.len(), "state length mismatch");
            for (o, xi) in out.iter_mut().zip(x.iter()) {
                *o += c * xi;
            }
        }
        out
    }
    fn is_finite(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}

impl ErrorNorm for Vec<f64> {
    fn scaled_error_norm(err: &Self, y0: &Self, y1: &Self, rtol: f64, atol: f64) -> f64 {
        rms_scaled_norm(err, y0, y1, rtol, atol)
    }
}

impl<const N: usize> State for [f64; N] {
    fn add_scaled(&self, terms: &[(f64, &Self)]) -> Self {
        let mut out = *self;
        for (c, x) in terms {
            for (o, xi) in out.iter_mut().zip(x.iter()) {
                *o += c * xi;
            }
        }
        out
    }
    fn is_finite(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}

impl<const N: usize> ErrorNorm for [f64; N] {
    fn scaled_error_norm(err: &Self, y0: &Self, y1: &Self, rtol: f64, atol: f64) -> f64 {
        rms_scaled_norm(err, y0, y1, rtol, atol)
    }
}

/// Wrapper that makes any vector-space type a [`State`]: `T: Clone + Add<Output = T> +
/// Mul<f64, Output = T>` (ndarray's `Array`, nalgebra types, your own).
///
/// `add_scaled` is computed as `self + c₁·x₁ + c₂·x₂ + …` with the type's own operators, so it
/// allocates one temporary per term. Finiteness is checked through the type's components, which
/// requires `&T: IntoIterator<Item = &f64>`; the same bound gives [`ErrorNorm`].
///
/// ```
/// use ode_solvers::{Method, VectorSpace, solve_fixed, FixedSteps};
/// use nalgebra::Vector2;
/// // y' = -y in a nalgebra vector wrapped as a generic vector space.
/// let sol = solve_fixed(&Method::Rk4.tableau(), |_t, y: &VectorSpace<Vector2<f64>>| {
///     VectorSpace(-y.0)
/// }, 0.0, 1.0, VectorSpace(Vector2::new(1.0, 2.0)), FixedSteps::Count(50), false).unwrap();
/// assert!((sol.y.0[0] - (-1.0f64).exp()).abs() < 1e-8);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VectorSpace<T>(pub T);

impl<T> State for VectorSpace<T>
where
    T: Clone + Add<Output = T> + Mul<f64, Output = T>,
    for<'a> &'a T: IntoIterator<Item = &'a f64>,
{
    fn add_scaled(&self, terms: &[(f64, &Self)]) -> Self {
        let mut acc = self.0.clone();
        for (c, x) in terms {
            acc = acc + x.0.clone() * *c;
        }
        VectorSpace(acc)
    }
    fn is_finite(&self) -> bool {
        (&self.0).into_iter().all(|v| v.is_finite())
    }
}

impl<T> ErrorNorm for VectorSpace<T>
where
    T: Clone + Add<Output = T> + Mul<f64, Output = T>,
    for<'a> &'a T: IntoIterator<Item = &'a f64>,
{
    fn scaled_error_norm(err: &Self, y0: &Self, y1: &Self, rtol: f64, atol: f64) -> f64 {
        rms_scaled_norm(&err.0, &y0.0, &y1.0, rtol, atol)
    }
}

#[cfg(feature = "nalgebra")]
mod nalgebra_impl {
    use super::{ErrorNorm, State, rms_scaled_norm};
    use nalgebra::{DefaultAllocator, Dim, OMatrix, allocator::Allocator};

    /// nalgebra's owned matrices and vectors (`SVector`, `DVector`, `DMatrix`, …).
    impl<R: Dim, C: Dim> State for OMatrix<f64, R, C>
    where
        DefaultAllocator: Allocator<R, C>,
    {
        /// # Panics
        /// If a term's shape differs from `self`'s.
        #[track_caller]
        fn add_scaled(&self, terms: &[(f64, &Self)]) -> Self {
            let mut out = self.clone();
            for (c, x) in terms {
                assert_eq!(x.shape(), out.shape(), "state shape mismatch");
                for (o, xi) in out.iter_mut().zip(x.iter()) {
                    *o += c * xi;
                }
            }
            out
        }
        fn is_finite(&self) -> bool {
            self.iter().all(|v| v.is_finite())
        }
    }

    impl<R: Dim, C: Dim> ErrorNorm for OMatrix<f64, R, C>
    where
        DefaultAllocator: Allocator<R, C>,
    {
        fn scaled_error_norm(err: &Self, y0: &Self, y1: &Self, rtol: f64, atol: f64) -> f64 {
            rms_scaled_norm(err.iter(), y0.iter(), y1.iter(), rtol, atol)
        }
    }
}

#[cfg(feature = "faer")]
mod faer_impl {
    use super::{ErrorNorm, State, rms_scaled_norm};
    use faer::Mat;

    /// faer's owned dense matrix (column-major).
    impl State for Mat<f64> {
        /// # Panics
        /// If a term's shape differs from `self`'s.
        #[track_caller]
        fn add_scaled(&self, terms: &[(f64, &Self)]) -> Self {
            let mut out = self.clone();
            for (c, x) in terms {
                assert!(
                    x.nrows() == out.nrows() && x.ncols() == out.ncols(),
                    "state shape mismatch"
                );
                for j in 0..out.ncols() {
                    let xs = x.col_as_slice(j);
                    for (o, xi) in out.col_as_slice_mut(j).iter_mut().zip(xs) {
                        *o += c * xi;
                    }
                }
            }
            out
        }
        fn is_finite(&self) -> bool {
            (0..self.ncols()).all(|j| self.col_as_slice(j).iter().all(|v| v.is_finite()))
        }
    }

    impl ErrorNorm for Mat<f64> {
        fn scaled_error_norm(err: &Self, y0: &Self, y1: &Self, rtol: f64, atol: f64) -> f64 {
            fn entries(m: &Mat<f64>) -> impl Iterator<Item = &f64> {
                (0..m.ncols()).flat_map(move |j| m.col_as_slice(j).iter())
            }
            rms_scaled_norm(entries(err), entries(y0), entries(y1), rtol, atol)
        }
    }
}

#[cfg(feature = "ndarray")]
mod ndarray_impl {
    use super::{ErrorNorm, State, rms_scaled_norm};
    use ndarray::{Array, Dimension, Zip};

    /// ndarray's owned arrays of any dimension (`Array1<f64>`, `Array2<f64>`, …).
    impl<D: Dimension> State for Array<f64, D> {
        /// # Panics
        /// If a term's shape differs from `self`'s.
        #[track_caller]
        fn add_scaled(&self, terms: &[(f64, &Self)]) -> Self {
            let mut out = self.clone();
            for (c, x) in terms {
                assert_eq!(x.shape(), out.shape(), "state shape mismatch");
                Zip::from(&mut out).and(*x).for_each(|o, xi| *o += c * xi);
            }
            out
        }
        fn is_finite(&self) -> bool {
            self.iter().all(|v| v.is_finite())
        }
    }

    impl<D: Dimension> ErrorNorm for Array<f64, D> {
        fn scaled_error_norm(err: &Self, y0: &Self, y1: &Self, rtol: f64, atol: f64) -> f64 {
            rms_scaled_norm(err.iter(), y0.iter(), y1.iter(), rtol, atol)
        }
    }
}
