//! The scalar types of matrices and tapes: [`Real`], implemented for `f64` (the default
//! everywhere) and `f32` (half the memory traffic and twice the SIMD lanes).

use crate::pool::Pooled;
use std::fmt::{Debug, Display};
use std::iter::Sum;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A floating-point scalar of a [`Matrix`](crate::Matrix) and a [`Tape`](crate::Tape): the
/// arithmetic, the few functions the tape's ops call, and the constants of the polynomial
/// `exp` behind the fast tanh. Implemented for `f32` and `f64` only (the trait is sealed).
///
/// The methods are the inherent ones of the type (the same bits); [`Real::hw_mul_add`] is the
/// fused multiply-add the kernels use only when the CPU has one (see [`Real::mul_add_fast`]).
pub trait Real:
    Pooled
    + Copy
    + Default
    + PartialEq
    + PartialOrd
    + Debug
    + Display
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Sum<Self>
    + for<'a> Sum<&'a Self>
    + serde::Serialize
    + serde::de::DeserializeOwned
    + faer::traits::ComplexField
    + faer::traits::Conjugate<Canonical = Self>
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// Size of the type in bytes.
    const BYTES: usize;
    /// Machine epsilon.
    const EPSILON: Self;
    /// The range [lo, hi] the polynomial `exp` clamps its argument to: e^lo and e^hi are
    /// normal and finite, and so is every scaling 2ᵏ on the way.
    const EXP_CLAMP: (Self, Self);
    /// log₂ e.
    const LOG2_E: Self;
    /// ln 2 in a high part (few significant bits, so k · high is exact) and the rest.
    const LN2_HI_LO: (Self, Self);
    /// 1.5 · 2^(mantissa bits): adding it rounds to an integer held in the low mantissa bits.
    const ROUND: Self;
    /// Taylor coefficients 1/n!, …, 1/1!, 1/0! of eʳ on |r| ≤ ln 2 / 2, highest first: degree
    /// 13 for f64 (truncation < 2e-16 relative), 7 for f32 (truncation < 6e-9, a tenth of an
    /// f32 ulp).
    const EXP_TAYLOR: &'static [Self];

    /// The nearest value to `x` (exact for `f64`).
    fn from_f64(x: f64) -> Self;
    /// The value as an `f64` (exact).
    fn to_f64(self) -> f64;
    /// `a · b + c` rounded once (the hardware instruction, or a slow software one without it).
    fn hw_mul_add(self, b: Self, c: Self) -> Self;
    /// |x|.
    fn abs(self) -> Self;
    /// |self| with the sign of `sign`.
    fn copysign(self, sign: Self) -> Self;
    /// The larger of the two (the other when one is NaN).
    fn max(self, other: Self) -> Self;
    /// `self` restricted to [lo, hi] (NaN stays NaN).
    fn clamp(self, lo: Self, hi: Self) -> Self;
    /// √x.
    fn sqrt(self) -> Self;
    /// eˣ (libm).
    fn exp(self) -> Self;
    /// ln x.
    fn ln(self) -> Self;
    /// xᵖ.
    fn powf(self, p: Self) -> Self;
    /// sin x.
    fn sin(self) -> Self;
    /// cos x.
    fn cos(self) -> Self;
    /// True unless NaN or ±∞.
    fn is_finite(self) -> bool;
    /// 2ᵏ for `kr` = k + [`Real::ROUND`] (k in the low mantissa bits, |k| within the exponent
    /// range): built in the exponent field, without a float → integer conversion, so loops
    /// over slices vectorise.
    fn pow2_rounded(kr: Self) -> Self;
    /// The slice as `&mut [f64]` when `Self` is `f64` (`None` for `f32`): lets kernels that
    /// exist in f64 only run unchanged on the f64 instantiation.
    fn as_f64_slice_mut(s: &mut [Self]) -> Option<&mut [f64]>;

    /// `a · b + c`: one fused multiply-add (a single rounding) when the build targets a CPU
    /// with FMA (the workspace builds for the host CPU), else a multiply and an add (the
    /// software fallback of [`Real::hw_mul_add`] would be slow).
    #[inline(always)]
    fn mul_add_fast(self, b: Self, c: Self) -> Self {
        if cfg!(target_feature = "fma") {
            self.hw_mul_add(b, c)
        } else {
            self * b + c
        }
    }
}

/// Implements the inherent-method forwarding shared by f32 and f64.
macro_rules! forward_inherent {
    ($t:ty) => {
        #[inline(always)]
        fn hw_mul_add(self, b: Self, c: Self) -> Self {
            <$t>::mul_add(self, b, c)
        }
        #[inline(always)]
        fn abs(self) -> Self {
            <$t>::abs(self)
        }
        #[inline(always)]
        fn copysign(self, sign: Self) -> Self {
            <$t>::copysign(self, sign)
        }
        #[inline(always)]
        fn max(self, other: Self) -> Self {
            <$t>::max(self, other)
        }
        #[inline(always)]
        fn clamp(self, lo: Self, hi: Self) -> Self {
            <$t>::clamp(self, lo, hi)
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            <$t>::sqrt(self)
        }
        #[inline(always)]
        fn exp(self) -> Self {
            <$t>::exp(self)
        }
        #[inline(always)]
        fn ln(self) -> Self {
            <$t>::ln(self)
        }
        #[inline(always)]
        fn powf(self, p: Self) -> Self {
            <$t>::powf(self, p)
        }
        #[inline(always)]
        fn sin(self) -> Self {
            <$t>::sin(self)
        }
        #[inline(always)]
        fn cos(self) -> Self {
            <$t>::cos(self)
        }
        #[inline(always)]
        fn is_finite(self) -> bool {
            <$t>::is_finite(self)
        }
    };
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const BYTES: usize = 8;
    const EPSILON: Self = f64::EPSILON;
    const EXP_CLAMP: (Self, Self) = (-708.0, 709.0);
    const LOG2_E: Self = std::f64::consts::LOG2_E;
    const LN2_HI_LO: (Self, Self) = (0.693_147_180_369_123_8, 1.908_214_929_270_587_7e-10);
    const ROUND: Self = 6_755_399_441_055_744.0;
    const EXP_TAYLOR: &'static [Self] = &[
        1.0 / 6_227_020_800.0,
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];

    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    forward_inherent!(f64);
    #[inline(always)]
    fn pow2_rounded(kr: Self) -> Self {
        f64::from_bits(kr.to_bits().wrapping_add(1023) << 52)
    }
    #[inline(always)]
    fn as_f64_slice_mut(s: &mut [Self]) -> Option<&mut [f64]> {
        Some(s)
    }
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const BYTES: usize = 4;
    const EPSILON: Self = f32::EPSILON;
    // k = round(x log₂ e) stays in [−126, 127]: 2ᵏ is a normal f32.
    const EXP_CLAMP: (Self, Self) = (-87.0, 88.0);
    const LOG2_E: Self = std::f32::consts::LOG2_E;
    // 0.693359375 = 355 / 512 has 9 significant bits (k · high is exact for |k| < 2¹⁵).
    const LN2_HI_LO: (Self, Self) = (355.0 / 512.0, -2.121_944_4e-4);
    const ROUND: Self = 12_582_912.0;
    const EXP_TAYLOR: &'static [Self] = &[
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];

    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    forward_inherent!(f32);
    #[inline(always)]
    fn pow2_rounded(kr: Self) -> Self {
        f32::from_bits(kr.to_bits().wrapping_add(127) << 23)
    }
    #[inline(always)]
    fn as_f64_slice_mut(_: &mut [Self]) -> Option<&mut [f64]> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_ln2_sums_to_ln2_and_round_constants_round() {
        let (hi, lo) = <f32 as Real>::LN2_HI_LO;
        assert!((f64::from(hi) + f64::from(lo) - std::f64::consts::LN_2).abs() < 1e-11);
        let (hi, lo) = <f64 as Real>::LN2_HI_LO;
        assert!((hi + lo - std::f64::consts::LN_2).abs() < 1e-17);
        for k in [-126.0_f32, -3.0, 0.0, 5.0, 127.0] {
            let kr = k + <f32 as Real>::ROUND;
            assert_eq!(
                f32::pow2_rounded(kr).to_bits(),
                2.0_f32.powi(k as i32).to_bits()
            );
        }
        for k in [-1022.0_f64, -7.0, 0.0, 9.0, 1023.0] {
            let kr = k + <f64 as Real>::ROUND;
            assert_eq!(
                f64::pow2_rounded(kr).to_bits(),
                2.0_f64.powi(k as i32).to_bits()
            );
        }
    }
}
