//! Activation functions σ with their first and second derivatives.

use serde::{Deserialize, Serialize};

use crate::fma::mul_add;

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

// Range reduction of [`exp_poly`]: x = k ln 2 + r with ln 2 split in a high
// and a low part, and k rounded by adding 1.5 · 2⁵².
const LOG2_E: f64 = std::f64::consts::LOG2_E;
const LN2_HI: f64 = 0.693_147_180_369_123_8;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
const ROUND: f64 = 6_755_399_441_055_744.0;

/// eˣ by range reduction x = k ln 2 + r, |r| ≤ ln 2 / 2, and a degree-13 Taylor polynomial
/// (truncation < 2e-16 relative) in Horner form (fused multiply-adds where the CPU has them), scaled by 2ᵏ through
/// the exponent bits. Branch-free and inlined, unlike a libm call; arguments are clamped to
/// [−708, 709] (no overflow to ∞).
#[inline]
pub(crate) fn exp_poly(x: f64) -> f64 {
    let x = x.clamp(-708.0, 709.0);
    let kr = mul_add(x, LOG2_E, ROUND);
    let k = kr - ROUND;
    let r = mul_add(-k, LN2_LO, mul_add(-k, LN2_HI, x));
    let mut p: f64 = 1.0 / 6_227_020_800.0; // 1/13!
    for c in EXP_TAYLOR {
        p = mul_add(p, r, c);
    }
    p * pow2_rounded(kr)
}

/// 2ᵏ for k + 1.5 · 2⁵² given as `kr` (its low mantissa bits hold k): the exponent field is
/// k + 1023. The same value as an f64 → i64 conversion of k, without one, so loops over
/// slices vectorise.
#[inline]
fn pow2_rounded(kr: f64) -> f64 {
    f64::from_bits(kr.to_bits().wrapping_add(1023) << 52)
}

/// tanh z = sign(z) · (1 − 2 / (e^{2|z|} + 1)) with [`exp_poly`]: absolute error within a few
/// 1e-16 of libm's tanh and several times faster here (the single-point path evaluates ~200 per
/// call).
#[inline]
pub(crate) fn tanh_fast(z: f64) -> f64 {
    let e = exp_poly(2.0 * z.abs());
    (1.0 - 2.0 / (e + 1.0)).copysign(z)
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
    let kr = mul_add(z, std::f64::consts::FRAC_2_PI, ROUND);
    let n = kr - ROUND;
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

/// Taylor coefficients 1/12!, …, 1/0! of eʳ after the leading 1/13!.
const EXP_TAYLOR: [f64; 13] = [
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

    /// σ over a slice, in place: `z[e] ← σ(z[e])` (vectorised for tanh, as
    /// [`Activation::apply_d1`]).
    pub fn apply(self, z: &mut [f64]) {
        match self {
            Self::Tanh => z.iter_mut().for_each(|v| *v = tanh_fast(*v)),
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

    /// σ and σ′ over a slice, in place: `zy[e] ← σ(zy[e])`, `d1[e] ← σ′(zy[e])`. One loop per
    /// activation, so the compiler vectorises tanh's (its exp is branch-free and inlined).
    ///
    /// # Panics
    /// If the lengths differ.
    pub fn apply_d1(self, zy: &mut [f64], d1: &mut [f64]) {
        assert_eq!(zy.len(), d1.len(), "apply_d1: lengths differ");
        match self {
            Self::Tanh => {
                for (v, di) in zy.iter_mut().zip(d1.iter_mut()) {
                    let t = tanh_fast(*v);
                    (*v, *di) = (t, 1.0 - t * t);
                }
            }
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

    /// σ, σ′ and σ″ over a slice, in place (see [`Activation::apply_d1`]).
    ///
    /// # Panics
    /// If the lengths differ.
    pub fn apply_d1_d2(self, zy: &mut [f64], d1: &mut [f64], d2: &mut [f64]) {
        assert!(
            d1.len() == zy.len() && d2.len() == zy.len(),
            "apply_d1_d2: lengths differ"
        );
        match self {
            Self::Tanh => {
                for ((v, d1i), d2i) in zy.iter_mut().zip(d1.iter_mut()).zip(d2.iter_mut()) {
                    let t = tanh_fast(*v);
                    let d = 1.0 - t * t;
                    (*v, *d1i, *d2i) = (t, d, -2.0 * t * d);
                }
            }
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
            tanh_fast(1e4).to_bits() == 1.0_f64.to_bits()
                && tanh_fast(-1e4).to_bits() == (-1.0_f64).to_bits()
        );
        assert!(tanh_fast(0.0).abs() < 1e-300 && exp_poly(-1e4) < 1e-300);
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
