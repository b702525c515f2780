//! The `f64` hot path: in-place right-hand sides `rhs(t, &y, &mut dy)` on slices, with a
//! workspace allocated once at construction and reused by every step and every solve. The
//! loops are the crate's one stepper ([`crate::stepper`] internally), over fixed-size arrays
//! for dimensions 1–8 (each combination unrolled and kept in registers) and over `Vec<f64>`
//! buffers above; the arithmetic, so the result, is the same either way.

use crate::stepper::{self, AdaptiveWork, Observer, Work};
use crate::{AdaptiveOptions, ErrorNorm, FixedSteps, SolveError, Stats, Tableau};

/// The stepper's view of a slice right-hand side on the buffers' state type.
#[inline]
fn on_state<S: AsRef<[f64]> + AsMut<[f64]>>(
    mut rhs: impl FnMut(f64, &[f64], &mut [f64]),
) -> impl FnMut(f64, &S, &mut S) {
    move |t, y, dy| rhs(t, y.as_ref(), dy.as_mut())
}

/// A state buffer as a slice (arrays and vectors alike).
#[inline]
fn view<S: AsRef<[f64]>>(s: &S) -> &[f64] {
    s.as_ref()
}

/// A state buffer as a mutable slice.
#[inline]
fn view_mut<S: AsMut<[f64]>>(s: &mut S) -> &mut [f64] {
    s.as_mut()
}

/// Stage and adaptive buffers of one state type (a [`FixedStepper`] leaves the adaptive ones,
/// four states, unused).
#[derive(Debug, Clone)]
struct Buffers<S> {
    ws: Work<S>,
    aw: AdaptiveWork<S>,
}

impl<S: ErrorNorm> Buffers<S> {
    fn new(tab: &Tableau, zero: S) -> Self {
        Self {
            ws: Work::new(tab, &zero),
            aw: AdaptiveWork::new(&zero),
        }
    }
}

/// The buffers for a dimension: arrays up to 8, vectors above.
#[derive(Debug, Clone)]
enum ByDim {
    D1(Buffers<[f64; 1]>),
    D2(Buffers<[f64; 2]>),
    D3(Buffers<[f64; 3]>),
    D4(Buffers<[f64; 4]>),
    D5(Buffers<[f64; 5]>),
    D6(Buffers<[f64; 6]>),
    D7(Buffers<[f64; 7]>),
    D8(Buffers<[f64; 8]>),
    Any(Buffers<Vec<f64>>),
}

/// Runs `$body` with `$b` bound to the buffers, whichever their state type.
macro_rules! with_buffers {
    ($bufs:expr, $b:ident => $body:expr) => {
        match $bufs {
            ByDim::D1($b) => $body,
            ByDim::D2($b) => $body,
            ByDim::D3($b) => $body,
            ByDim::D4($b) => $body,
            ByDim::D5($b) => $body,
            ByDim::D6($b) => $body,
            ByDim::D7($b) => $body,
            ByDim::D8($b) => $body,
            ByDim::Any($b) => $body,
        }
    };
}

impl ByDim {
    fn new(tab: &Tableau, dim: usize) -> Self {
        match dim {
            1 => Self::D1(Buffers::new(tab, [0.0; 1])),
            2 => Self::D2(Buffers::new(tab, [0.0; 2])),
            3 => Self::D3(Buffers::new(tab, [0.0; 3])),
            4 => Self::D4(Buffers::new(tab, [0.0; 4])),
            5 => Self::D5(Buffers::new(tab, [0.0; 5])),
            6 => Self::D6(Buffers::new(tab, [0.0; 6])),
            7 => Self::D7(Buffers::new(tab, [0.0; 7])),
            8 => Self::D8(Buffers::new(tab, [0.0; 8])),
            n => Self::Any(Buffers::new(tab, vec![0.0; n])),
        }
    }

    fn dim(&self) -> usize {
        with_buffers!(self, b => view(&b.ws.y).len())
    }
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
    bufs: ByDim,
}

impl FixedStepper {
    /// A stepper for `tab` and states of length `dim`.
    pub fn new(tab: Tableau, dim: usize) -> Self {
        Self {
            bufs: ByDim::new(&tab, dim),
            tab,
        }
    }

    /// The tableau.
    pub fn tableau(&self) -> &Tableau {
        &self.tab
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.bufs.dim()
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
        with_buffers!(&mut self.bufs, b => {
            let mut rhs = on_state(rhs);
            let ws = &mut b.ws;
            view_mut(&mut ws.y).copy_from_slice(y);
            rhs(t, &ws.y, &mut ws.k[0]);
            ws.stages(&self.tab, &mut rhs, t, h, t + h);
            y.copy_from_slice(view(&ws.y1));
        })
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
        with_buffers!(&mut self.bufs, b => {
            let ws = &mut b.ws;
            view_mut(&mut ws.y).copy_from_slice(y);
            let result = stepper::fixed(&self.tab, ws, &mut on_state(rhs), &grid, |_, _| {});
            y.copy_from_slice(view(&ws.y));
            result
        })
    }
}

/// Writes dense output rows into the caller's buffer.
struct Rows<'a> {
    out: &'a mut [f64],
    dim: usize,
}

impl<S: AsRef<[f64]>> Observer<S> for Rows<'_> {
    #[inline]
    fn output(&mut self, i: usize, y: &S) {
        self.out[i * self.dim..(i + 1) * self.dim].copy_from_slice(view(y));
    }
    #[inline]
    fn accepted(&mut self, _t: f64, _y: &S) {}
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
    bufs: ByDim,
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
        Ok(Self {
            bufs: ByDim::new(&tab, dim),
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
        self.bufs.dim()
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
        with_buffers!(&mut self.bufs, b => {
            view_mut(&mut b.ws.y).copy_from_slice(y);
            let stats = stepper::adaptive(
                &self.tab,
                &self.opts,
                &mut b.ws,
                &mut b.aw,
                &mut on_state(rhs),
                (t0, t1),
                t_eval,
                &mut Rows { out, dim },
            )?;
            y.copy_from_slice(view(&b.ws.y));
            Ok(stats)
        })
    }
}
