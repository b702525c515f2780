//! The `f64` hot path: in-place right-hand sides `rhs(t, &y, &mut dy)` on slices, with a
//! workspace allocated once at construction and reused by every step and every solve. The
//! loops are the crate's one stepper ([`crate::stepper`] internally) over `Vec<f64>` buffers.

use crate::stepper::{self, AdaptiveWork, Observer, Work};
use crate::{AdaptiveOptions, FixedSteps, SolveError, Stats, Tableau};

/// The stepper's view of a slice right-hand side (`Vec<f64>` buffers deref to slices).
#[inline]
fn on_vecs(
    mut rhs: impl FnMut(f64, &[f64], &mut [f64]),
) -> impl FnMut(f64, &Vec<f64>, &mut Vec<f64>) {
    move |t, y, dy| rhs(t, y, dy)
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
    ws: Work<Vec<f64>>,
}

impl FixedStepper {
    /// A stepper for `tab` and states of length `dim`.
    pub fn new(tab: Tableau, dim: usize) -> Self {
        Self {
            ws: Work::new(&tab, &vec![0.0; dim]),
            tab,
        }
    }

    /// The tableau.
    pub fn tableau(&self) -> &Tableau {
        &self.tab
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.ws.y.len()
    }

    /// One step `y ← y(t + h)` in place (`s` evaluations, no allocation, no finiteness check).
    ///
    /// # Panics
    /// If `y.len() != self.dim()`.
    #[track_caller]
    pub fn step(
        &mut self,
        rhs: impl FnMut(f64, &[f64], &mut [f64]),
        t: f64,
        y: &mut [f64],
        h: f64,
    ) {
        assert_eq!(
            y.len(),
            self.dim(),
            "state length must equal the stepper's dim"
        );
        let mut rhs = on_vecs(rhs);
        let ws = &mut self.ws;
        ws.y.copy_from_slice(y);
        rhs(t, &ws.y, &mut ws.k[0]);
        ws.stages(&self.tab, &mut rhs, t, h, t + h);
        y.copy_from_slice(&ws.y1);
    }

    /// Fixed-step solve from `(t0, y)` to `t1` over [`FixedSteps::grid`]; `y` holds the final
    /// state on success.
    ///
    /// # Errors
    /// As [`crate::solve_fixed`]. On error `y` holds the last finite step point.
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
        steps: FixedSteps,
    ) -> Result<Stats, SolveError> {
        assert_eq!(
            y.len(),
            self.dim(),
            "state length must equal the stepper's dim"
        );
        let grid = steps.grid(t0, t1)?;
        self.ws.y.copy_from_slice(y);
        let result = stepper::fixed(&self.tab, &mut self.ws, &mut on_vecs(rhs), &grid, |_, _| {});
        y.copy_from_slice(&self.ws.y);
        result
    }
}

/// Writes dense output rows into the caller's buffer.
struct Rows<'a> {
    out: &'a mut [f64],
    dim: usize,
}

impl Observer<Vec<f64>> for Rows<'_> {
    #[inline]
    fn output(&mut self, i: usize, y: &Vec<f64>) {
        self.out[i * self.dim..(i + 1) * self.dim].copy_from_slice(y);
    }
    #[inline]
    fn accepted(&mut self, _t: f64, _y: &Vec<f64>) {}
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
    ws: Work<Vec<f64>>,
    aw: AdaptiveWork<Vec<f64>>,
    opts: AdaptiveOptions,
}

impl AdaptiveSolver {
    /// A solver for the embedded pair `tab`, states of length `dim`, and `opts`
    /// (`opts.trajectory` is ignored: use [`AdaptiveSolver::solve_at`] for output).
    ///
    /// # Errors
    /// [`SolveError::InvalidInput`] for a fixed-step tableau or invalid options.
    pub fn new(tab: Tableau, dim: usize, opts: AdaptiveOptions) -> Result<Self, SolveError> {
        opts.validate(&tab, 0.0, 1.0)?;
        let zero = vec![0.0; dim];
        Ok(Self {
            ws: Work::new(&tab, &zero),
            aw: AdaptiveWork::new(&zero),
            tab,
            opts,
        })
    }

    /// The options.
    pub fn options(&self) -> &AdaptiveOptions {
        &self.opts
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.ws.y.len()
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
    pub fn solve_at(
        &mut self,
        rhs: impl FnMut(f64, &[f64], &mut [f64]),
        t0: f64,
        t1: f64,
        y: &mut [f64],
        t_eval: &[f64],
        out: &mut [f64],
    ) -> Result<Stats, SolveError> {
        let dim = self.dim();
        assert_eq!(y.len(), dim, "state length must equal the solver's dim");
        assert_eq!(
            out.len(),
            t_eval.len() * dim,
            "out must hold t_eval.len() · dim values"
        );
        self.ws.y.copy_from_slice(y);
        let stats = stepper::adaptive(
            &self.tab,
            &self.opts,
            &mut self.ws,
            &mut self.aw,
            &mut on_vecs(rhs),
            (t0, t1),
            t_eval,
            &mut Rows { out, dim },
        )?;
        y.copy_from_slice(&self.ws.y);
        Ok(stats)
    }
}
