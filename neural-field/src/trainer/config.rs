//! The settings of the loop: [`TrainerConfig`] over a selection and a non-finite policy, and
//! [`WeightDecay`].

use serde::{Deserialize, Serialize};

use super::{Every, StepLoss, Stop};
use crate::optim::LrSchedule;

/// How weight decay enters the step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum WeightDecay {
    /// Decoupled (AdamW): θ ← θ − lr λ θ inside Adam's update.
    Decoupled(f64),
    /// L2 in the gradient, g ← g + λ θ before clipping (PyTorch's `Adam(weight_decay=λ)`).
    L2(f64),
}

/// The settings of [`train`](super::train): `S` is the [`Selection`](super::Selection), `N` the
/// [`NonFinitePolicy`](super::NonFinitePolicy).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainerConfig<S = StepLoss, N = Stop> {
    /// Adam steps (at most).
    pub iterations: usize,
    /// Base learning rate.
    pub learning_rate: f64,
    /// The rate's schedule over `iterations`.
    pub schedule: LrSchedule,
    /// Clip the gradient's Euclidean norm to this.
    pub grad_clip: Option<f64>,
    /// Weight decay.
    pub weight_decay: WeightDecay,
    /// Which evaluations select the kept parameters.
    pub selection: S,
    /// Stop after this many evaluations without improvement.
    pub patience: Option<usize>,
    /// What a non-finite step does.
    pub non_finite: N,
    /// Stop after the step that exceeds this many seconds.
    pub budget_seconds: Option<f64>,
    /// Polyak averaging: with `Some(β)`, β ∈ (0, 1), an exponential moving average
    /// θ̄ ← β θ̄ + (1 − β) θ of the parameters after every finite step (θ̄ starts at θ₀).
    /// The evaluations of [`Every`] score θ̄ and keep-best keeps it, while the steps go on
    /// from θ. It averages out the minibatch noise of the last ≈ 1 / (1 − β) steps.
    #[serde(default)]
    pub average: Option<f64>,
}

impl Default for TrainerConfig {
    /// 1 000 steps at a constant 1e-3, no clipping or decay, the loss of every step as the
    /// criterion, no patience or budget, stop on a non-finite step, no averaging.
    fn default() -> Self {
        Self {
            iterations: 1000,
            learning_rate: 1e-3,
            schedule: LrSchedule::Constant,
            grad_clip: None,
            weight_decay: WeightDecay::Decoupled(0.0),
            selection: StepLoss,
            patience: None,
            non_finite: Stop,
            budget_seconds: None,
            average: None,
        }
    }
}

impl<S, N> TrainerConfig<S, N> {
    /// The same settings with another selection.
    pub fn select_by<T>(self, selection: T) -> TrainerConfig<T, N> {
        self.map(|_| selection, |n| n)
    }

    /// The same settings with another non-finite policy.
    pub fn on_non_finite<T>(self, non_finite: T) -> TrainerConfig<S, T> {
        self.map(|s| s, |_| non_finite)
    }

    /// The same settings with the selection and the non-finite policy mapped.
    fn map<T, U>(
        self,
        selection: impl FnOnce(S) -> T,
        non_finite: impl FnOnce(N) -> U,
    ) -> TrainerConfig<T, U> {
        TrainerConfig {
            iterations: self.iterations,
            learning_rate: self.learning_rate,
            schedule: self.schedule,
            grad_clip: self.grad_clip,
            weight_decay: self.weight_decay,
            selection: selection(self.selection),
            patience: self.patience,
            non_finite: non_finite(self.non_finite),
            budget_seconds: self.budget_seconds,
            average: self.average,
        }
    }

    /// Checks the values: a positive finite learning rate, clip and budget, a finite
    /// non-negative weight decay, evaluations every n ≥ 1 steps (`every`, none for
    /// [`StepLoss`]), an averaging factor in (0, 1) with evaluations.
    pub(super) fn check(&self, every: Option<usize>) -> Result<(), String> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let decay = match self.weight_decay {
            WeightDecay::Decoupled(l) | WeightDecay::L2(l) => l,
        };
        if !positive(self.learning_rate) {
            return Err(format!(
                "learning rate must be positive, got {}",
                self.learning_rate
            ));
        }
        if let Some(c) = self.grad_clip.filter(|c| !positive(*c)) {
            return Err(format!("gradient clip must be positive, got {c}"));
        }
        if let Some(b) = self.budget_seconds.filter(|b| !positive(*b)) {
            return Err(format!("budget must be positive, got {b} s"));
        }
        if !(decay.is_finite() && decay >= 0.0) {
            return Err(format!("weight decay must be ≥ 0, got {decay}"));
        }
        if every == Some(0) {
            return Err("evaluations every 0 steps".into());
        }
        if let Some(beta) = self.average {
            if !(beta > 0.0 && beta < 1.0) {
                return Err(format!("averaging factor must lie in (0, 1), got {beta}"));
            }
            if every.is_none() {
                return Err("averaging needs evaluations (Every)".into());
            }
        }
        Ok(())
    }
}

impl<N> TrainerConfig<StepLoss, N> {
    /// Checks the values: a positive finite learning rate, clip and budget, a finite
    /// non-negative weight decay, no averaging (nothing would score the average).
    ///
    /// # Errors
    /// The first bad value, named.
    pub fn validate(&self) -> Result<(), String> {
        self.check(None)
    }
}

impl<N> TrainerConfig<Every, N> {
    /// Checks the values: a positive finite learning rate, clip and budget, a finite
    /// non-negative weight decay, `Every(n)` with n ≥ 1, an averaging factor in (0, 1).
    ///
    /// # Errors
    /// The first bad value, named.
    pub fn validate(&self) -> Result<(), String> {
        self.check(Some(self.selection.0))
    }
}
