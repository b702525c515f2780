//! The sections of [`TrainSettings`](super::TrainSettings), one per thing they configure: each
//! with its defaults and its own checks. A section of a settings file may leave out any key:
//! it takes the default.

use anyhow::{Result, bail};
use diffeo_ds::neural_field::Activation;
use diffeo_ds::ode_solvers::Method;
use serde::{Deserialize, Serialize};

use super::kinds::{
    ArchitectureKind, AttemptSelection, MonitorKind, PrecisionKind, Sampling, Schedule,
};
use crate::names;

/// Units per hidden layer of the speed MLP by default.
pub const DEFAULT_SPEED_WIDTH: usize = 32;

/// `[network]`: the velocity field v(t, x) and the learned speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetworkSettings {
    /// Network shape of the velocity field: `mlp`, `resnet` or `resnet-ln`.
    #[serde(with = "names::by_name")]
    pub architecture: ArchitectureKind,
    /// Hidden layers (MLP) or residual blocks (ResNet).
    pub layers: usize,
    /// Units per hidden layer.
    pub width: usize,
    /// Hidden activation (`tanh`, `softplus`, `sigmoid`, `elu`, `sin`, `swish`).
    #[serde(with = "names::by_name")]
    pub activation: Activation,
    /// Start from the identity flow (zero output layer) instead of a random field.
    pub zero_init: bool,
    /// Hidden layers of a learned speed s(x) = exp(σ(x)) multiplying f, σ an MLP with the
    /// field's activation (0 = no learned speed; needs `trajectory.weight = 0` or a
    /// `trajectory.window`).
    pub speed_layers: usize,
    /// Units per hidden layer of the speed MLP.
    pub speed_width: usize,
}

impl Default for NetworkSettings {
    fn default() -> Self {
        Self {
            architecture: ArchitectureKind::Mlp,
            layers: 3,
            width: 64,
            activation: Activation::Tanh,
            zero_init: false,
            speed_layers: 0,
            speed_width: DEFAULT_SPEED_WIDTH,
        }
    }
}

impl NetworkSettings {
    /// # Errors
    /// No layers, no width or a speed MLP without width.
    pub fn validate(&self) -> Result<()> {
        if self.layers == 0 || self.width == 0 {
            bail!("network.layers and network.width must be at least 1");
        }
        if self.speed_width == 0 {
            bail!("network.speed_width must be at least 1");
        }
        Ok(())
    }
}

/// `[system]`: the flow φ (its Runge–Kutta integration and its pinning) and the latent system
/// ẏ = −k (y − y*) it carries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SystemSettings {
    /// Runge–Kutta method of the flow (torchdiffeq names: `rk4`, `dopri5`, …); fixed steps.
    #[serde(with = "names::by_name")]
    pub method: Method,
    /// Steps of the flow over t ∈ [0, 1].
    pub steps: usize,
    /// Pin the flow at the target, v(t, x) = N(x, t) − N(x*, t), so that φ_t(x*) = x* and
    /// y* = x*; otherwise the latent target is shifted to y* = φ_1⁻¹(x*).
    pub pinned: bool,
    /// Gain k of the latent system, k > 0: the rate at which every motion decays into the
    /// target (Df(x*) = −k I with the pinned flow).
    pub latent_gain: f64,
}

impl Default for SystemSettings {
    fn default() -> Self {
        Self {
            method: Method::Rk4,
            steps: 10,
            pinned: true,
            latent_gain: 1.0,
        }
    }
}

impl SystemSettings {
    /// # Errors
    /// No steps; a gain that is not positive.
    pub fn validate(&self) -> Result<()> {
        if self.steps == 0 {
            bail!("system.steps must be at least 1");
        }
        if !(self.latent_gain.is_finite() && self.latent_gain > 0.0) {
            bail!(
                "system.latent_gain must be positive, got {}",
                self.latent_gain
            );
        }
        Ok(())
    }
}

/// `[data]`: the pairs (x, ẋ) of each Adam step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DataSettings {
    /// How the pairs are chosen: `stratified` (a fresh draw of `points_per_demo` pairs from
    /// every demonstration's samples each step, at a stride with a random offset) or `fixed`
    /// (`points_per_demo` evenly spaced pairs chosen once, with `batch_size` minibatches of
    /// them).
    #[serde(with = "names::by_name")]
    pub sampling: Sampling,
    /// Training points per demonstration and step (`stratified`) or in all (`fixed`).
    pub points_per_demo: usize,
    /// Minibatch size of the `fixed` sampling (0 = all its pairs every step).
    pub batch_size: usize,
}

impl Default for DataSettings {
    fn default() -> Self {
        Self {
            sampling: Sampling::Stratified,
            points_per_demo: 20,
            batch_size: 0,
        }
    }
}

impl DataSettings {
    /// # Errors
    /// Points per demonstration outside 2..=1000.
    pub fn validate(&self) -> Result<()> {
        if self.points_per_demo < 2 || self.points_per_demo > 1000 {
            bail!(
                "data.points_per_demo must be in 2..=1000 (LASA demos have 1000 samples), got {}",
                self.points_per_demo
            );
        }
        Ok(())
    }
}

/// `[optimiser]`: Adam, its schedule and its stopping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OptimiserSettings {
    /// Adam steps.
    pub iterations: usize,
    /// Base learning rate.
    pub learning_rate: f64,
    /// Learning-rate schedule: `constant` or `cosine` (decay to `final_lr_fraction`).
    #[serde(with = "names::by_name")]
    pub schedule: Schedule,
    /// Learning rate at the last iteration of the cosine schedule, as a fraction of the base
    /// rate.
    pub final_lr_fraction: f64,
    /// Gradient-norm clip (0 = none).
    pub grad_clip: f64,
    /// Adam's decoupled weight decay.
    pub weight_decay: f64,
    /// Polyak averaging factor β of the parameters (0 = none): the monitor scores, and
    /// training keeps, the moving average θ̄ ← β θ̄ + (1 − β) θ of the steps' parameters.
    pub average: f64,
    /// Wall-clock budget of the training in seconds (0 = none: `iterations` decides).
    pub budget_seconds: f64,
    /// Scalar type of the loss and gradient's solves: `f64` or `f32` (half the memory
    /// traffic; the parameters, Adam, evaluation and the saved model stay f64; not with a
    /// learned speed).
    #[serde(with = "names::by_name")]
    pub precision: PrecisionKind,
}

impl Default for OptimiserSettings {
    fn default() -> Self {
        Self {
            iterations: 1200,
            learning_rate: 1e-3,
            schedule: Schedule::Constant,
            final_lr_fraction: 0.05,
            grad_clip: 10.0,
            weight_decay: 0.0,
            average: 0.0,
            budget_seconds: 0.0,
            precision: PrecisionKind::F32,
        }
    }
}

impl OptimiserSettings {
    /// # Errors
    /// The first value out of its range, naming the range.
    pub fn validate(&self) -> Result<()> {
        let lr = self.learning_rate;
        if !(lr.is_finite() && lr > 0.0) {
            bail!(
                "optimiser.learning_rate (--lr) must be a finite number > 0, e.g. 1e-3; got {lr}"
            );
        }
        let fraction = self.final_lr_fraction;
        if !(fraction.is_finite() && (0.0..=1.0).contains(&fraction)) {
            bail!("optimiser.final_lr_fraction must be in [0, 1], got {fraction}");
        }
        if !(self.grad_clip.is_finite() && self.grad_clip >= 0.0) {
            bail!(
                "optimiser.grad_clip must be ≥ 0 (0 = no clipping), got {}",
                self.grad_clip
            );
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            bail!(
                "optimiser.weight_decay must be ≥ 0, got {}",
                self.weight_decay
            );
        }
        if !(self.average == 0.0 || (self.average > 0.0 && self.average < 1.0)) {
            bail!(
                "optimiser.average must lie in (0, 1) (0 = none), got {}",
                self.average
            );
        }
        if !(self.budget_seconds.is_finite() && self.budget_seconds >= 0.0) {
            bail!(
                "optimiser.budget_seconds must be ≥ 0 (0 = none), got {}",
                self.budget_seconds
            );
        }
        Ok(())
    }
}

/// `[trajectory]`: the trajectory term added to the velocity loss, the squared error of the
/// system's closed-form solution from each training demonstration's start against the
/// demonstration (`diffeo_ds::trajectory_loss`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrajectorySettings {
    /// Weight of the term (0 = velocity loss only).
    pub weight: f64,
    /// Times per demonstration and step at which the term compares (stratified).
    pub points_per_demo: usize,
    /// Matching window in samples: each predicted point is compared with the nearest
    /// demonstration sample within this many of its time (0 = the sample at that time; see
    /// `diffeo_ds::TrajectoryLoss`).
    pub window: usize,
    /// Weight of the path part relative to the index-aligned part (0 = none; both are scaled
    /// by `weight`): the squared distance from each predicted point to the nearest sample
    /// anywhere along its demonstration.
    pub path_weight: f64,
}

impl Default for TrajectorySettings {
    fn default() -> Self {
        Self {
            weight: 1.0,
            points_per_demo: 20,
            window: 0,
            path_weight: 1.0,
        }
    }
}

impl TrajectorySettings {
    /// # Errors
    /// A negative weight; no points.
    pub fn validate(&self) -> Result<()> {
        if !(self.weight.is_finite() && self.weight >= 0.0) {
            bail!(
                "trajectory.weight must be ≥ 0 (0 = off), got {}",
                self.weight
            );
        }
        if !(self.path_weight.is_finite() && self.path_weight >= 0.0) {
            bail!(
                "trajectory.path_weight must be ≥ 0 (0 = none), got {}",
                self.path_weight
            );
        }
        if self.points_per_demo == 0 {
            bail!("trajectory.points_per_demo must be at least 1");
        }
        Ok(())
    }
}

/// `[monitor]`: what keeps the best parameters, and how often it looks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MonitorSettings {
    /// `rollout` (the MSE of the evaluation's Euler rollouts from the training
    /// demonstrations' starts), `rollout-area` (the swept error area of the same rollouts),
    /// `solution` (the same MSE for the system's closed-form solution from the same starts,
    /// without the time stepper and far cheaper) or `loss` (the velocity loss on a fixed
    /// subset of 100 pairs per demonstration).
    #[serde(with = "names::by_name")]
    pub criterion: MonitorKind,
    /// Evaluate the criterion every this many steps and keep the best parameters.
    pub eval_every: usize,
}

impl Default for MonitorSettings {
    fn default() -> Self {
        Self {
            criterion: MonitorKind::Solution,
            eval_every: 100,
        }
    }
}

impl MonitorSettings {
    /// # Errors
    /// Evaluating every 0 steps.
    pub fn validate(&self) -> Result<()> {
        if self.eval_every == 0 {
            bail!("monitor.eval_every must be at least 1");
        }
        Ok(())
    }
}

/// `[attempts]`: the seeds a run trains, restarts after a collapse, and how the kept one is
/// chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AttemptSettings {
    /// Seeds trained per run, at least 1: attempt i starts from seed `seed + i · 1000003`,
    /// and the attempt whose rollouts from the training demonstrations score best by
    /// `select_by` is kept; restarts on collapse come after these. Each attempt costs a full
    /// training.
    pub count: usize,
    /// How attempts are compared: `rollout` (the rollouts' MSE) or `rollout-area` (their
    /// swept error area; 2-D only).
    #[serde(with = "names::by_name")]
    pub select_by: AttemptSelection,
    /// Successive halving over the attempts: every attempt trains this many Adam steps, and
    /// only the one that then scores best by `select_by` (by its best parameters so far)
    /// trains the rest of `optimiser.iterations`; the kept model is the one a run of that
    /// attempt's seed alone gives. 0 (or at least the iterations) trains every attempt fully.
    pub select_after: usize,
    /// Restarts from a new seed (at most) when training collapses: when the rollout error on
    /// the training demonstrations exceeds `collapse_fraction` × their mean squared distance
    /// from the target. Of all attempts, the one that scores best by `select_by` is kept.
    pub restarts: usize,
    /// The collapse threshold of `restarts`, as a fraction of the demonstrations' spread.
    pub collapse_fraction: f64,
}

impl Default for AttemptSettings {
    fn default() -> Self {
        Self {
            count: 2,
            select_by: AttemptSelection::RolloutArea,
            select_after: 0,
            restarts: 0,
            collapse_fraction: 0.1,
        }
    }
}

impl AttemptSettings {
    /// # Errors
    /// No attempts; a collapse threshold that is not positive.
    pub fn validate(&self) -> Result<()> {
        if self.count == 0 {
            bail!("attempts.count (--attempts) must be at least 1");
        }
        if !(self.collapse_fraction.is_finite() && self.collapse_fraction > 0.0) {
            bail!(
                "attempts.collapse_fraction must be positive, got {}",
                self.collapse_fraction
            );
        }
        Ok(())
    }
}
