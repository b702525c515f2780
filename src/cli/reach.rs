//! `odemorph reach`: learn a 3-D Cartesian DS from one demonstration (CSV `t,x,y,z`, metres,
//! ending at the target) and run it on a kinematically simulated Franka Panda or FR3 at 1 kHz:
//! each tick is the robot controller's (`robot_control::Controller`, the same call that drives
//! a real arm or the physics simulation): ẋ = f(x) clipped to a speed limit, mapped to q̇ by
//! damped-least-squares velocity IK with the hand orientation held, each command limited to the
//! arm's joint position, velocity, acceleration and jerk limits with the controller's margins
//! (as libfranka requires of a commanded trajectory); q integrated and checked against the
//! joint limits. It is the fast in-process kinematic check: no dynamics, no robot interface.
//!
//! Three scenarios (the paper's): reproduce from the demonstration's start, converge from new
//! starts, recover from mid-motion pushes; `--trials` each.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use diffeo_ds::{DiffeoDs, LatentDynamics, Normalization, SavedModel, TrainReport, TrainingData};
use lasa_bench::plot::{self, Figure};
use learn::progress::{self, Bar};
use learn::rng::SplitMix64;
use learn::settings::{AttemptSelection, TrainFlags, TrainSettings};
use plotters::coord::Shift;
use plotters::prelude::*;
use robot_control::sim::{ReachSim, Scenario, TrialDraws, TrialResult};
use robot_control::{Controller, ControllerConfig};
use serde::Serialize;

use super::kin::{Robot, arm as robot_arm};
use super::train::prepare_out_dir;

/// Arguments of `odemorph reach`.
#[derive(Debug, Args)]
pub struct ReachArgs {
    /// Demonstration CSV with header `t,x,y,z` (s, m), ending at the target.
    #[arg(long, default_value = "assets/reach_demo.csv")]
    demo: PathBuf,
    /// Trials per scenario.
    #[arg(long, default_value_t = 10)]
    trials: usize,
    /// Simulated seconds per trial.
    #[arg(long, allow_negative_numbers = true, default_value_t = 10.0)]
    duration: f64,
    /// Cartesian speed limit applied to f(x) (m/s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.5)]
    max_speed: f64,
    /// Output directory.
    #[arg(long, default_value = "runs/reach")]
    out: PathBuf,
    /// The simulated arm (its joint limits and the limiter's).
    #[arg(long, value_enum, default_value_t = Robot::Panda)]
    robot: Robot,
    #[command(flatten)]
    flags: TrainFlags,
}

/// The bundled example: a 4 s minimum-jerk reach of 0.53 m along a bowed path, from
/// (0.45, −0.30, 0.50) m to (0.55, 0.15, 0.25) m in the Panda's base frame, sampled at 100 Hz.
const DEFAULT_DEMO: &str = "assets/reach_demo.csv";

/// Reads the demonstration (a CSV `t,x,y,z`, read as `train --demos` reads one) and the
/// record a model trained on it keeps.
fn read_demo(path: &Path) -> Result<(Vec<f64>, Vec<[f64; 3]>, diffeo_ds::DataRecord)> {
    // The bundled demonstration is also compiled in, so the default works from any directory.
    let bytes = if path == Path::new(DEFAULT_DEMO) && !path.exists() {
        include_bytes!("../../assets/reach_demo.csv").to_vec()
    } else {
        std::fs::read(path)
            .with_context(|| format!("cannot read demonstration {}", path.display()))?
    };
    let file = lasa_data::parse_csv(&bytes, path)?;
    if file.layout() != lasa_data::Layout::Cartesian {
        bail!(
            "{}: reach needs a Cartesian demonstration, header `t,x,y,z` (s, m); got `t,{}`",
            path.display(),
            file.columns.join(",")
        );
    }
    if file.t.len() < 10 {
        bail!(
            "{}: need at least 10 samples, got {}",
            path.display(),
            file.t.len()
        );
    }
    let x = (0..file.t.len())
        .map(|k| {
            let r = file.row(k);
            [r[0], r[1], r[2]]
        })
        .collect();
    let record = diffeo_ds::DataRecord {
        source: diffeo_ds::DataSource::Files {
            names: vec![path.display().to_string()],
        },
        sha256: lasa_data::sha256_of_files([bytes.as_slice()]),
        dim: 3,
        frame: diffeo_ds::Frame::Cartesian,
    };
    Ok((file.t, x, record))
}

#[derive(Serialize)]
struct Summary {
    demo: String,
    train_seconds: f64,
    final_loss: f64,
    trials: Vec<TrialResult>,
    max_final_error_m: f64,
    all_below_5mm: bool,
    any_limit_violated: bool,
    max_joint_speed_ratio: f64,
    max_joint_acceleration_ratio: f64,
    max_joint_jerk_ratio: f64,
    min_joint_limit_margin_rad: f64,
}

/// Runs `odemorph reach`.
pub fn run(args: &ReachArgs) -> Result<()> {
    check_args(args)?;
    let (t, x, record) = read_demo(&args.demo)?;
    let settings = train_settings(args)?;
    prepare_out_dir(&args.out)?;
    diffeo_ds::write_atomically(&args.out.join("config.toml"), settings.to_toml().as_bytes())?;
    let (data, normalization) = training_data(&t, &x, settings.data.points_per_demo)?;
    let (model, report) = train(&settings, &data, normalization, record)?;
    model.save(&args.out.join("model.json"))?;
    let trials = run_trials(args, model, &x, settings.seed)?;
    let summary = summarize(&args.demo, &report, trials);
    diffeo_ds::write_atomically(
        &args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    plot::write_figure(
        &args.out.join("paths"),
        (1500, 520),
        &Paths {
            demo: &x,
            trials: &summary.trials,
        },
    )?;
    print_summary(&summary)?;
    outln!("wrote {}", args.out.display())?;
    Ok(())
}

/// The arguments' own checks (before anything is read).
fn check_args(args: &ReachArgs) -> Result<()> {
    if args.trials == 0 {
        bail!("--trials must be at least 1");
    }
    for (name, value) in [
        ("--duration", args.duration),
        ("--max-speed", args.max_speed),
    ] {
        if !(value.is_finite() && value > 0.0) {
            bail!("{name} must be a finite number > 0, got {value}");
        }
    }
    Ok(())
}

/// The training settings: the flags', with one attempt.
fn train_settings(args: &ReachArgs) -> Result<TrainSettings> {
    let asked = args.flags.overrides.get("attempts.count")?;
    if asked
        .and_then(serde_json::Value::as_u64)
        .is_some_and(|n| n > 1)
    {
        bail!("reach trains one attempt: its demonstration has no rollouts to compare attempts by");
    }
    // One demonstration without rollouts to compare: one attempt, whatever the defaults say.
    let mut settings = args.flags.resolve()?;
    settings.attempts.count = 1;
    settings.attempts.select_by = AttemptSelection::Rollout;
    Ok(settings)
}

/// The training set from the demonstration (times `t`, positions `x`): about `points` samples
/// of the position relative to the target (the last sample) and of the velocity (central
/// differences, one-sided at the start, zero at the end), both divided by twice the largest
/// offset from the target; and that normalisation.
fn training_data(
    t: &[f64],
    x: &[[f64; 3]],
    points: usize,
) -> Result<(TrainingData, Normalization)> {
    let target = *x.last().expect("at least 10 samples");
    let max_abs = x
        .iter()
        .flat_map(|p| (0..3).map(move |k| (p[k] - target[k]).abs()))
        .fold(0.0, f64::max);
    if max_abs == 0.0 {
        bail!("the demonstration does not move");
    }
    let scale = 2.0 * max_abs;
    let n = x.len();
    let vel: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            if i == n - 1 {
                return [0.0; 3];
            }
            let (a, b) = (i.saturating_sub(1), i + 1);
            let h = t[b] - t[a];
            [0, 1, 2].map(|k| (x[b][k] - x[a][k]) / h)
        })
        .collect();
    let stride = (n / points.max(2)).max(1);
    let idx: Vec<usize> = (0..n)
        .step_by(stride)
        .chain(std::iter::once(n - 1))
        .collect();
    let xs: Vec<f64> = idx
        .iter()
        .flat_map(|&i| [0, 1, 2].map(|k| (x[i][k] - target[k]) / scale))
        .collect();
    let vs: Vec<f64> = idx
        .iter()
        .flat_map(|&i| vel[i].map(|v| v / scale))
        .collect();
    let normalization = Normalization {
        scale,
        offset: target.to_vec(),
        unit: "m".into(),
    };
    Ok((TrainingData::new(3, xs, vs)?, normalization))
}

/// Trains a 3-D DS on `data` with a progress bar; the model keeps `normalization` and `record`.
fn train(
    settings: &TrainSettings,
    data: &TrainingData,
    normalization: Normalization,
    record: diffeo_ds::DataRecord,
) -> Result<(SavedModel, TrainReport)> {
    let mut ds = DiffeoDs::new(
        settings.build_flow(&[0.0; 3])?,
        LatentDynamics::identity(3),
        vec![0.0; 3],
    )?;
    progress::install_ctrlc();
    let mut bar = Bar::new("train reach");
    // One path without a sampling interval per sample: monitor the velocity loss, and no
    // trajectory term (it needs the sampling interval too).
    let config = diffeo_ds::TrainConfig {
        monitor: diffeo_ds::Monitor::Loss {
            points_per_demo: None,
        },
        trajectory: None,
        ..settings.train_config()
    };
    let report = diffeo_ds::train(&mut ds, data, None, &config, |p| bar.observe(p));
    bar.finish();
    let report = report.context("training")?;
    let model = SavedModel {
        ds,
        normalization: Some(normalization),
        data: Some(record),
    };
    Ok((model, report))
}

/// `--trials` trials of the three scenarios on the simulated arm, their random starts and
/// pushes drawn from `seed`.
fn run_trials(
    args: &ReachArgs,
    model: SavedModel,
    demo: &[[f64; 3]],
    seed: u64,
) -> Result<Vec<TrialResult>> {
    let controller = Controller::new(
        model,
        robot_arm(args.robot, true),
        ControllerConfig {
            max_linear_speed: args.max_speed,
            ..ControllerConfig::default()
        },
    )?;
    let mut sim = ReachSim::new(controller, args.duration, demo.to_vec())?;
    let mut rng = SplitMix64::new(seed);
    let mut trials = Vec::with_capacity(3 * args.trials);
    for i in 0..args.trials {
        let reproduce = [0, 1, 2].map(|_| rng.symmetric());
        let new_start = [0, 1, 2].map(|_| rng.symmetric());
        let push_direction = [0, 1, 2].map(|_| rng.symmetric());
        let draws = TrialDraws {
            reproduce,
            new_start,
            push_direction,
            push_magnitude: rng.symmetric(),
        };
        trials.extend(sim.trial(&draws)?);
        eprintln!("reach: trial {} of {} done", i + 1, args.trials);
    }
    Ok(trials)
}

/// The summary of the trials: the worst of each figure.
fn summarize(demo: &Path, report: &TrainReport, trials: Vec<TrialResult>) -> Summary {
    let largest = |field: fn(&TrialResult) -> f64| trials.iter().map(field).fold(0.0, f64::max);
    Summary {
        demo: demo.display().to_string(),
        train_seconds: report.seconds,
        final_loss: report.final_loss,
        max_final_error_m: largest(|t| t.final_error_m),
        all_below_5mm: trials.iter().all(|t| t.final_error_m < 5e-3),
        any_limit_violated: trials.iter().any(|t| t.limits_violated),
        max_joint_speed_ratio: largest(|t| t.max_joint_speed_ratio),
        max_joint_acceleration_ratio: largest(|t| t.max_joint_acceleration_ratio),
        max_joint_jerk_ratio: largest(|t| t.max_joint_jerk_ratio),
        min_joint_limit_margin_rad: trials
            .iter()
            .map(|t| t.min_joint_limit_margin_rad)
            .fold(f64::INFINITY, f64::min),
        trials,
    }
}

/// Prints the summary's one line.
fn print_summary(summary: &Summary) -> Result<()> {
    outln!(
        "{} trials: max final error {:.2} mm, all < 5 mm: {}, limits violated: {}, max |q̇|/q̇_max {:.2}, max |q̈|/q̈_max {:.3}, max |q⃛|/q⃛_max {:.3}, min limit margin {:.3} rad",
        summary.trials.len(),
        summary.max_final_error_m * 1e3,
        summary.all_below_5mm,
        summary.any_limit_violated,
        summary.max_joint_speed_ratio,
        summary.max_joint_acceleration_ratio,
        summary.max_joint_jerk_ratio,
        summary.min_joint_limit_margin_rad
    )?;
    Ok(())
}

struct Paths<'a> {
    demo: &'a [[f64; 3]],
    trials: &'a [TrialResult],
}

impl Figure for Paths<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let panels = root.split_evenly((1, 3));
        for (p, axes) in panels.iter().zip([(0, 1), (0, 2), (1, 2)]) {
            self.draw_projection(p, axes)?;
        }
        Ok(())
    }
}

impl Paths<'_> {
    /// The bounds of every path's projection on the axes `(a, b)`, with a 5 % margin.
    fn bounds(&self, (a, b): (usize, usize)) -> ([f64; 2], [f64; 2]) {
        let pts = self
            .demo
            .iter()
            .chain(self.trials.iter().flat_map(|t| t.path.iter()));
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for q in pts {
            lo = [lo[0].min(q[a]), lo[1].min(q[b])];
            hi = [hi[0].max(q[a]), hi[1].max(q[b])];
        }
        let m = 0.05 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-3);
        ([lo[0] - m, lo[1] - m], [hi[0] + m, hi[1] + m])
    }

    /// One panel: the trials' paths and the demonstration projected on the axes `(a, b)`.
    fn draw_projection<DB: DrawingBackend>(
        &self,
        p: &DrawingArea<DB, Shift>,
        (a, b): (usize, usize),
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let names = ["x", "y", "z"];
        let (lo, hi) = self.bounds((a, b));
        let mut chart = ChartBuilder::on(p)
            .caption(
                format!("{}–{} projection", names[a], names[b]),
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(lo[0]..hi[0], lo[1]..hi[1])
            .map_err(plot::de)?;
        chart
            .configure_mesh()
            .x_desc(format!("{} (m)", names[a]))
            .y_desc(format!("{} (m)", names[b]))
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(plot::de)?;
        let colours = [RED, RGBColor(0, 150, 0), RGBColor(230, 140, 0)];
        for (scenario, colour) in Scenario::ALL.into_iter().zip(colours) {
            let trials = self.trials.iter().filter(|t| t.scenario == scenario);
            for (i, t) in trials.enumerate() {
                let s = chart
                    .draw_series(LineSeries::new(
                        t.path.iter().map(|q| (q[a], q[b])),
                        colour.stroke_width(1),
                    ))
                    .map_err(plot::de)?;
                if i == 0 {
                    s.label(scenario.name()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                }
            }
        }
        chart
            .draw_series(DashedLineSeries::new(
                self.demo.iter().map(|q| (q[a], q[b])),
                6,
                4,
                BLUE.stroke_width(2),
            ))
            .map_err(plot::de)?
            .label("demonstration")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], BLUE.stroke_width(2)));
        plot::draw_legend(&mut chart, SeriesLabelPosition::MiddleRight, 12)?;
        Ok(())
    }
}
