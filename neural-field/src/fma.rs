//! One fused multiply-add helper for the hand-written kernels.

/// `a · b + c`: one fused multiply-add (a single rounding) when the build targets a CPU with
/// FMA (the workspace builds for the host CPU), else a multiply and an add. `f64::mul_add`
/// alone would fall back to a slow software routine on targets without the instruction.
#[inline(always)]
pub(crate) fn mul_add(a: f64, b: f64, c: f64) -> f64 {
    if cfg!(target_feature = "fma") {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}
