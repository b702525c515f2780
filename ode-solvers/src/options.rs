//! Options, statistics and the step-size controller shared by the generic and the slice solvers.

use crate::{SolveError, Tableau};

/// Step statistics of one solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// Right-hand-side evaluations (including the one at `t0` and, for adaptive solves without
    /// `h0`, the one made by the initial-step algorithm).
    pub nfev: usize,
    /// Steps attempted (`accepted + rejected`).
    pub steps: usize,
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps.
    pub rejected: usize,
}

/// How a fixed-step solve divides its span.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FixedSteps {
    /// `n` equal steps of `(t1 − t0)/n`.
    Count(usize),
    /// Steps of this magnitude (> 0); the last one is shortened to land on `t1`.
    Size(f64),
}

impl FixedSteps {
    /// The step grid of this division of the span `t0 → t1`.
    ///
    /// # Errors
    /// [`SolveError::InvalidInput`] for a non-finite span, a zero step count or a step size
    /// that is not finite and positive.
    pub fn grid(self, t0: f64, t1: f64) -> Result<StepGrid, SolveError> {
        check_span(t0, t1)?;
        let span = t1 - t0;
        match self {
            FixedSteps::Count(0) => Err(SolveError::InvalidInput("step count must be ≥ 1".into())),
            FixedSteps::Count(n) => Ok(StepGrid::uniform(t0, t1, n)),
            FixedSteps::Size(h) if !(h.is_finite() && h > 0.0) => Err(SolveError::InvalidInput(
                format!("step size must be finite and > 0, got {h}"),
            )),
            FixedSteps::Size(h) => {
                let ratio = span.abs() / h;
                // Tolerate rounding in `span / h` so that e.g. 1.0 / 0.1 gives 10 steps, not 11.
                let n = (ratio * (1.0 - 1e-12)).ceil().max(1.0);
                if n > usize::MAX as f64 / 2.0 {
                    return Err(SolveError::InvalidInput(format!("step size {h} too small")));
                }
                Ok(StepGrid {
                    t0,
                    t1,
                    n: n as usize,
                    size: Some(h.copysign(span)),
                })
            }
        }
    }
}

/// The step points of a fixed-step solve: `n` steps from `t0` to `t1` (either direction),
/// exact at both ends.
///
/// [`StepGrid::uniform`] (what [`FixedSteps::Count`] uses) places the points at
/// `tᵢ = lo + (hi − lo)·j/n` over the ordered span `lo < hi`, with `j = i` forwards and
/// `j = n − i` backwards, so the backward grid visits the forward grid's points in reverse, bit
/// for bit (on `[0, 1]`: `tᵢ = i/n` both ways). A grid from [`FixedSteps::Size`] has the points
/// `t0 + i·h` and a last step shortened to land on `t1`.
///
/// ```
/// use ode_solvers::StepGrid;
/// let fwd: Vec<(f64, f64)> = StepGrid::uniform(0.0, 1.0, 10).steps().collect();
/// let mut back: Vec<f64> = StepGrid::uniform(1.0, 0.0, 10).points().collect();
/// back.reverse();
/// assert_eq!(fwd[3].0.to_bits(), (3.0f64 / 10.0).to_bits());
/// assert!(StepGrid::uniform(0.0, 1.0, 10).points().zip(back).all(|(a, b)| a.to_bits() == b.to_bits()));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepGrid {
    t0: f64,
    t1: f64,
    n: usize,
    /// Signed step of a [`FixedSteps::Size`] grid; `None` for a uniform one.
    size: Option<f64>,
}

impl StepGrid {
    /// `n` equal steps from `t0` to `t1` on the exact grid described above (`n = 0`: no steps).
    pub fn uniform(t0: f64, t1: f64, n: usize) -> Self {
        Self {
            t0,
            t1,
            n,
            size: None,
        }
    }

    /// Number of steps.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True for a grid without steps.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Start of the span.
    pub fn start(&self) -> f64 {
        self.t0
    }

    /// End of the span.
    pub fn end(&self) -> f64 {
        self.t1
    }

    /// Point `i` (`0 ≤ i ≤ len()`): `t0` at `i = 0`, exactly `t1` at `i = len()`.
    pub fn time(&self, i: usize) -> f64 {
        let n = self.n;
        if i == 0 {
            return self.t0;
        }
        if i >= n {
            return self.t1;
        }
        match self.size {
            Some(h) => self.t0 + i as f64 * h,
            None => {
                let (lo, hi, j) = if self.t1 >= self.t0 {
                    (self.t0, self.t1, i)
                } else {
                    (self.t1, self.t0, n - i)
                };
                lo + (hi - lo) * j as f64 / n as f64
            }
        }
    }

    /// The `len() + 1` points `t₀, …, tₙ`.
    pub fn points(&self) -> impl Iterator<Item = f64> + '_ {
        (0..=self.n).map(|i| self.time(i))
    }

    /// The steps as `(tᵢ, tᵢ₊₁ − tᵢ)`, in order.
    pub fn steps(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        (0..self.n).map(|i| {
            let t = self.time(i);
            (t, self.time(i + 1) - t)
        })
    }
}

/// Admits the next adaptive step from `t` with signed size `h` towards `t1` (`dir` = ±1): the
/// step-count and step-size guards, then the clamp of a step that would (nearly) overshoot
/// `t1`. Returns the possibly shortened `h`, the step's end time and whether it is the last.
pub(crate) fn admit_step(
    steps: usize,
    max_steps: usize,
    t: f64,
    h: f64,
    t1: f64,
    dir: f64,
) -> Result<(f64, f64, bool), SolveError> {
    if steps >= max_steps {
        return Err(SolveError::MaxStepsExceeded { t, steps });
    }
    if 0.1 * h.abs() <= t.abs() * f64::EPSILON || h.abs() < f64::MIN_POSITIVE {
        return Err(SolveError::StepSizeTooSmall { t, h });
    }
    if (t + 1.01 * h - t1) * dir > 0.0 {
        Ok((t1 - t, t1, true))
    } else {
        Ok((h, t + h, false))
    }
}

/// The size proposed after an accepted step: at most `h_max`, and not larger than the step just
/// taken if the one before it was rejected (Hairer's rule). Signed like `dir`.
pub(crate) fn next_step_after_accept(
    h_new: f64,
    h: f64,
    h_max: f64,
    dir: f64,
    after_reject: bool,
) -> f64 {
    let mut h_new = if h_new.abs() > h_max {
        dir * h_max
    } else {
        h_new
    };
    if after_reject {
        h_new = dir * h_new.abs().min(h.abs());
    }
    h_new
}

pub(crate) fn check_span(t0: f64, t1: f64) -> Result<(), SolveError> {
    if t0.is_finite() && t1.is_finite() {
        Ok(())
    } else {
        Err(SolveError::InvalidInput(format!(
            "time span must be finite, got {t0} → {t1}"
        )))
    }
}

/// Checks that output times are finite, ordered in the direction of integration and in the span.
pub(crate) fn check_t_eval(t0: f64, t1: f64, t_eval: &[f64]) -> Result<(), SolveError> {
    let dir = if t1 >= t0 { 1.0 } else { -1.0 };
    let mut prev = t0;
    for &te in t_eval {
        if !te.is_finite() || (te - prev) * dir < 0.0 || (te - t1) * dir > 0.0 {
            return Err(SolveError::InvalidInput(format!(
                "output times must be finite, ordered from t0 = {t0} to t1 = {t1}; got {te}"
            )));
        }
        prev = te;
    }
    Ok(())
}

/// Step-size controller.
///
/// Both variants follow Hairer's `dopri5.f`: with the scaled error `err` and
/// `k = min(p, p̂) + 1`,
///
/// ```text
/// fac₁₁ = err^(1/k − 0.75·β),   fac = fac₁₁ / err_prev^β,
/// h_new = h / clamp(fac / safety, 1/fac_max, 1/fac_min)      (accepted, err ≤ 1)
/// h_new = h / min(1/fac_min, fac₁₁ / safety)                  (rejected)
/// ```
///
/// where `err_prev = max(err of the last accepted step, 1e-4)` and after a rejection the next
/// accepted step may not grow. `β = 0` is the standard integral (I) controller
/// `h_new = h·clamp(safety·err^(−1/k), fac_min, fac_max)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Controller {
    /// Integral controller `h_new = h·safety·err^(−1/k)`.
    Integral,
    /// Hairer's proportional-integral (Lund-stabilised) controller with exponent `beta`
    /// (`dopri5.f` uses 0.04).
    PI {
        /// The `β` of `err_prev^β`; needs `0 ≤ β < 4/(3k)` (Hairer suggests ≤ 0.1).
        beta: f64,
    },
}

impl Controller {
    /// Hairer's PI controller with `dopri5.f`'s default `β = 0.04`.
    pub fn hairer_pi() -> Self {
        Controller::PI { beta: 0.04 }
    }

    fn beta(self) -> f64 {
        match self {
            Controller::Integral => 0.0,
            Controller::PI { beta } => beta,
        }
    }
}

/// Options of the adaptive solvers. `Default` gives `rtol = 1e-6`, `atol = 1e-9`, Hairer's
/// initial step, safety 0.9, factors in `[0.2, 10]`, no maximum step, 100 000 steps and the
/// integral controller.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptiveOptions {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Initial step magnitude; `None` selects it by Hairer's algorithm (`HINIT`, one extra
    /// right-hand-side evaluation).
    pub h0: Option<f64>,
    /// Safety factor on the optimal step (Hairer: 0.9).
    pub safety: f64,
    /// Smallest allowed `h_new / h` (Hairer's `FAC1`, 0.2).
    pub fac_min: f64,
    /// Largest allowed `h_new / h` (Hairer's `FAC2`, 10).
    pub fac_max: f64,
    /// Maximum step magnitude (`None`: the span length).
    pub h_max: Option<f64>,
    /// Maximum number of attempted steps.
    pub max_steps: usize,
    /// Step-size controller.
    pub controller: Controller,
    /// Record every accepted step point in [`crate::Solution::trajectory`] (generic solver).
    pub trajectory: bool,
}

impl Default for AdaptiveOptions {
    fn default() -> Self {
        Self {
            rtol: 1e-6,
            atol: 1e-9,
            h0: None,
            safety: 0.9,
            fac_min: 0.2,
            fac_max: 10.0,
            h_max: None,
            max_steps: 100_000,
            controller: Controller::Integral,
            trajectory: false,
        }
    }
}

impl AdaptiveOptions {
    /// Given tolerances, other options at their defaults.
    pub fn with_tol(rtol: f64, atol: f64) -> Self {
        Self {
            rtol,
            atol,
            ..Self::default()
        }
    }

    /// The configuration of Hairer's `dopri5.f` with its defaults: PI controller `β = 0.04`,
    /// safety 0.9, `fac ∈ [0.2, 10]`, `HINIT` unless `h0` is set.
    pub fn hairer(rtol: f64, atol: f64) -> Self {
        Self {
            rtol,
            atol,
            controller: Controller::hairer_pi(),
            ..Self::default()
        }
    }

    pub(crate) fn validate(&self, tab: &Tableau, t0: f64, t1: f64) -> Result<(), SolveError> {
        let bad = |m: String| Err(SolveError::InvalidInput(m));
        check_span(t0, t1)?;
        if !tab.is_adaptive() {
            return bad(format!(
                "method `{}` has no error estimate; use a fixed-step solve",
                tab.name()
            ));
        }
        if !(self.rtol.is_finite() && self.atol.is_finite() && self.rtol >= 0.0 && self.atol >= 0.0)
            || self.rtol + self.atol <= 0.0
        {
            return bad(format!(
                "tolerances must be finite, ≥ 0 and not both 0 (rtol = {}, atol = {})",
                self.rtol, self.atol
            ));
        }
        if let Some(h0) = self.h0
            && !(h0.is_finite() && h0 > 0.0)
        {
            return bad(format!("h0 must be finite and > 0, got {h0}"));
        }
        if let Some(hm) = self.h_max
            && hm.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        {
            return bad(format!("h_max must be > 0, got {hm}"));
        }
        if !(self.safety > 0.0 && self.safety <= 1.0) {
            return bad(format!("safety must be in (0, 1], got {}", self.safety));
        }
        if !(self.fac_min > 0.0
            && self.fac_min <= 1.0
            && self.fac_max >= 1.0
            && self.fac_max.is_finite())
        {
            return bad(format!(
                "need 0 < fac_min ≤ 1 ≤ fac_max < ∞, got {} and {}",
                self.fac_min, self.fac_max
            ));
        }
        let beta = self.controller.beta();
        let k = f64::from(tab.controller_order());
        if !(beta >= 0.0 && 1.0 / k - 0.75 * beta > 0.0) {
            return bad(format!(
                "PI controller beta must be in [0, {}), got {beta}",
                4.0 / (3.0 * k)
            ));
        }
        Ok(())
    }
}

/// The controller's memory between steps.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepControl {
    expo1: f64,
    beta: f64,
    facc1: f64,
    facc2: f64,
    safety: f64,
    facold: f64,
}

impl StepControl {
    pub(crate) fn new(opts: &AdaptiveOptions, tab: &Tableau) -> Self {
        let beta = opts.controller.beta();
        let k = f64::from(tab.controller_order());
        Self {
            expo1: 1.0 / k - 0.75 * beta,
            beta,
            facc1: 1.0 / opts.fac_min,
            facc2: 1.0 / opts.fac_max,
            safety: opts.safety,
            facold: 1e-4,
        }
    }

    /// Decide on a step with scaled error `err`: `(accepted, h_new)`.
    pub(crate) fn decide(&mut self, err: f64, h: f64) -> (bool, f64) {
        let fac11 = err.powf(self.expo1);
        if err <= 1.0 {
            let fac = fac11 / self.facold.powf(self.beta);
            let fac = (fac / self.safety).min(self.facc1).max(self.facc2);
            self.facold = err.max(1e-4);
            (true, h / fac)
        } else {
            (false, h / self.facc1.min(fac11 / self.safety))
        }
    }
}
