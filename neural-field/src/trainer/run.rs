//! The loop: [`Run`], [`train`](super::train) in pieces, and the kept parameters.

use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use super::policy::{NonFiniteStep, Scoring, Verdict};
use super::{
    NonFinitePolicy, Objective, Outcome, Progress, Score, Selection, StepLoss, Stop,
    TerminationReason, TrainError, TrainerConfig, TrainerReport, WeightDecay,
};
use crate::optim::{Adam, AdamConfig, clip_grad_norm};

/// A step before it is taken.
enum Proposal {
    /// The step's loss and the parameters after it, all finite.
    Finite { loss: f64, params: Vec<f64> },
    /// A non-finite loss or gradient (`loss_not_finite`), or non-finite stepped parameters.
    NonFinite { loss_not_finite: bool },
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

/// [`train`] in pieces: a run that can pause after any step ([`Run::run_until`]) and go on
/// later, with the same bits as one uninterrupted [`train`] of the same settings. Successive
/// halving uses it: several runs train a prefix, and only the best goes on. `S` is the
/// [`Selection`], `N` the [`NonFinitePolicy`], as in [`TrainerConfig`].
///
/// [`train`]: super::train
pub struct Run<O: Objective, S: Selection<O> = StepLoss, N = Stop> {
    objective: O,
    config: TrainerConfig<Scoring<O>, N>,
    /// The last finite parameters (a non-finite step never replaces them).
    params: Vec<f64>,
    best: KeepBest,
    initial: S::Initial,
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

impl<O: Objective, S: Selection<O>, N: NonFinitePolicy> Run<O, S, N> {
    /// Validates `config` and scores the start ([`Every`](super::Every)).
    ///
    /// # Errors
    /// As [`train`](super::train).
    pub fn new(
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
        let (initial, start_score) = S::score_start(&mut objective)?;
        let best = KeepBest {
            params: params.clone(),
            score: start_score.unwrap_or(Score::of(f64::INFINITY)),
            iteration: 0,
            evals_since: 0,
            history: start_score.iter().map(|s| (0, s.criterion)).collect(),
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
    /// As [`train`](super::train).
    pub fn run_until(
        &mut self,
        steps: usize,
        mut observer: impl FnMut(&Progress) -> ControlFlow<()>,
    ) -> Result<(), TrainError<O::Error, N::Failure>> {
        let start = Instant::now();
        let n = self.config.iterations;
        let elapsed = |s: &Self| Duration::from_secs_f64(s.seconds) + start.elapsed();
        let mut it = self.iterations_run;
        while it < steps.min(n) && self.ended.is_none() {
            let lr = self.config.learning_rate * self.config.schedule.factor(it, n) * self.backoff;
            let value = match self.propose(it, lr)? {
                Proposal::Finite { loss, params } => {
                    self.accept(params)?;
                    loss
                }
                Proposal::NonFinite { loss_not_finite } => {
                    match self.reject(it, lr, loss_not_finite)? {
                        Some(value) => value,
                        None => break,
                    }
                }
            };
            self.iterations_run = it + 1;
            let over_budget = self
                .config
                .budget_seconds
                .is_some_and(|b| elapsed(self).as_secs_f64() >= b);
            self.score_if_due(it + 1, over_budget)?;
            let progress = Progress {
                iteration: it + 1,
                iterations: n,
                loss: value,
                best_loss: self.best.score.criterion,
                learning_rate: lr,
                elapsed: elapsed(self),
            };
            let interrupted = observer(&progress).is_break();
            self.ended = self.ending(it + 1, interrupted, over_budget);
            it += 1;
        }
        if n == 0 {
            self.ended.get_or_insert(TerminationReason::Iterations);
        }
        self.seconds += start.elapsed().as_secs_f64();
        Ok(())
    }

    /// Step `it` at rate `lr` proposed: the loss and gradient (the step's loss recorded with
    /// [`StepLoss`]), L2 decay and clipping applied, and Adam's step taken on a copy of the
    /// parameters.
    fn propose(
        &mut self,
        it: usize,
        lr: f64,
    ) -> Result<Proposal, TrainError<O::Error, N::Failure>> {
        let config = self.config;
        let Some((loss, mut grad)) = self.objective.loss_and_gradient(it)? else {
            return Ok(Proposal::NonFinite {
                loss_not_finite: true,
            });
        };
        if let Scoring::StepLoss = config.selection {
            self.best.record(it, Some(Score::of(loss)), &self.params);
        }
        if let WeightDecay::L2(l) = config.weight_decay {
            grad.iter_mut()
                .zip(&self.params)
                .for_each(|(g, p)| *g += l * p);
        }
        if let Some(c) = config.grad_clip {
            clip_grad_norm(&mut grad, c);
        }
        let mut params = self.params.clone();
        self.adam.config.lr = lr;
        self.adam.step(&mut params, &grad);
        Ok(if params.iter().all(|p| p.is_finite()) {
            Proposal::Finite { loss, params }
        } else {
            Proposal::NonFinite {
                loss_not_finite: false,
            }
        })
    }

    /// Takes a finite step's `params`, and folds them into the average.
    fn accept(&mut self, params: Vec<f64>) -> Result<(), TrainError<O::Error, N::Failure>> {
        self.objective.update(&params)?;
        self.params = params;
        self.retries = 0;
        if let Some((beta, avg)) = &mut self.average {
            for (a, p) in avg.iter_mut().zip(&self.params) {
                *a = *beta * *a + (1.0 - *beta) * p;
            }
        }
        Ok(())
    }

    /// What the non-finite policy makes of a non-finite step `it`: the step's loss (NaN) after
    /// a rollback, none when the run ends there, or the policy's failure.
    fn reject(
        &mut self,
        it: usize,
        lr: f64,
        loss_not_finite: bool,
    ) -> Result<Option<f64>, TrainError<O::Error, N::Failure>> {
        let step = NonFiniteStep {
            iteration: it,
            retries: self.retries + 1,
            loss_not_finite,
            learning_rate: lr,
        };
        match self.config.non_finite.react(&step) {
            Verdict::Fail(failure) => Err(TrainError::NonFinite(failure)),
            Verdict::End => {
                self.ended = Some(TerminationReason::NonFinite);
                Ok(None)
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
                Ok(Some(f64::NAN))
            }
        }
    }

    /// With [`Every`](super::Every), scores the parameters after `steps_run` steps when an
    /// evaluation is due (every `every` steps, the last step, or over the budget).
    fn score_if_due(
        &mut self,
        steps_run: usize,
        over_budget: bool,
    ) -> Result<(), TrainError<O::Error, N::Failure>> {
        let config = self.config;
        let Scoring::Every {
            every,
            criterion,
            recoverable,
        } = config.selection
        else {
            return Ok(());
        };
        if !(steps_run.is_multiple_of(every) || steps_run == config.iterations || over_budget) {
            return Ok(());
        }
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
        self.best.record(steps_run, score, scored);
        if self.average.is_some() {
            self.objective.restore(&self.params)?;
        }
        Ok(())
    }

    /// Why the run ends after `steps_run` steps, if it does.
    fn ending(
        &self,
        steps_run: usize,
        interrupted: bool,
        over_budget: bool,
    ) -> Option<TerminationReason> {
        if interrupted {
            Some(TerminationReason::Interrupted)
        } else if over_budget {
            Some(TerminationReason::Budget)
        } else if self
            .config
            .patience
            .is_some_and(|p| self.best.evals_since >= p)
        {
            Some(TerminationReason::Patience)
        } else if steps_run == self.config.iterations {
            Some(TerminationReason::Iterations)
        } else {
            None
        }
    }

    /// Ends the run: with [`StepLoss`] a run that completed its steps scores its last
    /// parameters (a non-finite loss there ends it as [`TerminationReason::NonFinite`], or
    /// fails as the policy says at the start), then the objective takes the best parameters.
    /// A run that has not ended counts as interrupted.
    ///
    /// # Errors
    /// As [`train`](super::train).
    pub fn finish(mut self) -> Outcome<(O, TrainerReport<S::Initial>), O, N> {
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
