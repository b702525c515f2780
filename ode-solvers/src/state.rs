//! The state abstraction: what a Runge–Kutta method needs from the thing it integrates.
//!
//! An explicit Runge–Kutta step only ever forms linear combinations
//! `y + h·Σ aᵢⱼ·kⱼ` of the state and the stage derivatives, so [`State`] asks for two in-place
//! operations: [`State::copy_from`] and [`State::add_scaled_assign`] (`self ← self + Σ cᵢ·xᵢ`
//! in one go). The solvers keep one buffer per stage and form every combination in place, which
//! is what lets the allocating generic API and the allocation-free slice API share one stepper.
//! A reverse-mode autodiff tape can implement the combination as a single node and `copy_from`
//! as reassigning its node handles. Time `t`, the step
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
///
/// The solvers work in place: they keep one buffer per stage and per intermediate state and
/// form every combination as `out.copy_from(y)` followed by `out.add_scaled_assign(terms)`,
/// so an implementation for a heap-backed type allocates nothing after the buffers exist.
pub trait State: Clone {
    /// `self ← self + Σ cᵢ·xᵢ` (axpy over a list of terms), accumulating left to right per
    /// component: `((selfⱼ + c₁·x₁ⱼ) + c₂·x₂ⱼ) + …`.
    fn add_scaled_assign(&mut self, terms: &[(f64, &Self)]);

    /// `self ← other` (reusing `self`'s storage where the type has any).
    fn copy_from(&mut self, other: &Self);

    /// False if any component is NaN or infinite (used for [`crate::SolveError::NonFinite`]).
    fn is_finite(&self) -> bool;

    /// `self ← base + Σ cᵢ·xᵢ` with the terms from an iterator: the form in which the stepper
    /// assembles its stage combinations. The provided implementation is
    /// [`State::copy_from`] followed by one [`State::add_scaled_assign`] over all terms (collected
    /// on the stack up to 16 terms); slice-backed types override it with one fused pass.
    #[inline]
    fn set_combination<'a>(&mut self, base: &'a Self, terms: impl Iterator<Item = (f64, &'a Self)>)
    where
        Self: 'a,
    {
        self.copy_from(base);
        let mut buf: [(f64, &Self); STACK_TERMS] = [(0.0, base); STACK_TERMS];
        let mut n = 0;
        let mut spill: Vec<(f64, &Self)> = Vec::new();
        for t in terms {
            if n < STACK_TERMS {
                buf[n] = t;
                n += 1;
            } else {
                if spill.is_empty() {
                    spill.extend_from_slice(&buf);
                }
                spill.push(t);
            }
        }
        if !spill.is_empty() {
            self.add_scaled_assign(&spill);
        } else if n > 0 {
            self.add_scaled_assign(&buf[..n]);
        }
    }

    /// `self + Σ cᵢ·xᵢ` as a new value: a clone of `self` followed by
    /// [`State::add_scaled_assign`], so `y.add_scaled(&[])` is `y`.
    #[must_use]
    fn add_scaled(&self, terms: &[(f64, &Self)]) -> Self {
        let mut out = self.clone();
        out.add_scaled_assign(terms);
        out
    }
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

/// `out ← out + Σ cᵢ·xᵢ` on slices, accumulating left to right per component. Lengths 1–8
/// run a fully unrolled copy of the loop (the common small ODE and flow dimensions).
///
/// # Panics
/// If a term's length differs from `out.len()`.
#[track_caller]
#[inline]
pub fn axpy_slice<X: AsRef<[f64]> + ?Sized>(out: &mut [f64], terms: &[(f64, &X)]) {
    match out.len() {
        1 => axpy_fixed::<1, X>(out, terms),
        2 => axpy_fixed::<2, X>(out, terms),
        3 => axpy_fixed::<3, X>(out, terms),
        4 => axpy_fixed::<4, X>(out, terms),
        5 => axpy_fixed::<5, X>(out, terms),
        6 => axpy_fixed::<6, X>(out, terms),
        7 => axpy_fixed::<7, X>(out, terms),
        8 => axpy_fixed::<8, X>(out, terms),
        n => {
            for (c, x) in terms {
                let x = (*x).as_ref();
                assert_eq!(x.len(), n, "state length mismatch");
                for (o, xi) in out.iter_mut().zip(x) {
                    *o += c * xi;
                }
            }
        }
    }
}

#[track_caller]
#[inline]
fn axpy_fixed<const N: usize, X: AsRef<[f64]> + ?Sized>(out: &mut [f64], terms: &[(f64, &X)]) {
    let out: &mut [f64; N] = out.try_into().expect("length matched by the caller");
    let mut acc = *out;
    for (c, x) in terms {
        let x: &[f64; N] = (*x).as_ref().try_into().expect("state length mismatch");
        for i in 0..N {
            acc[i] += c * x[i];
        }
    }
    *out = acc;
}

/// Terms up to which a term list is assembled on the stack.
const STACK_TERMS: usize = 16;

/// `out ← base + Σ cᵢ·xᵢ` on slices in one pass over the terms (unrolled for lengths 1–8),
/// accumulating left to right per component as [`axpy_slice`] does.
///
/// # Panics
/// If `base` or a term differs in length from `out`.
#[track_caller]
#[inline]
pub fn combine_slice<'a, X: AsRef<[f64]> + ?Sized + 'a>(
    out: &mut [f64],
    base: &[f64],
    terms: impl Iterator<Item = (f64, &'a X)>,
) {
    fn fixed<'a, const N: usize, X: AsRef<[f64]> + ?Sized + 'a>(
        out: &mut [f64],
        base: &[f64],
        terms: impl Iterator<Item = (f64, &'a X)>,
    ) {
        let mut acc: [f64; N] = base.try_into().expect("state length mismatch");
        for (c, x) in terms {
            let x: &[f64; N] = x.as_ref().try_into().expect("state length mismatch");
            for i in 0..N {
                acc[i] += c * x[i];
            }
        }
        let out: &mut [f64; N] = out.try_into().expect("length matched by the caller");
        *out = acc;
    }
    assert_eq!(base.len(), out.len(), "state length mismatch");
    match out.len() {
        1 => fixed::<1, X>(out, base, terms),
        2 => fixed::<2, X>(out, base, terms),
        3 => fixed::<3, X>(out, base, terms),
        4 => fixed::<4, X>(out, base, terms),
        5 => fixed::<5, X>(out, base, terms),
        6 => fixed::<6, X>(out, base, terms),
        7 => fixed::<7, X>(out, base, terms),
        8 => fixed::<8, X>(out, base, terms),
        n => {
            out.copy_from_slice(base);
            for (c, x) in terms {
                let x = x.as_ref();
                assert_eq!(x.len(), n, "state length mismatch");
                for (o, xi) in out.iter_mut().zip(x) {
                    *o += c * xi;
                }
            }
        }
    }
}

/// [`axpy_slice`] for any container that views as a slice (`Vec<f64>`, nalgebra, …).
#[cfg(feature = "nalgebra")]
#[track_caller]
#[inline]
fn axpy_as_slice<T>(out: &mut [f64], terms: &[(f64, &T)], view: impl Fn(&T) -> &[f64]) {
    let mut buf: [(f64, &[f64]); STACK_TERMS] = [(0.0, &[]); STACK_TERMS];
    for chunk in terms.chunks(STACK_TERMS) {
        for (b, (c, x)) in buf.iter_mut().zip(chunk) {
            *b = (*c, view(x));
        }
        axpy_slice(out, &buf[..chunk.len()]);
    }
}

impl State for f64 {
    fn add_scaled_assign(&mut self, terms: &[(f64, &Self)]) {
        *self = terms.iter().fold(*self, |acc, (c, x)| acc + c * **x);
    }
    fn copy_from(&mut self, other: &Self) {
        *self = *other;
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
    #[inline]
    fn add_scaled_assign(&mut self, terms: &[(f64, &Self)]) {
        axpy_slice(self, terms);
    }
    /// Resizes `self` to `other`'s length if they differ.
    #[inline]
    fn copy_from(&mut self, other: &Self) {
        if self.len() == other.len() {
            self.copy_from_slice(other);
        } else {
            self.clone_from(other);
        }
    }
    /// One fused pass ([`combine_slice`]); resizes `self` to `base`'s length if they differ.
    #[track_caller]
    #[inline]
    fn set_combination<'a>(&mut self, base: &'a Self, terms: impl Iterator<Item = (f64, &'a Self)>)
    where
        Self: 'a,
    {
        if self.len() != base.len() {
            self.resize(base.len(), 0.0);
        }
        combine_slice(self, base, terms);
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
    #[inline]
    fn add_scaled_assign(&mut self, terms: &[(f64, &Self)]) {
        for (c, x) in terms {
            for (o, xi) in self.iter_mut().zip(x.iter()) {
                *o += c * xi;
            }
        }
    }
    #[inline]
    fn copy_from(&mut self, other: &Self) {
        *self = *other;
    }
    /// One pass in registers, accumulating left to right per component (the same arithmetic
    /// as the provided method, without its term list).
    #[inline]
    fn set_combination<'a>(&mut self, base: &'a Self, terms: impl Iterator<Item = (f64, &'a Self)>)
    where
        Self: 'a,
    {
        let mut acc = *base;
        for (c, x) in terms {
            for (a, xi) in acc.iter_mut().zip(x) {
                *a += c * xi;
            }
        }
        *self = acc;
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
/// `add_scaled_assign` is computed as `self + c₁·x₁ + c₂·x₂ + …` with the type's own
/// operators, so it allocates one temporary per term (no in-place operators are assumed). Finiteness is checked through the type's components, which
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
    fn add_scaled_assign(&mut self, terms: &[(f64, &Self)]) {
        for (c, x) in terms {
            self.0 = self.0.clone() + x.0.clone() * *c;
        }
    }
    fn copy_from(&mut self, other: &Self) {
        self.0.clone_from(&other.0);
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
    use super::{ErrorNorm, State, axpy_as_slice, rms_scaled_norm};
    use nalgebra::{DefaultAllocator, Dim, OMatrix, allocator::Allocator};

    /// nalgebra's owned matrices and vectors (`SVector`, `DVector`, `DMatrix`, …).
    impl<R: Dim, C: Dim> State for OMatrix<f64, R, C>
    where
        DefaultAllocator: Allocator<R, C>,
    {
        /// # Panics
        /// If a term's shape differs from `self`'s.
        #[track_caller]
        fn add_scaled_assign(&mut self, terms: &[(f64, &Self)]) {
            for (_, x) in terms {
                assert_eq!(x.shape(), self.shape(), "state shape mismatch");
            }
            axpy_as_slice(self.as_mut_slice(), terms, |x| x.as_slice());
        }
        /// Reshapes `self` to `other`'s shape if they differ.
        fn copy_from(&mut self, other: &Self) {
            if self.shape() == other.shape() {
                self.as_mut_slice().copy_from_slice(other.as_slice());
            } else {
                self.clone_from(other);
            }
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
        fn add_scaled_assign(&mut self, terms: &[(f64, &Self)]) {
            for (c, x) in terms {
                assert!(
                    x.nrows() == self.nrows() && x.ncols() == self.ncols(),
                    "state shape mismatch"
                );
                for j in 0..self.ncols() {
                    let xs = x.col_as_slice(j);
                    for (o, xi) in self.col_as_slice_mut(j).iter_mut().zip(xs) {
                        *o += c * xi;
                    }
                }
            }
        }
        /// Reshapes `self` to `other`'s shape if they differ.
        fn copy_from(&mut self, other: &Self) {
            if self.nrows() == other.nrows() && self.ncols() == other.ncols() {
                for j in 0..self.ncols() {
                    self.col_as_slice_mut(j)
                        .copy_from_slice(other.col_as_slice(j));
                }
            } else {
                self.clone_from(other);
            }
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
        fn add_scaled_assign(&mut self, terms: &[(f64, &Self)]) {
            for (c, x) in terms {
                assert_eq!(x.shape(), self.shape(), "state shape mismatch");
                Zip::from(&mut *self).and(*x).for_each(|o, xi| *o += c * xi);
            }
        }
        /// Reshapes `self` to `other`'s shape if they differ.
        fn copy_from(&mut self, other: &Self) {
            if self.shape() == other.shape() {
                self.assign(other);
            } else {
                self.clone_from(other);
            }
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
