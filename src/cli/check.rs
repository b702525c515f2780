//! `odemorph check`: the stability figures of a saved model, as JSON. Rollouts from random
//! starts in a box (by default [−1, 1]^d, twice the normalised data's extent) must reach x*
//! and V(x) = ‖φ_1⁻¹(x) − y*‖²_K must fall at every step; starts far away (‖x₀‖ = 10, 10³,
//! 10⁶) must converge or end with a typed error, and no rollout may hold NaN or ±∞.
//! With `--goal` the same checks run on the system moved to that goal ([`MovedGoal`]).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use diffeo_ds::{
    DataRecord, Frame, JacobianMode, MovedGoal, PathCheck, PathOutcome, RolloutConfig, SavedModel,
    TimeStepper,
};
use learn::rng::SplitMix64;
use rayon::prelude::*;
use serde::Serialize;

/// The time integrator of the check's rollouts.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum StepperArg {
    /// x ← x + dt f(x) (as the LASA evaluation).
    Euler,
    /// Classic RK4 in time.
    Rk4,
}

/// Arguments of `odemorph check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// Model file.
    #[arg(long)]
    model: PathBuf,
    /// Random starts in the box.
    #[arg(long, default_value_t = 10_000)]
    starts: usize,
    /// A moved goal in the data's task units (x1,x2,...; a pose model: the position x,y,z in m):
    /// check the system translated so that its equilibrium is there (starts around it).
    #[arg(long, allow_hyphen_values = true, value_delimiter = ',')]
    goal: Option<Vec<f64>>,
    /// Half-width of the box of starts around x* or the --goal (model units; the data span
    /// [−0.5, 0.5]).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    half_width: f64,
    /// Convergence radius ‖x − x*‖ <.
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    tolerance: f64,
    /// Time integrator.
    #[arg(long, value_enum, default_value_t = StepperArg::Rk4)]
    stepper: StepperArg,
    /// Time step.
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true)]
    dt: f64,
    /// Steps per rollout at most.
    #[arg(long, default_value_t = 2000)]
    max_steps: usize,
    /// Far-away start radii ‖x₀ − x*‖ (comma-separated; empty for none).
    #[arg(long, value_delimiter = ',', default_value = "10,1e3,1e6")]
    far: Vec<f64>,
    /// Starts per far-away radius (random directions; 0 skips them).
    #[arg(long, default_value_t = 16)]
    far_starts: usize,
    /// How f is computed: variational, tangent, backward-jacobian.
    #[arg(long, default_value = "tangent")]
    mode: JacobianMode,
    /// Seed of the starts.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Grid points per axis of the search for a pose model's largest sublevel set inside the
    /// log map's domain (`diffeo_ds::pose::log_domain_level`).
    #[arg(long, default_value_t = 5)]
    log_domain_resolution: usize,
}

/// For a pose model: the largest level c whose sublevel set {V < c} stays inside the box of
/// starts (positions) and the log map's domain ‖r‖ < π, where the guarantee holds for the pose.
#[derive(Serialize)]
struct PoseDomain {
    /// The level c (grid estimate; the true one is at most this).
    level: f64,
    /// The state (m, rad) on the boundary where V is smallest.
    argmin: [f64; 6],
    /// Boundary states evaluated.
    evaluated: usize,
    /// The position box (m), per axis [lo, hi] (around the moved goal with `--goal`).
    position_box: [[f64; 2]; 3],
    /// Random starts with V(x₀) < level, where convergence of the pose is guaranteed.
    starts_inside: usize,
    /// Of those, the ones that converged with V falling at every step.
    starts_inside_converged: usize,
}

/// Starts per lockstep batch.
const CHUNK: usize = 250;

/// One start that failed, for the report.
#[derive(Serialize)]
struct Failure {
    start: Vec<f64>,
    error: String,
}

/// Counts and worst cases over a set of rollouts.
#[derive(Serialize)]
struct Group {
    starts: usize,
    converged: usize,
    not_converged: usize,
    failed: usize,
    non_finite: usize,
    lyapunov_decreasing: usize,
    /// Largest ‖x_last − x*‖ over the rollouts that did not fail.
    max_final_distance: f64,
    /// max over every step of every rollout of V(xₖ₊₁)/V(xₖ).
    worst_lyapunov_ratio: f64,
    /// Most steps any converged rollout took, and its start.
    max_steps_to_converge: usize,
    slowest_start: Option<Vec<f64>>,
    /// The start that ended farthest from x*.
    farthest_end_start: Option<Vec<f64>>,
    /// Up to 10 failed starts with their errors.
    failures: Vec<Failure>,
}

impl Group {
    fn of(paths: &[PathCheck]) -> Self {
        let count = |p: fn(&PathCheck) -> bool| paths.iter().filter(|c| p(c)).count();
        let ok: Vec<&PathCheck> = paths
            .iter()
            .filter(|c| !matches!(c.outcome, PathOutcome::Failed(_)))
            .collect();
        let farthest = ok
            .iter()
            .max_by(|a, b| a.final_distance.total_cmp(&b.final_distance));
        let slowest = paths
            .iter()
            .filter(|c| c.outcome == PathOutcome::Converged)
            .max_by_key(|c| c.steps);
        Self {
            starts: paths.len(),
            converged: count(|c| c.outcome == PathOutcome::Converged),
            not_converged: count(|c| c.outcome == PathOutcome::NotConverged),
            failed: count(|c| matches!(c.outcome, PathOutcome::Failed(_))),
            non_finite: count(|c| !c.finite),
            lyapunov_decreasing: ok.iter().filter(|c| c.lyapunov_decreasing).count(),
            max_final_distance: farthest.map_or(0.0, |c| c.final_distance),
            worst_lyapunov_ratio: ok
                .iter()
                .map(|c| c.worst_lyapunov_ratio)
                .fold(0.0, f64::max),
            max_steps_to_converge: slowest.map_or(0, |c| c.steps),
            slowest_start: slowest.map(|c| c.start.clone()),
            farthest_end_start: farthest.map(|c| c.start.clone()),
            failures: paths
                .iter()
                .filter_map(|c| match &c.outcome {
                    PathOutcome::Failed(e) => Some(Failure {
                        start: c.start.clone(),
                        error: e.clone(),
                    }),
                    _ => None,
                })
                .take(10)
                .collect(),
        }
    }
}

#[derive(Serialize)]
struct FarGroup {
    radius: f64,
    #[serde(flatten)]
    group: Group,
}

#[derive(Serialize)]
struct Report {
    model: String,
    dim: usize,
    seed: u64,
    stepper: &'static str,
    dt: f64,
    max_steps: usize,
    tolerance: f64,
    mode: &'static str,
    box_half_width: f64,
    /// The moved goal (`--goal`) in model units, or the trained target x*.
    goal: Vec<f64>,
    /// Whether `goal` was moved from the trained target.
    moved_goal: bool,
    random_starts: Group,
    /// Pose models only: the sublevel set inside the log map's domain.
    #[serde(skip_serializing_if = "Option::is_none")]
    pose_log_domain: Option<PoseDomain>,
    far_away: Vec<FarGroup>,
    /// Every box start converged with V falling at every step, and every far start converged
    /// or ended with a typed error; no rollout held a non-finite state.
    passed: bool,
    seconds: f64,
}

impl StepperArg {
    fn stepper(self) -> TimeStepper {
        match self {
            Self::Euler => TimeStepper::Euler,
            Self::Rk4 => TimeStepper::Rk4,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::Euler => "euler",
            Self::Rk4 => "rk4",
        }
    }
}

impl CheckArgs {
    /// Refuses values out of range, naming the flag.
    fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("--half-width", self.half_width),
            ("--tolerance", self.tolerance),
            ("--dt", self.dt),
        ] {
            if !(v.is_finite() && v > 0.0) {
                bail!("{name} must be a finite number > 0, got {v}");
            }
        }
        if let Some(r) = self.far.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
            bail!("--far radii must be finite numbers > 0, got {r}");
        }
        if self.starts == 0 || self.max_steps == 0 {
            bail!("--starts and --max-steps must be at least 1");
        }
        if self.mode == JacobianMode::Autograd {
            bail!(
                "--mode autograd has no batched rollout; use variational, tangent or backward-jacobian"
            );
        }
        Ok(())
    }

    /// The rollouts' settings.
    fn rollout_config(&self) -> RolloutConfig {
        RolloutConfig {
            stepper: self.stepper.stepper(),
            dt: self.dt,
            steps: self.max_steps,
            stop_radius: Some(self.tolerance),
            mode: self.mode,
        }
    }
}

/// The system checked: the model's, or the one moved to `--goal`.
struct Checked<'a> {
    ds: &'a diffeo_ds::DiffeoDs,
    moved: Option<MovedGoal<'a>>,
    config: RolloutConfig,
}

impl Checked<'_> {
    /// Its equilibrium.
    fn target(&self) -> Vec<f64> {
        self.moved
            .as_ref()
            .map_or_else(|| self.ds.target().to_vec(), |m| m.goal().to_vec())
    }

    /// The rollouts from `starts` (`n × d` row-major), in lockstep batches on rayon's pool.
    fn paths(&self, starts: &[f64]) -> Result<Vec<PathCheck>> {
        let d = self.ds.dim();
        let parts: Vec<Vec<PathCheck>> = starts
            .par_chunks(CHUNK * d)
            .map(|part| match &self.moved {
                Some(m) => m.check_paths(part, &self.config, CHUNK),
                None => diffeo_ds::check_paths(self.ds, part, &self.config, CHUNK),
            })
            .collect::<Result<_, _>>()?;
        Ok(parts.into_iter().flatten().collect())
    }
}

/// `n` starts at distance `radius` from `target` in random directions (`n × d` row-major).
fn far_starts(rng: &mut SplitMix64, target: &[f64], radius: f64, n: usize) -> Vec<f64> {
    let d = target.len();
    let mut far = Vec::with_capacity(n * d);
    for _ in 0..n {
        let dir: Vec<f64> = (0..d).map(|_| rng.symmetric()).collect();
        let norm = dir.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-12);
        far.extend(dir.iter().zip(target).map(|(u, t)| t + radius * u / norm));
    }
    far
}

/// Runs `odemorph check`.
pub fn run(args: &CheckArgs) -> Result<()> {
    args.validate()?;
    let clock = Instant::now();
    let model = SavedModel::load(&args.model)?;
    let ds = &model.ds;
    let d = ds.dim();
    let checked = Checked {
        ds,
        moved: match &args.goal {
            Some(goal) => Some(MovedGoal::new(ds, goal_in_model_units(&model, goal)?)?),
            None => None,
        },
        config: args.rollout_config(),
    };
    let target = checked.target();
    let mut rng = SplitMix64::new(args.seed);
    let starts: Vec<f64> = (0..args.starts * d)
        .map(|i| target[i % d] + args.half_width * rng.symmetric())
        .collect();
    let random_paths = checked.paths(&starts)?;
    let pose_log_domain =
        pose_log_domain(&model, checked.moved.as_ref(), &starts, &random_paths, args)?;
    let random_starts = Group::of(&random_paths);
    let far_away = args
        .far
        .iter()
        .map(|&radius| {
            let far = far_starts(&mut rng, &target, radius, args.far_starts);
            Ok(FarGroup {
                radius,
                group: Group::of(&checked.paths(&far)?),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let r = &random_starts;
    let passed = r.converged == r.starts
        && r.lyapunov_decreasing == r.starts
        && r.non_finite == 0
        && far_away
            .iter()
            .all(|f| f.group.not_converged == 0 && f.group.non_finite == 0);
    let report = Report {
        model: args.model.display().to_string(),
        dim: d,
        seed: args.seed,
        stepper: args.stepper.name(),
        dt: args.dt,
        max_steps: args.max_steps,
        tolerance: args.tolerance,
        mode: args.mode.name(),
        box_half_width: args.half_width,
        goal: target,
        moved_goal: checked.moved.is_some(),
        random_starts,
        pose_log_domain,
        far_away,
        passed,
        seconds: clock.elapsed().as_secs_f64(),
    };
    outln!("{}", serde_json::to_string_pretty(&report)?)?;
    if !report.passed {
        bail!("check failed: see the JSON report on stdout");
    }
    Ok(())
}

/// For a pose model, its sublevel set inside the log map's domain ([`pose_domain`]) for the box
/// of `starts`, reported around the moved goal if there is one; none for other models.
fn pose_log_domain(
    model: &SavedModel,
    moved: Option<&MovedGoal>,
    starts: &[f64],
    random_paths: &[PathCheck],
    args: &CheckArgs,
) -> Result<Option<PoseDomain>> {
    if !matches!(
        &model.data,
        Some(DataRecord {
            frame: Frame::Pose { .. },
            ..
        })
    ) {
        return Ok(None);
    }
    // A pose goal moves the position only (see `goal_in_model_units`), so V's sublevel sets and
    // the log map's domain move with it: the original system's figures hold.
    let d = model.ds.dim();
    let original: Vec<f64> = match moved {
        Some(m) => starts
            .chunks_exact(d)
            .flat_map(|x| m.to_original(x))
            .collect(),
        None => starts.to_vec(),
    };
    let mut domain = pose_domain(model, &original, random_paths, args)?;
    if let Some(m) = moved {
        // Report the position box around the moved goal, in metres.
        let scale = model.normalization.as_ref().map_or(1.0, |n| n.scale);
        for (i, side) in domain.position_box.iter_mut().enumerate() {
            let shift = scale * (m.goal()[i] - model.ds.target()[i]);
            side.iter_mut().for_each(|b| *b += shift);
        }
    }
    Ok(Some(domain))
}

/// The pose model's sublevel set inside the log domain, for the box of starts' positions, and
/// which random starts lie in it.
fn pose_domain(
    model: &SavedModel,
    starts: &[f64],
    paths: &[PathCheck],
    args: &CheckArgs,
) -> Result<PoseDomain> {
    let (scale, offset) = match &model.normalization {
        Some(n) => (n.scale, n.offset.clone()),
        None => (1.0, vec![0.0; 6]),
    };
    let target = model.ds.target();
    let position_box: [[f64; 2]; 3] = std::array::from_fn(|i| {
        let c = offset[i] + scale * target[i];
        [c - scale * args.half_width, c + scale * args.half_width]
    });
    let found = diffeo_ds::pose::log_domain_level(
        &model.ds,
        model.normalization.as_ref(),
        position_box,
        args.log_domain_resolution,
    )?;
    let mut inside = 0;
    let mut inside_converged = 0;
    for (x0, path) in starts.chunks_exact(6).zip(paths) {
        let (v, _) = model.ds.lyapunov(x0)?;
        if v < found.level {
            inside += 1;
            if path.outcome == PathOutcome::Converged && path.lyapunov_decreasing {
                inside_converged += 1;
            }
        }
    }
    Ok(PoseDomain {
        level: found.level,
        argmin: found.argmin,
        evaluated: found.evaluated,
        position_box,
        starts_inside: inside,
        starts_inside_converged: inside_converged,
    })
}

/// A `--goal` given in the data's task units, in the model's (normalised) coordinates:
/// (goal − offset) / scale. A pose model takes a position x, y, z (m): its goal orientation stays
/// the trained one, whose log map the model's rotation coordinates are taken about.
///
/// # Errors
/// A goal whose length is not the data's dimension (3 for a pose), or not finite.
pub fn goal_in_model_units(model: &SavedModel, goal: &[f64]) -> Result<Vec<f64>> {
    let d = model.ds.dim();
    let pose = matches!(
        model.data,
        Some(DataRecord {
            frame: Frame::Pose { .. },
            ..
        })
    );
    let expected = if pose { 3 } else { d };
    if goal.len() != expected {
        let what = if pose {
            "a pose model's goal is a position x,y,z in m (its orientation stays the trained one)"
        } else {
            "one value per coordinate, in the data's task units"
        };
        bail!(
            "--goal has {} values but the model needs {expected}: {what}",
            goal.len()
        );
    }
    if let Some(v) = goal.iter().find(|v| !v.is_finite()) {
        bail!("--goal must be finite, got {v}");
    }
    let (scale, offset) = match &model.normalization {
        Some(n) => (n.scale, n.offset.clone()),
        None => (1.0, vec![0.0; d]),
    };
    let mut out = model.ds.target().to_vec();
    for (i, g) in goal.iter().enumerate() {
        out[i] = (g - offset[i]) / scale;
    }
    Ok(out)
}
