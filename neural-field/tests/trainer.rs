//! The shared training loop's policies on small objectives whose every step is known.

use std::ops::ControlFlow;

use neural_field::trainer::{
    self, Diverged, Evaluate, Every, NonFinitePolicy, NonFiniteStart, Objective, Progress,
    Rollback, Score, Selection, TerminationReason, TrainError, TrainReport, TrainerConfig,
    WeightDecay,
};

/// f(θ) = Σ (θᵢ − 1)², with scripted non-finite steps and a scripted criterion.
struct Scripted {
    theta: Vec<f64>,
    /// Steps whose gradient is NaN.
    nan_steps: Vec<usize>,
    /// Criterion values returned in turn by `criterion` (then the loss).
    criteria: Vec<f64>,
    evaluations: usize,
    restores: usize,
    /// The parameters of every step's update, in order.
    stepped: Vec<Vec<f64>>,
    /// The parameters each loss and gradient was computed at, and each criterion scored.
    at_steps: Vec<Vec<f64>>,
    scored: Vec<Vec<f64>>,
}

impl Scripted {
    fn new(theta: Vec<f64>) -> Self {
        Self {
            theta,
            nan_steps: Vec::new(),
            criteria: Vec::new(),
            evaluations: 0,
            restores: 0,
            stepped: Vec::new(),
            at_steps: Vec::new(),
            scored: Vec::new(),
        }
    }

    fn loss(&self) -> f64 {
        self.theta.iter().map(|t| (t - 1.0) * (t - 1.0)).sum()
    }
}

impl Objective for Scripted {
    type Error = String;

    fn params(&self) -> Vec<f64> {
        self.theta.clone()
    }

    fn update(&mut self, params: &[f64]) -> Result<(), String> {
        self.stepped.push(params.to_vec());
        self.theta = params.to_vec();
        Ok(())
    }

    fn restore(&mut self, params: &[f64]) -> Result<(), String> {
        self.restores += 1;
        self.theta = params.to_vec();
        Ok(())
    }

    fn loss_and_gradient(&mut self, step: usize) -> Result<Option<(f64, Vec<f64>)>, String> {
        self.at_steps.push(self.theta.clone());
        if self.nan_steps.contains(&step) {
            return Ok(None);
        }
        let grad = self.theta.iter().map(|t| 2.0 * (t - 1.0)).collect();
        Ok(Some((self.loss(), grad)))
    }
}

impl Evaluate for Scripted {
    fn criterion(&mut self) -> Result<Score, String> {
        self.scored.push(self.theta.clone());
        let c = self.criteria.get(self.evaluations).copied();
        self.evaluations += 1;
        Ok(Score {
            criterion: c.unwrap_or_else(|| self.loss()),
            loss: self.loss(),
        })
    }
}

/// What [`run`] gives: the outcome of `train` whose selection knows `I` of the start, under
/// the policy `N`, and every step's progress.
type Outcome<I, N> = (
    Result<trainer::TrainerReport<I>, TrainError<String, <N as NonFinitePolicy>::Failure>>,
    Vec<Progress>,
);

fn run<'a, S: Selection<&'a mut Scripted>, N: NonFinitePolicy>(
    obj: &'a mut Scripted,
    config: &TrainerConfig<S, N>,
) -> Outcome<S::Initial, N> {
    let mut seen = Vec::new();
    let r = trainer::train(obj, config, |p| {
        seen.push(p.clone());
        ControlFlow::Continue(())
    });
    (r, seen)
}

#[test]
fn the_report_of_every_holds_the_start_s_score_and_step_loss_the_first_step_s_loss() {
    // At θ = 3 the loss is 4; the scripted criterion of the start is 9.
    let config = TrainerConfig {
        iterations: 4,
        learning_rate: 0.1,
        ..TrainerConfig::default()
    };
    let mut obj = Scripted::new(vec![3.0]);
    obj.criteria = vec![9.0];
    let r = run(&mut obj, &config.select_by(Every(2))).0.unwrap();
    // `Every` always scores the start: its report's `initial` is a score, not an option.
    let start: Score = r.initial;
    assert_eq!(
        start,
        Score {
            criterion: 9.0,
            loss: 4.0
        }
    );
    assert_eq!(r.history[0], (0, 9.0));
    let report = TrainReport::from(r.clone());
    assert_eq!(
        (report.initial_loss, report.best_loss, report.final_loss),
        (4.0, r.best.criterion, r.best.loss)
    );
    assert_eq!(
        (
            report.best_iteration,
            report.iterations_run,
            report.kept_attempt
        ),
        (r.best_iteration, 4, 0)
    );
    assert_eq!(report.history, r.history);
    // `StepLoss` knows nothing of the start before the first step, whose loss is the initial.
    let mut obj = Scripted::new(vec![3.0]);
    let r = run(&mut obj, &config).0.unwrap();
    let () = r.initial;
    assert_eq!(r.history[0], (0, 4.0));
    assert_eq!(r.history.len(), 5);
    assert_eq!(
        TrainReport::from(r).initial_loss.to_bits(),
        4.0f64.to_bits()
    );
    // A first step rolled back: no loss of the start was seen.
    let mut obj = Scripted::new(vec![3.0]);
    obj.nan_steps = vec![0];
    let rolled_back = config.on_non_finite(Rollback { max_retries: 2 });
    let r = run(&mut obj, &rolled_back).0.unwrap();
    assert_eq!(r.history[0].0, 1);
    assert!(TrainReport::from(r).initial_loss.is_nan());
}

#[test]
fn a_rolled_back_step_restores_the_parameters_and_halves_the_rate() {
    let mut obj = Scripted::new(vec![3.0]);
    obj.nan_steps = vec![2, 3];
    let config = TrainerConfig {
        iterations: 6,
        learning_rate: 0.1,
        ..TrainerConfig::default()
    }
    .select_by(Every(100))
    .on_non_finite(Rollback { max_retries: 2 });
    let (r, seen) = run(&mut obj, &config);
    let r = r.unwrap();
    assert_eq!((r.rollbacks, r.iterations_run), (2, 6));
    let lrs: Vec<f64> = seen.iter().map(|p| p.learning_rate).collect();
    assert_eq!(lrs, [0.1, 0.1, 0.1, 0.05, 0.025, 0.025]);
    assert!(seen[2].loss.is_nan() && seen[3].loss.is_nan() && seen[4].loss.is_finite());
    // Scored at the start and after the last step only; the last is the best.
    assert_eq!(r.history.iter().map(|h| h.0).collect::<Vec<_>>(), [0, 6]);
    assert_eq!(r.best_iteration, 6);
}

#[test]
fn too_many_non_finite_steps_in_a_row_diverge_with_the_best_parameters_restored() {
    let mut obj = Scripted::new(vec![3.0]);
    obj.nan_steps = vec![1, 2, 3, 4];
    let config = TrainerConfig {
        iterations: 10,
        ..TrainerConfig::default()
    }
    .select_by(Every(1))
    .on_non_finite(Rollback { max_retries: 3 });
    let (r, _) = run(&mut obj, &config);
    match r {
        Err(TrainError::NonFinite(Diverged {
            iteration, retries, ..
        })) => assert_eq!((iteration, retries), (4, 4)),
        other => panic!("expected divergence, got {other:?}"),
    }
    // The best was after step 1 (the only finite update).
    assert!(obj.theta[0] < 3.0);
}

#[test]
fn the_stop_policy_ends_training_and_fails_only_at_the_start() {
    let config = TrainerConfig {
        iterations: 10,
        ..TrainerConfig::default()
    };
    let mut obj = Scripted::new(vec![3.0]);
    obj.nan_steps = vec![0];
    assert!(matches!(
        run(&mut obj, &config).0,
        Err(TrainError::NonFinite(NonFiniteStart))
    ));
    let mut obj = Scripted::new(vec![3.0]);
    obj.nan_steps = vec![4];
    let r = run(&mut obj, &config).0.unwrap();
    assert_eq!(r.termination, TerminationReason::NonFinite);
    // Steps 0–3 scored θ₀…θ₃; the kept one is θ₃, the lowest.
    assert_eq!(r.history.len(), 4);
    assert_eq!(r.best_iteration, 3);
}

#[test]
fn step_loss_selection_scores_every_step_and_the_final_parameters() {
    let mut obj = Scripted::new(vec![3.0, -1.0]);
    let config = TrainerConfig {
        iterations: 5,
        learning_rate: 0.1,
        ..TrainerConfig::default()
    };
    let r = run(&mut obj, &config).0.unwrap();
    assert_eq!(r.termination, TerminationReason::Iterations);
    assert_eq!(
        r.history.iter().map(|h| h.0).collect::<Vec<_>>(),
        [0, 1, 2, 3, 4, 5]
    );
    assert!(r.history.windows(2).all(|w| w[1].1 < w[0].1));
    assert_eq!(r.best_iteration, 5);
    assert_eq!(r.best.criterion.to_bits(), obj.loss().to_bits());
}

#[test]
fn patience_counts_evaluations_without_improvement_and_keeps_the_best() {
    let mut obj = Scripted::new(vec![3.0]);
    // Start 10, then 5, 7, 8, 9, …: the best is after step 1.
    obj.criteria = vec![10.0, 5.0, 7.0, 8.0, 9.0, 9.5, 9.7];
    let config = TrainerConfig {
        iterations: 50,
        patience: Some(3),
        ..TrainerConfig::default()
    }
    .select_by(Every(1));
    let (r, seen) = run(&mut obj, &config);
    let r = r.unwrap();
    assert_eq!(r.termination, TerminationReason::Patience);
    assert_eq!((r.best_iteration, r.iterations_run, seen.len()), (1, 4, 4));
    assert_eq!(r.best.criterion.to_bits(), 5.0f64.to_bits());
    assert!(
        seen.iter()
            .all(|p| p.best_loss.to_bits() == 5.0f64.to_bits())
    );
}

#[test]
fn l2_decay_enters_the_gradient_and_decoupled_decay_the_update() {
    // At θ = 1 the loss gradient is 0, so only the decay moves θ. Adam's first step moves a
    // parameter by lr · g / (|g| + ε) ≈ lr for the L2 gradient g = λθ, and by lr · λ θ
    // when decoupled.
    let step = |wd| {
        let mut obj = Scripted::new(vec![1.0]);
        // A criterion that improves, so the stepped parameters are the kept ones.
        obj.criteria = vec![1.0, 0.5];
        let config = TrainerConfig {
            iterations: 1,
            learning_rate: 0.01,
            weight_decay: wd,
            ..TrainerConfig::default()
        }
        .select_by(Every(1));
        let _ = run(&mut obj, &config);
        obj.theta[0]
    };
    let l2 = step(WeightDecay::L2(0.1));
    let decoupled = step(WeightDecay::Decoupled(0.1));
    assert!(
        (l2 - (1.0 - 0.01 * 0.1 / (0.1 + 1e-8))).abs() < 1e-15,
        "{l2}"
    );
    assert!(
        (decoupled - (1.0 - 0.01 * 0.1)).abs() < 1e-15,
        "{decoupled}"
    );
}

#[test]
fn settings_out_of_range_are_refused_before_any_step() {
    fn refused<S: for<'a> Selection<&'a mut Scripted>>(bad: TrainerConfig<S>) {
        let mut obj = Scripted::new(vec![3.0]);
        assert!(matches!(
            run(&mut obj, &bad).0,
            Err(TrainError::InvalidConfig(_))
        ));
        assert_eq!(obj.theta, [3.0], "no step was taken");
    }
    for bad in [
        TrainerConfig {
            learning_rate: 0.0,
            ..TrainerConfig::default()
        },
        TrainerConfig {
            grad_clip: Some(f64::NAN),
            ..TrainerConfig::default()
        },
        TrainerConfig {
            weight_decay: WeightDecay::L2(-1.0),
            ..TrainerConfig::default()
        },
        TrainerConfig {
            average: Some(0.9), // nothing to score the average with
            ..TrainerConfig::default()
        },
    ] {
        refused(bad);
    }
    for bad in [
        TrainerConfig::default().select_by(Every(0)),
        TrainerConfig {
            average: Some(1.0),
            ..TrainerConfig::default()
        }
        .select_by(Every(5)),
    ] {
        refused(bad);
    }
}

#[test]
fn averaging_scores_and_keeps_the_moving_average_while_the_steps_go_on_from_the_iterate() {
    let mut obj = Scripted::new(vec![3.0, -2.0]);
    // The start, then the averages after steps 2 and 4; the first average is the best.
    obj.criteria = vec![10.0, 1.0, 5.0];
    let config = TrainerConfig {
        iterations: 4,
        learning_rate: 0.1,
        average: Some(0.5),
        ..TrainerConfig::default()
    }
    .select_by(Every(2));
    let report = run(&mut obj, &config).0.unwrap();
    assert_eq!(obj.stepped.len(), 4);
    // Every step starts from the previous step's parameters, not from the average.
    for k in 1..4 {
        assert_eq!(obj.at_steps[k], obj.stepped[k - 1], "step {k}");
    }
    // θ̄ ← ½ θ̄ + ½ θ after each step, from θ̄ = θ₀.
    let mut avg = vec![vec![3.0, -2.0]];
    for p in &obj.stepped {
        let a = avg.last().unwrap();
        avg.push(a.iter().zip(p).map(|(a, p)| 0.5 * a + 0.5 * p).collect());
    }
    assert_eq!(obj.scored, [avg[0].clone(), avg[2].clone(), avg[4].clone()]);
    assert_ne!(avg[2], obj.stepped[1]);
    // The best evaluation's average is what the objective is left with.
    assert_eq!((report.best_iteration, report.best.criterion), (2, 1.0));
    assert_eq!(obj.theta, avg[2]);
}

#[test]
fn a_run_in_pieces_takes_the_steps_of_one_uninterrupted_run() {
    // A rollback, a scripted criterion (keep-best picks step 4, not the last) and averaging.
    let script = || {
        let mut obj = Scripted::new(vec![3.0, -2.0]);
        obj.nan_steps = vec![5];
        obj.criteria = vec![9.0, 5.0, 1.0, 4.0, 3.0, 2.0];
        obj
    };
    let config = TrainerConfig {
        iterations: 10,
        learning_rate: 0.1,
        average: Some(0.5),
        ..TrainerConfig::default()
    }
    .select_by(Every(2))
    .on_non_finite(Rollback { max_retries: 2 });
    let mut whole = script();
    let (want, seen_whole) = run(&mut whole, &config);
    let want = want.unwrap();
    let mut seen = Vec::new();
    let mut run = trainer::Run::new(script(), &config).unwrap();
    for until in [3, 3, 4, 7, 100] {
        run.run_until(until, |p| {
            seen.push(p.clone());
            ControlFlow::Continue(())
        })
        .unwrap();
        assert_eq!(run.iterations_run(), until.min(10));
    }
    assert!(run.has_ended());
    let (pieces, got) = run.finish().unwrap();
    assert_eq!(pieces.stepped, whole.stepped);
    assert_eq!(pieces.at_steps, whole.at_steps);
    assert_eq!(pieces.scored, whole.scored);
    assert_eq!(pieces.theta, whole.theta);
    let steps = |s: &[Progress]| -> Vec<(usize, u64, u64)> {
        s.iter()
            .map(|p| (p.iteration, p.loss.to_bits(), p.learning_rate.to_bits()))
            .collect()
    };
    assert_eq!(steps(&seen), steps(&seen_whole));
    assert_eq!(
        (got.best, got.best_iteration, got.history, got.rollbacks),
        (want.best, want.best_iteration, want.history, want.rollbacks)
    );
    assert_eq!(
        (got.termination, want.best_iteration),
        (TerminationReason::Iterations, 4)
    );
}

#[test]
fn the_best_so_far_is_scored_without_disturbing_the_run() {
    let script = || {
        let mut obj = Scripted::new(vec![3.0]);
        obj.criteria = vec![9.0, 1.0, 4.0, 3.0];
        obj
    };
    let config = TrainerConfig {
        iterations: 6,
        learning_rate: 0.1,
        ..TrainerConfig::default()
    }
    .select_by(Every(2));
    let mut whole = script();
    run(&mut whole, &config).0.unwrap();
    let mut run = trainer::Run::new(script(), &config).unwrap();
    run.run_until(4, |_| ControlFlow::Continue(())).unwrap();
    // The best so far is step 2's parameters (criterion 1), not the current step 4's.
    let at_best = run.with_best(|o| o.theta.clone()).unwrap();
    assert_eq!(at_best, whole.stepped[1]);
    assert_eq!(run.best().criterion.to_bits(), 1.0f64.to_bits());
    run.run_until(6, |_| ControlFlow::Continue(())).unwrap();
    let (obj, _) = run.finish().unwrap();
    assert_eq!(obj.stepped, whole.stepped);
    assert_eq!(obj.theta, whole.theta);
}
