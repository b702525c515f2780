//! The generic solvers: one Runge–Kutta step, fixed-step and adaptive solves over any [`State`].

use crate::options::{StepControl, admit_step, grid_time, next_step_after_accept};
use crate::{
    AdaptiveOptions, ErrorNorm, FixedSteps, Interpolant, SolveError, State, Stats, Tableau,
};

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

/// Terms up to which a combination is assembled on the stack.
const MAX_STACK_TERMS: usize = 16;

/// `y + Σ lead + h·Σ wᵢ·kᵢ`, skipping zero weights (one [`State::add_scaled`] call; the term
/// list lives on the stack for up to 16 terms).
fn combine_with<S: State>(y: &S, lead: &[(f64, &S)], h: f64, w: &[f64], ks: &[S]) -> S {
    let weighted = w
        .iter()
        .zip(ks)
        .filter(|(w, _)| **w != 0.0)
        .map(|(w, k)| (h * w, k));
    if lead.len() + w.len() <= MAX_STACK_TERMS {
        let mut terms = [(0.0, y); MAX_STACK_TERMS];
        let mut n = 0;
        for t in lead.iter().copied().chain(weighted) {
            terms[n] = t;
            n += 1;
        }
        y.add_scaled(&terms[..n])
    } else {
        let terms: Vec<(f64, &S)> = lead.iter().copied().chain(weighted).collect();
        y.add_scaled(&terms)
    }
}

/// `y + h·Σ wᵢ·kᵢ`, skipping zero weights.
fn combine<S: State>(y: &S, h: f64, w: &[f64], ks: &[S]) -> S {
    combine_with(y, &[], h, w, ks)
}

/// All stages of one step into `ks` (which holds `k₁ = f(t, y)` at index 0 on entry; any
/// other entries are dropped), and the new state `y₁`.
///
/// For an FSAL method the last stage is evaluated as `f(t_next, y₁)` with the propagated `y₁`
/// (its coefficients are `b`), so it is exactly the next step's `k₁`. `s − 1` evaluations.
fn step_stages<S: State>(
    tab: &Tableau,
    f: &mut impl FnMut(f64, &S) -> S,
    t: f64,
    y: &S,
    h: f64,
    t_next: f64,
    ks: &mut Vec<S>,
) -> S {
    let s = tab.stages();
    ks.truncate(1);
    let explicit = if tab.fsal { s - 1 } else { s };
    for i in 1..explicit {
        let yi = combine(y, h, &tab.a[i], ks);
        ks.push(f(t + tab.c[i] * h, &yi));
    }
    let y1 = combine(y, h, &tab.b, ks);
    if tab.fsal {
        ks.push(f(t_next, &y1));
    }
    y1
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
    let mut ks = Vec::with_capacity(tab.stages());
    ks.push(f(t, y));
    step_stages(tab, f, t, y, h, t + h, &mut ks)
}

/// Fixed-step solve of `y' = f(t, y)` from `(t0, y0)` to `t1` (either direction), returning the
/// final state, optionally every step point, and statistics (`s` evaluations per step).
///
/// Any tableau works, embedded pairs included (their error estimate is ignored).
///
/// # Errors
/// [`SolveError::InvalidInput`] for a zero step count, a non-positive step size or a non-finite
/// span; [`SolveError::NonFinite`] if the state or a derivative becomes NaN/∞.
pub fn solve_fixed<S: State>(
    tab: &Tableau,
    mut f: impl FnMut(f64, &S) -> S,
    t0: f64,
    t1: f64,
    y0: S,
    steps: FixedSteps,
    trajectory: bool,
) -> Result<Solution<S>, SolveError> {
    let (n, h_nominal) = steps.plan(t0, t1)?;
    if !y0.is_finite() {
        return Err(SolveError::NonFinite { t: t0 });
    }
    let s = tab.stages();
    let mut traj = trajectory.then(|| Trajectory {
        t: vec![t0],
        y: vec![y0.clone()],
    });
    let mut y = y0;
    let mut ks = Vec::with_capacity(s);
    ks.push(f(t0, &y));
    let mut stats = Stats {
        nfev: 1,
        ..Stats::default()
    };
    for i in 0..n {
        let t = grid_time(t0, t1, h_nominal, i, n);
        let t_next = grid_time(t0, t1, h_nominal, i + 1, n);
        if !ks[0].is_finite() {
            return Err(SolveError::NonFinite { t });
        }
        let y1 = step_stages(tab, &mut f, t, &y, t_next - t, t_next, &mut ks);
        stats.nfev += s - 1;
        stats.steps += 1;
        stats.accepted += 1;
        if !y1.is_finite() {
            return Err(SolveError::NonFinite { t });
        }
        y = y1;
        if let Some(tr) = traj.as_mut() {
            tr.t.push(t_next);
            tr.y.push(y.clone());
        }
        if i + 1 == n {
            break;
        }
        ks[0] = if tab.fsal {
            ks.pop().expect("a tableau has at least one stage")
        } else {
            stats.nfev += 1;
            f(t_next, &y)
        };
    }
    Ok(Solution {
        t: t1,
        y,
        stats,
        trajectory: traj,
        output: Vec::new(),
    })
}

/// Dense output inside an accepted step `t → t + h` at `θ = (τ − t)/h ∈ [0, 1]`.
///
/// Exact at the endpoints (`θ = 0` gives `y0`, `θ = 1` gives `y1`). `ks` are the step's stages
/// (`ks[0] = f0`; an FSAL method's last stage may be absent), `f1 = f(t + h, y1)`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn dense_state<S: State>(
    tab: &Tableau,
    theta: f64,
    h: f64,
    y0: &S,
    y1: &S,
    ks: &[S],
    f1: &S,
) -> S {
    let f0 = &ks[0];
    if theta <= 0.0 {
        return y0.clone();
    }
    if theta >= 1.0 {
        return y1.clone();
    }
    let w = interpolation_weights(tab, theta);
    match &tab.interpolant {
        Interpolant::CubicHermite => {
            y0.add_scaled(&[(w.cy, y1), (-w.cy, y0), (h * w.w0, f0), (h * w.w1, f1)])
        }
        Interpolant::Dopri5 { .. } => {
            // The seven stages of Dormand–Prince 5(4); the seventh is `f(t + h, y1) = f1`.
            let stages = ks.iter().take(6).chain(std::iter::once(f1));
            let mut terms: Vec<(f64, &S)> = vec![(w.cy, y1), (-w.cy, y0)];
            for (wi, k) in w.stage.iter().zip(stages) {
                if *wi != 0.0 {
                    terms.push((h * wi, k));
                }
            }
            y0.add_scaled(&terms)
        }
    }
}

/// `y(θ) = y0 + cy·(y1 − y0) + h·(w0·f0 + w1·f1)` (Hermite) or
/// `y0 + cy·(y1 − y0) + h·Σ stageᵢ·kᵢ` (Dormand–Prince).
pub(crate) struct Weights {
    pub(crate) cy: f64,
    pub(crate) w0: f64,
    pub(crate) w1: f64,
    pub(crate) stage: [f64; 7],
}

pub(crate) fn interpolation_weights(tab: &Tableau, theta: f64) -> Weights {
    let (a, b) = (theta, 1.0 - theta);
    match &tab.interpolant {
        Interpolant::CubicHermite => {
            // Hermite basis: h01 = 3θ² − 2θ³, h10 = θ(1−θ)², h11 = −θ²(1−θ).
            Weights {
                cy: a * a * (3.0 - 2.0 * a),
                w0: a * b * b,
                w1: -a * a * b,
                stage: [0.0; 7],
            }
        }
        Interpolant::Dopri5 { d } => {
            // Expand Hairer's CONTD5 in y1 − y0 and h·kᵢ.
            let a2b = a * a * b;
            let a2b2 = a2b * b;
            let mut stage = d.map(|di| a2b2 * di);
            stage[0] += a * b - a2b;
            stage[6] -= a2b;
            Weights {
                cy: a - a * b + 2.0 * a2b,
                w0: 0.0,
                w1: 0.0,
                stage,
            }
        }
    }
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

/// Hairer's initial step size (`HINIT` of `dopri5.f`), one evaluation of `f`.
///
/// `d₀ = ‖y0‖, d₁ = ‖f0‖` (scaled RMS norms, `sk = atol + rtol·|y0|`);
/// `h = 0.01·d₀/d₁` (or 1e-6 if either is tiny); `d₂ = ‖f(t0 + h, y0 + h·f0) − f0‖ / h`;
/// `h₁ = (0.01 / max(d₁, d₂))^(1/p)`; result `min(100·h, h₁, h_max)`.
#[allow(clippy::too_many_arguments)]
fn initial_step<S: ErrorNorm>(
    f: &mut impl FnMut(f64, &S) -> S,
    t0: f64,
    y0: &S,
    f0: &S,
    order: u32,
    opts: &AdaptiveOptions,
    h_max: f64,
    dir: f64,
) -> f64 {
    let (rtol, atol) = (opts.rtol, opts.atol);
    let dny = S::scaled_error_norm(y0, y0, y0, rtol, atol).powi(2);
    let dnf = S::scaled_error_norm(f0, y0, y0, rtol, atol).powi(2);
    let h = if dnf <= 1e-10 || dny <= 1e-10 {
        1e-6
    } else {
        (dny / dnf).sqrt() * 0.01
    };
    let h = h.min(h_max);
    let y1 = y0.add_scaled(&[(dir * h, f0)]);
    let f1 = f(t0 + dir * h, &y1);
    let df = f1.add_scaled(&[(-1.0, f0)]);
    let der2 = S::scaled_error_norm(&df, y0, y0, rtol, atol) / h;
    finish_initial_step(h, der2, dnf, order, h_max)
}

pub(crate) fn finish_initial_step(h: f64, der2: f64, dnf: f64, order: u32, h_max: f64) -> f64 {
    let der12 = der2.abs().max(dnf.sqrt());
    let h1 = if der12 <= 1e-15 || !der12.is_finite() {
        (h * 1e-3).max(1e-6)
    } else {
        (0.01 / der12).powf(1.0 / f64::from(order))
    };
    (100.0 * h).min(h1).min(h_max)
}

/// Adaptive solve that also returns the state at each of `t_eval` (ordered from `t0` towards
/// `t1`) by the method's dense output: Dormand–Prince 5(4)'s fourth-order interpolant for
/// `dopri5`, cubic Hermite for the others. The step sequence does not depend on `t_eval`.
///
/// # Errors
/// As [`solve_adaptive`], plus [`SolveError::InvalidInput`] for badly ordered output times.
#[allow(clippy::too_many_lines)]
pub fn solve_adaptive_at<S: ErrorNorm>(
    tab: &Tableau,
    mut f: impl FnMut(f64, &S) -> S,
    t0: f64,
    t1: f64,
    y0: S,
    t_eval: &[f64],
    opts: &AdaptiveOptions,
) -> Result<Solution<S>, SolveError> {
    opts.validate(tab, t0, t1)?;
    check_t_eval(t0, t1, t_eval)?;
    let e = tab.b_err.as_deref().expect("validated: adaptive tableau");
    let mut stats = Stats::default();
    let mut traj = opts.trajectory.then(|| Trajectory {
        t: vec![t0],
        y: vec![y0.clone()],
    });
    let mut output = Vec::with_capacity(t_eval.len());
    if !y0.is_finite() {
        return Err(SolveError::NonFinite { t: t0 });
    }
    let span = t1 - t0;
    if span == 0.0 {
        output.extend(t_eval.iter().map(|_| y0.clone()));
        return Ok(Solution {
            t: t1,
            y: y0,
            stats,
            trajectory: traj,
            output,
        });
    }
    let dir = span.signum();
    let h_max = opts.h_max.unwrap_or(f64::INFINITY).min(span.abs());

    let mut t = t0;
    let mut y = y0;
    // Stage buffer, reused by every step; `ks[0] = f(t, y)` at the start of each step.
    let mut ks = Vec::with_capacity(tab.stages());
    ks.push(f(t, &y));
    stats.nfev += 1;
    if !ks[0].is_finite() {
        return Err(SolveError::NonFinite { t });
    }
    let mut h = match opts.h0 {
        Some(h0) => h0.min(h_max),
        None => {
            stats.nfev += 1;
            initial_step(&mut f, t, &y, &ks[0], tab.order, opts, h_max, dir)
        }
    } * dir;
    let mut control = StepControl::new(opts, tab);
    let mut next_out = 0;
    let mut reject = false;
    loop {
        let (h_step, t_next, last) = admit_step(stats.steps, opts.max_steps, t, h, t1, dir)?;
        h = h_step;
        stats.steps += 1;
        let y1 = step_stages(tab, &mut f, t, &y, h, t_next, &mut ks);
        stats.nfev += tab.stages() - 1;
        if !y1.is_finite() {
            return Err(SolveError::NonFinite { t });
        }
        // `y − y` is an exact zero: the error estimate is `h·Σ eᵢ·kᵢ` as one combination.
        let err_state = combine_with(&y, &[(-1.0, &y)], h, e, &ks);
        let err = S::scaled_error_norm(&err_state, &y, &y1, opts.rtol, opts.atol);
        if !err.is_finite() {
            return Err(SolveError::NonFinite { t });
        }
        let (accepted, mut h_new) = control.decide(err, h);
        if accepted {
            stats.accepted += 1;
            let f1 = if tab.fsal {
                ks.pop().expect("a tableau has at least one stage")
            } else {
                stats.nfev += 1;
                f(t_next, &y1)
            };
            if !f1.is_finite() {
                return Err(SolveError::NonFinite { t: t_next });
            }
            while next_out < t_eval.len() && (t_eval[next_out] - t_next) * dir <= 0.0 {
                let theta = if (t_eval[next_out] - t_next) * dir >= 0.0 {
                    1.0
                } else {
                    (t_eval[next_out] - t) / h
                };
                output.push(dense_state(tab, theta, h, &y, &y1, &ks, &f1));
                next_out += 1;
            }
            if let Some(tr) = traj.as_mut() {
                tr.t.push(t_next);
                tr.y.push(y1.clone());
            }
            t = t_next;
            y = y1;
            ks[0] = f1;
            if last {
                break;
            }
            h_new = next_step_after_accept(h_new, h, h_max, dir, reject);
            reject = false;
        } else {
            stats.rejected += 1;
            reject = true;
        }
        h = h_new;
    }
    Ok(Solution {
        t: t1,
        y,
        stats,
        trajectory: traj,
        output,
    })
}
