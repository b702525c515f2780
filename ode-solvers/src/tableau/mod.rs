//! Butcher tableaus as data, one named constructor per method, and the [`Method`] names.
//!
//! An `s`-stage explicit Runge–Kutta method advances `y(t) → y(t + h)` by
//!
//! ```text
//! kᵢ = f(t + cᵢ·h, y + h·Σⱼ<ᵢ aᵢⱼ·kⱼ),   i = 1..s
//! y₁ = y + h·Σᵢ bᵢ·kᵢ                      (order p)
//! err = h·Σᵢ eᵢ·kᵢ,  eᵢ = bᵢ − b̂ᵢ           (embedded pair: b̂ has order p̂ < p)
//! ```
//!
//! This file holds the [`Tableau`] type, its checks and builders; the coefficients live in
//! `fixed` (the fixed-step methods) and `embedded` (the embedded pairs), the names in `method`.
//!
//! [`Method`]: crate::Method

#![allow(clippy::excessive_precision, clippy::unreadable_literal)]

mod embedded;
mod fixed;
pub(crate) mod method;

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

    /// Method name (torchdiffeq spelling, see [`Method`](crate::Method)).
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
}
