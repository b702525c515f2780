//! A moved goal at run time: the learned system translated so that its equilibrium sits at a
//! new goal x*' instead of the trained target x*.
//!
//! The moved system is f'(x) = f((x − x*') + x*) (evaluated in that order), with the Lyapunov function V'(x) = V((x − x*') + x*)
//! (design notes §7, the affine conjugation with A = I). A translation conjugates the whole
//! system, y* = φ_1⁻¹(x*) included, so the guarantee carries over unchanged: every path of f'
//! is a path of f shifted by x*' − x*, and V' falls along it exactly as V does along the
//! original. This holds for a pinned flow and an unpinned one alike. At x = x*' the shifted
//! point is x* bit for bit (x*' − x*' = 0), so f'(x*') = f(x*) bit for bit: for a pinned flow
//! (φ_1(x*) = x*) exactly zero in the tangent, variational and autograd modes (backward-jacobian:
//! to rounding, ~1e-17), for an unpinned one zero to solver rounding.
//!
//! **What it does not keep.** The motion keeps its shape and its offset from the goal: it is the
//! trained motion carried along rigidly. Anything fixed in the world is not carried along: the
//! shape relative to obstacles (a path that went round an obstacle now passes beside where it
//! was), workspace and joint limits (a shifted path may leave the reachable space), and the
//! region of the state space that the demonstrations covered (the field is only as good as the
//! data near the shifted start). For a pose model (state (p, r)) a shift of r moves the goal
//! orientation to q* ⊗ Exp(r*'), and the log map's domain ‖r − r*' + r*‖ < π moves with it.

use crate::DsError;
use crate::ds::{DiffeoDs, JacobianMode};
use crate::rollout::{Rollout, RolloutConfig};
use crate::stability::{PathCheck, check_paths};

/// A learned system with its equilibrium moved to a new goal by a translation (see the module
/// docs for what it keeps and what it does not).
///
/// ```
/// # use diffeo_ds::neural_field::{Activation, Network, NetworkSpec};
/// # use diffeo_ds::{DiffeoDs, Flow, Integration, JacobianMode, LatentDynamics, MovedGoal};
/// let target = vec![0.0, 0.0];
/// let net = Network::new(NetworkSpec::mlp(2, 2, 8, Activation::Tanh)).unwrap();
/// let flow = Flow::pinned(net, Integration::default(), target.clone()).unwrap();
/// let ds = DiffeoDs::new(flow, LatentDynamics::identity(2), target).unwrap();
/// let moved = MovedGoal::new(&ds, vec![0.3, -0.2]).unwrap();
/// assert_eq!(moved.velocity(&[0.3, -0.2], JacobianMode::Tangent).unwrap(), [0.0, 0.0]);
/// assert!(MovedGoal::new(&ds, vec![0.3]).is_err()); // wrong dimension
/// ```
#[derive(Debug, Clone)]
pub struct MovedGoal<'a> {
    ds: &'a DiffeoDs,
    goal: Vec<f64>,
}

impl<'a> MovedGoal<'a> {
    /// The system `ds` moved so that its equilibrium is `goal` (model coordinates).
    ///
    /// # Errors
    /// [`DsError::DimensionMismatch`] if `goal` does not have d entries;
    /// [`DsError::NonFinite`] if it holds NaN or ±∞.
    pub fn new(ds: &'a DiffeoDs, goal: Vec<f64>) -> Result<Self, DsError> {
        if goal.len() != ds.dim() {
            return Err(DsError::DimensionMismatch {
                what: "moved goal",
                expected: ds.dim(),
                got: goal.len(),
            });
        }
        if !goal.iter().all(|v| v.is_finite()) {
            return Err(DsError::NonFinite { what: "moved goal" });
        }
        Ok(Self { ds, goal })
    }

    /// The new goal x*' (the equilibrium of f').
    pub fn goal(&self) -> &[f64] {
        &self.goal
    }

    /// The system it moves.
    pub fn ds(&self) -> &'a DiffeoDs {
        self.ds
    }

    /// (x − x*') + x*: a point of the moved system in the original system's coordinates.
    pub fn to_original(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .zip(&self.goal)
            .zip(self.ds.target())
            .map(|((x, g), t)| (x - g) + t)
            .collect()
    }

    /// (z − x*) + x*': a point of the original system in the moved system's coordinates.
    pub fn from_original(&self, z: &[f64]) -> Vec<f64> {
        z.iter()
            .zip(self.ds.target())
            .zip(&self.goal)
            .map(|((z, t), g)| (z - t) + g)
            .collect()
    }

    /// Checks a point's length (its values are checked by the system's own query).
    fn check_len(&self, x: &[f64], what: &'static str) -> Result<(), DsError> {
        if x.len().is_multiple_of(self.ds.dim()) {
            Ok(())
        } else {
            Err(DsError::DimensionMismatch {
                what,
                expected: self.ds.dim(),
                got: x.len(),
            })
        }
    }

    /// f'(x) = f((x − x*') + x*).
    ///
    /// # Errors
    /// As [`DiffeoDs::velocity`].
    pub fn velocity(&self, x: &[f64], mode: JacobianMode) -> Result<Vec<f64>, DsError> {
        if x.len() != self.ds.dim() {
            return Err(DsError::DimensionMismatch {
                what: "query point",
                expected: self.ds.dim(),
                got: x.len(),
            });
        }
        self.ds.velocity(&self.to_original(x), mode)
    }

    /// V'(x) = V((x − x*') + x*) and its derivative along f'.
    ///
    /// # Errors
    /// As [`DiffeoDs::lyapunov`].
    pub fn lyapunov(&self, x: &[f64]) -> Result<(f64, f64), DsError> {
        if x.len() != self.ds.dim() {
            return Err(DsError::DimensionMismatch {
                what: "query point",
                expected: self.ds.dim(),
                got: x.len(),
            });
        }
        self.ds.lyapunov(&self.to_original(x))
    }

    /// Integrates ẋ = f'(x) from `x0`: the original system's rollout from (x0 − x*') + x*,
    /// shifted back (the stop radius is measured from x*').
    ///
    /// # Errors
    /// As [`DiffeoDs::rollout`].
    pub fn rollout(&self, x0: &[f64], config: &RolloutConfig) -> Result<Rollout, DsError> {
        if x0.len() != self.ds.dim() {
            return Err(DsError::DimensionMismatch {
                what: "rollout start",
                expected: self.ds.dim(),
                got: x0.len(),
            });
        }
        let path = self.ds.rollout(&self.to_original(x0), config)?;
        Ok(self.shift_back(path, x0))
    }

    /// [`DiffeoDs::rollouts`] of the moved system (n × d row-major starts).
    ///
    /// # Errors
    /// As [`DiffeoDs::rollouts`].
    pub fn rollouts(
        &self,
        starts: &[f64],
        config: &RolloutConfig,
    ) -> Result<Vec<Rollout>, DsError> {
        self.check_len(starts, "rollout starts")?;
        let paths = self.ds.rollouts(&self.to_original_batch(starts), config)?;
        Ok(paths
            .into_iter()
            .zip(starts.chunks_exact(self.ds.dim()))
            .map(|(p, x0)| self.shift_back(p, x0))
            .collect())
    }

    /// [`check_paths`] of the moved system: convergence to x*', V' falling at every step. The
    /// reported starts are in the moved coordinates; distances and V ratios are the original
    /// system's, which a translation leaves unchanged.
    ///
    /// # Errors
    /// As [`check_paths`].
    pub fn check_paths(
        &self,
        starts: &[f64],
        config: &RolloutConfig,
        chunk: usize,
    ) -> Result<Vec<PathCheck>, DsError> {
        self.check_len(starts, "rollout starts")?;
        let mut checks = check_paths(self.ds, &self.to_original_batch(starts), config, chunk)?;
        for (c, x0) in checks.iter_mut().zip(starts.chunks_exact(self.ds.dim())) {
            c.start = x0.to_vec();
        }
        Ok(checks)
    }

    /// [`MovedGoal::to_original`] row by row.
    fn to_original_batch(&self, xs: &[f64]) -> Vec<f64> {
        xs.chunks_exact(self.ds.dim())
            .flat_map(|x| self.to_original(x))
            .collect()
    }

    /// A rollout of the original system in the moved coordinates, starting at `x0` itself
    /// (the round trip through the original coordinates may change its last bit).
    fn shift_back(&self, path: Rollout, x0: &[f64]) -> Rollout {
        let mut states: Vec<f64> = path
            .states
            .chunks_exact(path.dim)
            .flat_map(|z| self.from_original(z))
            .collect();
        states[..x0.len()].copy_from_slice(x0);
        Rollout { states, ..path }
    }
}
