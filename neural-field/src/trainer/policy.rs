//! The policies whose choice changes what can happen: the selection ([`StepLoss`], [`Every`])
//! and the non-finite policy ([`Stop`], [`Rollback`]), with the loop's side of them (named in
//! the traits' hidden methods only, so not nameable outside the trainer).

use serde::{Deserialize, Serialize};

use super::{Evaluate, Objective, Score};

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
    /// What the report holds of the start ([`TrainerReport::initial`]): nothing (`()`) for
    /// [`StepLoss`], whose first score comes with the first step, and the start's [`Score`]
    /// for [`Every`], which always scores it.
    ///
    /// [`TrainerReport::initial`]: super::TrainerReport::initial
    type Initial: Copy + std::fmt::Debug + PartialEq;

    /// How the loop scores parameters under this selection.
    #[doc(hidden)]
    fn scoring(&self) -> Scoring<O>;

    /// Scores the start: what the report keeps of it, and the score keep-best starts from.
    ///
    /// # Errors
    /// The objective's.
    #[doc(hidden)]
    fn score_start(objective: &mut O) -> Result<(Self::Initial, Option<Score>), O::Error>;
}

impl<O: Objective> Selection<O> for StepLoss {
    type Initial = ();

    fn scoring(&self) -> Scoring<O> {
        Scoring::StepLoss
    }

    fn score_start(_: &mut O) -> Result<((), Option<Score>), O::Error> {
        Ok(((), None))
    }
}

impl<O: Evaluate> Selection<O> for Every {
    type Initial = Score;

    fn scoring(&self) -> Scoring<O> {
        Scoring::Every {
            every: self.0,
            criterion: O::criterion,
            recoverable: O::recoverable,
        }
    }

    fn score_start(objective: &mut O) -> Result<(Score, Option<Score>), O::Error> {
        let score = objective.criterion()?;
        Ok((score, Some(score)))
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

/// End training ([`TerminationReason::NonFinite`](super::TerminationReason::NonFinite)); a
/// non-finite loss or gradient at the start fails with [`NonFiniteStart`].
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

// The loop's side of the policies.

/// How parameters are scored ([`Selection::scoring`]).
pub enum Scoring<O: Objective> {
    /// The loss of every step.
    StepLoss,
    /// The objective's criterion every `every` steps.
    Every {
        /// Steps between evaluations.
        every: usize,
        /// [`Evaluate::criterion`].
        criterion: fn(&mut O) -> Result<Score, O::Error>,
        /// [`Evaluate::recoverable`].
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
    /// End the run ([`TerminationReason::NonFinite`](super::TerminationReason::NonFinite)).
    End,
    /// Put back the last finite parameters and go on, or then fail with `give_up`.
    Rollback {
        /// The failure, when too many steps in a row were not finite.
        give_up: Option<F>,
    },
}
