//! The one Runge–Kutta stepper: stage evaluation, the fixed-step loop, the adaptive loop, the
//! initial step and dense output, written once over [`State`]'s in-place operations.
//!
//! Both public APIs drive these loops: the generic one ([`crate::solve_fixed`],
//! [`crate::solve_adaptive_at`], [`crate::rk_step`]) with a workspace of owned states built
//! from `y0` and an adapter `dy ← f(t, y)`, and the allocation-free slice one
//! ([`crate::FixedStepper`], [`crate::AdaptiveSolver`]) with a workspace of `Vec<f64>` made
//! once at construction.

use crate::options::{StepControl, admit_step, check_t_eval, next_step_after_accept};
use crate::{AdaptiveOptions, ErrorNorm, Interpolant, SolveError, State, Stats, StepGrid, Tableau};

/// The non-zero weights of one tableau row with their stage indices: `(j, wⱼ)`.
type SparseRow = Vec<(usize, f64)>;

fn sparse_row(w: &[f64]) -> SparseRow {
    w.iter()
        .enumerate()
        .filter(|(_, w)| **w != 0.0)
        .map(|(j, w)| (j, *w))
        .collect()
}

/// `out ← base + h·Σ wⱼ·kⱼ` over the sparse `row`, accumulating left to right, as one
/// [`State::set_combination`].
#[inline]
fn combine<S: State>(out: &mut S, base: &S, h: f64, row: &[(usize, f64)], k: &[S]) {
    out.set_combination(base, row.iter().map(|&(j, w)| (h * w, &k[j])));
}

/// Stage buffers and the current and candidate states for one tableau.
#[derive(Debug, Clone)]
pub(crate) struct Work<S> {
    /// Sparse rows of `A` (stage `i` at index `i`), `b` and the error weights `e`.
    rows: Vec<SparseRow>,
    row_b: SparseRow,
    row_e: SparseRow,
    /// The `s` stage derivatives.
    pub(crate) k: Vec<S>,
    /// Stage argument / scratch.
    tmp: S,
    /// The current state (start of the step).
    pub(crate) y: S,
    /// The candidate state (end of the step).
    pub(crate) y1: S,
}

impl<S: State> Work<S> {
    /// Buffers for `tab`, every state a copy of `like` (which also becomes the current state).
    pub(crate) fn new(tab: &Tableau, like: &S) -> Self {
        Self {
            rows: tab.a().iter().map(|r| sparse_row(r)).collect(),
            row_b: sparse_row(tab.b()),
            row_e: tab.b_err().map(sparse_row).unwrap_or_default(),
            k: vec![like.clone(); tab.stages()],
            tmp: like.clone(),
            y: like.clone(),
            y1: like.clone(),
        }
    }

    /// Stages 2..s and `y1` from `y` given `k[0] = f(t, y)`; `s − 1` evaluations. An FSAL
    /// method evaluates its last stage as `f(t_next, y1)` with the propagated `y1` (its
    /// coefficients are `b`), so it is exactly the next step's `k₁`.
    #[inline]
    pub(crate) fn stages(
        &mut self,
        tab: &Tableau,
        rhs: &mut impl FnMut(f64, &S, &mut S),
        t: f64,
        h: f64,
        t_next: f64,
    ) {
        let s = tab.stages();
        let c = tab.c();
        let explicit = if tab.is_fsal() { s - 1 } else { s };
        for (i, (ci, row)) in c.iter().zip(&self.rows).enumerate().take(explicit).skip(1) {
            combine(&mut self.tmp, &self.y, h, row, &self.k);
            rhs(t + ci * h, &self.tmp, &mut self.k[i]);
        }
        combine(&mut self.y1, &self.y, h, &self.row_b, &self.k);
        if tab.is_fsal() {
            rhs(t_next, &self.y1, &mut self.k[s - 1]);
        }
    }
}

/// The fixed-step loop over `grid` from `ws.y` (the final state on success, the last finite
/// step point on error). `on_step(t, y)` sees every step point after the start.
///
/// # Errors
/// [`SolveError::NonFinite`] if the state or a derivative becomes NaN/∞.
pub(crate) fn fixed<S: State>(
    tab: &Tableau,
    ws: &mut Work<S>,
    rhs: &mut impl FnMut(f64, &S, &mut S),
    grid: &StepGrid,
    mut on_step: impl FnMut(f64, &S),
) -> Result<Stats, SolveError> {
    let s = tab.stages();
    let n = grid.len();
    if !ws.y.is_finite() {
        return Err(SolveError::NonFinite { t: grid.start() });
    }
    let mut stats = Stats {
        nfev: 1,
        ..Stats::default()
    };
    rhs(grid.start(), &ws.y, &mut ws.k[0]);
    for i in 0..n {
        let t = grid.time(i);
        let t_next = grid.time(i + 1);
        if !ws.k[0].is_finite() {
            return Err(SolveError::NonFinite { t });
        }
        ws.stages(tab, rhs, t, t_next - t, t_next);
        stats.nfev += s - 1;
        stats.steps += 1;
        stats.accepted += 1;
        if !ws.y1.is_finite() {
            return Err(SolveError::NonFinite { t });
        }
        std::mem::swap(&mut ws.y, &mut ws.y1);
        on_step(t_next, &ws.y);
        if i + 1 == n {
            break;
        }
        if tab.is_fsal() {
            ws.k.swap(0, s - 1);
        } else {
            stats.nfev += 1;
            rhs(t_next, &ws.y, &mut ws.k[0]);
        }
    }
    Ok(stats)
}

/// The adaptive loop's extra buffers.
#[derive(Debug, Clone)]
pub(crate) struct AdaptiveWork<S> {
    /// `f(t1, y1)` of an accepted step (non-FSAL methods) / initial-step scratch.
    f1: S,
    /// Error estimate.
    err: S,
    /// Dense output.
    dense: S,
    /// All zeros (the base of the error estimate).
    zero: S,
}

impl<S: State> AdaptiveWork<S> {
    /// Buffers shaped like `like` (finite: the zero state is `like − like`).
    pub(crate) fn new(like: &S) -> Self {
        let mut zero = like.clone();
        zero.set_combination(like, std::iter::once((-1.0, like)));
        Self {
            f1: like.clone(),
            err: like.clone(),
            dense: like.clone(),
            zero,
        }
    }
}

/// Hairer's initial step size (`HINIT` of `dopri5.f`), one evaluation of `rhs`.
///
/// `d₀ = ‖y0‖, d₁ = ‖f0‖` (scaled RMS norms, `sk = atol + rtol·|y0|`);
/// `h = 0.01·d₀/d₁` (or 1e-6 if either is tiny); `d₂ = ‖f(t0 + h, y0 + h·f0) − f0‖ / h`;
/// `h₁ = (0.01 / max(d₁, d₂))^(1/p)`; result `min(100·h, h₁, h_max)`. `tmp` and `df` are
/// scratch.
#[allow(clippy::too_many_arguments)]
fn initial_step<S: ErrorNorm>(
    rhs: &mut impl FnMut(f64, &S, &mut S),
    t0: f64,
    y0: &S,
    f0: &S,
    (tmp, df): (&mut S, &mut S),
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
    tmp.copy_from(y0);
    tmp.add_scaled_assign(&[(dir * h, f0)]);
    rhs(t0 + dir * h, tmp, df);
    df.add_scaled_assign(&[(-1.0, f0)]);
    let der2 = S::scaled_error_norm(df, y0, y0, rtol, atol) / h;
    let der12 = der2.abs().max(dnf.sqrt());
    let h1 = if der12 <= 1e-15 || !der12.is_finite() {
        (h * 1e-3).max(1e-6)
    } else {
        (0.01 / der12).powf(1.0 / f64::from(order))
    };
    (100.0 * h).min(h1).min(h_max)
}

/// Dense output inside an accepted step `t → t + h` at `θ = (τ − t)/h ∈ [0, 1]` into `out`.
///
/// Exact at the endpoints (`θ = 0` gives `y0`, `θ = 1` gives `y1`). `k` are the step's stages
/// (`k[0] = f0`), `f1 = f(t + h, y1)`.
#[allow(clippy::too_many_arguments)]
fn dense_into<S: State>(
    out: &mut S,
    tab: &Tableau,
    theta: f64,
    h: f64,
    y0: &S,
    y1: &S,
    k: &[S],
    f1: &S,
) {
    if theta <= 0.0 {
        out.copy_from(y0);
        return;
    }
    if theta >= 1.0 {
        out.copy_from(y1);
        return;
    }
    out.copy_from(y0);
    let (a, b) = (theta, 1.0 - theta);
    match tab.interpolant() {
        Interpolant::CubicHermite => {
            // Hermite basis: h01 = 3θ² − 2θ³, h10 = θ(1−θ)², h11 = −θ²(1−θ).
            let cy = a * a * (3.0 - 2.0 * a);
            let (w0, w1) = (a * b * b, -a * a * b);
            out.add_scaled_assign(&[(cy, y1), (-cy, y0), (h * w0, &k[0]), (h * w1, f1)]);
        }
        Interpolant::Dopri5 { d } => {
            // Hairer's CONTD5 expanded in y1 − y0 and h·kᵢ; the seventh stage is
            // `f(t + h, y1) = f1`.
            let a2b = a * a * b;
            let a2b2 = a2b * b;
            let mut w = d.map(|di| a2b2 * di);
            w[0] += a * b - a2b;
            w[6] -= a2b;
            let cy = a - a * b + 2.0 * a2b;
            let mut terms: [(f64, &S); 9] = [(0.0, y0); 9];
            terms[0] = (cy, y1);
            terms[1] = (-cy, y0);
            let mut n = 2;
            for (wi, ki) in w.iter().zip(k.iter().take(6).chain(std::iter::once(f1))) {
                if *wi != 0.0 {
                    terms[n] = (h * wi, ki);
                    n += 1;
                }
            }
            out.add_scaled_assign(&terms[..n]);
        }
    }
}

/// What the adaptive loop reports besides the final state.
pub(crate) trait Observer<S> {
    /// The state at output time `t_eval[i]`.
    fn output(&mut self, i: usize, y: &S);
    /// An accepted step ending at `(t, y)`.
    fn accepted(&mut self, t: f64, y: &S);
}

/// The adaptive loop from `(t0, ws.y)` to `t1` (embedded pairs only): `ws.y` holds the final
/// state on success. Dense output at each of `t_eval` goes to `obs.output`, in order.
///
/// # Errors
/// [`SolveError::InvalidInput`] for bad options, a fixed-step tableau or badly ordered output
/// times, [`SolveError::StepSizeTooSmall`], [`SolveError::MaxStepsExceeded`],
/// [`SolveError::NonFinite`].
#[allow(clippy::too_many_arguments)]
pub(crate) fn adaptive<S: ErrorNorm>(
    tab: &Tableau,
    opts: &AdaptiveOptions,
    ws: &mut Work<S>,
    aw: &mut AdaptiveWork<S>,
    rhs: &mut impl FnMut(f64, &S, &mut S),
    (t0, t1): (f64, f64),
    t_eval: &[f64],
    obs: &mut impl Observer<S>,
) -> Result<Stats, SolveError> {
    opts.validate(tab, t0, t1)?;
    check_t_eval(t0, t1, t_eval)?;
    let mut stats = Stats::default();
    if !ws.y.is_finite() {
        return Err(SolveError::NonFinite { t: t0 });
    }
    let span = t1 - t0;
    if span == 0.0 {
        for i in 0..t_eval.len() {
            obs.output(i, &ws.y);
        }
        return Ok(stats);
    }
    let s = tab.stages();
    let fsal = tab.is_fsal();
    let dir = span.signum();
    let h_max = opts.h_max.unwrap_or(f64::INFINITY).min(span.abs());
    let (rtol, atol) = (opts.rtol, opts.atol);

    let mut t = t0;
    rhs(t, &ws.y, &mut ws.k[0]);
    stats.nfev += 1;
    if !ws.k[0].is_finite() {
        return Err(SolveError::NonFinite { t });
    }
    let mut h = match opts.h0 {
        Some(h0) => h0.min(h_max),
        None => {
            stats.nfev += 1;
            let scratch = (&mut ws.tmp, &mut aw.f1);
            let order = tab.order();
            initial_step(rhs, t, &ws.y, &ws.k[0], scratch, order, opts, h_max, dir)
        }
    } * dir;
    let mut control = StepControl::new(opts, tab);
    let mut next_out = 0;
    let mut reject = false;
    loop {
        let (h_step, t_next, last) = admit_step(stats.steps, opts.max_steps, t, h, t1, dir)?;
        h = h_step;
        stats.steps += 1;
        ws.stages(tab, rhs, t, h, t_next);
        stats.nfev += s - 1;
        if !ws.y1.is_finite() {
            return Err(SolveError::NonFinite { t });
        }
        // The error estimate `h·Σ eᵢ·kᵢ` as one combination from an exact zero.
        combine(&mut aw.err, &aw.zero, h, &ws.row_e, &ws.k);
        let err = S::scaled_error_norm(&aw.err, &ws.y, &ws.y1, rtol, atol);
        if !err.is_finite() {
            return Err(SolveError::NonFinite { t });
        }
        let (accepted, mut h_new) = control.decide(err, h);
        if accepted {
            stats.accepted += 1;
            if !fsal {
                stats.nfev += 1;
                rhs(t_next, &ws.y1, &mut aw.f1);
            }
            let f1 = if fsal { &ws.k[s - 1] } else { &aw.f1 };
            if !f1.is_finite() {
                return Err(SolveError::NonFinite { t: t_next });
            }
            while next_out < t_eval.len() && (t_eval[next_out] - t_next) * dir <= 0.0 {
                let theta = if (t_eval[next_out] - t_next) * dir >= 0.0 {
                    1.0
                } else {
                    (t_eval[next_out] - t) / h
                };
                dense_into(&mut aw.dense, tab, theta, h, &ws.y, &ws.y1, &ws.k, f1);
                obs.output(next_out, &aw.dense);
                next_out += 1;
            }
            obs.accepted(t_next, &ws.y1);
            std::mem::swap(&mut ws.y, &mut ws.y1);
            if fsal {
                ws.k.swap(0, s - 1);
            } else {
                std::mem::swap(&mut ws.k[0], &mut aw.f1);
            }
            t = t_next;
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
    Ok(stats)
}
