//! Rollouts: integrate the learned system ẋ = f(x) in time from a start point.

use serde::{Deserialize, Serialize};

use crate::ds::{DiffeoDs, JacobianMode};
use ode_solvers::{FixedStepper, Method};

use crate::DsError;

/// The time integrator of a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TimeStepper {
    /// x ← x + dt f(x), as the LASA evaluations do.
    #[default]
    Euler,
    /// Classic RK4 in time (four queries per step).
    Rk4,
}

/// Settings of a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RolloutConfig {
    /// Time integrator.
    pub stepper: TimeStepper,
    /// Time step (the demonstration's dt for LASA).
    pub dt: f64,
    /// Number of steps at most (a LASA demonstration's length minus one).
    pub steps: usize,
    /// Stop early once ‖x − x*‖ < this.
    pub stop_radius: Option<f64>,
    /// How f is computed.
    pub mode: JacobianMode,
}

impl RolloutConfig {
    /// Euler with `dt` for `steps` steps, no early stop, `Tangent` mode.
    pub fn euler(dt: f64, steps: usize) -> Self {
        Self {
            stepper: TimeStepper::Euler,
            dt,
            steps,
            stop_radius: None,
            mode: JacobianMode::Tangent,
        }
    }
}

/// A rolled-out trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Rollout {
    /// Dimension d.
    pub dim: usize,
    /// States x₀, x₁, …, row-major (len = (steps + 1) · d).
    pub states: Vec<f64>,
    /// Whether the stop radius was reached (always false without one).
    pub reached_target: bool,
}

impl Rollout {
    /// Number of states.
    pub fn len(&self) -> usize {
        self.states.len() / self.dim
    }

    /// True if there are no states (never, for a successful rollout).
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// State `i`.
    pub fn state(&self, i: usize) -> &[f64] {
        &self.states[i * self.dim..(i + 1) * self.dim]
    }

    /// The last state.
    pub fn last(&self) -> &[f64] {
        self.state(self.len() - 1)
    }
}

impl TimeStepper {
    /// The Runge–Kutta method of the time stepper.
    fn method(self) -> Method {
        match self {
            TimeStepper::Euler => Method::Euler,
            TimeStepper::Rk4 => Method::Rk4Classic,
        }
    }
}

impl RolloutConfig {
    pub(crate) fn check(&self) -> Result<(), DsError> {
        if self.dt.is_finite() && self.dt > 0.0 {
            Ok(())
        } else {
            Err(DsError::InvalidConfig(format!(
                "rollout dt must be positive, got {}",
                self.dt
            )))
        }
    }
}

impl DiffeoDs {
    /// Whether `x` is inside the stop radius of `config` around x* (never without one).
    fn within_stop_radius(&self, x: &[f64], config: &RolloutConfig) -> bool {
        config.stop_radius.is_some_and(|r| {
            x.iter()
                .zip(self.target())
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt()
                < r
        })
    }

    /// Integrates ẋ = f(x) from `x0`.
    ///
    /// # Errors
    /// A non-positive or non-finite `dt`; a bad start point; a failed query.
    pub fn rollout(&self, x0: &[f64], config: &RolloutConfig) -> Result<Rollout, DsError> {
        let d = self.dim();
        config.check()?;
        self.flow().check_point(x0, "rollout start")?;
        let mut ws = self.workspace();
        let mut stepper = FixedStepper::new(config.stepper.method().tableau(), d);
        let mut states = Vec::with_capacity((config.steps + 1) * d);
        states.extend_from_slice(x0);
        let mut x = x0.to_vec();
        let near = |x: &[f64]| self.within_stop_radius(x, config);
        let mut reached = near(&x);
        let mut failure = None;
        for _ in 0..config.steps {
            if reached {
                break;
            }
            // The system is autonomous: the stepper's time argument is unused.
            stepper.step(
                |_t, xs, dx| {
                    if failure.is_none()
                        && let Err(e) = self.velocity_into(xs, config.mode, dx, &mut ws)
                    {
                        failure = Some(e);
                    }
                },
                0.0,
                &mut x,
                config.dt,
            );
            if let Some(e) = failure {
                return Err(e);
            }
            states.extend_from_slice(&x);
            reached = near(&x);
        }
        Ok(Rollout {
            dim: d,
            states,
            reached_target: reached,
        })
    }

    /// Rollouts from many starts at once (n × d row-major `starts`), advanced in lockstep so
    /// that every time step evaluates f for all running starts in batched solves (one per
    /// chunk of [`DiffeoDs::batch_chunk`] starts). Each start stops on its own once inside the stop
    /// radius.
    /// The result equals [`DiffeoDs::rollout`] per start to rounding.
    ///
    /// # Errors
    /// As [`DiffeoDs::rollout`], for the first failing start.
    pub fn rollouts(
        &self,
        starts: &[f64],
        config: &RolloutConfig,
    ) -> Result<Vec<Rollout>, DsError> {
        let d = self.dim();
        crate::flow::check_batch(starts, d)?;
        config.check()?;
        for x0 in starts.chunks_exact(d) {
            self.flow().check_point(x0, "rollout start")?;
        }
        let near = |x: &[f64]| self.within_stop_radius(x, config);
        let mut out: Vec<Rollout> = starts
            .chunks_exact(d)
            .map(|x0| Rollout {
                dim: d,
                states: x0.to_vec(),
                reached_target: near(x0),
            })
            .collect();
        let tableau = config.stepper.method().tableau();
        // One workspace (and its cached N(x*, t)) and one stepper for the whole rollout; the
        // stepper is rebuilt only when a start stops and the state shrinks.
        let mut ws = self.workspace();
        let mut stepper = FixedStepper::new(tableau.clone(), starts.len());
        let (mut running, mut x) = (Vec::new(), Vec::new());
        for _ in 0..config.steps {
            running.clear();
            running.extend((0..out.len()).filter(|&i| !out[i].reached_target));
            if running.is_empty() {
                break;
            }
            x.clear();
            for &i in &running {
                x.extend_from_slice(out[i].last());
            }
            if stepper.dim() != x.len() {
                stepper = FixedStepper::new(tableau.clone(), x.len());
            }
            let mut failure = None;
            stepper.step(
                |_t, xs, dx| {
                    if failure.is_some() {
                        return;
                    }
                    let chunk = self.batch_chunk() * d;
                    for (xc, oc) in xs.chunks(chunk).zip(dx.chunks_mut(chunk)) {
                        if let Err(e) = self.velocities_with(xc, config.mode, oc, &mut ws) {
                            failure = Some(e);
                            return;
                        }
                    }
                },
                0.0,
                &mut x,
                config.dt,
            );
            if let Some(e) = failure {
                return Err(e);
            }
            for (&i, xi) in running.iter().zip(x.chunks_exact(d)) {
                out[i].states.extend_from_slice(xi);
                out[i].reached_target = near(xi);
            }
        }
        Ok(out)
    }
}
