//! Discrete dynamic movement primitives (Ijspeert, Nakanishi, Hoffmann, Pastor & Schaal,
//! "Dynamical movement primitives", Neural Computation 25, 2013).
//!
//! Per dimension, with phase s, position y, scaled velocity z and duration τ:
//!
//! - canonical system τ ṡ = −α_s s, s(0) = 1, so s(t) = exp(−α_s t / τ);
//! - transformation system τ ż = α_z (β_z (g − y) − z) + f(s),  τ ẏ = z;
//! - forcing term f(s) = k · s · Σᵢ ψᵢ(s) wᵢ / Σᵢ ψᵢ(s), ψᵢ(s) = exp(−hᵢ (s − cᵢ)²),
//!   with k = (g − y₀) / (g_demo − y₀,demo) the spatial scaling of Ijspeert et al. (k = 1 when
//!   reproducing the demonstration, and k = 1 in a dimension whose demonstrated amplitude is
//!   below 1e-9 of the demonstration's extent, where the ratio is undefined), or k = 1 always
//!   ([`DmpScaling::Unscaled`]).
//!
//! Fitting (locally weighted regression, one independent weighted least-squares problem per
//! basis function): from the demonstration's y, ẏ and ÿ (ÿ by central differences of ẏ),
//! f_target(t) = τ² ÿ − α_z (β_z (g − y) − τ ẏ), and
//! wᵢ = Σ_t ψᵢ(s_t) s_t f_target(t) / Σ_t ψᵢ(s_t) s_t².
//!
//! Centres cᵢ = exp(−α_s i / (N − 1)) (equally spaced in time), widths hᵢ = κ / (cᵢ₊₁ − cᵢ)²
//! (h_{N−1} = h_{N−2}, κ = [`DmpConfig::width_scale`]).
//!
//! The forcing term vanishes only as s → 0, so at the end of the demonstrated duration
//! (s = 0.01) a reproduction is near, not at, the goal; integrated for longer it converges to g
//! (the spring–damper is critically damped with natural frequency √(α_z β_z)/τ).

use ode_solvers::{FixedStepper, Method};
use serde::{Deserialize, Serialize};

use crate::demo::{Demonstration, MotionModel, check_rollout_args};
use crate::error::BaselineError;

/// How a re-targeted rollout scales the forcing term per dimension.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum DmpScaling {
    /// Ijspeert et al.'s k = (g − y₀) / (g_demo − y₀,demo) per dimension. Ill-conditioned when a
    /// dimension's demonstrated amplitude is small: a new start then magnifies the shape.
    #[default]
    PerAxis,
    /// k = 1: the demonstrated forcing term unchanged, only the spring's goal moves.
    Unscaled,
}

/// Hyper-parameters of a discrete DMP.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DmpConfig {
    /// Number of Gaussian basis functions N (15).
    pub n_basis: usize,
    /// Spring constant α_z (25).
    pub alpha_z: f64,
    /// Damping ratio term β_z (α_z / 4 = 6.25: critically damped).
    pub beta_z: f64,
    /// Canonical decay α_s; the default −ln 0.01 ≈ 4.605 makes s(τ) = 0.01.
    pub alpha_s: f64,
    /// RK4 steps per output step of a rollout (1).
    pub substeps: usize,
    /// Width factor κ of the basis functions: hᵢ = κ / (cᵢ₊₁ − cᵢ)² (4: on LASA Sshape, GShape,
    /// Angle and Snake it gave 3–8× lower reproduction MSE than κ = 1, and lower than κ = 2, 8,
    /// 16; see `docs/baselines.md` in the repository).
    pub width_scale: f64,
    /// Forcing-term scaling of re-targeted rollouts ([`DmpScaling::PerAxis`]).
    #[serde(default)]
    pub scaling: DmpScaling,
}

impl Default for DmpConfig {
    /// N = 15, α_z = 25, β_z = 6.25, α_s = −ln 0.01, κ = 4, one RK4 step per output step,
    /// per-axis scaling.
    fn default() -> Self {
        Self {
            n_basis: 15,
            alpha_z: 25.0,
            beta_z: 25.0 / 4.0,
            alpha_s: -(0.01_f64.ln()),
            substeps: 1,
            width_scale: 4.0,
            scaling: DmpScaling::PerAxis,
        }
    }
}

impl DmpConfig {
    fn check(&self) -> Result<(), BaselineError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if self.n_basis < 2 {
            return Err(BaselineError::InvalidConfig(
                "a DMP needs at least 2 basis functions".into(),
            ));
        }
        if !(pos(self.alpha_z) && pos(self.beta_z) && pos(self.alpha_s) && pos(self.width_scale)) {
            return Err(BaselineError::InvalidConfig(
                "α_z, β_z, α_s and width_scale must be positive".into(),
            ));
        }
        if self.substeps == 0 {
            return Err(BaselineError::InvalidConfig(
                "substeps must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// One discrete DMP fitted to one demonstration (all d dimensions share the phase).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dmp {
    config: DmpConfig,
    dim: usize,
    /// Duration τ = (T − 1) dt of the demonstration.
    tau: f64,
    start: Vec<f64>,
    goal: Vec<f64>,
    /// The demonstration's initial velocity (z₀ = τ ẏ₀).
    start_velocity: Vec<f64>,
    centers: Vec<f64>,
    widths: Vec<f64>,
    /// `d × N` row-major: weights of dimension i in row i.
    weights: Vec<f64>,
    /// Per-dimension extent of the demonstration (for the degenerate-amplitude rule).
    extent: Vec<f64>,
}

impl Dmp {
    /// Fits a DMP to one demonstration in ℝ^`dim` (goal = its last sample, start = its first,
    /// τ = its duration).
    ///
    /// # Errors
    /// [`BaselineError::InvalidDemo`] for a malformed demonstration (fewer than 3 samples, …),
    /// [`BaselineError::InvalidConfig`] for a bad config.
    pub fn fit(
        demo: &Demonstration<'_>,
        dim: usize,
        config: &DmpConfig,
    ) -> Result<Self, BaselineError> {
        config.check()?;
        let t_len = demo.check(dim, 0, 3)?;
        let dt = demo.dt;
        let tau = (t_len - 1) as f64 * dt;
        let n = config.n_basis;
        let centers: Vec<f64> = (0..n)
            .map(|i| (-config.alpha_s * i as f64 / (n - 1) as f64).exp())
            .collect();
        let mut widths: Vec<f64> = centers
            .windows(2)
            .map(|c| config.width_scale / (c[1] - c[0]).powi(2))
            .collect();
        widths.push(widths[n - 2]);
        let start = demo.position(0, dim).to_vec();
        let goal = demo.position(t_len - 1, dim).to_vec();
        let start_velocity = demo.velocities[..dim].to_vec();
        let mut extent = vec![0.0; dim];
        for (i, e) in extent.iter_mut().enumerate() {
            let (lo, hi) = (0..t_len)
                .map(|k| demo.positions[k * dim + i])
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                });
            *e = hi - lo;
        }
        let phase: Vec<f64> = (0..t_len)
            .map(|k| (-config.alpha_s * k as f64 * dt / tau).exp())
            .collect();
        let psi: Vec<f64> = phase
            .iter()
            .flat_map(|&s| {
                centers
                    .iter()
                    .zip(&widths)
                    .map(move |(c, h)| (-h * (s - c).powi(2)).exp())
            })
            .collect();
        let mut weights = vec![0.0; dim * n];
        let vel = |k: usize, i: usize| demo.velocities[k * dim + i];
        for i in 0..dim {
            let g = goal[i];
            let mut num = vec![0.0; n];
            let mut den = vec![0.0; n];
            for k in 0..t_len {
                // Central differences inside, one-sided at the ends (numpy.gradient's rule).
                let acc = if k == 0 {
                    (vel(1, i) - vel(0, i)) / dt
                } else if k == t_len - 1 {
                    (vel(k, i) - vel(k - 1, i)) / dt
                } else {
                    (vel(k + 1, i) - vel(k - 1, i)) / (2.0 * dt)
                };
                let y = demo.positions[k * dim + i];
                let f_target =
                    tau * tau * acc - config.alpha_z * (config.beta_z * (g - y) - tau * vel(k, i));
                let s = phase[k];
                for b in 0..n {
                    let p = psi[k * n + b];
                    num[b] += p * s * f_target;
                    den[b] += p * s * s;
                }
            }
            for b in 0..n {
                weights[i * n + b] = if den[b] > 1e-300 {
                    num[b] / den[b]
                } else {
                    0.0
                };
            }
        }
        if weights.iter().any(|w| !w.is_finite()) {
            return Err(BaselineError::Numerical(
                "DMP weights are not finite".into(),
            ));
        }
        Ok(Self {
            config: *config,
            dim,
            tau,
            start,
            goal,
            start_velocity,
            centers,
            widths,
            weights,
            extent,
        })
    }

    /// The demonstration's start y₀.
    pub fn start(&self) -> &[f64] {
        &self.start
    }

    /// The goal g (the demonstration's last sample).
    pub fn goal(&self) -> &[f64] {
        &self.goal
    }

    /// The duration τ of the demonstration (s).
    pub fn duration(&self) -> f64 {
        self.tau
    }

    /// The LWR weights, `d × N` row-major.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The configuration it was fitted with.
    pub fn config(&self) -> &DmpConfig {
        &self.config
    }

    /// The phase s(t) = exp(−α_s t / τ).
    pub fn phase(&self, t: f64) -> f64 {
        (-self.config.alpha_s * t / self.tau).exp()
    }

    /// The unscaled forcing term s · Σψᵢwᵢ/Σψᵢ of dimension `i` at phase `s`.
    ///
    /// # Panics
    /// If `i >= dim`.
    #[track_caller]
    pub fn forcing(&self, i: usize, s: f64) -> f64 {
        assert!(i < self.dim, "forcing: dimension {i} out of range");
        let n = self.config.n_basis;
        let (mut num, mut den) = (0.0, 0.0);
        for b in 0..n {
            let p = (-self.widths[b] * (s - self.centers[b]).powi(2)).exp();
            num += p * self.weights[i * n + b];
            den += p;
        }
        if den > 1e-300 { s * num / den } else { 0.0 }
    }

    /// Rolls out from `start` towards `goal` (re-targeting), `steps` steps of `dt`, with the
    /// demonstration's τ: RK4 on (y, z) with the phase s(t) evaluated exactly. The initial scaled
    /// velocity is z₀ = k ⊙ τ ẏ₀,demo. Returns `(steps + 1) × d` row-major.
    ///
    /// # Errors
    /// [`BaselineError::InvalidArgument`] for a bad start, goal or dt;
    /// [`BaselineError::Numerical`] if the state becomes non-finite.
    pub fn rollout_to(
        &self,
        start: &[f64],
        goal: &[f64],
        dt: f64,
        steps: usize,
    ) -> Result<Vec<f64>, BaselineError> {
        let d = self.dim;
        check_rollout_args(d, start, dt)?;
        check_rollout_args(d, goal, dt)?;
        let k: Vec<f64> = (0..d)
            .map(|i| {
                let amp = self.goal[i] - self.start[i];
                if self.config.scaling == DmpScaling::Unscaled {
                    1.0
                } else if amp.abs() > 1e-9 * self.extent[i].max(f64::MIN_POSITIVE) {
                    (goal[i] - start[i]) / amp
                } else {
                    1.0
                }
            })
            .collect();
        let c = self.config;
        let tau = self.tau;
        let mut state = vec![0.0; 2 * d];
        state[..d].copy_from_slice(start);
        for i in 0..d {
            state[d + i] = k[i] * tau * self.start_velocity[i];
        }
        let rhs = |t: f64, y: &[f64], dy: &mut [f64]| {
            let s = self.phase(t);
            for i in 0..d {
                dy[i] = y[d + i] / tau;
                dy[d + i] = (c.alpha_z * (c.beta_z * (goal[i] - y[i]) - y[d + i])
                    + k[i] * self.forcing(i, s))
                    / tau;
            }
        };
        let mut stepper = FixedStepper::new(Method::Rk4.tableau(), 2 * d);
        let mut out = Vec::with_capacity((steps + 1) * d);
        out.extend_from_slice(start);
        let h = dt / c.substeps as f64;
        for step in 0..steps {
            for sub in 0..c.substeps {
                let t = step as f64 * dt + sub as f64 * h;
                stepper.step(rhs, t, &mut state, h);
            }
            if state.iter().any(|v| !v.is_finite()) {
                return Err(BaselineError::Numerical(format!(
                    "DMP state not finite at step {}",
                    step + 1
                )));
            }
            out.extend_from_slice(&state[..d]);
        }
        Ok(out)
    }
}

impl MotionModel for Dmp {
    fn dim(&self) -> usize {
        self.dim
    }

    /// Time-indexed: from `start` to this DMP's goal, with its τ (see [`Dmp::rollout_to`]).
    fn rollout(&self, start: &[f64], dt: f64, steps: usize) -> Result<Vec<f64>, BaselineError> {
        self.rollout_to(start, &self.goal, dt, steps)
    }
}

/// One DMP per demonstration (DMPs model a single trajectory).
///
/// As a [`MotionModel`] it rolls out the DMP whose demonstrated start is nearest (Euclidean) to
/// the requested start, re-targeted to that start and to its own goal: the generalisation
/// protocol of the comparison. For reproduction, roll out `dmps()[n]` from demonstration n's start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DmpSet {
    dmps: Vec<Dmp>,
}

impl DmpSet {
    /// The DMPs, in demonstration order.
    pub fn dmps(&self) -> &[Dmp] {
        &self.dmps
    }

    /// Index of the DMP whose start is nearest to `start`.
    ///
    /// # Panics
    /// If the set is empty or `start.len()` differs from the dimension.
    #[track_caller]
    pub fn nearest(&self, start: &[f64]) -> usize {
        let d2 = |a: &[f64]| {
            a.iter()
                .zip(start)
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f64>()
        };
        assert!(!self.dmps.is_empty(), "nearest: the DMP set is empty");
        assert_eq!(start.len(), self.dmps[0].dim, "nearest: wrong dimension");
        (0..self.dmps.len())
            .min_by(|&a, &b| d2(self.dmps[a].start()).total_cmp(&d2(self.dmps[b].start())))
            .unwrap_or(0)
    }
}

impl MotionModel for DmpSet {
    fn dim(&self) -> usize {
        self.dmps.first().map_or(0, |d| d.dim)
    }

    fn rollout(&self, start: &[f64], dt: f64, steps: usize) -> Result<Vec<f64>, BaselineError> {
        if self.dmps.is_empty() {
            return Err(BaselineError::InvalidArgument(
                "the DMP set is empty".into(),
            ));
        }
        check_rollout_args(self.dim(), start, dt)?;
        self.dmps[self.nearest(start)].rollout(start, dt, steps)
    }
}

/// Fits one DMP per demonstration.
///
/// # Errors
/// [`BaselineError::InvalidArgument`] if there is no demonstration; the errors of
/// [`Dmp::fit`], tagged with the demonstration's index.
pub fn fit_dmps(
    demos: &[Demonstration<'_>],
    dim: usize,
    config: &DmpConfig,
) -> Result<DmpSet, BaselineError> {
    if demos.is_empty() {
        return Err(BaselineError::InvalidArgument("no demonstrations".into()));
    }
    let dmps = demos
        .iter()
        .enumerate()
        .map(|(n, demo)| {
            Dmp::fit(demo, dim, config).map_err(|e| match e {
                BaselineError::InvalidDemo { problem, .. } => {
                    BaselineError::InvalidDemo { demo: n, problem }
                }
                other => other,
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(DmpSet { dmps })
}
