//! One training loop for every model of the workspace, split as argmin splits it: the problem
//! is an [`Objective`] (parameters, loss and gradient), with [`Evaluate`] when it has a
//! criterion of its own; the solver is [`Adam`], and [`train`] is the loop with its policies
//! (schedule, clipping, weight decay, keep-best, patience, what a non-finite step does, a
//! wall-clock budget, an observer that can stop it).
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
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::optim::{Adam, AdamConfig, LrSchedule, clip_grad_norm};

use policy::{NonFiniteStep, Scoring, Verdict};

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

/// How weight decay enters the step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum WeightDecay {
    /// Decoupled (AdamW): θ ← θ − lr λ θ inside Adam's update.
    Decoupled(f64),
    /// L2 in the gradient, g ← g + λ θ before clipping (PyTorch's `Adam(weight_decay=λ)`).
    L2(f64),
}

/// Selection by the loss every step computes, as the criterion of the parameters it was
/// computed at (before that step's update): every step is an evaluation. Any objective.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StepLoss;

/// Selection by [`Evaluate::criterion`] at the start, every this many steps and after the last.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Every(pub usize);

/// Which evaluations select the kept parameters of an objective `O` (and what patience
/// counts): [`StepLoss`] for any objective, [`Every`] for one that can [`Evaluate`] itself.
pub trait Selection<O: Objective>: Copy {
    /// How the loop scores parameters under this selection.
    #[doc(hidden)]
    fn scoring(&self) -> Scoring<O>;
}

impl<O: Objective> Selection<O> for StepLoss {
    fn scoring(&self) -> Scoring<O> {
        Scoring::StepLoss
    }
}

impl<O: Evaluate> Selection<O> for Every {
    fn scoring(&self) -> Scoring<O> {
        Scoring::Every {
            every: self.0,
            criterion: O::criterion,
            recoverable: O::recoverable,
        }
    }
}

/// What a non-finite loss, gradient or updated parameter vector does: [`Stop`] or
/// [`Rollback`], each with its own way to fail.
pub trait NonFinitePolicy: Copy {
    /// The error of a run this policy gives up.
    type Failure;

    /// What the loop does with a non-finite step.
    #[doc(hidden)]
    fn react(&self, step: &NonFiniteStep) -> Verdict<Self::Failure>;
}

/// End training ([`TerminationReason::NonFinite`]); a non-finite loss or gradient at the
/// start fails with [`NonFiniteStart`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Stop;

/// Put back the last finite parameters, forget Adam's moments and halve the learning rate
/// from then on; more than `max_retries` in a row fails with [`Diverged`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rollback {
    /// Consecutive non-finite steps tolerated.
    pub max_retries: usize,
}

impl NonFinitePolicy for Stop {
    type Failure = NonFiniteStart;

    fn react(&self, step: &NonFiniteStep) -> Verdict<NonFiniteStart> {
        if step.iteration == 0 && step.loss_not_finite {
            Verdict::Fail(NonFiniteStart)
        } else {
            Verdict::End
        }
    }
}

impl NonFinitePolicy for Rollback {
    type Failure = Diverged;

    fn react(&self, step: &NonFiniteStep) -> Verdict<Diverged> {
        Verdict::Rollback {
            give_up: (step.retries > self.max_retries).then_some(Diverged {
                iteration: step.iteration,
                retries: step.retries,
                learning_rate: step.learning_rate,
            }),
        }
    }
}

/// How [`Stop`] fails: the loss or gradient at the start was not finite.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the loss or gradient at the start is not finite")]
pub struct NonFiniteStart;

/// How [`Rollback`] fails: more than `max_retries` consecutive non-finite steps; the
/// objective holds the best parameters.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "{retries} consecutive non-finite steps up to step {iteration} (learning rate {learning_rate:e})"
)]
pub struct Diverged {
    /// The step at which it gave up.
    pub iteration: usize,
    /// Consecutive non-finite steps.
    pub retries: usize,
    /// The learning rate of that step.
    pub learning_rate: f64,
}

/// The settings of [`train`]: `S` is the [`Selection`], `N` the [`NonFinitePolicy`].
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

/// Why [`train`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TerminationReason {
    /// All planned steps ran.
    #[default]
    Iterations,
    /// The wall-clock budget ran out.
    Budget,
    /// The criterion stopped improving.
    Patience,
    /// The observer asked to stop.
    Interrupted,
    /// A step was not finite ([`Stop`], or a non-finite loss at the last parameters).
    NonFinite,
}

/// What [`train`] did; the objective holds the best parameters when it returns.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainerReport {
    /// The score at the start ([`Every`] only).
    pub initial: Option<Score>,
    /// The best score seen (the kept parameters'); an infinite criterion if none was.
    pub best: Score,
    /// The step count at which the kept parameters were reached (0 = the start).
    pub best_iteration: usize,
    /// Steps run.
    pub iterations_run: usize,
    /// Steps rolled back ([`Rollback`]).
    pub rollbacks: usize,
    /// Why training stopped.
    pub termination: TerminationReason,
    /// (step count, criterion) at every evaluation, NaN where it could not be computed.
    pub history: Vec<(usize, f64)>,
    /// Wall-clock seconds.
    pub seconds: f64,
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
    fn check(&self, every: Option<usize>) -> Result<(), String> {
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

impl<E, F> From<E> for TrainError<E, F> {
    fn from(e: E) -> Self {
        TrainError::Objective(e)
    }
}

/// The loop's side of the policies, named in their traits' hidden methods only.
mod policy {
    use super::{Objective, Score};

    /// How parameters are scored ([`super::Selection::scoring`]).
    pub enum Scoring<O: Objective> {
        /// The loss of every step.
        StepLoss,
        /// The objective's criterion every `every` steps.
        Every {
            /// Steps between evaluations.
            every: usize,
            /// [`super::Evaluate::criterion`].
            criterion: fn(&mut O) -> Result<Score, O::Error>,
            /// [`super::Evaluate::recoverable`].
            recoverable: fn(&O::Error) -> bool,
        },
    }

    impl<O: Objective> Clone for Scoring<O> {
        fn clone(&self) -> Self {
            *self
        }
    }

    impl<O: Objective> Copy for Scoring<O> {}

    impl<O: Objective> Scoring<O> {
        /// The steps between evaluations, none for the step loss.
        pub fn every(&self) -> Option<usize> {
            match self {
                Scoring::StepLoss => None,
                Scoring::Every { every, .. } => Some(*every),
            }
        }
    }

    /// A non-finite step, as its policy sees it.
    pub struct NonFiniteStep {
        /// The step (0-based).
        pub iteration: usize,
        /// Consecutive non-finite steps, this one included.
        pub retries: usize,
        /// Whether the loss or gradient (not only the update) was not finite.
        pub loss_not_finite: bool,
        /// The learning rate of the step.
        pub learning_rate: f64,
    }

    /// What the loop does with a non-finite step.
    pub enum Verdict<F> {
        /// Fail at once.
        Fail(F),
        /// End the run ([`super::TerminationReason::NonFinite`]).
        End,
        /// Put back the last finite parameters and go on, or then fail with `give_up`.
        Rollback {
            /// The failure, when too many steps in a row were not finite.
            give_up: Option<F>,
        },
    }
}

/// The kept parameters and what patience counts.
struct KeepBest {
    params: Vec<f64>,
    score: Score,
    iteration: usize,
    evals_since: usize,
    history: Vec<(usize, f64)>,
}

impl KeepBest {
    /// Records an evaluation of `params` reached after `iteration` steps (`None`: it could not
    /// be computed).
    fn record(&mut self, iteration: usize, score: Option<Score>, params: &[f64]) {
        match score.filter(|s| s.criterion.is_finite()) {
            Some(s) => {
                self.history.push((iteration, s.criterion));
                if s.criterion < self.score.criterion {
                    self.score = s;
                    self.iteration = iteration;
                    self.params.clear();
                    self.params.extend_from_slice(params);
                    self.evals_since = 0;
                } else {
                    self.evals_since += 1;
                }
            }
            None => {
                self.history.push((iteration, f64::NAN));
                self.evals_since += 1;
            }
        }
    }
}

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
) -> Result<TrainerReport, TrainError<O::Error, N::Failure>> {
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

/// [`train`] in pieces: a run that can pause after any step ([`Run::run_until`]) and go on
/// later, with the same bits as one uninterrupted [`train`] of the same settings. Successive
/// halving uses it: several runs train a prefix, and only the best goes on.
pub struct Run<O: Objective, N = Stop> {
    objective: O,
    config: TrainerConfig<Scoring<O>, N>,
    /// The last finite parameters (a non-finite step never replaces them).
    params: Vec<f64>,
    best: KeepBest,
    initial: Option<Score>,
    adam: Adam,
    backoff: f64,
    retries: usize,
    rollbacks: usize,
    iterations_run: usize,
    /// Why the run ended, once it has (no further step runs).
    ended: Option<TerminationReason>,
    average: Option<(f64, Vec<f64>)>,
    /// Seconds of the pieces before the current one.
    seconds: f64,
}

impl<O: Objective, N: NonFinitePolicy> Run<O, N> {
    /// Validates `config` and scores the start ([`Every`]).
    ///
    /// # Errors
    /// As [`train`].
    pub fn new<S: Selection<O>>(
        objective: O,
        config: &TrainerConfig<S, N>,
    ) -> Result<Self, TrainError<O::Error, N::Failure>> {
        let config = config.select_by(config.selection.scoring());
        config
            .check(config.selection.every())
            .map_err(TrainError::InvalidConfig)?;
        let start = Instant::now();
        let mut objective = objective;
        let params = objective.params();
        let initial = match config.selection {
            Scoring::Every { criterion, .. } => Some(criterion(&mut objective)?),
            Scoring::StepLoss => None,
        };
        let best = KeepBest {
            params: params.clone(),
            score: initial.unwrap_or(Score::of(f64::INFINITY)),
            iteration: 0,
            evals_since: 0,
            history: initial.iter().map(|s| (0, s.criterion)).collect(),
        };
        let decoupled = match config.weight_decay {
            WeightDecay::Decoupled(l) => l,
            WeightDecay::L2(_) => 0.0,
        };
        let adam = Adam::new(AdamConfig {
            lr: config.learning_rate,
            weight_decay: decoupled,
            ..AdamConfig::default()
        });
        let average = config.average.map(|beta| (beta, params.clone()));
        Ok(Self {
            objective,
            config,
            params,
            best,
            initial,
            adam,
            backoff: 1.0,
            retries: 0,
            rollbacks: 0,
            iterations_run: 0,
            ended: None,
            average,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Steps run so far.
    pub fn iterations_run(&self) -> usize {
        self.iterations_run
    }

    /// Whether the run has ended (all steps, the budget, patience, the observer, or a
    /// non-finite step with [`Stop`]).
    pub fn has_ended(&self) -> bool {
        self.ended.is_some()
    }

    /// The best score so far.
    pub fn best(&self) -> Score {
        self.best.score
    }

    /// Calls `f` on the objective holding the best parameters so far, then puts the current
    /// ones back: what the run would give if it finished now, without ending it.
    ///
    /// # Errors
    /// The objective's, from putting the parameters in or back.
    pub fn with_best<R>(&mut self, f: impl FnOnce(&mut O) -> R) -> Result<R, O::Error> {
        self.objective.restore(&self.best.params)?;
        let out = f(&mut self.objective);
        self.objective.restore(&self.params)?;
        Ok(out)
    }

    /// Runs steps until `steps` have run in all (at most the configured `iterations`) or the
    /// run ends. `observer` is called after every step; `ControlFlow::Break(())` ends the run
    /// after that step.
    ///
    /// # Errors
    /// As [`train`].
    pub fn run_until(
        &mut self,
        steps: usize,
        mut observer: impl FnMut(&Progress) -> ControlFlow<()>,
    ) -> Result<(), TrainError<O::Error, N::Failure>> {
        let start = Instant::now();
        let (config, n) = (self.config, self.config.iterations);
        let elapsed = |s: &Self| Duration::from_secs_f64(s.seconds) + start.elapsed();
        let mut it = self.iterations_run;
        while it < steps.min(n) && self.ended.is_none() {
            let lr = config.learning_rate * config.schedule.factor(it, n) * self.backoff;
            let step = self.objective.loss_and_gradient(it)?;
            let loss_not_finite = step.is_none();
            let mut next = None;
            if let Some((value, mut grad)) = step {
                if let Scoring::StepLoss = config.selection {
                    self.best.record(it, Some(Score::of(value)), &self.params);
                }
                if let WeightDecay::L2(l) = config.weight_decay {
                    grad.iter_mut()
                        .zip(&self.params)
                        .for_each(|(g, p)| *g += l * p);
                }
                if let Some(c) = config.grad_clip {
                    clip_grad_norm(&mut grad, c);
                }
                let mut stepped = self.params.clone();
                self.adam.config.lr = lr;
                self.adam.step(&mut stepped, &grad);
                if stepped.iter().all(|p| p.is_finite()) {
                    next = Some((value, stepped));
                }
            }
            let value = match next {
                Some((value, stepped)) => {
                    self.objective.update(&stepped)?;
                    self.params = stepped;
                    self.retries = 0;
                    if let Some((beta, avg)) = &mut self.average {
                        for (a, p) in avg.iter_mut().zip(&self.params) {
                            *a = *beta * *a + (1.0 - *beta) * p;
                        }
                    }
                    value
                }
                None => match config.non_finite.react(&NonFiniteStep {
                    iteration: it,
                    retries: self.retries + 1,
                    loss_not_finite,
                    learning_rate: lr,
                }) {
                    Verdict::Fail(failure) => return Err(TrainError::NonFinite(failure)),
                    Verdict::End => {
                        self.ended = Some(TerminationReason::NonFinite);
                        break;
                    }
                    Verdict::Rollback { give_up } => {
                        self.retries += 1;
                        self.rollbacks += 1;
                        self.backoff *= 0.5;
                        self.objective.restore(&self.params)?;
                        self.adam.reset();
                        if let Some(failure) = give_up {
                            self.objective.restore(&self.best.params)?;
                            return Err(TrainError::NonFinite(failure));
                        }
                        f64::NAN
                    }
                },
            };
            self.iterations_run = it + 1;
            let over_budget = config
                .budget_seconds
                .is_some_and(|b| elapsed(self).as_secs_f64() >= b);
            if let Scoring::Every {
                every,
                criterion,
                recoverable,
            } = config.selection
                && ((it + 1).is_multiple_of(every) || it + 1 == n || over_budget)
            {
                // With averaging, θ̄ is scored (and kept), then the steps go on from θ.
                let scored = match &self.average {
                    Some((_, avg)) => {
                        self.objective.restore(avg)?;
                        avg
                    }
                    None => &self.params,
                };
                let score = match criterion(&mut self.objective) {
                    Ok(s) => Some(s),
                    Err(e) if recoverable(&e) => None,
                    Err(e) => return Err(e.into()),
                };
                self.best.record(it + 1, score, scored);
                if self.average.is_some() {
                    self.objective.restore(&self.params)?;
                }
            }
            let progress = Progress {
                iteration: it + 1,
                iterations: n,
                loss: value,
                best_loss: self.best.score.criterion,
                learning_rate: lr,
                elapsed: elapsed(self),
            };
            if observer(&progress).is_break() {
                self.ended = Some(TerminationReason::Interrupted);
            } else if over_budget {
                self.ended = Some(TerminationReason::Budget);
            } else if config.patience.is_some_and(|p| self.best.evals_since >= p) {
                self.ended = Some(TerminationReason::Patience);
            } else if it + 1 == n {
                self.ended = Some(TerminationReason::Iterations);
            }
            it += 1;
        }
        if n == 0 {
            self.ended.get_or_insert(TerminationReason::Iterations);
        }
        self.seconds += start.elapsed().as_secs_f64();
        Ok(())
    }

    /// Ends the run: with [`StepLoss`] a run that completed its steps scores its last
    /// parameters (a non-finite loss there ends it as [`TerminationReason::NonFinite`], or
    /// fails as the policy says at the start), then the objective takes the best parameters.
    /// A run that has not ended counts as interrupted.
    ///
    /// # Errors
    /// As [`train`].
    pub fn finish(mut self) -> Result<(O, TrainerReport), TrainError<O::Error, N::Failure>> {
        let start = Instant::now();
        let n = self.config.iterations;
        let mut termination = self.ended.unwrap_or(TerminationReason::Interrupted);
        if termination == TerminationReason::Iterations
            && let Scoring::StepLoss = self.config.selection
        {
            // The parameters of the last step have not been scored yet.
            match self.objective.loss_and_gradient(n)? {
                Some((value, _)) => self.best.record(n, Some(Score::of(value)), &self.params),
                None => match self.config.non_finite.react(&NonFiniteStep {
                    iteration: n,
                    retries: 0,
                    loss_not_finite: true,
                    learning_rate: f64::NAN,
                }) {
                    // With no step run these are the start parameters.
                    Verdict::Fail(failure) => return Err(TrainError::NonFinite(failure)),
                    Verdict::End | Verdict::Rollback { .. } => {
                        termination = TerminationReason::NonFinite;
                    }
                },
            }
        }
        if self.iterations_run == n && termination != TerminationReason::NonFinite {
            termination = TerminationReason::Iterations;
        }
        self.objective.restore(&self.best.params)?;
        let report = TrainerReport {
            initial: self.initial,
            best: self.best.score,
            best_iteration: self.best.iteration,
            iterations_run: self.iterations_run,
            rollbacks: self.rollbacks,
            termination,
            history: self.best.history,
            seconds: self.seconds + start.elapsed().as_secs_f64(),
        };
        Ok((self.objective, report))
    }
}
