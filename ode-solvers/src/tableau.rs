//! Butcher tableaus as data, one named constructor per method, and the [`Method`] names.
//!
//! An `s`-stage explicit Runge–Kutta method advances `y(t) → y(t + h)` by
//!
//! ```text
//! kᵢ = f(t + cᵢ·h, y + h·Σⱼ<ᵢ aᵢⱼ·kⱼ),   i = 1..s
//! y₁ = y + h·Σᵢ bᵢ·kᵢ                      (order p)
//! err = h·Σᵢ eᵢ·kᵢ,  eᵢ = bᵢ − b̂ᵢ           (embedded pair: b̂ has order p̂ < p)
//! ```

#![allow(clippy::excessive_precision, clippy::unreadable_literal)]

use std::fmt;
use std::str::FromStr;

/// How a method interpolates inside an accepted step (dense output).
#[derive(Debug, Clone, PartialEq)]
pub enum Interpolant {
    /// Cubic Hermite through `y₀, f(t₀, y₀), y₁, f(t₁, y₁)` (third order; every method).
    CubicHermite,
    /// Dormand–Prince 5(4)'s fourth-order continuous extension (Shampine 1986, as in Hairer's
    /// `dopri5.f` `CONTD5`), with `rcont5 = h·Σ dᵢ·kᵢ`:
    /// `y(θ) = y₀ + θ(r₂ + (1−θ)(r₃ + θ(r₄ + (1−θ)·r₅)))`,
    /// `r₂ = y₁ − y₀`, `r₃ = h·k₁ − r₂`, `r₄ = r₂ − h·k₇ − r₃`.
    Dopri5 {
        /// The seven `dᵢ` weights (`d₂ = 0`).
        d: [f64; 7],
    },
}

/// A Butcher tableau plus what the solvers need to know about it.
///
/// Built by [`Tableau::new`] (which validates the coefficients) and optionally
/// [`Tableau::with_embedded`] / [`Tableau::with_error_weights`] and
/// [`Tableau::with_interpolant`]; the fields are read through accessors. Whether the method is
/// FSAL and whether it is adaptive are derived from the coefficients, never stated by hand.
#[derive(Debug, Clone, PartialEq)]
pub struct Tableau {
    name: &'static str,
    a: Vec<Vec<f64>>,
    b: Vec<f64>,
    c: Vec<f64>,
    b_err: Option<Vec<f64>>,
    order: u32,
    err_order: Option<u32>,
    /// Cached [`Tableau::derive_fsal`] of the coefficients.
    fsal: bool,
    interpolant: Interpolant,
}

/// Tolerance of the consistency checks of [`Tableau::new`] (row sums, weight sums).
pub const TABLEAU_TOLERANCE: f64 = 1e-14;

/// What is wrong with a tableau's coefficients ([`Tableau::new`] and the `with_*` builders).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TableauError {
    /// A coefficient array has the wrong length (`what` names it: `"c"`, `"A row 2"`, …).
    #[error("tableau `{name}`: {what} has {found} entries, expected {expected}")]
    Shape {
        /// Method name.
        name: &'static str,
        /// The array that is the wrong size.
        what: String,
        /// Its expected length.
        expected: usize,
        /// Its actual length.
        found: usize,
    },
    /// A coefficient is NaN or infinite.
    #[error("tableau `{name}`: {what} is not finite")]
    NonFinite {
        /// Method name.
        name: &'static str,
        /// The coefficient (`"A[2][1]"`, `"b[0]"`, …).
        what: String,
    },
    /// `Σⱼ aᵢⱼ ≠ cᵢ` (the stage would not be consistent).
    #[error("tableau `{name}`: row {row} of A sums to {sum}, but c[{row}] = {c}")]
    RowSum {
        /// Method name.
        name: &'static str,
        /// Stage index.
        row: usize,
        /// The row sum.
        sum: f64,
        /// The node.
        c: f64,
    },
    /// `Σ bᵢ ≠ 1`.
    #[error("tableau `{name}`: the weights b sum to {sum}, not 1")]
    WeightSum {
        /// Method name.
        name: &'static str,
        /// The sum.
        sum: f64,
    },
    /// `Σ b̂ᵢ ≠ 1` for the embedded solution.
    #[error("tableau `{name}`: the embedded weights b̂ sum to {sum}, not 1")]
    EmbeddedWeightSum {
        /// Method name.
        name: &'static str,
        /// The sum.
        sum: f64,
    },
    /// A method order of zero.
    #[error("tableau `{name}`: {what} must be ≥ 1")]
    ZeroOrder {
        /// Method name.
        name: &'static str,
        /// `"order"` or `"embedded order"`.
        what: &'static str,
    },
    /// Dormand–Prince dense output on a tableau it does not belong to.
    #[error(
        "tableau `{name}`: the Dormand–Prince interpolant needs a 7-stage FSAL method, got {stages} stages{}",
        if *fsal { "" } else { " (not FSAL)" }
    )]
    Interpolant {
        /// Method name.
        name: &'static str,
        /// Stage count.
        stages: usize,
        /// Whether the tableau is FSAL.
        fsal: bool,
    },
}

fn check_finite(name: &'static str, what: &str, v: &[f64]) -> Result<(), TableauError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(TableauError::NonFinite {
            name,
            what: format!("{what}[{i}]"),
        }),
        None => Ok(()),
    }
}

fn check_len(
    name: &'static str,
    what: &str,
    v: &[f64],
    expected: usize,
) -> Result<(), TableauError> {
    if v.len() == expected {
        Ok(())
    } else {
        Err(TableauError::Shape {
            name,
            what: what.to_string(),
            expected,
            found: v.len(),
        })
    }
}

impl Tableau {
    /// A fixed-step method from its coefficients: `a[i]` holds the `i` entries `aᵢ₀..aᵢ,ᵢ₋₁`
    /// (strictly lower triangular), `b` and `c` one entry per stage, `order` the order `p`.
    /// Dense output is cubic Hermite.
    ///
    /// ```
    /// use ode_solvers::{Tableau, TableauError};
    /// let heun = Tableau::new("heun", vec![vec![], vec![1.0]], vec![0.5, 0.5], vec![0.0, 1.0], 2);
    /// assert!(heun.is_ok());
    /// let bad = Tableau::new("bad", vec![vec![], vec![0.5]], vec![0.5, 0.5], vec![0.0, 1.0], 2);
    /// assert!(matches!(bad, Err(TableauError::RowSum { row: 1, .. })));
    /// ```
    ///
    /// # Errors
    /// [`TableauError`] naming the first inconsistency: array lengths, non-finite entries,
    /// `Σⱼ aᵢⱼ ≠ cᵢ` or `Σ bᵢ ≠ 1` (beyond [`TABLEAU_TOLERANCE`]), or `order = 0`.
    pub fn new(
        name: &'static str,
        a: Vec<Vec<f64>>,
        b: Vec<f64>,
        c: Vec<f64>,
        order: u32,
    ) -> Result<Self, TableauError> {
        let s = b.len();
        if s == 0 {
            return Err(TableauError::Shape {
                name,
                what: "b".into(),
                expected: 1,
                found: 0,
            });
        }
        if a.len() != s {
            return Err(TableauError::Shape {
                name,
                what: "A (rows)".into(),
                expected: s,
                found: a.len(),
            });
        }
        check_len(name, "c", &c, s)?;
        check_finite(name, "b", &b)?;
        check_finite(name, "c", &c)?;
        for (i, row) in a.iter().enumerate() {
            check_len(name, &format!("A row {i}"), row, i)?;
            check_finite(name, &format!("A[{i}]"), row)?;
            let sum: f64 = row.iter().sum();
            if (sum - c[i]).abs() > TABLEAU_TOLERANCE {
                return Err(TableauError::RowSum {
                    name,
                    row: i,
                    sum,
                    c: c[i],
                });
            }
        }
        let sum: f64 = b.iter().sum();
        if (sum - 1.0).abs() > TABLEAU_TOLERANCE {
            return Err(TableauError::WeightSum { name, sum });
        }
        if order == 0 {
            return Err(TableauError::ZeroOrder {
                name,
                what: "order",
            });
        }
        let fsal = Self::derive_fsal(&a, &b, &c);
        Ok(Self {
            name,
            a,
            b,
            c,
            b_err: None,
            order,
            err_order: None,
            fsal,
            interpolant: Interpolant::CubicHermite,
        })
    }

    /// Makes this an embedded pair with the embedded weights `b̂` of order `err_order`
    /// (error weights `eᵢ = bᵢ − b̂ᵢ`).
    ///
    /// # Errors
    /// [`TableauError`] if `b̂` has the wrong length, a non-finite entry, `Σ b̂ᵢ ≠ 1`, or
    /// `err_order = 0`.
    pub fn with_embedded(self, b_hat: &[f64], err_order: u32) -> Result<Self, TableauError> {
        check_len(self.name, "b̂", b_hat, self.stages())?;
        check_finite(self.name, "b̂", b_hat)?;
        let e: Vec<f64> = self.b.iter().zip(b_hat).map(|(b, bh)| b - bh).collect();
        self.with_error_weights(e, err_order)
    }

    /// Makes this an embedded pair from its error weights `eᵢ = bᵢ − b̂ᵢ` directly (as
    /// published for Dormand–Prince 5(4)), with embedded order `err_order`.
    ///
    /// # Errors
    /// [`TableauError`] if `e` has the wrong length, a non-finite entry, the implied
    /// `b̂ = b − e` does not sum to 1, or `err_order = 0`.
    pub fn with_error_weights(mut self, e: Vec<f64>, err_order: u32) -> Result<Self, TableauError> {
        let name = self.name;
        check_len(name, "e", &e, self.stages())?;
        check_finite(name, "e", &e)?;
        let sum: f64 = self.b.iter().zip(&e).map(|(b, e)| b - e).sum();
        if (sum - 1.0).abs() > TABLEAU_TOLERANCE {
            return Err(TableauError::EmbeddedWeightSum { name, sum });
        }
        if err_order == 0 {
            return Err(TableauError::ZeroOrder {
                name,
                what: "embedded order",
            });
        }
        self.b_err = Some(e);
        self.err_order = Some(err_order);
        Ok(self)
    }

    /// Replaces the dense-output formula.
    ///
    /// # Errors
    /// [`TableauError::Interpolant`] for [`Interpolant::Dopri5`] on a tableau that is not a
    /// 7-stage FSAL method.
    pub fn with_interpolant(mut self, interpolant: Interpolant) -> Result<Self, TableauError> {
        if matches!(interpolant, Interpolant::Dopri5 { .. }) && !(self.stages() == 7 && self.fsal) {
            return Err(TableauError::Interpolant {
                name: self.name,
                stages: self.stages(),
                fsal: self.fsal,
            });
        }
        self.interpolant = interpolant;
        Ok(self)
    }

    /// First Same As Last from the coefficients: the last node is 1 and the last row of `A`
    /// equals `b` (whose last entry is then 0), so the last stage is `f(t + h, y₁)`.
    // Exact comparisons: the shortcut replaces the last stage by `f(t + h, y₁)`, which is that
    // stage only if the coefficients are the same numbers.
    #[allow(clippy::float_cmp)]
    fn derive_fsal(a: &[Vec<f64>], b: &[f64], c: &[f64]) -> bool {
        let s = b.len();
        s >= 2
            && c[s - 1] == 1.0
            && b[s - 1] == 0.0
            && a[s - 1].iter().zip(&b[..s - 1]).all(|(a, b)| a == b)
    }

    /// Method name (torchdiffeq spelling, see [`Method`]).
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Strictly lower-triangular coupling coefficients: `a()[i]` has `i` entries
    /// `aᵢ₀..aᵢ,ᵢ₋₁`.
    pub fn a(&self) -> &[Vec<f64>] {
        &self.a
    }

    /// Weights of the propagated solution.
    pub fn b(&self) -> &[f64] {
        &self.b
    }

    /// Nodes (`c[0] = 0`).
    pub fn c(&self) -> &[f64] {
        &self.c
    }

    /// Error weights `eᵢ = bᵢ − b̂ᵢ` of the embedded solution (adaptive methods only).
    pub fn b_err(&self) -> Option<&[f64]> {
        self.b_err.as_deref()
    }

    /// Order `p` of the propagated solution.
    pub fn order(&self) -> u32 {
        self.order
    }

    /// Order `p̂` of the embedded solution (`None` for fixed-step methods).
    pub fn err_order(&self) -> Option<u32> {
        self.err_order
    }

    /// First Same As Last (derived from the coefficients): the last stage is `f(t + h, y₁)`,
    /// so it is the next step's first stage.
    pub fn is_fsal(&self) -> bool {
        self.fsal
    }

    /// Dense output formula.
    pub fn interpolant(&self) -> &Interpolant {
        &self.interpolant
    }

    /// Number of stages `s`.
    pub fn stages(&self) -> usize {
        self.b.len()
    }

    /// True for an embedded pair (usable by the adaptive solvers): an embedded `b̂` exists.
    pub fn is_adaptive(&self) -> bool {
        self.b_err.is_some()
    }

    /// The order the step-size controller works with: `min(p, p̂) + 1` (the local error
    /// estimate is `O(h^(p̂+1))`); `p + 1` for fixed-step methods.
    pub fn controller_order(&self) -> u32 {
        self.err_order.map_or(self.order, |q| q.min(self.order)) + 1
    }

    /// The embedded (lower-order) solution `b̂ = b − e` as a method of its own (order `p̂`),
    /// for checking both orders of a pair; `None` for fixed-step methods.
    pub fn embedded_solution(&self) -> Option<Tableau> {
        let e = self.b_err.as_ref()?;
        let b_hat: Vec<f64> = self.b.iter().zip(e).map(|(b, e)| b - e).collect();
        let fsal = Self::derive_fsal(&self.a, &b_hat, &self.c);
        Some(Tableau {
            b: b_hat,
            b_err: None,
            order: self.err_order?,
            err_order: None,
            fsal,
            interpolant: Interpolant::CubicHermite,
            ..self.clone()
        })
    }

    /// A shipped fixed-step method (its coefficients are checked by the tests).
    fn fixed(name: &'static str, a: Vec<Vec<f64>>, b: Vec<f64>, c: Vec<f64>, order: u32) -> Self {
        Self::new(name, a, b, c, order).expect("a shipped tableau is valid")
    }

    /// A shipped embedded pair.
    fn embedded(
        name: &'static str,
        (a, b, c): (Vec<Vec<f64>>, Vec<f64>, Vec<f64>),
        b_hat: &[f64],
        order: u32,
        err_order: u32,
    ) -> Self {
        Self::new(name, a, b, c, order)
            .and_then(|t| t.with_embedded(b_hat, err_order))
            .expect("a shipped tableau is valid")
    }

    /// Forward Euler, order 1 (Euler 1768).
    pub fn euler() -> Self {
        Self::fixed("euler", vec![vec![]], vec![1.0], vec![0.0], 1)
    }

    /// Explicit midpoint rule, order 2 (Runge 1895): `k₂ = f(t + h/2, y + h/2·k₁)`, `y₁ = y + h·k₂`.
    pub fn midpoint() -> Self {
        Self::fixed(
            "midpoint",
            vec![vec![], vec![0.5]],
            vec![0.0, 1.0],
            vec![0.0, 0.5],
            2,
        )
    }

    /// Heun's method (explicit trapezoid), order 2 (Heun 1900).
    pub fn heun2() -> Self {
        Self::fixed(
            "heun2",
            vec![vec![], vec![1.0]],
            vec![0.5, 0.5],
            vec![0.0, 1.0],
            2,
        )
    }

    /// Heun's third-order method: `c = (0, 1/3, 2/3)`, `a₃₂ = 2/3`, `b = (1/4, 0, 3/4)`
    /// (Heun 1900; Hairer–Nørsett–Wanner I, Table II.1.1).
    pub fn heun3() -> Self {
        Self::fixed(
            "heun3",
            vec![vec![], vec![1.0 / 3.0], vec![0.0, 2.0 / 3.0]],
            vec![0.25, 0.0, 0.75],
            vec![0.0, 1.0 / 3.0, 2.0 / 3.0],
            3,
        )
    }

    /// Kutta's 3/8 rule, order 4 (Kutta 1901) — torchdiffeq's `rk4` and the paper's choice:
    /// `c = (0, 1/3, 2/3, 1)`, `b = (1/8, 3/8, 3/8, 1/8)`.
    pub fn rk4_three_eighths() -> Self {
        Self::fixed(
            "rk4",
            vec![
                vec![],
                vec![1.0 / 3.0],
                vec![-1.0 / 3.0, 1.0],
                vec![1.0, -1.0, 1.0],
            ],
            vec![0.125, 0.375, 0.375, 0.125],
            vec![0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0],
            4,
        )
    }

    /// The classic fourth-order Runge–Kutta method (Kutta 1901): `b = (1/6, 1/3, 1/3, 1/6)`.
    pub fn rk4_classic() -> Self {
        Self::fixed(
            "rk4-classic",
            vec![vec![], vec![0.5], vec![0.0, 0.5], vec![0.0, 0.0, 1.0]],
            vec![1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0],
            vec![0.0, 0.5, 0.5, 1.0],
            4,
        )
    }

    /// Heun–Euler 2(1): Heun's method with forward Euler embedded (torchdiffeq `adaptive_heun`).
    pub fn adaptive_heun() -> Self {
        Self::embedded(
            "adaptive-heun",
            (vec![vec![], vec![1.0]], vec![0.5, 0.5], vec![0.0, 1.0]),
            &[1.0, 0.0],
            2,
            1,
        )
    }

    /// Fehlberg's RK1(2) pair (Fehlberg 1969, NASA TR R-315), propagating the second-order
    /// solution as torchdiffeq's `fehlberg2` does: `c = (0, 1/2, 1)`, `a₃ = (1/256, 255/256)`,
    /// `b = (1/512, 255/256, 1/512)`, `b̂ = (1/256, 255/256, 0)`.
    pub fn fehlberg2() -> Self {
        Self::embedded(
            "fehlberg2",
            (
                vec![vec![], vec![0.5], vec![1.0 / 256.0, 255.0 / 256.0]],
                vec![1.0 / 512.0, 255.0 / 256.0, 1.0 / 512.0],
                vec![0.0, 0.5, 1.0],
            ),
            &[1.0 / 256.0, 255.0 / 256.0, 0.0],
            2,
            1,
        )
    }

    /// Bogacki–Shampine 3(2), FSAL (Bogacki & Shampine 1989, Appl. Math. Lett. 2(4)).
    pub fn bosh3() -> Self {
        Self::embedded(
            "bosh3",
            (
                vec![
                    vec![],
                    vec![0.5],
                    vec![0.0, 0.75],
                    vec![2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0],
                ],
                vec![2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0, 0.0],
                vec![0.0, 0.5, 0.75, 1.0],
            ),
            &[7.0 / 24.0, 0.25, 1.0 / 3.0, 0.125],
            3,
            2,
        )
    }

    /// Dormand–Prince 5(4), FSAL, 7 stages (Dormand & Prince 1980, J. Comput. Appl. Math. 6),
    /// with the error weights `E` and the dense-output weights `D` of Hairer's `dopri5.f`
    /// (continuous extension of Shampine 1986).
    pub fn dopri5() -> Self {
        let b = vec![
            35.0 / 384.0,
            0.0,
            500.0 / 1113.0,
            125.0 / 192.0,
            -2187.0 / 6784.0,
            11.0 / 84.0,
            0.0,
        ];
        let a = vec![
            vec![],
            vec![1.0 / 5.0],
            vec![3.0 / 40.0, 9.0 / 40.0],
            vec![44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
            vec![
                19372.0 / 6561.0,
                -25360.0 / 2187.0,
                64448.0 / 6561.0,
                -212.0 / 729.0,
            ],
            vec![
                9017.0 / 3168.0,
                -355.0 / 33.0,
                46732.0 / 5247.0,
                49.0 / 176.0,
                -5103.0 / 18656.0,
            ],
            b[..6].to_vec(),
        ];
        let c = vec![0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
        let e = vec![
            71.0 / 57600.0,
            0.0,
            -71.0 / 16695.0,
            71.0 / 1920.0,
            -17253.0 / 339200.0,
            22.0 / 525.0,
            -1.0 / 40.0,
        ];
        let d = [
            -12715105075.0 / 11282082432.0,
            0.0,
            87487479700.0 / 32700410799.0,
            -10690763975.0 / 1880347072.0,
            701980252875.0 / 199316789632.0,
            -1453857185.0 / 822651844.0,
            69997945.0 / 29380423.0,
        ];
        Self::new("dopri5", a, b, c, 5)
            .and_then(|t| t.with_error_weights(e, 4))
            .and_then(|t| t.with_interpolant(Interpolant::Dopri5 { d }))
            .expect("a shipped tableau is valid")
    }

    /// Dormand–Prince 8(7), 13 stages: RK8(7)13M of Prince & Dormand 1981 ("High order embedded
    /// Runge–Kutta formulae", J. Comput. Appl. Math. 7(1)), with the paper's rational
    /// coefficients (torchdiffeq's `dopri8`). Propagates the eighth-order solution.
    pub fn dopri8() -> Self {
        let a = vec![
            vec![],
            vec![1.0 / 18.0],
            vec![1.0 / 48.0, 1.0 / 16.0],
            vec![1.0 / 32.0, 0.0, 3.0 / 32.0],
            vec![5.0 / 16.0, 0.0, -75.0 / 64.0, 75.0 / 64.0],
            vec![3.0 / 80.0, 0.0, 0.0, 3.0 / 16.0, 3.0 / 20.0],
            vec![
                29443841.0 / 614563906.0,
                0.0,
                0.0,
                77736538.0 / 692538347.0,
                -28693883.0 / 1125000000.0,
                23124283.0 / 1800000000.0,
            ],
            vec![
                16016141.0 / 946692911.0,
                0.0,
                0.0,
                61564180.0 / 158732637.0,
                22789713.0 / 633445777.0,
                545815736.0 / 2771057229.0,
                -180193667.0 / 1043307555.0,
            ],
            vec![
                39632708.0 / 573591083.0,
                0.0,
                0.0,
                -433636366.0 / 683701615.0,
                -421739975.0 / 2616292301.0,
                100302831.0 / 723423059.0,
                790204164.0 / 839813087.0,
                800635310.0 / 3783071287.0,
            ],
            vec![
                246121993.0 / 1340847787.0,
                0.0,
                0.0,
                -37695042795.0 / 15268766246.0,
                -309121744.0 / 1061227803.0,
                -12992083.0 / 490766935.0,
                6005943493.0 / 2108947869.0,
                393006217.0 / 1396673457.0,
                123872331.0 / 1001029789.0,
            ],
            vec![
                -1028468189.0 / 846180014.0,
                0.0,
                0.0,
                8478235783.0 / 508512852.0,
                1311729495.0 / 1432422823.0,
                -10304129995.0 / 1701304382.0,
                -48777925059.0 / 3047939560.0,
                15336726248.0 / 1032824649.0,
                -45442868181.0 / 3398467696.0,
                3065993473.0 / 597172653.0,
            ],
            vec![
                185892177.0 / 718116043.0,
                0.0,
                0.0,
                -3185094517.0 / 667107341.0,
                -477755414.0 / 1098053517.0,
                -703635378.0 / 230739211.0,
                5731566787.0 / 1027545527.0,
                5232866602.0 / 850066563.0,
                -4093664535.0 / 808688257.0,
                3962137247.0 / 1805957418.0,
                65686358.0 / 487910083.0,
            ],
            vec![
                403863854.0 / 491063109.0,
                0.0,
                0.0,
                -5068492393.0 / 434740067.0,
                -411421997.0 / 543043805.0,
                652783627.0 / 914296604.0,
                11173962825.0 / 925320556.0,
                -13158990841.0 / 6184727034.0,
                3936647629.0 / 1978049680.0,
                -160528059.0 / 685178525.0,
                248638103.0 / 1413531060.0,
                0.0,
            ],
        ];
        let b = vec![
            14005451.0 / 335480064.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -59238493.0 / 1068277825.0,
            181606767.0 / 758867731.0,
            561292985.0 / 797845732.0,
            -1041891430.0 / 1371343529.0,
            760417239.0 / 1151165299.0,
            118820643.0 / 751138087.0,
            -528747749.0 / 2220607170.0,
            0.25,
        ];
        let b_hat = [
            13451932.0 / 455176623.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -808719846.0 / 976000145.0,
            1757004468.0 / 5645159321.0,
            656045339.0 / 265891186.0,
            -3867574721.0 / 1518517206.0,
            465885868.0 / 322736535.0,
            53011238.0 / 667516719.0,
            2.0 / 45.0,
            0.0,
        ];
        let c = vec![
            0.0,
            1.0 / 18.0,
            1.0 / 12.0,
            1.0 / 8.0,
            5.0 / 16.0,
            3.0 / 8.0,
            59.0 / 400.0,
            93.0 / 200.0,
            5490023248.0 / 9719169821.0,
            13.0 / 20.0,
            1201146811.0 / 1299019798.0,
            1.0,
            1.0,
        ];
        Self::embedded("dopri8", (a, b, c), &b_hat, 8, 7)
    }
}

/// The eleven methods by name (torchdiffeq spellings).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// `euler`: forward Euler, order 1.
    Euler,
    /// `midpoint`: explicit midpoint, order 2.
    Midpoint,
    /// `heun2`: Heun's method, order 2.
    Heun2,
    /// `heun3`: Heun's third-order method.
    Heun3,
    /// `rk4` (alias `rk4-38`): Kutta's 3/8 rule, order 4 (torchdiffeq's `rk4`).
    Rk4,
    /// `rk4-classic`: the classic RK4.
    Rk4Classic,
    /// `adaptive-heun`: Heun–Euler 2(1).
    AdaptiveHeun,
    /// `fehlberg2`: Fehlberg 2(1).
    Fehlberg2,
    /// `bosh3`: Bogacki–Shampine 3(2).
    Bosh3,
    /// `dopri5`: Dormand–Prince 5(4).
    Dopri5,
    /// `dopri8`: Dormand–Prince 8(7), 13 stages.
    Dopri8,
}

impl Method {
    /// Every method, fixed-step ones first.
    pub const ALL: [Method; 11] = [
        Method::Euler,
        Method::Midpoint,
        Method::Heun2,
        Method::Heun3,
        Method::Rk4,
        Method::Rk4Classic,
        Method::AdaptiveHeun,
        Method::Fehlberg2,
        Method::Bosh3,
        Method::Dopri5,
        Method::Dopri8,
    ];

    /// The name as torchdiffeq spells it (what [`FromStr`] accepts).
    pub fn name(self) -> &'static str {
        match self {
            Method::Euler => "euler",
            Method::Midpoint => "midpoint",
            Method::Heun2 => "heun2",
            Method::Heun3 => "heun3",
            Method::Rk4 => "rk4",
            Method::Rk4Classic => "rk4-classic",
            Method::AdaptiveHeun => "adaptive-heun",
            Method::Fehlberg2 => "fehlberg2",
            Method::Bosh3 => "bosh3",
            Method::Dopri5 => "dopri5",
            Method::Dopri8 => "dopri8",
        }
    }

    /// The method's Butcher tableau.
    pub fn tableau(self) -> Tableau {
        match self {
            Method::Euler => Tableau::euler(),
            Method::Midpoint => Tableau::midpoint(),
            Method::Heun2 => Tableau::heun2(),
            Method::Heun3 => Tableau::heun3(),
            Method::Rk4 => Tableau::rk4_three_eighths(),
            Method::Rk4Classic => Tableau::rk4_classic(),
            Method::AdaptiveHeun => Tableau::adaptive_heun(),
            Method::Fehlberg2 => Tableau::fehlberg2(),
            Method::Bosh3 => Tableau::bosh3(),
            Method::Dopri5 => Tableau::dopri5(),
            Method::Dopri8 => Tableau::dopri8(),
        }
    }

    /// True for the embedded pairs (adaptive step size), read off the tableau.
    pub fn is_adaptive(self) -> bool {
        self.tableau().is_adaptive()
    }

    /// The embedded pairs among [`Method::ALL`], in that order.
    pub fn adaptive() -> impl Iterator<Item = Method> {
        Method::ALL.into_iter().filter(|m| m.is_adaptive())
    }

    /// The names of the embedded pairs, comma separated (for error messages).
    pub fn adaptive_names() -> String {
        Method::adaptive()
            .map(Method::name)
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Other accepted spellings: `rk4-38` names Kutta's 3/8 rule unambiguously (torchdiffeq's
    /// `rk4` is that rule, not the classic RK4).
    pub fn aliases(self) -> &'static [&'static str] {
        match self {
            Method::Rk4 => &["rk4-38"],
            _ => &[],
        }
    }

    /// All valid names, comma separated (for error messages); aliases in parentheses.
    pub fn valid_names() -> String {
        Method::ALL
            .map(|m| match m.aliases() {
                [] => m.name().to_string(),
                a => format!("{} (or {})", m.name(), a.join(", ")),
            })
            .join(", ")
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown method name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown method `{name}`; valid methods: {}", Method::valid_names())]
pub struct UnknownMethod {
    /// The name that was given.
    pub name: String,
}

impl FromStr for Method {
    type Err = UnknownMethod;

    /// Parses the torchdiffeq spelling (`rk4_classic`/`adaptive_heun` with underscores too)
    /// or an alias (`rk4-38`).
    ///
    /// ```
    /// use ode_solvers::Method;
    /// assert_eq!("rk4-38".parse::<Method>(), Ok(Method::Rk4));
    /// assert_eq!("RK4_classic".parse::<Method>(), Ok(Method::Rk4Classic));
    /// ```
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let norm = s.trim().to_ascii_lowercase().replace('_', "-");
        Method::ALL
            .into_iter()
            .find(|m| m.name() == norm || m.aliases().contains(&norm.as_str()))
            .ok_or_else(|| UnknownMethod {
                name: s.to_string(),
            })
    }
}
