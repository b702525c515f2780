//! The generic solvers: one Runge–Kutta step, fixed-step and adaptive solves over any [`State`].

use crate::stepper::{self, AdaptiveWork, Observer, Work};
use crate::{AdaptiveOptions, ErrorNorm, FixedSteps, SolveError, State, Stats, Tableau};

/// Step points of a solve (`t[0] = t0`, then every accepted step).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory<S> {
    /// Times.
    pub t: Vec<f64>,
    /// States at those times.
    pub y: Vec<S>,
}

/// Result of a solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution<S> {
    /// Final time (`t1`).
    pub t: f64,
    /// State at `t1`.
    pub y: S,
    /// Step statistics.
    pub stats: Stats,
    /// Every step point, if requested.
    pub trajectory: Option<Trajectory<S>>,
    /// States at the requested output times ([`solve_adaptive_at`]), in order; empty otherwise.
    pub output: Vec<S>,
}

/// `dy ← f(t, y)`: the in-place right-hand side the stepper calls, around an owning one.
fn in_place<S>(mut f: impl FnMut(f64, &S) -> S) -> impl FnMut(f64, &S, &mut S) {
    move |t, y, dy| *dy = f(t, y)
}

/// One explicit Runge–Kutta step `y(t) → y(t + h)` with tableau `tab` (`s` evaluations of `f`).
///
/// This is the building block for checkpointed training: call it step by step, store the
/// states at step boundaries, and recompute a single step during the backward pass. It does not
/// check finiteness (see [`solve_fixed`] for that).
///
/// ```
/// use ode_solvers::{rk_step, Tableau};
/// // y' = y from y = 1 with RK4 (3/8 rule): one step of h = 0.1 matches e^0.1 to O(h⁵).
/// let y1 = rk_step(&Tableau::rk4_three_eighths(), &mut |_t, y: &f64| *y, 0.0, &1.0, 0.1);
/// assert!((y1 - 0.1f64.exp()).abs() < 1e-6);
/// ```
pub fn rk_step<S: State>(
    tab: &Tableau,
    f: &mut impl FnMut(f64, &S) -> S,
    t: f64,
    y: &S,
    h: f64,
) -> S {
    let mut ws = Work::new(tab, y);
    let mut rhs = in_place(f);
    rhs(t, y, &mut ws.k[0]);
    ws.stages(tab, &mut rhs, t, h, t + h);
    ws.y1
}

/// Fixed-step solve of `y' = f(t, y)` from `(t0, y0)` to `t1` (either direction), returning the
/// final state, optionally every step point, and statistics (`s` evaluations per step). The
/// step points are those of [`FixedSteps::grid`] (see [`crate::StepGrid`]).
///
/// Any tableau works, embedded pairs included (their error estimate is ignored).
///
/// # Errors
/// [`SolveError::InvalidInput`] for a zero step count, a non-positive step size or a non-finite
/// span; [`SolveError::NonFinite`] if the state or a derivative becomes NaN/∞.
pub fn solve_fixed<S: State>(
    tab: &Tableau,
    f: impl FnMut(f64, &S) -> S,
    t0: f64,
    t1: f64,
    y0: S,
    steps: FixedSteps,
    trajectory: bool,
) -> Result<Solution<S>, SolveError> {
    let grid = steps.grid(t0, t1)?;
    let mut traj = trajectory.then(|| Trajectory {
        t: vec![t0],
        y: vec![y0.clone()],
    });
    let mut ws = Work::new(tab, &y0);
    let stats = stepper::fixed(tab, &mut ws, &mut in_place(f), &grid, |t, y| {
        if let Some(tr) = traj.as_mut() {
            tr.t.push(t);
            tr.y.push(y.clone());
        }
    })?;
    Ok(Solution {
        t: t1,
        y: ws.y,
        stats,
        trajectory: traj,
        output: Vec::new(),
    })
}

/// Adaptive solve with error control (embedded pairs only): see [`AdaptiveOptions`].
///
/// ```
/// use ode_solvers::{solve_adaptive, AdaptiveOptions, Method};
/// let opts = AdaptiveOptions::with_tol(1e-10, 1e-10);
/// let sol = solve_adaptive(&Method::Dopri5.tableau(), |_t, y: &f64| -y, 0.0, 2.0, 1.0, &opts).unwrap();
/// assert!((sol.y - (-2.0f64).exp()).abs() < 1e-9);
/// assert_eq!(sol.stats.steps, sol.stats.accepted + sol.stats.rejected);
/// ```
///
/// # Errors
/// [`SolveError::InvalidInput`] for bad options or a fixed-step tableau,
/// [`SolveError::StepSizeTooSmall`], [`SolveError::MaxStepsExceeded`], [`SolveError::NonFinite`].
pub fn solve_adaptive<S: ErrorNorm>(
    tab: &Tableau,
    f: impl FnMut(f64, &S) -> S,
    t0: f64,
    t1: f64,
    y0: S,
    opts: &AdaptiveOptions,
) -> Result<Solution<S>, SolveError> {
    solve_adaptive_at(tab, f, t0, t1, y0, &[], opts)
}

/// Collects dense output and (optionally) the trajectory of a generic adaptive solve.
struct Collect<S> {
    output: Vec<S>,
    trajectory: Option<Trajectory<S>>,
}

impl<S: Clone> Observer<S> for Collect<S> {
    fn output(&mut self, _i: usize, y: &S) {
        self.output.push(y.clone());
    }
    fn accepted(&mut self, t: f64, y: &S) {
        if let Some(tr) = self.trajectory.as_mut() {
            tr.t.push(t);
            tr.y.push(y.clone());
        }
    }
}

/// Adaptive solve that also returns the state at each of `t_eval` (ordered from `t0` towards
/// `t1`) by the method's dense output: Dormand–Prince 5(4)'s fourth-order interpolant for
/// `dopri5`, cubic Hermite for the others. The step sequence does not depend on `t_eval`.
///
/// # Errors
/// As [`solve_adaptive`], plus [`SolveError::InvalidInput`] for badly ordered output times.
pub fn solve_adaptive_at<S: ErrorNorm>(
    tab: &Tableau,
    f: impl FnMut(f64, &S) -> S,
    t0: f64,
    t1: f64,
    y0: S,
    t_eval: &[f64],
    opts: &AdaptiveOptions,
) -> Result<Solution<S>, SolveError> {
    let mut obs = Collect {
        output: Vec::with_capacity(t_eval.len()),
        trajectory: opts.trajectory.then(|| Trajectory {
            t: vec![t0],
            y: vec![y0.clone()],
        }),
    };
    let mut ws = Work::new(tab, &y0);
    let mut aw = AdaptiveWork::new(&y0);
    let rhs = &mut in_place(f);
    let stats = stepper::adaptive(tab, opts, &mut ws, &mut aw, rhs, (t0, t1), t_eval, &mut obs)?;
    Ok(Solution {
        t: t1,
        y: ws.y,
        stats,
        trajectory: obs.trajectory,
        output: obs.output,
    })
}
