//! One training loop for every model of the workspace, split as argmin splits it: the problem
//! is an [`Objective`] (parameters, loss and gradient), with [`Evaluate`] when it has a
//! criterion of its own; the solver is [`Adam`](crate::Adam), and [`train`] is the loop with
//! its policies (schedule, clipping, weight decay, keep-best, patience, what a non-finite step
//! does, a wall-clock budget, an observer that can stop it).
//!
//! The two policies whose choice changes what can happen are types: the selection
//! ([`StepLoss`] for any objective, [`Every`] only for one that can [`Evaluate`] itself) and the
//! non-finite policy ([`Stop`], which fails only with [`NonFiniteStart`], and [`Rollback`],
//! which fails only with [`Diverged`]), so a caller handles exactly the outcomes its choice has.
//!
//! Each step `it` (0-based) of [`train`]:
//! 1. the objective's loss and gradient at the current parameters θ_it;
//! 2. with [`StepLoss`], that loss is the criterion of θ_it;
//! 3. weight decay, clipping and the Adam update to θ_{it+1};
//! 4. with [`Every`], the objective's criterion of θ_{it+1} every n steps and after the last;
//! 5. the observer, then the stops: interrupted, budget, patience.
//!
//! With `StepLoss` a run that completes its steps evaluates θ_N once more at the end. The kept
//! parameters are those of the lowest criterion seen (strictly lower than the best so far).
//!
//! [`train`] returns the loop's [`TrainerReport`], whose `initial` is what the selection knows
//! of the start (the start's [`Score`] with `Every`, nothing with `StepLoss`); the models turn
//! it into the [`TrainReport`] they return and save.
//!
//! The files: the settings (`config.rs`), the policies (`policy.rs`), the loop (`run.rs`) and
//! the reports (`report.rs`).
//!
//! ```
//! use neural_field::trainer::{self, Objective, TrainerConfig};
//! // Minimise (θ − 3)².
//! struct Parabola(Vec<f64>);
//! impl Objective for Parabola {
//!     type Error = std::convert::Infallible;
//!     fn params(&self) -> Vec<f64> { self.0.clone() }
//!     fn update(&mut self, p: &[f64]) -> Result<(), Self::Error> { self.0 = p.to_vec(); Ok(()) }
//!     fn loss_and_gradient(&mut self, _: usize) -> Result<Option<(f64, Vec<f64>)>, Self::Error> {
//!         let r = self.0[0] - 3.0;
//!         Ok(Some((r * r, vec![2.0 * r])))
//!     }
//! }
//! let config = TrainerConfig { iterations: 2000, learning_rate: 0.05, ..TrainerConfig::default() };
//! let mut p = Parabola(vec![0.0]);
//! let report = trainer::train(&mut p, &config, |_| std::ops::ControlFlow::Continue(())).unwrap();
//! assert!((p.0[0] - 3.0).abs() < 1e-3 && report.best.criterion < 1e-6);
//! ```

use std::ops::ControlFlow;
use std::time::Duration;

use serde::{Deserialize, Serialize};

mod config;
mod policy;
mod report;
mod run;

pub use config::{TrainerConfig, WeightDecay};
pub use policy::{
    Diverged, Every, NonFinitePolicy, NonFiniteStart, Rollback, Selection, StepLoss, Stop,
};
pub use report::{TerminationReason, TrainReport, TrainerReport};
pub use run::Run;

/// What the loop needs of a model and its data.
pub trait Objective {
    /// The model's own error type.
    type Error;

    /// The current parameters (read once, at the start).
    fn params(&self) -> Vec<f64>;

    /// Takes the parameters of a finite Adam step.
    ///
    /// # Errors
    /// The model's; it ends training.
    fn update(&mut self, params: &[f64]) -> Result<(), Self::Error>;

    /// Puts back earlier parameters (a rollback, and the best ones at the end); by default as
    /// [`Objective::update`].
    ///
    /// # Errors
    /// The model's; it ends training.
    fn restore(&mut self, params: &[f64]) -> Result<(), Self::Error> {
        self.update(params)
    }

    /// The loss and its gradient for step `step` at the current parameters (a minibatch may
    /// be drawn here); `Ok(None)` when they are not finite (handled by the [`NonFinitePolicy`]).
    ///
    /// # Errors
    /// The model's; it ends training.
    fn loss_and_gradient(&mut self, step: usize) -> Result<Option<(f64, Vec<f64>)>, Self::Error>;
}

/// An objective with a criterion of its own, which [`Every`] selects by.
pub trait Evaluate: Objective {
    /// The criterion of the current parameters.
    ///
    /// # Errors
    /// The model's. At the start an error ends training; later, an error for which
    /// [`Evaluate::recoverable`] holds counts as no improvement.
    fn criterion(&mut self) -> Result<Score, Self::Error>;

    /// Whether a criterion error after the start only means "no improvement" (for example a
    /// rollout that left the finite numbers). None is, by default.
    fn recoverable(_error: &Self::Error) -> bool {
        false
    }
}

/// A criterion value with the training loss it came with (the same number when the criterion
/// is the loss).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// What selects the kept parameters (lower is better).
    pub criterion: f64,
    /// The training loss at the same parameters.
    pub loss: f64,
}

impl Score {
    /// A score whose criterion is the loss.
    pub fn of(loss: f64) -> Self {
        Self {
            criterion: loss,
            loss,
        }
    }
}

/// What the observer sees after every step.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Steps done (1-based).
    pub iteration: usize,
    /// Steps planned.
    pub iterations: usize,
    /// This step's loss (NaN for a non-finite step that was rolled back).
    pub loss: f64,
    /// The best criterion so far.
    pub best_loss: f64,
    /// The learning rate used.
    pub learning_rate: f64,
    /// Time since training started.
    pub elapsed: Duration,
}

/// How [`train`] fails; `F` is the non-finite policy's [`NonFinitePolicy::Failure`].
#[derive(Debug, thiserror::Error)]
pub enum TrainError<E, F> {
    /// The objective's error.
    #[error("{0}")]
    Objective(E),
    /// A setting out of range (named in the message).
    #[error("invalid training setting: {0}")]
    InvalidConfig(String),
    /// The non-finite policy gave up: [`NonFiniteStart`] for [`Stop`], [`Diverged`] for
    /// [`Rollback`].
    #[error("{0}")]
    NonFinite(F),
}

impl<E, F> From<E> for TrainError<E, F> {
    fn from(e: E) -> Self {
        TrainError::Objective(e)
    }
}

/// What [`train`] and [`Run::finish`] return: `T`, or how the loop failed for the objective
/// `O` under the non-finite policy `N`.
type Outcome<T, O, N> =
    Result<T, TrainError<<O as Objective>::Error, <N as NonFinitePolicy>::Failure>>;

/// Trains `objective` (pass `&mut` to keep it) with Adam under `config`, leaving it with the
/// best parameters seen. `observer` is called after every step; `ControlFlow::Break(())` stops
/// after that step ([`TerminationReason::Interrupted`]).
///
/// # Errors
/// [`TrainError::InvalidConfig`] for a setting out of range (as `validate` says); the
/// objective's errors;
/// [`TrainError::NonFinite`] with the policy's failure ([`NonFiniteStart`] or [`Diverged`]).
pub fn train<O: Objective, S: Selection<O>, N: NonFinitePolicy>(
    objective: O,
    config: &TrainerConfig<S, N>,
    observer: impl FnMut(&Progress) -> ControlFlow<()>,
) -> Outcome<TrainerReport<S::Initial>, O, N> {
    let mut run = Run::new(objective, config)?;
    run.run_until(config.iterations, observer)?;
    Ok(run.finish()?.1)
}

impl<O: Objective> Objective for &mut O {
    type Error = O::Error;

    fn params(&self) -> Vec<f64> {
        (**self).params()
    }

    fn update(&mut self, params: &[f64]) -> Result<(), Self::Error> {
        (**self).update(params)
    }

    fn restore(&mut self, params: &[f64]) -> Result<(), Self::Error> {
        (**self).restore(params)
    }

    fn loss_and_gradient(&mut self, step: usize) -> Result<Option<(f64, Vec<f64>)>, Self::Error> {
        (**self).loss_and_gradient(step)
    }
}

impl<O: Evaluate> Evaluate for &mut O {
    fn criterion(&mut self) -> Result<Score, Self::Error> {
        (**self).criterion()
    }

    fn recoverable(error: &Self::Error) -> bool {
        O::recoverable(error)
    }
}
