//! What a run did: the loop's [`TrainerReport`], with the criterion and loss of its scores, and
//! the [`TrainReport`] the models return and the files keep.

use serde::{Deserialize, Deserializer, Serialize};

use super::Score;

/// Why [`train`](super::train) stopped.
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
    /// A step was not finite ([`Stop`](super::Stop), or a non-finite loss at the last
    /// parameters).
    NonFinite,
}

/// What [`train`](super::train) did; the objective holds the best parameters when it returns.
/// `I` is what the selection knows of the start ([`Selection::Initial`]): `()` for
/// [`StepLoss`](super::StepLoss), the start's [`Score`] for [`Every`](super::Every).
///
/// [`Selection::Initial`]: super::Selection::Initial
#[derive(Debug, Clone, PartialEq)]
pub struct TrainerReport<I = ()> {
    /// The start's score ([`Every`](super::Every)), or nothing ([`StepLoss`](super::StepLoss)).
    pub initial: I,
    /// The best score seen (the kept parameters'); an infinite criterion if none was.
    pub best: Score,
    /// The step count at which the kept parameters were reached (0 = the start).
    pub best_iteration: usize,
    /// Steps run.
    pub iterations_run: usize,
    /// Steps rolled back ([`Rollback`](super::Rollback)).
    pub rollbacks: usize,
    /// Why training stopped.
    pub termination: TerminationReason,
    /// (step count, criterion) at every evaluation, NaN where it could not be computed.
    pub history: Vec<(usize, f64)>,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// What a training run did, as the workspace's models return it and its files keep it: the
/// ODE method's (`diffeo_ds::train`, the `training` block of `metrics.json`) and SDS-EF's
/// (`baselines`). It is the loop's [`TrainerReport`] with the scores as numbers
/// ([`From`]), and the index of the kept attempt.
///
/// Files written before the report was shared still read: the `training` block of an older
/// `metrics.json` (no `best_loss`, `best_iteration` or `rollbacks`: NaN, 0 and 0) and the
/// keys `final_train_loss` and `attempt` (earlier `restarts`) of `diffeo_ds::TrainReport`. A
/// NaN is written as `null` and read back as NaN.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// The training loss at the start: the start's score with [`Every`](super::Every), the
    /// first step's loss with [`StepLoss`](super::StepLoss) (NaN if that was not finite).
    #[serde(deserialize_with = "nan_if_null")]
    pub initial_loss: f64,
    /// The best criterion seen, the kept parameters' (with `StepLoss` their loss).
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub best_loss: f64,
    /// The training loss of the kept parameters (on the subset the criterion scores).
    #[serde(alias = "final_train_loss", deserialize_with = "nan_if_null")]
    pub final_loss: f64,
    /// The step count at which the kept parameters were reached (0 = the start).
    #[serde(default)]
    pub best_iteration: usize,
    /// Adam steps run.
    pub iterations_run: usize,
    /// Steps rolled back ([`Rollback`](super::Rollback)).
    #[serde(default)]
    pub rollbacks: usize,
    /// Why training stopped (`interrupted` after Ctrl-C or a stopping observer).
    #[serde(default)]
    pub termination: TerminationReason,
    /// (step count, criterion) at every evaluation, NaN where it could not be computed. With
    /// `StepLoss` every step's loss, so a run that completes has `iterations + 1` entries.
    #[serde(default, deserialize_with = "history_nan_if_null")]
    pub history: Vec<(usize, f64)>,
    /// The index of the kept run among a caller's attempts from new seeds (0 = the first; a
    /// single run is attempt 0).
    #[serde(default, alias = "attempt", alias = "restarts")]
    pub kept_attempt: usize,
    /// Wall-clock seconds of training (a caller that trains several attempts sums theirs).
    pub seconds: f64,
}

impl TrainReport {
    /// Whether the observer stopped training before its own end (every step, patience, the
    /// budget or a non-finite step): the model is then the best of a shorter run than its
    /// settings say.
    pub fn interrupted(&self) -> bool {
        self.termination == TerminationReason::Interrupted
    }
}

impl<I> TrainerReport<I> {
    /// The report with the start's training loss `initial_loss`, as attempt 0.
    fn summary(self, initial_loss: f64) -> TrainReport {
        TrainReport {
            initial_loss,
            best_loss: self.best.criterion,
            final_loss: self.best.loss,
            best_iteration: self.best_iteration,
            iterations_run: self.iterations_run,
            rollbacks: self.rollbacks,
            termination: self.termination,
            history: self.history,
            kept_attempt: 0,
            seconds: self.seconds,
        }
    }
}

/// A run selected by [`Every`](super::Every): the initial loss is the start's score's.
impl From<TrainerReport<Score>> for TrainReport {
    fn from(report: TrainerReport<Score>) -> Self {
        let initial_loss = report.initial.loss;
        report.summary(initial_loss)
    }
}

/// A run selected by [`StepLoss`](super::StepLoss): the initial loss is the first step's,
/// NaN when that step was not finite (rolled back, so never an evaluation).
impl From<TrainerReport> for TrainReport {
    fn from(report: TrainerReport) -> Self {
        let initial_loss = match report.history.first() {
            Some(&(0, loss)) => loss,
            _ => f64::NAN,
        };
        report.summary(initial_loss)
    }
}

fn nan() -> f64 {
    f64::NAN
}

/// A number that may be `null` (serde_json writes a NaN so): NaN.
fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// A history whose criteria may be `null`: NaN there.
fn history_nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<(usize, f64)>, D::Error> {
    let history = Vec::<(usize, Option<f64>)>::deserialize(d)?;
    Ok(history
        .into_iter()
        .map(|(i, c)| (i, c.unwrap_or(f64::NAN)))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(json: &str) -> TrainReport {
        serde_json::from_str(json).unwrap()
    }

    #[test]
    fn the_training_block_of_an_older_metrics_file_reads() {
        // As `learn`'s `TrainingSummary` wrote it before the report was shared.
        let r = read(
            r#"{"initial_loss": 0.5, "final_loss": 0.01, "iterations_run": 300,
                "termination": "patience", "seconds": 12.5,
                "history": [[0, 0.4], [100, 0.02]], "kept_attempt": 2}"#,
        );
        assert_eq!(
            (
                r.initial_loss,
                r.final_loss,
                r.iterations_run,
                r.kept_attempt
            ),
            (0.5, 0.01, 300, 2)
        );
        assert_eq!(r.termination, TerminationReason::Patience);
        assert_eq!(r.history, [(0, 0.4), (100, 0.02)]);
        assert!(r.best_loss.is_nan() && r.best_iteration == 0 && r.rollbacks == 0);
        // Without the keys that had defaults there.
        let r = read(
            r#"{"initial_loss": 0.5, "final_loss": 0.01, "iterations_run": 3,
                "termination": "interrupted", "seconds": 1.0}"#,
        );
        assert!(r.history.is_empty() && r.kept_attempt == 0 && r.interrupted());
    }

    #[test]
    fn an_older_diffeo_ds_train_report_reads() {
        let old = r#"{"initial_loss": 0.5, "best_loss": 0.02, "final_train_loss": 0.01,
            "best_iteration": 100, "iterations_run": 300, "rollbacks": 1,
            "history": [[0, 0.4], [100, 0.02]], "restarts": 1, "seconds": 12.5}"#;
        let r = read(old);
        assert_eq!((r.final_loss, r.kept_attempt, r.rollbacks), (0.01, 1, 1));
        assert_eq!(r.termination, TerminationReason::Iterations);
        let r = read(&old.replace("restarts", "attempt"));
        assert_eq!(r.kept_attempt, 1);
    }

    #[test]
    fn a_report_with_nan_reads_back() {
        let r = TrainReport {
            initial_loss: f64::NAN,
            best_loss: 0.25,
            final_loss: 0.25,
            best_iteration: 2,
            iterations_run: 4,
            rollbacks: 0,
            termination: TerminationReason::NonFinite,
            history: vec![(0, f64::NAN), (2, 0.25)],
            kept_attempt: 0,
            seconds: 0.5,
        };
        let back = read(&serde_json::to_string(&r).unwrap());
        assert!(back.initial_loss.is_nan() && back.history[0].1.is_nan());
        assert_eq!((back.history[1], back.best_loss), ((2, 0.25), 0.25));
    }
}
