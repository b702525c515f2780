//! The settings of [`train`](fn@crate::train): which pairs each step sees ([`Minibatch`]), what
//! selects the kept parameters ([`Monitor`]), and the rest of [`TrainConfig`].

use neural_field::LrSchedule;
use neural_field::trainer::{Every, Rollback, TrainerConfig, WeightDecay};
use serde::{Deserialize, Serialize};

use crate::DsError;
use crate::ds::DiffeoDs;
use crate::trajectory::TrajectoryLoss;

/// The scalar type of the training tape: the solves of the loss and its gradient run in it,
/// while the master parameters, Adam, evaluation and the saved model stay f64.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// f64 throughout (the default).
    #[default]
    F64,
    /// The tape in f32: the parameters rounded to f32 on it, the gradient accumulated in f64.
    F32,
}

impl Precision {
    /// The precision of the scalar type `T`.
    pub fn of<T: neural_field::Real>() -> Self {
        if std::any::TypeId::of::<T>() == std::any::TypeId::of::<f32>() {
            Self::F32
        } else {
            Self::F64
        }
    }

    /// Its name, `f64` or `f32`.
    pub fn name(self) -> &'static str {
        match self {
            Self::F64 => "f64",
            Self::F32 => "f32",
        }
    }

    /// Checks that `ds` can train in this precision.
    ///
    /// # Errors
    /// [`DsError::Unsupported`] for a learned speed in f32 (its network runs on an f64 tape
    /// only).
    pub fn check_system(self, ds: &DiffeoDs) -> Result<(), DsError> {
        if self == Self::F32 && ds.speed_network().is_some() {
            return Err(DsError::Unsupported {
                what: "a learned speed",
                precision: self,
            });
        }
        Ok(())
    }
}

impl std::str::FromStr for Precision {
    type Err = DsError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [Self::F64, Self::F32]
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                DsError::InvalidConfig(format!("unknown precision `{s}`; valid: f64, f32"))
            })
    }
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which pairs each Adam step sees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Minibatch {
    /// Every pair, every step.
    Full,
    /// `size` pairs per step, drawn without replacement from a reshuffled order (epochs).
    Shuffled {
        /// Pairs per step.
        size: usize,
    },
    /// A fresh stratified draw every step: from each demonstration of length T, the rows
    /// o, o + s, …, with stride s = ⌊T / per_demo⌋ and a random offset o ∈ [0, s).
    Stratified {
        /// Pairs drawn from each demonstration per step.
        per_demo: usize,
    },
}

/// What decides which parameters [`train`](fn@crate::train) keeps (and what patience watches).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Monitor {
    /// The training loss (or the validation loss, when given) on a fixed subset of at most
    /// `points_per_demo` evenly spaced pairs per demonstration (`None`: every pair).
    Loss {
        /// Pairs per demonstration in the fixed subset.
        points_per_demo: Option<usize>,
    },
    /// The evaluation protocol itself: the mean index-aligned squared error of explicit Euler
    /// rollouts from each training demonstration's start, with its dt and length, against the
    /// demonstration. Needs demonstrations with a sampling interval
    /// ([`crate::TrainingData::from_demos`]).
    Rollout,
    /// The swept error area of the same rollouts against the demonstrations (mean over the
    /// demonstrations; 2-D only): the evaluation's SEA, which scores the path more than the
    /// timing.
    RolloutArea,
    /// The same error as `Rollout` for the system's closed-form solution from each start at
    /// the demonstration's times ([`crate::solution_error`]): no time-stepping error, and a
    /// fraction of the cost. Needs a diagonal latent gain and no learned speed.
    Solution,
}

/// Settings of [`train`](fn@crate::train).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Number of Adam steps (at most; see `budget_seconds`).
    pub iterations: usize,
    /// Wall-clock budget: stop after the step that exceeds it (`None`: no budget).
    pub budget_seconds: Option<f64>,
    /// Base learning rate.
    pub learning_rate: f64,
    /// Learning-rate schedule.
    pub schedule: LrSchedule,
    /// Which pairs each step sees.
    pub minibatch: Minibatch,
    /// Clip the gradient's Euclidean norm to this (none if `None`).
    pub grad_clip: Option<f64>,
    /// Adam's decoupled weight decay.
    pub weight_decay: f64,
    /// Seed of the minibatch draws.
    pub seed: u64,
    /// Evaluate the monitored criterion every this many iterations, keeping the best
    /// parameters seen.
    pub eval_every: usize,
    /// What selects the kept parameters.
    pub monitor: Monitor,
    /// Stop after this many evaluations without improvement of the monitored criterion.
    pub patience: Option<usize>,
    /// Consecutive non-finite steps tolerated (each rolls back and halves the rate).
    pub max_retries: usize,
    /// Threads (and batch shards) for the gradient; results are bit-for-bit reproducible for
    /// a given value.
    pub threads: usize,
    /// A trajectory term added to the velocity loss (see [`crate::trajectory_loss`]); needs
    /// demonstrations with a sampling interval and a diagonal latent gain.
    pub trajectory: Option<TrajectoryLoss>,
    /// Polyak averaging of the parameters with this factor β: the monitor scores, and
    /// training keeps, the moving average θ̄ ← β θ̄ + (1 − β) θ (see
    /// `neural_field::trainer::TrainerConfig::average`).
    pub average: Option<f64>,
    /// The scalar type of the loss and gradient's tape (missing in a file: f64).
    pub precision: Precision,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            iterations: 1000,
            budget_seconds: None,
            learning_rate: 5e-3,
            schedule: LrSchedule::Cosine {
                final_fraction: 0.05,
            },
            minibatch: Minibatch::Full,
            grad_clip: Some(10.0),
            weight_decay: 0.0,
            seed: 0,
            eval_every: 25,
            monitor: Monitor::Loss {
                points_per_demo: None,
            },
            patience: None,
            max_retries: 8,
            threads: 2,
            trajectory: None,
            average: None,
            precision: Precision::F64,
        }
    }
}

impl TrainConfig {
    /// Checks the values.
    ///
    /// # Errors
    /// [`DsError::InvalidConfig`] naming the bad value.
    pub fn validate(&self) -> Result<(), DsError> {
        // The loop's own settings (rate, clip, decay, budget, evaluation interval).
        self.trainer_config()
            .validate()
            .map_err(DsError::InvalidConfig)?;
        let bad = |m: String| Err(DsError::InvalidConfig(m));
        match self.minibatch {
            Minibatch::Shuffled { size: 0 } => {
                return bad("minibatch size must be at least 1".into());
            }
            Minibatch::Stratified { per_demo: 0 } => {
                return bad("minibatch per_demo must be at least 1".into());
            }
            _ => {}
        }
        if self.monitor
            == (Monitor::Loss {
                points_per_demo: Some(0),
            })
        {
            return bad("monitor points_per_demo must be at least 1".into());
        }
        if self.threads == 0 {
            return bad("threads must be at least 1".into());
        }
        if let Some(t) = self.trajectory {
            if !(t.weight.is_finite() && t.weight > 0.0) {
                return bad(format!(
                    "trajectory weight must be positive, got {}",
                    t.weight
                ));
            }
            if t.points_per_demo == 0 {
                return bad("trajectory points_per_demo must be at least 1".into());
            }
            if !(t.path_weight.is_finite() && t.path_weight >= 0.0) {
                return bad(format!(
                    "trajectory path_weight must be ≥ 0, got {}",
                    t.path_weight
                ));
            }
        }
        Ok(())
    }

    /// The settings of the loop, `neural_field::trainer::train`: the monitor every
    /// `eval_every` steps, decoupled weight decay, rollback with halving on non-finite steps,
    /// averaging as `average` says.
    pub(super) fn trainer_config(&self) -> TrainerConfig<Every, Rollback> {
        TrainerConfig {
            iterations: self.iterations,
            learning_rate: self.learning_rate,
            schedule: self.schedule,
            grad_clip: self.grad_clip,
            weight_decay: WeightDecay::Decoupled(self.weight_decay),
            selection: Every(self.eval_every),
            patience: self.patience,
            non_finite: Rollback {
                max_retries: self.max_retries,
            },
            budget_seconds: self.budget_seconds,
            average: self.average,
        }
    }
}
