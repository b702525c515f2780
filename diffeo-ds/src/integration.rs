//! How the flow's ODE is integrated: a fixed grid of steps (the paper's RK4 × N) or an
//! adaptive embedded pair with tolerances, and the `f64` driver that runs either on slices.

use std::fmt;
use std::str::FromStr;

use ode_solvers::{
    AdaptiveOptions, AdaptiveSolver, FixedStepper, FixedSteps, Method, SolveError, StepGrid,
    Tableau,
};
use serde::{Deserialize, Serialize};

use crate::DsError;

/// The integration scheme for φ_t, t ∈ [0, 1], and for everything carried along with it.
///
/// `Fixed` is the default and the only scheme training accepts (reverse mode runs through its
/// stages). Fixed steps use the solver's exact grid tᵢ = i/n both ways ([`StepGrid`]), so the
/// backward solve visits the forward solve's step points in reverse.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Integration {
    /// `steps` equal steps of `method` (an embedded pair's error estimate is ignored).
    Fixed {
        /// The Runge–Kutta method.
        #[serde(with = "method_name")]
        method: Method,
        /// Number of steps over [0, 1].
        steps: usize,
    },
    /// Error-controlled steps of an embedded pair.
    Adaptive {
        /// The embedded Runge–Kutta pair.
        #[serde(with = "method_name")]
        method: Method,
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance.
        atol: f64,
    },
}

impl Default for Integration {
    /// RK4 (3/8 rule, torchdiffeq's `rk4`, the paper's choice) with 10 steps.
    fn default() -> Self {
        Integration::Fixed {
            method: Method::Rk4,
            steps: 10,
        }
    }
}

impl fmt::Display for Integration {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Integration::Fixed { method, steps } => write!(f, "{method} × {steps} steps"),
            Integration::Adaptive { method, rtol, atol } => {
                write!(f, "{method} (rtol {rtol:e}, atol {atol:e})")
            }
        }
    }
}

impl Integration {
    /// The Runge–Kutta method.
    pub fn method(&self) -> Method {
        match *self {
            Integration::Fixed { method, .. } | Integration::Adaptive { method, .. } => method,
        }
    }

    /// Checks the settings: at least one fixed step; an adaptive method must be an embedded
    /// pair with positive finite tolerances.
    ///
    /// # Errors
    /// [`DsError::InvalidConfig`] saying which value is wrong.
    pub fn validate(&self) -> Result<(), DsError> {
        match *self {
            Integration::Fixed { steps: 0, .. } => Err(DsError::InvalidConfig(
                "fixed integration needs at least one step".into(),
            )),
            Integration::Adaptive { method, .. } if !method.is_adaptive() => {
                Err(DsError::InvalidConfig(format!(
                    "`{method}` has no error estimate; adaptive integration needs one of {}",
                    Method::adaptive_names()
                )))
            }
            Integration::Adaptive { rtol, atol, .. }
                if !(rtol.is_finite() && atol.is_finite() && rtol > 0.0 && atol > 0.0) =>
            {
                Err(DsError::InvalidConfig(format!(
                    "tolerances must be positive and finite (rtol {rtol}, atol {atol})"
                )))
            }
            _ => Ok(()),
        }
    }
}

/// Serde of a [`Method`] by its torchdiffeq name (`"rk4"`, `"dopri5"`, …).
mod method_name {
    use super::*;
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(m: &Method, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(m.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Method, D::Error> {
        let name = String::deserialize(d)?;
        Method::from_str(&name).map_err(serde::de::Error::custom)
    }
}

/// Direction of a solve over [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Direction {
    /// t: 0 → 1 (the flow φ_1).
    Forward,
    /// t: 1 → 0 (the inverse flow φ_1⁻¹).
    Backward,
}

impl Direction {
    /// The span `(t0, t1)` of a solve in this direction.
    pub(crate) fn span(self) -> (f64, f64) {
        match self {
            Direction::Forward => (0.0, 1.0),
            Direction::Backward => (1.0, 0.0),
        }
    }

    /// The fixed grid of `n` steps over [0, 1] walked in this direction: tᵢ = i/n, exact at
    /// both ends, the backward grid being the forward one reversed.
    pub(crate) fn grid(self, n: usize) -> StepGrid {
        let (t0, t1) = self.span();
        StepGrid::uniform(t0, t1, n)
    }
}

enum Solver {
    Fixed { stepper: FixedStepper, steps: usize },
    Adaptive(AdaptiveSolver),
}

/// Reusable solvers, one per state length, so repeated solves do not allocate.
pub(crate) struct Integrator {
    scheme: Integration,
    tableau: Tableau,
    solvers: Vec<(usize, Solver)>,
}

impl Integrator {
    pub(crate) fn new(scheme: Integration) -> Self {
        Self {
            scheme,
            tableau: scheme.method().tableau(),
            solvers: Vec::new(),
        }
    }

    /// Integrates `state` over [0, 1] in `dir` with `rhs(t, y, dy)`, in place.
    pub(crate) fn solve(
        &mut self,
        mut rhs: impl FnMut(f64, &[f64], &mut [f64]),
        state: &mut [f64],
        dir: Direction,
    ) -> Result<(), DsError> {
        let dim = state.len();
        let idx = match self.solvers.iter().position(|(d, _)| *d == dim) {
            Some(i) => i,
            None => {
                let solver = match self.scheme {
                    Integration::Fixed { steps, .. } => Solver::Fixed {
                        stepper: FixedStepper::new(self.tableau.clone(), dim),
                        steps,
                    },
                    Integration::Adaptive { rtol, atol, .. } => {
                        Solver::Adaptive(AdaptiveSolver::new(
                            self.tableau.clone(),
                            dim,
                            AdaptiveOptions::with_tol(rtol, atol),
                        )?)
                    }
                };
                self.solvers.push((dim, solver));
                self.solvers.len() - 1
            }
        };
        match &mut self.solvers[idx].1 {
            Solver::Fixed { stepper, steps } => {
                let (t0, t1) = dir.span();
                match stepper.solve(&mut rhs, t0, t1, state, FixedSteps::Count(*steps)) {
                    Ok(_) => Ok(()),
                    Err(SolveError::NonFinite { .. }) => {
                        Err(DsError::NonFinite { what: "flow state" })
                    }
                    Err(e) => Err(e.into()),
                }
            }
            Solver::Adaptive(solver) => {
                let (t0, t1) = dir.span();
                solver.solve(&mut rhs, t0, t1, state)?;
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A non-autonomous linear right-hand side (pure in `t` and `y`).
    fn rhs(t: f64, y: &[f64], dy: &mut [f64]) {
        for (i, d) in dy.iter_mut().enumerate() {
            let j = (i + 1) % y.len();
            *d = (1.0 + t) * y[j] - 0.3 * y[i] + t * t;
        }
    }

    #[test]
    fn fixed_grid_matches_stepping_over_i_over_n_bit_for_bit() {
        // The grid this crate used to build itself: tᵢ = i/n walked forward, and
        // t = (n − k)/n with h = (n − k − 1)/n − (n − k)/n backward.
        for method in Method::ALL {
            for steps in [1usize, 7, 10] {
                let scheme = Integration::Fixed { method, steps };
                let mut integrator = Integrator::new(scheme);
                let mut stepper = FixedStepper::new(method.tableau(), 3);
                for dir in [Direction::Forward, Direction::Backward] {
                    let mut y = vec![0.4, -1.2, 2.0];
                    integrator.solve(rhs, &mut y, dir).unwrap();
                    let mut by_hand = vec![0.4, -1.2, 2.0];
                    let n = steps as f64;
                    for k in 0..steps {
                        let (a, b) = match dir {
                            Direction::Forward => (k, k + 1),
                            Direction::Backward => (steps - k, steps - k - 1),
                        };
                        let t = a as f64 / n;
                        stepper.step(rhs, t, &mut by_hand, b as f64 / n - t);
                    }
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&y), bits(&by_hand), "{method} × {steps}, {dir:?}");
                }
            }
        }
    }

    #[test]
    fn fixed_blow_up_is_a_non_finite_flow_state() {
        let mut integrator = Integrator::new(Integration::default());
        let mut y = vec![1.0];
        let err = integrator
            .solve(
                |_t, y, dy| dy[0] = 1e200 * y[0] * y[0],
                &mut y,
                Direction::Forward,
            )
            .unwrap_err();
        assert!(
            matches!(err, DsError::NonFinite { what: "flow state" }),
            "{err:?}"
        );
    }

    #[test]
    fn adaptive_error_lists_the_embedded_pairs() {
        let scheme = Integration::Adaptive {
            method: Method::Rk4,
            rtol: 1e-6,
            atol: 1e-6,
        };
        let msg = scheme.validate().unwrap_err().to_string();
        for m in Method::adaptive() {
            assert!(msg.contains(m.name()), "{msg}");
        }
        assert!(
            msg.contains("adaptive-heun, fehlberg2, bosh3, dopri5, dopri8"),
            "{msg}"
        );
    }
}
