//! One fused multiply-add helper for the hand-written kernels.

use crate::real::Real;

/// `a · b + c`: one fused multiply-add (a single rounding) when the build targets a CPU with
/// FMA (the workspace builds for the host CPU), else a multiply and an add (see
/// [`Real::mul_add_fast`]). `f64::mul_add` alone would fall back to a slow software routine on
/// targets without the instruction.
#[inline(always)]
pub(crate) fn mul_add<T: Real>(a: T, b: T, c: T) -> T {
    a.mul_add_fast(b, c)
}
