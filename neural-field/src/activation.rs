//! Activation functions σ with their first and second derivatives.

use serde::{Deserialize, Serialize};

use crate::fma::mul_add;
use crate::real::Real;

/// A scalar activation function σ applied elementwise.
///
/// Each is smooth enough for the reverse-over-forward scheme: the tangent pass uses σ′ and the
/// reverse sweep over it uses σ″ (ELU with α = 1 is C¹ with a jump in σ″ at 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Activation {
    /// σ(z) = tanh z. Lipschitz constant 1.
    Tanh,
    /// σ(z) = ln(1 + eᶻ). Lipschitz constant 1.
    Softplus,
    /// σ(z) = 1 / (1 + e⁻ᶻ). Lipschitz constant 1/4.
    Sigmoid,
    /// σ(z) = z for z > 0, eᶻ − 1 otherwise (α = 1). Lipschitz constant 1.
    Elu,
    /// σ(z) = sin z (SIREN-style). Lipschitz constant 1.
    Sin,
    /// σ(z) = z · sigmoid(z) (SiLU). Lipschitz constant ≈ 1.0998 (bounded by 1.1).
    Swish,
}

/// eˣ by range reduction x = k ln 2 + r, |r| ≤ ln 2 / 2, and a Taylor polynomial in Horner
/// form (fused multiply-adds where the CPU has them), scaled by 2ᵏ through the exponent bits.
/// Branch-free and inlined, unlike a libm call; arguments are clamped to
/// [`Real::EXP_CLAMP`] (no overflow to ∞).
///
/// The constants are `T`'s: in f64 degree 13 (truncation < 2e-16 relative; within 1e-15 of
/// libm, tested), in f32 degree 7 (truncation < 6e-9, under a tenth of an f32 ulp; within 2
/// f32 ulps of f64 libm over [−87, 88], tested). k rounds by adding [`Real::ROUND`].
#[inline]
pub(crate) fn exp_poly<T: Real>(x: T) -> T {
    let (lo, hi) = T::EXP_CLAMP;
    let (ln2_hi, ln2_lo) = T::LN2_HI_LO;
    let x = x.clamp(lo, hi);
    let kr = mul_add(x, T::LOG2_E, T::ROUND);
    let k = kr - T::ROUND;
    let r = mul_add(-k, ln2_lo, mul_add(-k, ln2_hi, x));
    let c = T::EXP_TAYLOR;
    let mut p = c[0];
    for &ci in &c[1..] {
        p = mul_add(p, r, ci);
    }
    p * T::pow2_rounded(kr)
}

/// tanh z = sign(z) · (1 − 2 / (e^{2|z|} + 1)) with [`exp_poly`]: in f64 absolute error
/// within a few 1e-16 of libm's tanh and several times faster here (the single-point path
/// evaluates ~200 per call); in f32 within 2 · `f32::EPSILON` of f64 libm (tested). The
/// error is absolute, not relative: near 0 the subtraction cancels (|z| ≪ 1e-4 gives ±0).
#[inline]
pub(crate) fn tanh_fast<T: Real>(z: T) -> T {
    let two = T::from_f64(2.0);
    let e = exp_poly(two * z.abs());
    (T::ONE - two / (e + T::ONE)).copysign(z)
}

/// π/2 in three parts of 33, 33 and 53 significant bits: n · P1 and n · P2 are exact for
/// |n| < 2²⁰, so the reduction z − n π/2 loses nothing to rounding on any CPU.
const PIO2_1: f64 = 1.570_796_326_734_125_6;
const PIO2_2: f64 = 6.077_100_506_303_966e-11;
const PIO2_3: f64 = 2.022_266_248_795_950_6e-21;
/// Largest |z| reduced by [`sin_cos_fast`] itself (n stays far below 2²⁰); larger arguments
/// go to libm.
const SIN_COS_FAST_MAX: f64 = 1e5;

/// (sin z, cos z) by reduction z = n π/2 + r, |r| ≤ π/4 (Cody–Waite, three parts of π/2) and
/// Taylor polynomials in r² (through r¹⁹ and r¹⁸; truncation below 1e-19) in Horner form,
/// the quadrant chosen from n's low bits. Branch-free for |z| ≤ 1e5, so loops over slices
/// vectorise; absolute error within 1.2e-16 of libm's `sin_cos` (tested), several times faster
/// (SDS-EF's coupling layers evaluate ~7 million per training epoch).
#[inline]
pub(crate) fn sin_cos_fast(z: f64) -> (f64, f64) {
    if z.abs() > SIN_COS_FAST_MAX || !z.is_finite() {
        return z.sin_cos();
    }
    sin_cos_reduced(z)
}

/// [`sin_cos_fast`] without the hand-off to libm: valid for |z| ≤ [`SIN_COS_FAST_MAX`]. The
/// slice loops call it on every entry (so they vectorise) and redo the rare larger ones.
#[inline(always)]
fn sin_cos_reduced(z: f64) -> (f64, f64) {
    let kr = mul_add(z, std::f64::consts::FRAC_2_PI, f64::ROUND);
    let n = kr - f64::ROUND;
    let r = mul_add(-n, PIO2_3, mul_add(-n, PIO2_2, mul_add(-n, PIO2_1, z)));
    let r2 = r * r;
    let mut ps = SIN_TAYLOR[0];
    for c in &SIN_TAYLOR[1..] {
        ps = mul_add(ps, r2, *c);
    }
    let sin_r = mul_add(ps * r2, r, r);
    let mut pc = COS_TAYLOR[0];
    for c in &COS_TAYLOR[1..] {
        pc = mul_add(pc, r2, *c);
    }
    let cos_r = mul_add(pc, r2, 1.0);
    // n mod 4 from the low mantissa bits of `kr` (two's complement for negative n).
    let q = kr.to_bits() & 3;
    let (s, c) = if q & 1 == 0 {
        (sin_r, cos_r)
    } else {
        (cos_r, -sin_r)
    };
    if q & 2 == 0 { (s, c) } else { (-s, -c) }
}

/// The entries of `z` that [`sin_cos_reduced`] cannot take (|z| > 1e5 or not finite), with
/// their indices, or `None` (the usual case: one vectorised pass to check).
fn any_large(z: &[f64]) -> Option<Vec<(usize, f64)>> {
    let large = |v: f64| v.is_nan() || v.abs() > SIN_COS_FAST_MAX;
    if !z.iter().fold(false, |acc, v| acc | large(*v)) {
        return None;
    }
    Some(
        z.iter()
            .enumerate()
            .filter(|(_, v)| large(**v))
            .map(|(e, v)| (e, *v))
            .collect(),
    )
}

/// Writes libm's (sin, cos) of each saved large entry through `set(index, (sin, cos))`.
fn redo_large(orig: &[(usize, f64)], mut set: impl FnMut(usize, (f64, f64))) {
    for &(e, v) in orig {
        set(e, v.sin_cos());
    }
}

/// Taylor coefficients −1/19!, 1/17!, …, −1/3! of (sin r − r)/r³ in r², highest first.
const SIN_TAYLOR: [f64; 9] = [
    -1.0 / 121_645_100_408_832_000.0,
    1.0 / 355_687_428_096_000.0,
    -1.0 / 1_307_674_368_000.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 39_916_800.0,
    1.0 / 362_880.0,
    -1.0 / 5_040.0,
    1.0 / 120.0,
    -1.0 / 6.0,
];

/// Taylor coefficients −1/18!, 1/16!, …, −1/2! of (cos r − 1)/r² in r², highest first.
const COS_TAYLOR: [f64; 9] = [
    -1.0 / 6_402_373_705_728_000.0,
    1.0 / 20_922_789_888_000.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 479_001_600.0,
    -1.0 / 3_628_800.0,
    1.0 / 40_320.0,
    -1.0 / 720.0,
    1.0 / 24.0,
    -0.5,
];

#[inline]
pub(crate) fn sigmoid(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

#[inline]
pub(crate) fn softplus(z: f64) -> f64 {
    z.max(0.0) + (-z.abs()).exp().ln_1p()
}

impl Activation {
    /// Every activation, in declaration order.
    pub const ALL: [Activation; 6] = [
        Self::Tanh,
        Self::Softplus,
        Self::Sigmoid,
        Self::Elu,
        Self::Sin,
        Self::Swish,
    ];

    /// The lower-case name (`tanh`, `softplus`, `sigmoid`, `elu`, `sin`, `swish`), as
    /// [`FromStr`](std::str::FromStr) reads it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Tanh => "tanh",
            Self::Softplus => "softplus",
            Self::Sigmoid => "sigmoid",
            Self::Elu => "elu",
            Self::Sin => "sin",
            Self::Swish => "swish",
        }
    }

    /// σ(z).
    #[inline]
    pub fn value(self, z: f64) -> f64 {
        match self {
            Self::Tanh => tanh_fast(z),
            Self::Softplus => softplus(z),
            Self::Sigmoid => sigmoid(z),
            Self::Elu => {
                if z > 0.0 {
                    z
                } else {
                    z.exp_m1()
                }
            }
            Self::Sin => sin_cos_fast(z).0,
            Self::Swish => z * sigmoid(z),
        }
    }

    /// (σ(z), σ′(z)).
    #[inline]
    pub fn value_d1(self, z: f64) -> (f64, f64) {
        match self {
            Self::Tanh => {
                let y = tanh_fast(z);
                (y, 1.0 - y * y)
            }
            Self::Softplus => (softplus(z), sigmoid(z)),
            Self::Sigmoid => {
                let s = sigmoid(z);
                (s, s * (1.0 - s))
            }
            Self::Elu => {
                if z > 0.0 {
                    (z, 1.0)
                } else {
                    let e = z.exp();
                    (z.exp_m1(), e)
                }
            }
            Self::Sin => sin_cos_fast(z),
            Self::Swish => {
                let s = sigmoid(z);
                (z * s, s + z * s * (1.0 - s))
            }
        }
    }

    /// σ′(z).
    #[inline]
    pub fn d1(self, z: f64) -> f64 {
        self.value_d1(z).1
    }

    /// (σ′(z), σ″(z)).
    #[inline]
    pub fn d1_d2(self, z: f64) -> (f64, f64) {
        match self {
            Self::Tanh => {
                let y = tanh_fast(z);
                let d1 = 1.0 - y * y;
                (d1, -2.0 * y * d1)
            }
            Self::Softplus => {
                let s = sigmoid(z);
                (s, s * (1.0 - s))
            }
            Self::Sigmoid => {
                let s = sigmoid(z);
                let d1 = s * (1.0 - s);
                (d1, d1 * (1.0 - 2.0 * s))
            }
            Self::Elu => {
                if z > 0.0 {
                    (1.0, 0.0)
                } else {
                    let e = z.exp();
                    (e, e)
                }
            }
            Self::Sin => {
                let (s, c) = sin_cos_fast(z);
                (c, -s)
            }
            Self::Swish => {
                let s = sigmoid(z);
                let ds = s * (1.0 - s);
                (s + z * ds, ds * (2.0 + z * (1.0 - 2.0 * s)))
            }
        }
    }

    /// (σ(z), σ′(z), σ″(z)).
    #[inline]
    pub fn value_d1_d2(self, z: f64) -> (f64, f64, f64) {
        match self {
            Self::Tanh => {
                let y = tanh_fast(z);
                let d1 = 1.0 - y * y;
                (y, d1, -2.0 * y * d1)
            }
            Self::Sin => {
                let (s, c) = sin_cos_fast(z);
                (s, c, -s)
            }
            _ => {
                let (d1, d2) = self.d1_d2(z);
                (self.value(z), d1, d2)
            }
        }
    }

    /// σ(z) in `T`: tanh by `T`'s own kernel, the others evaluated in f64 and rounded to `T`
    /// (the same bits as [`Activation::value`] for f64).
    #[inline]
    pub fn value_in<T: Real>(self, z: T) -> T {
        match self {
            Self::Tanh => tanh_fast(z),
            _ => T::from_f64(self.value(z.to_f64())),
        }
    }

    /// σ′(z) in `T` (see [`Activation::value_in`]).
    #[inline]
    pub fn d1_in<T: Real>(self, z: T) -> T {
        match self {
            Self::Tanh => {
                let y = tanh_fast(z);
                T::ONE - y * y
            }
            _ => T::from_f64(self.d1(z.to_f64())),
        }
    }

    /// σ″(z) in `T` (see [`Activation::value_in`]).
    #[inline]
    pub fn d2_in<T: Real>(self, z: T) -> T {
        match self {
            Self::Tanh => {
                let y = tanh_fast(z);
                let d1 = T::ONE - y * y;
                -T::from_f64(2.0) * y * d1
            }
            _ => T::from_f64(self.d1_d2(z.to_f64()).1),
        }
    }

    /// σ over a slice, in place: `z[e] ← σ(z[e])`. Tanh runs `T`'s kernel in one loop that
    /// the compiler vectorises (its exp is branch-free and inlined; f32 fills twice the lanes);
    /// the other activations run their f64 kernels (for f32 entry by entry through f64,
    /// rounded back).
    pub fn apply<T: Real>(self, z: &mut [T]) {
        if self == Self::Tanh {
            z.iter_mut().for_each(|v| *v = tanh_fast(*v));
            return;
        }
        if let Some(z) = T::as_f64_slice_mut(z) {
            self.apply_f64(z);
            return;
        }
        z.iter_mut().for_each(|v| *v = self.value_in(*v));
    }

    fn apply_f64(self, z: &mut [f64]) {
        match self {
            Self::Sin => {
                let big = any_large(z);
                z.iter_mut().for_each(|v| *v = sin_cos_reduced(*v).0);
                if let Some(orig) = big {
                    redo_large(&orig, |e, (s, _)| z[e] = s);
                }
            }
            _ => z.iter_mut().for_each(|v| *v = self.value(*v)),
        }
    }

    /// σ and σ′ over a slice, in place: `zy[e] ← σ(zy[e])`, `d1[e] ← σ′(zy[e])` (kernels as
    /// in [`Activation::apply`]).
    ///
    /// # Panics
    /// If the lengths differ.
    pub fn apply_d1<T: Real>(self, zy: &mut [T], d1: &mut [T]) {
        assert_eq!(zy.len(), d1.len(), "apply_d1: lengths differ");
        if self == Self::Tanh {
            for (v, di) in zy.iter_mut().zip(d1.iter_mut()) {
                let t = tanh_fast(*v);
                (*v, *di) = (t, T::ONE - t * t);
            }
            return;
        }
        if let (Some(zy), Some(d1)) = (T::as_f64_slice_mut(zy), T::as_f64_slice_mut(d1)) {
            self.apply_d1_f64(zy, d1);
            return;
        }
        for (v, di) in zy.iter_mut().zip(d1.iter_mut()) {
            let (y, d) = self.value_d1(v.to_f64());
            (*v, *di) = (T::from_f64(y), T::from_f64(d));
        }
    }

    fn apply_d1_f64(self, zy: &mut [f64], d1: &mut [f64]) {
        match self {
            Self::Sin => {
                let big = any_large(zy);
                for (v, di) in zy.iter_mut().zip(d1.iter_mut()) {
                    (*v, *di) = sin_cos_reduced(*v);
                }
                if let Some(orig) = big {
                    redo_large(&orig, |e, (s, c)| (zy[e], d1[e]) = (s, c));
                }
            }
            _ => {
                for (v, di) in zy.iter_mut().zip(d1.iter_mut()) {
                    (*v, *di) = self.value_d1(*v);
                }
            }
        }
    }

    /// σ, σ′ and σ″ over a slice, in place (kernels as in [`Activation::apply`]).
    ///
    /// # Panics
    /// If the lengths differ.
    pub fn apply_d1_d2<T: Real>(self, zy: &mut [T], d1: &mut [T], d2: &mut [T]) {
        assert!(
            d1.len() == zy.len() && d2.len() == zy.len(),
            "apply_d1_d2: lengths differ"
        );
        if self == Self::Tanh {
            let two = T::from_f64(2.0);
            for ((v, d1i), d2i) in zy.iter_mut().zip(d1.iter_mut()).zip(d2.iter_mut()) {
                let t = tanh_fast(*v);
                let d = T::ONE - t * t;
                (*v, *d1i, *d2i) = (t, d, -two * t * d);
            }
            return;
        }
        if let (Some(zy), Some(d1), Some(d2)) = (
            T::as_f64_slice_mut(zy),
            T::as_f64_slice_mut(d1),
            T::as_f64_slice_mut(d2),
        ) {
            self.apply_d1_d2_f64(zy, d1, d2);
            return;
        }
        for ((v, d1i), d2i) in zy.iter_mut().zip(d1.iter_mut()).zip(d2.iter_mut()) {
            let (y, a, b) = self.value_d1_d2(v.to_f64());
            (*v, *d1i, *d2i) = (T::from_f64(y), T::from_f64(a), T::from_f64(b));
        }
    }

    fn apply_d1_d2_f64(self, zy: &mut [f64], d1: &mut [f64], d2: &mut [f64]) {
        match self {
            Self::Sin => {
                let big = any_large(zy);
                for ((v, d1i), d2i) in zy.iter_mut().zip(d1.iter_mut()).zip(d2.iter_mut()) {
                    let (s, c) = sin_cos_reduced(*v);
                    (*v, *d1i, *d2i) = (s, c, -s);
                }
                if let Some(orig) = big {
                    redo_large(&orig, |e, (s, c)| (zy[e], d1[e], d2[e]) = (s, c, -s));
                }
            }
            _ => {
                for ((v, d1i), d2i) in zy.iter_mut().zip(d1.iter_mut()).zip(d2.iter_mut()) {
                    (*v, *d1i, *d2i) = self.value_d1_d2(*v);
                }
            }
        }
    }

    /// A global Lipschitz constant of σ (an upper bound on |σ′|).
    pub fn lipschitz(self) -> f64 {
        match self {
            Self::Tanh | Self::Softplus | Self::Elu | Self::Sin => 1.0,
            Self::Sigmoid => 0.25,
            Self::Swish => 1.1,
        }
    }
}

impl std::fmt::Display for Activation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// An activation name that [`Activation`]'s `FromStr` does not know.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown activation `{0}`; valid: tanh, softplus, sigmoid, elu, sin, swish (or silu)")]
pub struct UnknownActivation(pub String);

impl std::str::FromStr for Activation {
    type Err = UnknownActivation;

    /// A name of [`Activation::name`], case-insensitive; `silu` is accepted for `swish`.
    ///
    /// ```
    /// use neural_field::Activation;
    /// assert_eq!("Tanh".parse::<Activation>().unwrap(), Activation::Tanh);
    /// assert_eq!("silu".parse::<Activation>().unwrap(), Activation::Swish);
    /// assert!("relu".parse::<Activation>().is_err());
    /// ```
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let lower = s.to_ascii_lowercase();
        if lower == "silu" {
            return Ok(Self::Swish);
        }
        Self::ALL
            .into_iter()
            .find(|a| a.name() == lower)
            .ok_or_else(|| UnknownActivation(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_exp_and_tanh_match_libm() {
        let mut worst_exp = 0.0_f64;
        let mut worst_tanh = 0.0_f64;
        for i in -40_000..=40_000 {
            let x = f64::from(i) * 1e-3;
            worst_exp = worst_exp.max((exp_poly(x) - x.exp()).abs() / x.exp());
            worst_tanh = worst_tanh.max((tanh_fast(x) - x.tanh()).abs());
        }
        assert!(worst_exp < 1e-15, "exp relative error {worst_exp:e}");
        assert!(worst_tanh < 1e-15, "tanh absolute error {worst_tanh:e}");
        assert!(
            tanh_fast(1e4_f64).to_bits() == 1.0_f64.to_bits()
                && tanh_fast(-1e4_f64).to_bits() == (-1.0_f64).to_bits()
        );
        assert!(tanh_fast(0.0_f64).abs() < 1e-300 && exp_poly(-1e4_f64) < 1e-300);
        let z: Vec<f64> = (-2000..2000).map(|i| f64::from(i) * 3.7e-3).collect();
        let (mut y, mut d1, mut d2) = (z.clone(), vec![0.0; z.len()], vec![0.0; z.len()]);
        Activation::Tanh.apply_d1_d2(&mut y, &mut d1, &mut d2);
        for (e, &zi) in z.iter().enumerate() {
            let (ys, d1s, d2s) = Activation::Tanh.value_d1_d2(zi);
            assert_eq!(
                [y[e], d1[e], d2[e]].map(f64::to_bits),
                [ys, d1s, d2s].map(f64::to_bits)
            );
        }
    }

    #[test]
    fn f32_polynomial_exp_and_tanh_match_f64_libm() {
        // exp over its whole unclamped range, in f32 ulps of the exact (f64) value.
        let mut worst_exp_ulps = 0.0_f64;
        for i in -870_000..=880_000 {
            let x = i as f32 * 1e-4;
            let exact = f64::from(x).exp();
            let ulp = f64::from(f32::EPSILON) * exact; // an ulp is at most this
            worst_exp_ulps = worst_exp_ulps.max((f64::from(exp_poly(x)) - exact).abs() / ulp);
        }
        assert!(worst_exp_ulps <= 2.0, "f32 exp error {worst_exp_ulps} ulps");
        // tanh absolute error, in units of f32::EPSILON (an ulp of 1, tanh's largest values).
        let mut worst_tanh = 0.0_f64;
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-4;
            let err = (f64::from(tanh_fast(x)) - f64::from(x).tanh()).abs();
            worst_tanh = worst_tanh.max(err / f64::from(f32::EPSILON));
        }
        assert!(
            worst_tanh <= 2.0,
            "f32 tanh error {worst_tanh} × f32::EPSILON"
        );
        assert_eq!(
            [tanh_fast(1e4_f32), tanh_fast(-1e4_f32)].map(f32::to_bits),
            [1.0_f32, -1.0].map(f32::to_bits)
        );
        assert!(tanh_fast(f32::NAN).is_nan() && exp_poly(-1e4_f32) < 1e-37);
        // The error is absolute, not relative: 1 − 2/(e + 1) cancels near 0, so tiny
        // arguments give (signed) zeros, within an ulp of 1 of the true value.
        assert_eq!(tanh_fast(1e-9_f32).to_bits(), 0.0_f32.to_bits());
        assert!((f64::from(tanh_fast(1e-3_f32)) - 1e-3_f64.tanh()).abs() < 2e-8);
        // The slice kernels in f32 agree with the scalar ones bit for bit, and the other
        // activations are their f64 values rounded to f32.
        let z: Vec<f32> = (-2000..2000).map(|i| i as f32 * 3.7e-3).collect();
        for act in Activation::ALL {
            let (mut y, mut d1, mut d2) = (z.clone(), vec![0.0; z.len()], vec![0.0; z.len()]);
            act.apply_d1_d2(&mut y, &mut d1, &mut d2);
            for (e, &zi) in z.iter().enumerate() {
                let want = [act.value_in(zi), act.d1_in(zi), act.d2_in(zi)];
                assert_eq!(
                    [y[e], d1[e], d2[e]].map(f32::to_bits),
                    want.map(f32::to_bits)
                );
                if act != Activation::Tanh {
                    assert_eq!(
                        want[0].to_bits(),
                        (act.value(f64::from(zi)) as f32).to_bits()
                    );
                }
            }
        }
    }

    #[test]
    fn polynomial_sin_cos_matches_libm() {
        let mut worst = 0.0_f64;
        // Every quadrant, both signs, around multiples of π/2, and up to the libm hand-off.
        let mut zs: Vec<f64> = (-200_000..=200_000)
            .map(|i| f64::from(i) * 1.3e-4)
            .collect();
        zs.extend((-2000..=2000).map(|i| f64::from(i) * std::f64::consts::FRAC_PI_2));
        zs.extend((0..2000).map(|i| 1e5 * f64::from(i) / 2000.0 + 0.123));
        zs.extend([1e5, -1e5, 1e5 + 1.0, 3e7, -2.5e12, 0.0, -0.0, 1e-300]);
        for &z in &zs {
            let (s, c) = sin_cos_fast(z);
            let (sl, cl) = z.sin_cos();
            worst = worst.max((s - sl).abs()).max((c - cl).abs());
        }
        assert!(worst < 1e-15, "sin/cos absolute error {worst:e}");
        assert!(sin_cos_fast(f64::NAN).0.is_nan() && sin_cos_fast(f64::INFINITY).1.is_nan());
        // The slice paths (vectorised, large entries redone) equal the scalar one bit for bit.
        let z: Vec<f64> = zs.iter().step_by(97).copied().chain([f64::NAN]).collect();
        let (mut y, mut d1, mut d2) = (z.clone(), vec![0.0; z.len()], vec![0.0; z.len()]);
        Activation::Sin.apply_d1_d2(&mut y, &mut d1, &mut d2);
        let (mut y1, mut e1) = (z.clone(), vec![0.0; z.len()]);
        Activation::Sin.apply_d1(&mut y1, &mut e1);
        let mut y0 = z.clone();
        Activation::Sin.apply(&mut y0);
        for (e, &zi) in z.iter().enumerate() {
            let (s, c, m) = Activation::Sin.value_d1_d2(zi);
            let want = [s, c, m, s, c, s].map(f64::to_bits);
            assert_eq!(
                [y[e], d1[e], d2[e], y1[e], e1[e], y0[e]].map(f64::to_bits),
                want,
                "z = {zi}"
            );
        }
    }
}
