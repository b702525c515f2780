//! `odemorph lasa-bench`: train and evaluate the ODE method and the baselines (SDS-EF, DMP) on
//! many shapes × seeds under the reproduction and generalisation protocols; CSV and Markdown
//! tables, the exported rollouts and Fig. 6-style box plots.

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use baselines::{DmpConfig, SdsEfConfig};
use clap::Args;
use lasa_bench::compare::{
    BenchShape, CompareSettings, DmpScalingName, Job, MethodKind, Preprocessing, Protocol,
    SdsEfRelease, Trial,
};
use lasa_bench::sweep::Sweep;
use lasa_data::Shape;
use learn::names::NameParser;
use learn::progress;
use learn::settings::TrainFlags;
use rayon::prelude::*;

use super::train::{parse_shape_list, prepare_out_dir};

/// The shapes of `--shapes`, parsed with the command line.
#[derive(Debug, Clone)]
struct ShapeList(Vec<Shape>);

/// Arguments of `odemorph lasa-bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// `all` or a comma-separated list of shape names.
    #[arg(long, default_value = "all", value_parser = |text: &str| parse_shape_list(text).map(ShapeList))]
    shapes: ShapeList,
    /// Seeds per shape (seed, seed + 1, …).
    #[arg(long, default_value_t = 1)]
    trials: usize,
    /// Methods to compare, comma-separated: any of `ode`, `sdsef-release` (SDS-EF with the
    /// release's data density and schedule), `sdsef` (SDS-EF with the `--sdsef-*` settings
    /// below), `dmp`.
    #[arg(long, value_delimiter = ',', default_value = "ode",
          value_parser = NameParser::<MethodKind>::new())]
    methods: Vec<MethodKind>,
    /// Protocols, comma-separated: any of `reproduction`, `generalisation`.
    #[arg(long, value_delimiter = ',', default_value = "reproduction,generalisation",
          value_parser = NameParser::<Protocol>::new())]
    protocols: Vec<Protocol>,
    /// Data preprocessing for every method: `project` (the project's normalisation) or
    /// `official` (the SDS-EF release's pipeline).
    #[arg(long, default_value = "project", value_parser = NameParser::<Preprocessing>::new())]
    preprocessing: Preprocessing,
    /// SDS-EF: maximum Adam steps (the release allows 5000; see docs/benchmark.md for the schedule).
    #[arg(long, default_value_t = 1000)]
    sdsef_epochs: usize,
    /// SDS-EF: Adam learning rate (the release's is 1e-4 over 5000 steps; 1e-3 suits the
    /// shorter default schedule, see docs/benchmark.md).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1e-3)]
    sdsef_lr: f64,
    /// SDS-EF: evenly spaced training pairs per demonstration (the release's density ≈ 250).
    #[arg(long, default_value_t = 250)]
    sdsef_points_per_demo: usize,
    /// SDS-EF: stop after this many steps without improvement.
    #[arg(long, default_value_t = 250)]
    sdsef_patience: usize,
    /// SDS-EF: wall-clock training budget, e.g. `90s` (the equal-time variant); none by default.
    #[arg(long, value_parser = learn::settings::parse_seconds)]
    sdsef_budget: Option<f64>,
    /// DMP: forcing-term scaling of re-targeted rollouts (generalisation): `per-axis`
    /// (Ijspeert et al.) or `unscaled`.
    #[arg(long, default_value = "per-axis", value_parser = NameParser::<DmpScalingName>::new())]
    dmp_scaling: DmpScalingName,
    /// Output directory.
    #[arg(long, default_value = "runs/lasa-bench")]
    out: PathBuf,
    /// Reuse the trials already saved in `OUT/trials/` that were run with the same settings
    /// (an interrupted or partly failed benchmark goes on where it stopped).
    #[arg(long)]
    resume: bool,
    /// Train nothing: write the tables and plots from the trials saved in `OUT/trials/` with
    /// the same settings, and list the jobs that have none as not run (a report over runs
    /// made in several sittings or output directories; implies `--resume`).
    #[arg(long)]
    report_only: bool,
    /// Other output directories whose saved trials (`DIR/trials/`) are reused, read-only, for
    /// jobs that have none in `OUT/trials/` with the same settings: e.g. the ODE method's seeds
    /// from one run beside a baseline run in another (`--reuse-from results/compare3`).
    #[arg(long, value_delimiter = ',')]
    reuse_from: Vec<PathBuf>,
    #[command(flatten)]
    flags: TrainFlags,
}

/// Runs `odemorph lasa-bench`.
pub fn run(args: &BenchArgs) -> Result<()> {
    let settings = CompareSettings {
        sdsef: SdsEfConfig {
            epochs: args.sdsef_epochs,
            lr: args.sdsef_lr,
            patience: args.sdsef_patience,
            budget_seconds: args.sdsef_budget.filter(|b| *b > 0.0),
            ..SdsEfConfig::default()
        },
        dmp: DmpConfig {
            scaling: args.dmp_scaling.into(),
            ..DmpConfig::default()
        },
        ode: args.flags.resolve()?,
        sdsef_points_per_demo: args.sdsef_points_per_demo,
        sdsef_release: SdsEfRelease::default(),
    };
    let sweep = Sweep {
        reuse_from: args.reuse_from.clone(),
        ..Sweep::new(
            args.out.clone(),
            &args.methods,
            &args.protocols,
            args.shapes.0.clone(),
            args.trials,
            args.preprocessing,
            settings,
        )?
    };
    prepare_out_dir(&sweep.out)?;
    sweep.write_config()?;
    progress::install_ctrlc();

    let benches: Vec<BenchShape> = sweep
        .shapes
        .iter()
        .map(|&s| BenchShape::load(s, sweep.preprocessing))
        .collect::<Result<_>>()?;
    let bench_of = |job: &Job| benches.iter().find(|b| b.shape == job.shape);
    let jobs = sweep.jobs();
    let total = jobs.len();
    let done = Mutex::new(0usize);
    let start = Instant::now();
    // Per job: the trial, or (report-only) the job with no saved trial, or an error.
    let results: Vec<Result<std::result::Result<Trial, Job>>> = jobs
        .par_iter()
        .map(|job| {
            // Saved trials are read only when they may be reused.
            let found = (args.resume || args.report_only)
                .then(|| sweep.saved(job))
                .flatten();
            let trial = match found {
                Some(trial) => trial,
                None if args.report_only => return Ok(Err(*job)),
                None if progress::interrupted() => bail!("interrupted"),
                None => {
                    let bench = bench_of(job).context("a shape outside the sweep")?;
                    sweep.run_job(job, bench, &progress::interrupted)?
                }
            };
            let mut d = done.lock().unwrap_or_else(|e| e.into_inner());
            *d += 1;
            eprintln!(
                "[{}/{}] {}: MSE {:.3e} SEA {:.3e} ({:.1} s)",
                *d,
                total,
                job.name(),
                trial.run.mean.mse,
                trial.run.mean.sea,
                trial.run.fit_seconds
            );
            Ok(Ok(trial))
        })
        .collect();
    // A failed job does not discard the others: the tables are written from what succeeded,
    // the failures are listed, and the command fails at the end.
    let mut trials = Vec::new();
    let mut failures = Vec::new();
    let mut not_run = Vec::new();
    for r in results {
        match r {
            Ok(Ok(t)) => trials.push(t),
            Ok(Err(job)) => not_run.push(job),
            Err(e) => failures.push(format!("{e:#}")),
        }
    }
    let wall = (!args.report_only).then(|| start.elapsed().as_secs_f64());
    let md = sweep.write_report(&trials, &failures, &not_run, wall)?;
    out!("{md}")?;
    outln!("wrote {}", args.out.display())?;
    if !failures.is_empty() {
        bail!(
            "{} of {total} jobs failed (the tables hold the others): {}",
            failures.len(),
            failures.join("; ")
        );
    }
    Ok(())
}
