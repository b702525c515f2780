//! Canonical initial-value problems with reference solutions, shared by tests, benches and the
//! CLI.
//!
//! | name | equation | span | reference |
//! |---|---|---|---|
//! | `linear` | `y' = [[−1, 2], [−2, −1]]·y`, `y(0) = (1, 0)` | 0–10 | exact: `e^(−t)·(cos 2t, −sin 2t)` |
//! | `exponential` | `y' = −y`, `y(0) = 1` | 0–2 | exact: `e^(−t)` |
//! | `arenstorf` | restricted three-body orbit, `μ = 0.012277471` | one period | periodic: `y(T) = y(0)` |
//! | `lorenz` | `σ = 10, ρ = 28, β = 8/3`, `y(0) = (1, 1, 1)` | 0–10 | high-accuracy end value |
//! | `vanderpol` | `x'' = μ(1 − x²)x' − x`, `μ = 1`, `(2, 0)` | 0–20 | high-accuracy end value |
//! | `brusselator` | `a = 1, b = 3`, `(1.5, 3)` | 0–20 | high-accuracy end value |
//! | `kepler` | two-body orbit, `e = 0.5`, from periapsis | 0–20 | exact via Kepler's equation; energy `−1/2` |
//!
//! The high-accuracy end values were computed with this crate's `dopri8` at
//! `rtol = atol = 1e-14` and agree with `dopri5` at `1e-13` (the test suite re-derives them).

#![allow(clippy::unreadable_literal, clippy::excessive_precision)]

use std::fmt;

/// Arenstorf's mass ratio `μ` (Hairer, Nørsett & Wanner I, eq. II.0.1).
pub const ARENSTORF_MU: f64 = 0.012277471;
/// Period of the Arenstorf orbit (Hairer's `dr_dopri5.f`, `XEND`).
pub const ARENSTORF_PERIOD: f64 = 17.0652165601579625588917206249;
/// Eccentricity of the Kepler problem.
pub const KEPLER_E: f64 = 0.5;

/// The reference solution of a problem.
#[derive(Clone, Copy)]
pub enum Reference {
    /// Closed-form solution `y(t)`.
    Exact(fn(f64) -> Vec<f64>),
    /// The state at the default end time `t1` only.
    AtEnd(&'static [f64]),
}

impl fmt::Debug for Reference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reference::Exact(_) => f.write_str("Exact(..)"),
            Reference::AtEnd(y) => write!(f, "AtEnd({y:?})"),
        }
    }
}

/// A test problem `y' = f(t, y)`, `y(t0) = y0`, on its default span `[t0, t1]`.
#[derive(Debug, Clone)]
pub struct Problem {
    /// CLI name.
    pub name: &'static str,
    /// Start time.
    pub t0: f64,
    /// Default end time.
    pub t1: f64,
    /// Initial state.
    pub y0: Vec<f64>,
    rhs: fn(f64, &[f64], &mut [f64]),
    /// Reference solution.
    pub reference: Reference,
}

/// An unknown problem name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown problem `{name}`; valid problems: {}", Problem::NAMES.join(", "))]
pub struct UnknownProblem {
    /// The name that was given.
    pub name: String,
}

impl Problem {
    /// All problem names.
    pub const NAMES: [&'static str; 7] = [
        "linear",
        "exponential",
        "arenstorf",
        "lorenz",
        "vanderpol",
        "brusselator",
        "kepler",
    ];

    /// The problem called `name` (see [`Problem::NAMES`]).
    ///
    /// # Errors
    /// [`UnknownProblem`] listing the valid names.
    pub fn by_name(name: &str) -> Result<Self, UnknownProblem> {
        Ok(match name.trim().to_ascii_lowercase().as_str() {
            "linear" => linear(),
            "exponential" => exponential(),
            "arenstorf" => arenstorf(),
            "lorenz" => lorenz(),
            "vanderpol" | "van-der-pol" => vanderpol(),
            "brusselator" => brusselator(),
            "kepler" => kepler(),
            _ => {
                return Err(UnknownProblem {
                    name: name.to_string(),
                });
            }
        })
    }

    /// Every problem.
    pub fn all() -> Vec<Self> {
        Self::NAMES
            .iter()
            .map(|n| Self::by_name(n).expect("listed name"))
            .collect()
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.y0.len()
    }

    /// In-place right-hand side `dy ← f(t, y)`.
    ///
    /// # Panics
    /// If `y` or `dy` is shorter than [`Problem::dim`].
    #[track_caller]
    pub fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        (self.rhs)(t, y, dy);
    }

    /// The in-place right-hand side as a plain function pointer.
    pub fn rhs_fn(&self) -> fn(f64, &[f64], &mut [f64]) {
        self.rhs
    }

    /// Allocating right-hand side for the generic solvers (`Vec<f64>` state).
    pub fn f(&self, t: f64, y: &[f64]) -> Vec<f64> {
        let mut dy = vec![0.0; y.len()];
        (self.rhs)(t, y, &mut dy);
        dy
    }

    /// The exact solution at `t`, if the problem has one.
    pub fn exact(&self, t: f64) -> Option<Vec<f64>> {
        match self.reference {
            Reference::Exact(y) => Some(y(t)),
            Reference::AtEnd(_) => None,
        }
    }

    /// Reference state at the default end time `t1`.
    pub fn reference_end(&self) -> Vec<f64> {
        match self.reference {
            Reference::Exact(y) => y(self.t1),
            Reference::AtEnd(y) => y.to_vec(),
        }
    }
}

/// `y' = [[−1, 2], [−2, −1]]·y` from `(1, 0)` on `[0, 10]`: a decaying rotation.
pub fn linear() -> Problem {
    Problem {
        name: "linear",
        t0: 0.0,
        t1: 10.0,
        y0: vec![1.0, 0.0],
        rhs: |_t, y, dy| {
            dy[0] = -y[0] + 2.0 * y[1];
            dy[1] = -2.0 * y[0] - y[1];
        },
        reference: Reference::Exact(|t| {
            let d = (-t).exp();
            vec![d * (2.0 * t).cos(), -d * (2.0 * t).sin()]
        }),
    }
}

/// `y' = −y` from `1` on `[0, 2]`.
pub fn exponential() -> Problem {
    Problem {
        name: "exponential",
        t0: 0.0,
        t1: 2.0,
        y0: vec![1.0],
        rhs: |_t, y, dy| dy[0] = -y[0],
        reference: Reference::Exact(|t| vec![(-t).exp()]),
    }
}

/// Arenstorf orbit of the restricted three-body problem (Hairer, Nørsett & Wanner I, §II.0),
/// state `(y₁, y₂, y₁', y₂')`, one period from `(0.994, 0, 0, −2.00158510637908252240537862224)`.
pub fn arenstorf() -> Problem {
    Problem {
        name: "arenstorf",
        t0: 0.0,
        t1: ARENSTORF_PERIOD,
        y0: vec![0.994, 0.0, 0.0, -2.00158510637908252240537862224],
        rhs: arenstorf_rhs,
        reference: Reference::AtEnd(&[0.994, 0.0, 0.0, -2.00158510637908252240537862224]),
    }
}

/// The right-hand side of [`arenstorf`] as a function item, so that a caller passing it by
/// name (not through [`Problem::rhs_fn`]'s pointer) lets the compiler inline it.
///
/// # Panics
/// If `y` or `dy` has fewer than 4 entries.
#[inline]
pub fn arenstorf_rhs(_t: f64, y: &[f64], dy: &mut [f64]) {
    let mu = ARENSTORF_MU;
    let mu1 = 1.0 - mu;
    let r1 = (y[0] + mu).powi(2) + y[1] * y[1];
    let r1 = r1 * r1.sqrt();
    let r2 = (y[0] - mu1).powi(2) + y[1] * y[1];
    let r2 = r2 * r2.sqrt();
    dy[0] = y[2];
    dy[1] = y[3];
    dy[2] = y[0] + 2.0 * y[3] - mu1 * (y[0] + mu) / r1 - mu * (y[0] - mu1) / r2;
    dy[3] = y[1] - 2.0 * y[2] - mu1 * y[1] / r1 - mu * y[1] / r2;
}

/// Lorenz system `σ = 10, ρ = 28, β = 8/3` from `(1, 1, 1)` on `[0, 10]`.
pub fn lorenz() -> Problem {
    Problem {
        name: "lorenz",
        t0: 0.0,
        t1: 10.0,
        y0: vec![1.0, 1.0, 1.0],
        rhs: |_t, y, dy| {
            dy[0] = 10.0 * (y[1] - y[0]);
            dy[1] = y[0] * (28.0 - y[2]) - y[1];
            dy[2] = y[0] * y[1] - 8.0 / 3.0 * y[2];
        },
        reference: Reference::AtEnd(&LORENZ_END),
    }
}

/// Van der Pol oscillator `x'' = μ(1 − x²)x' − x`, `μ = 1`, from `(2, 0)` on `[0, 20]`.
pub fn vanderpol() -> Problem {
    Problem {
        name: "vanderpol",
        t0: 0.0,
        t1: 20.0,
        y0: vec![2.0, 0.0],
        rhs: |_t, y, dy| {
            dy[0] = y[1];
            dy[1] = (1.0 - y[0] * y[0]) * y[1] - y[0];
        },
        reference: Reference::AtEnd(&VANDERPOL_END),
    }
}

/// Brusselator `u' = a + u²v − (b + 1)u`, `v' = bu − u²v`, `a = 1, b = 3`, from `(1.5, 3)` on
/// `[0, 20]`.
pub fn brusselator() -> Problem {
    Problem {
        name: "brusselator",
        t0: 0.0,
        t1: 20.0,
        y0: vec![1.5, 3.0],
        rhs: |_t, y, dy| {
            let uuv = y[0] * y[0] * y[1];
            dy[0] = 1.0 + uuv - 4.0 * y[0];
            dy[1] = 3.0 * y[0] - uuv;
        },
        reference: Reference::AtEnd(&BRUSSELATOR_END),
    }
}

/// Kepler two-body orbit (`GM = 1`, semi-major axis 1, period 2π) with eccentricity
/// `e = 0.5`, state `(x, y, x', y')` from periapsis `(1 − e, 0, 0, √((1 + e)/(1 − e)))` on
/// `[0, 20]`. Exact solution through Kepler's equation `E − e·sin E = t`; energy
/// [`kepler_energy`] `= −1/2` and angular momentum `√(1 − e²)` are invariant.
pub fn kepler() -> Problem {
    let e = KEPLER_E;
    Problem {
        name: "kepler",
        t0: 0.0,
        t1: 20.0,
        y0: vec![1.0 - e, 0.0, 0.0, ((1.0 + e) / (1.0 - e)).sqrt()],
        rhs: |_t, y, dy| {
            let r2 = y[0] * y[0] + y[1] * y[1];
            let r3 = r2 * r2.sqrt();
            dy[0] = y[2];
            dy[1] = y[3];
            dy[2] = -y[0] / r3;
            dy[3] = -y[1] / r3;
        },
        reference: Reference::Exact(kepler_exact),
    }
}

/// Exact Kepler orbit of [`kepler`] at time `t` (Newton on `E − e·sin E = t`).
pub fn kepler_exact(t: f64) -> Vec<f64> {
    let e = KEPLER_E;
    let mut ea = t;
    for _ in 0..50 {
        let d = (ea - e * ea.sin() - t) / (1.0 - e * ea.cos());
        ea -= d;
        if d.abs() < 1e-16 {
            break;
        }
    }
    let (s, c) = ea.sin_cos();
    let b = (1.0 - e * e).sqrt();
    let den = 1.0 - e * c;
    vec![c - e, b * s, -s / den, b * c / den]
}

/// Kepler energy `½|v|² − 1/r` (invariant, `−1/2` for [`kepler`]).
pub fn kepler_energy(y: &[f64]) -> f64 {
    0.5 * (y[2] * y[2] + y[3] * y[3]) - 1.0 / (y[0] * y[0] + y[1] * y[1]).sqrt()
}

/// Kepler angular momentum `x·y' − y·x'` (invariant, `√(1 − e²)` for [`kepler`]).
pub fn kepler_angular_momentum(y: &[f64]) -> f64 {
    y[0] * y[3] - y[1] * y[2]
}

/// Lorenz state at `t = 10` (this crate's `dopri8` at `rtol = atol = 1e-14`; `dopri5` at
/// `1e-13` agrees to 2e-11).
const LORENZ_END: [f64; 3] = [-4.902687541134858, -3.74387292180297, 24.690858102791];
/// Van der Pol state at `t = 20` (as [`LORENZ_END`]; agreement 4e-13).
const VANDERPOL_END: [f64; 2] = [2.008149762174949, -0.04250887527317418];
/// Brusselator state at `t = 20` (as [`LORENZ_END`]; agreement 1e-14).
const BRUSSELATOR_END: [f64; 2] = [0.49863707126834544, 4.5967803494520165];
