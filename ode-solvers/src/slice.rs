//! The `f64` hot path: in-place right-hand sides `rhs(t, &y, &mut dy)` on slices, with a
//! workspace allocated once at construction and reused by every step and every solve.

use crate::options::{StepControl, admit_step, grid_time, next_step_after_accept};
use crate::solve::{check_t_eval, finish_initial_step, interpolation_weights};
use crate::state::{combine_into, rms_scaled_norm};
use crate::{AdaptiveOptions, FixedSteps, Interpolant, SolveError, Stats, Tableau};

/// Stage buffers for one tableau and one state dimension.
#[derive(Debug, Clone)]
struct Workspace {
    dim: usize,
    /// Sparse rows of `a` (stage `i` at index `i`), `b` and the error weights `e`.
    rows: Vec<SparseRow>,
    row_b: SparseRow,
    row_e: SparseRow,
    /// `s·dim` stage derivatives, stage `i` at `i·dim..(i+1)·dim`.
    k: Vec<f64>,
    /// Stage argument / scratch.
    tmp: Vec<f64>,
    /// Candidate new state.
    y1: Vec<f64>,
}

impl Workspace {
    fn new(tab: &Tableau, dim: usize) -> Self {
        let s = tab.stages();
        Self {
            dim,
            rows: tab.a.iter().map(|r| sparse_row(r, dim)).collect(),
            row_b: sparse_row(&tab.b, dim),
            row_e: tab
                .b_err
                .as_deref()
                .map(|e| sparse_row(e, dim))
                .unwrap_or_default(),
            k: vec![0.0; s * dim],
            tmp: vec![0.0; dim],
            y1: vec![0.0; dim],
        }
    }

    /// Stages 2..s and `y1` given `k[0..dim] = f(t, y)`; `s − 1` evaluations. FSAL methods
    /// evaluate their last stage at `(t_next, y1)`.
    fn stages(
        &mut self,
        tab: &Tableau,
        rhs: &mut impl FnMut(f64, &[f64], &mut [f64]),
        t: f64,
        y: &[f64],
        h: f64,
        t_next: f64,
    ) {
        let (dim, s) = (self.dim, tab.stages());
        let explicit = if tab.fsal { s - 1 } else { s };
        for i in 1..explicit {
            combine(&mut self.tmp, Some(y), h, &self.rows[i], &self.k);
            let (_, rest) = self.k.split_at_mut(i * dim);
            rhs(t + tab.c[i] * h, &self.tmp, &mut rest[..dim]);
        }
        combine(&mut self.y1, Some(y), h, &self.row_b, &self.k);
        if tab.fsal {
            let (_, last) = self.k.split_at_mut((s - 1) * dim);
            rhs(t_next, &self.y1, last);
        }
    }
}

/// The non-zero weights of one tableau row with the offsets of their stages in the stage
/// buffer: `(j·dim, wⱼ)`.
type SparseRow = Vec<(usize, f64)>;

fn sparse_row(w: &[f64], dim: usize) -> SparseRow {
    w.iter()
        .enumerate()
        .filter(|(_, w)| **w != 0.0)
        .map(|(j, w)| (j * dim, *w))
        .collect()
}

/// `out ← base + h·Σ wⱼ·kⱼ` over the stage buffer `k` (`base = None`: from zero). Accumulates
/// left to right per component, in the same order as the generic path, so both give identical
/// bits. Small dimensions (1–8) run a fully unrolled copy of the loop.
#[inline]
fn combine(out: &mut [f64], base: Option<&[f64]>, h: f64, row: &[(usize, f64)], k: &[f64]) {
    match out.len() {
        1 => combine_fixed::<1>(out, base, h, row, k),
        2 => combine_fixed::<2>(out, base, h, row, k),
        3 => combine_fixed::<3>(out, base, h, row, k),
        4 => combine_fixed::<4>(out, base, h, row, k),
        5 => combine_fixed::<5>(out, base, h, row, k),
        6 => combine_fixed::<6>(out, base, h, row, k),
        7 => combine_fixed::<7>(out, base, h, row, k),
        8 => combine_fixed::<8>(out, base, h, row, k),
        dim => {
            match base {
                Some(b) => out.copy_from_slice(b),
                None => out.fill(0.0),
            }
            for (off, w) in row {
                let c = h * w;
                for (o, x) in out.iter_mut().zip(&k[*off..off + dim]) {
                    *o += c * x;
                }
            }
        }
    }
}

#[inline]
fn combine_fixed<const N: usize>(
    out: &mut [f64],
    base: Option<&[f64]>,
    h: f64,
    row: &[(usize, f64)],
    k: &[f64],
) {
    let out: &mut [f64; N] = out.try_into().expect("length checked by the caller");
    *out = match base {
        Some(b) => b.try_into().expect("state length"),
        None => [0.0; N],
    };
    for (off, w) in row {
        let c = h * w;
        let x: &[f64; N] = k[*off..off + N].try_into().expect("stage length");
        for i in 0..N {
            out[i] += c * x[i];
        }
    }
}

fn all_finite(x: &[f64]) -> bool {
    x.iter().all(|v| v.is_finite())
}

/// Fixed-step solver on `f64` slices with a reusable workspace (no allocation after `new`).
///
/// ```
/// use ode_solvers::{FixedStepper, FixedSteps, Method};
/// let mut stepper = FixedStepper::new(Method::Rk4.tableau(), 2);
/// let mut y = [1.0, 0.0];
/// // Harmonic oscillator y'' = −y for one period.
/// let rhs = |_t: f64, y: &[f64], dy: &mut [f64]| { dy[0] = y[1]; dy[1] = -y[0]; };
/// let stats = stepper.solve(rhs, 0.0, std::f64::consts::TAU, &mut y, FixedSteps::Count(100)).unwrap();
/// assert!((y[0] - 1.0).abs() < 1e-5 && y[1].abs() < 1e-5);
/// assert_eq!(stats.nfev, 400);
/// ```
#[derive(Debug, Clone)]
pub struct FixedStepper {
    tab: Tableau,
    ws: Workspace,
}

impl FixedStepper {
    /// A stepper for `tab` and states of length `dim`.
    pub fn new(tab: Tableau, dim: usize) -> Self {
        Self {
            ws: Workspace::new(&tab, dim),
            tab,
        }
    }

    /// The tableau.
    pub fn tableau(&self) -> &Tableau {
        &self.tab
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.ws.dim
    }

    /// One step `y ← y(t + h)` in place (`s` evaluations, no allocation, no finiteness check).
    ///
    /// # Panics
    /// If `y.len() != self.dim()`.
    #[track_caller]
    pub fn step(
        &mut self,
        mut rhs: impl FnMut(f64, &[f64], &mut [f64]),
        t: f64,
        y: &mut [f64],
        h: f64,
    ) {
        assert_eq!(
            y.len(),
            self.ws.dim,
            "state length must equal the stepper's dim"
        );
        let dim = self.ws.dim;
        rhs(t, y, &mut self.ws.k[..dim]);
        self.ws.stages(&self.tab, &mut rhs, t, y, h, t + h);
        y.copy_from_slice(&self.ws.y1);
    }

    /// Fixed-step solve from `(t0, y)` to `t1`; `y` holds the final state on success.
    ///
    /// # Errors
    /// As [`crate::solve_fixed`]. On error `y` holds the last finite step point.
    ///
    /// # Panics
    /// If `y.len() != self.dim()`.
    #[track_caller]
    pub fn solve(
        &mut self,
        mut rhs: impl FnMut(f64, &[f64], &mut [f64]),
        t0: f64,
        t1: f64,
        y: &mut [f64],
        steps: FixedSteps,
    ) -> Result<Stats, SolveError> {
        assert_eq!(
            y.len(),
            self.ws.dim,
            "state length must equal the stepper's dim"
        );
        let (n, h_nominal) = steps.plan(t0, t1)?;
        if !all_finite(y) {
            return Err(SolveError::NonFinite { t: t0 });
        }
        let (dim, s) = (self.ws.dim, self.tab.stages());
        let mut stats = Stats {
            nfev: 1,
            ..Stats::default()
        };
        rhs(t0, y, &mut self.ws.k[..dim]);
        for i in 0..n {
            let t = grid_time(t0, t1, h_nominal, i, n);
            let t_next = grid_time(t0, t1, h_nominal, i + 1, n);
            if !all_finite(&self.ws.k[..dim]) {
                return Err(SolveError::NonFinite { t });
            }
            self.ws
                .stages(&self.tab, &mut rhs, t, y, t_next - t, t_next);
            stats.nfev += s - 1;
            stats.steps += 1;
            stats.accepted += 1;
            if !all_finite(&self.ws.y1) {
                return Err(SolveError::NonFinite { t });
            }
            y.copy_from_slice(&self.ws.y1);
            if i + 1 == n {
                break;
            }
            if self.tab.fsal {
                self.ws.k.copy_within((s - 1) * dim..s * dim, 0);
            } else {
                stats.nfev += 1;
                rhs(t_next, y, &mut self.ws.k[..dim]);
            }
        }
        Ok(stats)
    }
}

/// Adaptive solver on `f64` slices with a reusable workspace: after [`AdaptiveSolver::new`]
/// neither steps nor solves allocate.
///
/// ```
/// use ode_solvers::{AdaptiveOptions, AdaptiveSolver, Method};
/// let mut solver = AdaptiveSolver::new(Method::Dopri5.tableau(), 1, AdaptiveOptions::with_tol(1e-9, 1e-12)).unwrap();
/// let mut y = [1.0];
/// let stats = solver.solve(|_t, y, dy| dy[0] = -y[0], 0.0, 1.0, &mut y).unwrap();
/// assert!((y[0] - (-1.0f64).exp()).abs() < 1e-9);
/// assert!(stats.accepted > 0);
/// ```
#[derive(Debug, Clone)]
pub struct AdaptiveSolver {
    tab: Tableau,
    ws: Workspace,
    opts: AdaptiveOptions,
    /// Error estimate scratch.
    err: Vec<f64>,
    /// `f(t1, y1)` of the accepted step (non-FSAL methods) / HINIT scratch.
    f1: Vec<f64>,
    /// The current state (start of the step being attempted); swapped with the candidate on
    /// acceptance.
    ycur: Vec<f64>,
}

impl AdaptiveSolver {
    /// A solver for the embedded pair `tab`, states of length `dim`, and `opts`
    /// (`opts.trajectory` is ignored: use [`AdaptiveSolver::solve_at`] for output).
    ///
    /// # Errors
    /// [`SolveError::InvalidInput`] for a fixed-step tableau or invalid options.
    pub fn new(tab: Tableau, dim: usize, opts: AdaptiveOptions) -> Result<Self, SolveError> {
        opts.validate(&tab, 0.0, 1.0)?;
        Ok(Self {
            ws: Workspace::new(&tab, dim),
            tab,
            opts,
            err: vec![0.0; dim],
            f1: vec![0.0; dim],
            ycur: vec![0.0; dim],
        })
    }

    /// The options.
    pub fn options(&self) -> &AdaptiveOptions {
        &self.opts
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.ws.dim
    }

    /// Adaptive solve from `(t0, y)` to `t1`; `y` holds the final state on success and is left
    /// unchanged on error.
    ///
    /// # Errors
    /// As [`crate::solve_adaptive`].
    ///
    /// # Panics
    /// If `y.len() != self.dim()`.
    #[track_caller]
    pub fn solve(
        &mut self,
        rhs: impl FnMut(f64, &[f64], &mut [f64]),
        t0: f64,
        t1: f64,
        y: &mut [f64],
    ) -> Result<Stats, SolveError> {
        self.solve_at(rhs, t0, t1, y, &[], &mut [])
    }

    /// Adaptive solve that also writes the state at each of `t_eval` (ordered from `t0` towards
    /// `t1`) into `out` (row `i` at `i·dim..(i+1)·dim`) by dense output.
    ///
    /// # Errors
    /// As [`crate::solve_adaptive_at`].
    ///
    /// # Panics
    /// If `y.len() != self.dim()` or `out.len() != t_eval.len() · dim`.
    #[track_caller]
    #[allow(clippy::too_many_lines)]
    pub fn solve_at(
        &mut self,
        mut rhs: impl FnMut(f64, &[f64], &mut [f64]),
        t0: f64,
        t1: f64,
        y: &mut [f64],
        t_eval: &[f64],
        out: &mut [f64],
    ) -> Result<Stats, SolveError> {
        let dim = self.ws.dim;
        assert_eq!(y.len(), dim, "state length must equal the solver's dim");
        assert_eq!(
            out.len(),
            t_eval.len() * dim,
            "out must hold t_eval.len() · dim values"
        );
        let opts = &self.opts;
        opts.validate(&self.tab, t0, t1)?;
        check_t_eval(t0, t1, t_eval)?;
        let mut stats = Stats::default();
        if !all_finite(y) {
            return Err(SolveError::NonFinite { t: t0 });
        }
        let span = t1 - t0;
        if span == 0.0 {
            for row in out.chunks_exact_mut(dim.max(1)) {
                row.copy_from_slice(y);
            }
            return Ok(stats);
        }
        let s = self.tab.stages();
        let fsal = self.tab.fsal;
        let dir = span.signum();
        let h_max = opts.h_max.unwrap_or(f64::INFINITY).min(span.abs());
        let (rtol, atol) = (opts.rtol, opts.atol);

        let mut t = t0;
        self.ycur.copy_from_slice(y);
        rhs(t, y, &mut self.ws.k[..dim]);
        stats.nfev += 1;
        if !all_finite(&self.ws.k[..dim]) {
            return Err(SolveError::NonFinite { t });
        }
        let mut h = match opts.h0 {
            Some(h0) => h0.min(h_max),
            None => {
                stats.nfev += 1;
                let f0 = &self.ws.k[..dim];
                let dny = rms_scaled_norm(&*y, &*y, &*y, rtol, atol).powi(2);
                let dnf = rms_scaled_norm(f0, &*y, &*y, rtol, atol).powi(2);
                let h = if dnf <= 1e-10 || dny <= 1e-10 {
                    1e-6
                } else {
                    (dny / dnf).sqrt() * 0.01
                };
                let h = h.min(h_max);
                combine_into(&mut self.ws.tmp, y, &[(dir * h, f0)]);
                rhs(t + dir * h, &self.ws.tmp, &mut self.f1);
                for (d, f0i) in self.f1.iter_mut().zip(f0) {
                    *d -= f0i;
                }
                let der2 = rms_scaled_norm(&self.f1, &*y, &*y, rtol, atol) / h;
                finish_initial_step(h, der2, dnf, self.tab.order, h_max)
            }
        } * dir;
        let mut control = StepControl::new(opts, &self.tab);
        let mut next_out = 0;
        let mut reject = false;
        loop {
            let (h_step, t_next, last) = admit_step(stats.steps, opts.max_steps, t, h, t1, dir)?;
            h = h_step;
            stats.steps += 1;
            self.ws
                .stages(&self.tab, &mut rhs, t, &self.ycur, h, t_next);
            stats.nfev += s - 1;
            if !all_finite(&self.ws.y1) {
                return Err(SolveError::NonFinite { t });
            }
            combine(&mut self.err, None, h, &self.ws.row_e, &self.ws.k);
            let err = rms_scaled_norm(&self.err, &self.ycur, &self.ws.y1, rtol, atol);
            if !err.is_finite() {
                return Err(SolveError::NonFinite { t });
            }
            let (accepted, mut h_new) = control.decide(err, h);
            if accepted {
                stats.accepted += 1;
                if !fsal {
                    stats.nfev += 1;
                    rhs(t_next, &self.ws.y1, &mut self.f1);
                }
                let f1 = if fsal {
                    &self.ws.k[(s - 1) * dim..]
                } else {
                    &self.f1[..]
                };
                if !all_finite(f1) {
                    return Err(SolveError::NonFinite { t: t_next });
                }
                while next_out < t_eval.len() && (t_eval[next_out] - t_next) * dir <= 0.0 {
                    let row = &mut out[next_out * dim..(next_out + 1) * dim];
                    let theta = if (t_eval[next_out] - t_next) * dir >= 0.0 {
                        1.0
                    } else {
                        (t_eval[next_out] - t) / h
                    };
                    self.dense_into(row, theta, h, f1);
                    next_out += 1;
                }
                std::mem::swap(&mut self.ycur, &mut self.ws.y1);
                if fsal {
                    self.ws.k.copy_within((s - 1) * dim..s * dim, 0);
                } else {
                    self.ws.k[..dim].copy_from_slice(&self.f1);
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
        y.copy_from_slice(&self.ycur);
        Ok(stats)
    }

    /// Dense output of the step just accepted (`self.ycur → self.ws.y1`, stages in `self.ws.k`,
    /// `f1 = f(t1, y1)`) at `θ`.
    fn dense_into(&self, row: &mut [f64], theta: f64, h: f64, f1: &[f64]) {
        if theta <= 0.0 {
            row.copy_from_slice(&self.ycur);
            return;
        }
        if theta >= 1.0 {
            row.copy_from_slice(&self.ws.y1);
            return;
        }
        let dim = self.ws.dim;
        let w = interpolation_weights(&self.tab, theta);
        for (i, r) in row.iter_mut().enumerate() {
            let (y0, y1) = (self.ycur[i], self.ws.y1[i]);
            let mut v = y0 + w.cy * y1 - w.cy * y0;
            match self.tab.interpolant {
                Interpolant::CubicHermite => {
                    v += h * w.w0 * self.ws.k[i];
                    v += h * w.w1 * f1[i];
                }
                Interpolant::Dopri5 { .. } => {
                    for (j, wj) in w.stage.iter().enumerate() {
                        if *wj != 0.0 {
                            v += h * wj * self.ws.k[j * dim + i];
                        }
                    }
                }
            }
            *r = v;
        }
    }
}
