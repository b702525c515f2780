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
use diffeo_ds::{DiffeoDs, LatentDynamics, TrainingData};
use franka_kin::{IkConfig, JointVector, Pose, READY_POSE, Task, VelocityIkConfig};
use lasa_bench::plot::{self, Figure};
use learn::progress::{self, Bar};
use learn::rng::SplitMix64;
use learn::settings::{AttemptSelection, TrainFlags, TrainSettings};
use nalgebra::{Translation3, Vector3};
use plotters::coord::Shift;
use plotters::prelude::*;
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

#[derive(Debug, Clone, Serialize)]
struct TrialResult {
    scenario: String,
    start: [f64; 3],
    final_error_m: f64,
    time_to_converge_s: Option<f64>,
    max_joint_speed_ratio: f64,
    /// max over ticks and joints of |q̈| / q̈_max, q̈ = (q̇ₖ − q̇ₖ₋₁)/dt.
    max_joint_acceleration_ratio: f64,
    /// max over ticks and joints of |q⃛| / q⃛_max, q⃛ = (q̈ₖ − q̈ₖ₋₁)/dt.
    max_joint_jerk_ratio: f64,
    min_joint_limit_margin_rad: f64,
    limits_violated: bool,
    /// Mean over the executed path of the distance to the nearest demonstration sample (m).
    mean_distance_to_demo_m: f64,
    #[serde(skip)]
    path: Vec<[f64; 3]>,
}

struct Sim {
    /// The per-tick controller (its limiters' memory is reset for every trial).
    controller: Controller,
    /// The hand orientation every start is placed at (the controller then holds it).
    rotation: nalgebra::Rotation3<f64>,
    duration: f64,
}

impl Sim {
    /// One 1 kHz run from `start`; `push` = (time, displacement): over 0.1 s the hand is moved
    /// by the displacement from outside (as a hand pushing it would), on top of the commands.
    fn run(
        &mut self,
        scenario: &str,
        start: [f64; 3],
        push: Option<(f64, [f64; 3])>,
    ) -> Result<TrialResult> {
        let dt = self.controller.config().dt;
        let arm = self.controller.arm().clone();
        let pose = Pose::from_parts(
            Translation3::new(start[0], start[1], start[2]),
            self.rotation,
        );
        let seed = JointVector::from(READY_POSE);
        let mut q = arm
            .inverse_kinematics(&pose, Some(&seed), &IkConfig::default())
            .with_context(|| format!("start {start:?} is not reachable"))?
            .q;
        self.controller.reset();
        let lim = *arm.limits();
        // The arm starts at rest: q̇ = q̈ = 0 before the first tick.
        let mut dq_prev = JointVector::zeros();
        let mut ddq_prev = JointVector::zeros();
        let (mut max_acc, mut max_jerk) = (0.0_f64, 0.0_f64);
        let (mut max_ratio, mut min_margin, mut violated) = (0.0_f64, f64::INFINITY, false);
        let mut converged_at: Option<f64> = None;
        let mut path = Vec::new();
        let steps = (self.duration / dt).round() as usize;
        let mut err = f64::INFINITY;
        for k in 0..steps {
            let t = k as f64 * dt;
            let qa: [f64; 7] = std::array::from_fn(|i| q[i]);
            let command = *self.controller.tick(&qa, None)?;
            err = command.position_error;
            if k % 10 == 0 {
                let x = arm.forward_kinematics(&q)?.translation.vector;
                path.push([x[0], x[1], x[2]]);
            }
            let pushing = push.filter(|(tp, _)| t >= *tp && t < tp + 0.1);
            if err < 5e-3 && pushing.is_none() && push.is_none_or(|(tp, _)| t >= tp + 0.1) {
                converged_at.get_or_insert(t);
            } else if err >= 5e-3 {
                converged_at = None;
            }
            let dq = JointVector::from(command.joint_velocity);
            q += dq * dt;
            if let Some((_, d)) = pushing {
                let v = Vector3::new(d[0], d[1], d[2]) / 0.1;
                let moved =
                    arm.velocity_ik(&q, &Task::Position(v), &VelocityIkConfig::default(), None)?;
                q += moved.dq * dt;
            }
            let ddq = (dq - dq_prev) / dt;
            for i in 0..7 {
                max_acc = max_acc.max(ddq[i].abs() / lim.ddq_max[i]);
                max_jerk = max_jerk.max((ddq[i] - ddq_prev[i]).abs() / dt / lim.dddq_max[i]);
                max_ratio = max_ratio.max(dq[i].abs() / lim.dq_max[i]);
                min_margin = min_margin.min((q[i] - lim.q_min[i]).min(lim.q_max[i] - q[i]));
            }
            dq_prev = dq;
            ddq_prev = ddq;
            if !lim.contains(&q) {
                violated = true;
                break;
            }
        }
        Ok(TrialResult {
            scenario: scenario.into(),
            start,
            final_error_m: err,
            time_to_converge_s: converged_at,
            max_joint_speed_ratio: max_ratio,
            max_joint_acceleration_ratio: max_acc,
            max_joint_jerk_ratio: max_jerk,
            min_joint_limit_margin_rad: min_margin,
            limits_violated: violated,
            mean_distance_to_demo_m: 0.0,
            path,
        })
    }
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
    let (t, x, record) = read_demo(&args.demo)?;
    if args.flags.attempts.is_some_and(|n| n > 1) {
        bail!("reach trains one attempt: its demonstration has no rollouts to compare attempts by");
    }
    // One demonstration without rollouts to compare: one attempt, whatever the defaults say.
    let settings = TrainSettings {
        attempts: 1,
        select_by: AttemptSelection::Rollout,
        ..args.flags.resolve()?
    };
    prepare_out_dir(&args.out)?;
    diffeo_ds::write_atomically(&args.out.join("config.toml"), settings.to_toml().as_bytes())?;
    let target = *x.last().expect("at least 10 samples");
    let max_abs = x
        .iter()
        .flat_map(|p| (0..3).map(move |k| (p[k] - target[k]).abs()))
        .fold(0.0, f64::max);
    if max_abs == 0.0 {
        bail!("the demonstration does not move");
    }
    let scale = 2.0 * max_abs;
    // Velocities by central differences (one-sided at the ends); the last one is zero.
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
    let stride = (n / settings.points_per_demo.max(2)).max(1);
    let idx: Vec<usize> = (0..n)
        .step_by(stride)
        .chain(std::iter::once(n - 1))
        .collect();
    let xs: Vec<f64> = idx
        .iter()
        .flat_map(|&i| {
            (0..3)
                .map(|k| (x[i][k] - target[k]) / scale)
                .collect::<Vec<_>>()
        })
        .collect();
    let vs: Vec<f64> = idx
        .iter()
        .flat_map(|&i| (0..3).map(|k| vel[i][k] / scale).collect::<Vec<_>>())
        .collect();
    let data = TrainingData::new(3, xs, vs)?;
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
    let report = diffeo_ds::train(&mut ds, &data, None, &config, |p| bar.observe(p));
    bar.finish();
    let report = report.context("training")?;
    let model = diffeo_ds::SavedModel {
        ds,
        normalization: Some(diffeo_ds::Normalization {
            scale,
            offset: target.to_vec(),
            unit: "m".into(),
        }),
        data: Some(record),
    };
    model.save(&args.out.join("model.json"))?;

    let arm = robot_arm(args.robot, true);
    let ready = arm.kinematics(&JointVector::from(READY_POSE))?;
    let controller = Controller::new(
        model,
        arm,
        ControllerConfig {
            max_linear_speed: args.max_speed,
            ..ControllerConfig::default()
        },
    )?;
    let mut sim = Sim {
        controller,
        rotation: ready.pose.rotation,
        duration: args.duration,
    };
    let mut rng = SplitMix64::new(settings.seed);
    let mut trials = Vec::new();
    for i in 0..args.trials {
        // (1) the demonstration's start (within 1 mm).
        let s = [0, 1, 2].map(|k| x[0][k] + 1e-3 * rng.symmetric());
        trials.push(sim.run("reproduce", s, None)?);
        // (2) new starts up to 10 cm away from the demonstration's start.
        let s = [0, 1, 2].map(|k| x[0][k] + 0.1 * rng.symmetric());
        trials.push(sim.run("new-start", s, None)?);
        // (3) a push of 3–5 cm in a random direction, 1 s into the motion.
        let mut d = [rng.symmetric(), rng.symmetric(), rng.symmetric()];
        let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-9);
        let mag = 0.04 + 0.01 * rng.symmetric();
        d = d.map(|c| c / norm * mag);
        trials.push(sim.run("perturbed", x[0], Some((1.0, d)))?);
        eprintln!("reach: trial {} of {} done", i + 1, args.trials);
    }
    for tr in &mut trials {
        let d: f64 = tr
            .path
            .iter()
            .map(|p| {
                x.iter()
                    .map(|q| {
                        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2))
                            .sqrt()
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .sum();
        tr.mean_distance_to_demo_m = d / tr.path.len().max(1) as f64;
    }
    let max_err = trials.iter().map(|t| t.final_error_m).fold(0.0, f64::max);
    let largest = |field: fn(&_) -> f64| trials.iter().map(field).fold(0.0, f64::max);
    let summary = Summary {
        demo: args.demo.display().to_string(),
        train_seconds: report.seconds,
        final_loss: report.final_train_loss,
        max_final_error_m: max_err,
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
    };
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
    outln!(
        "{} trials: max final error {:.2} mm, all < 5 mm: {}, limits violated: {}, max |q̇|/q̇_max {:.2}, max |q̈|/q̈_max {:.3}, max |q⃛|/q⃛_max {:.3}, min limit margin {:.3} rad",
        summary.trials.len(),
        max_err * 1e3,
        summary.all_below_5mm,
        summary.any_limit_violated,
        summary.max_joint_speed_ratio,
        summary.max_joint_acceleration_ratio,
        summary.max_joint_jerk_ratio,
        summary.min_joint_limit_margin_rad
    )?;
    outln!("wrote {}", args.out.display())?;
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
        let names = ["x", "y", "z"];
        for (p, (a, b)) in panels.iter().zip([(0, 1), (0, 2), (1, 2)]) {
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
            let mut chart = ChartBuilder::on(p)
                .caption(
                    format!("{}–{} projection", names[a], names[b]),
                    ("sans-serif", 18),
                )
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(55)
                .build_cartesian_2d(lo[0] - m..hi[0] + m, lo[1] - m..hi[1] + m)
                .map_err(plot::de)?;
            chart
                .configure_mesh()
                .x_desc(format!("{} (m)", names[a]))
                .y_desc(format!("{} (m)", names[b]))
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(plot::de)?;
            for (scenario, colour) in [
                ("reproduce", RED),
                ("new-start", RGBColor(0, 150, 0)),
                ("perturbed", RGBColor(230, 140, 0)),
            ] {
                for (i, t) in self
                    .trials
                    .iter()
                    .filter(|t| t.scenario == scenario)
                    .enumerate()
                {
                    let s = chart
                        .draw_series(LineSeries::new(
                            t.path.iter().map(|q| (q[a], q[b])),
                            colour.stroke_width(1),
                        ))
                        .map_err(plot::de)?;
                    if i == 0 {
                        s.label(scenario).legend(move |(x, y)| {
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
        }
        Ok(())
    }
}
