//! `odemorph lasa-bench`: train and evaluate the ODE method and the baselines (SDS-EF, DMP) on
//! many shapes × seeds under the reproduction and generalisation protocols; CSV and Markdown
//! tables, the exported rollouts and Fig. 6-style box plots.

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use baselines::{DmpConfig, SdsEfConfig};
use clap::Args;
use lasa_data::Shape;
use odemorph::compare::{
    self, BenchShape, CompareSettings, DmpScalingName, MethodKind, Preprocessing, Protocol,
    SdsEfRelease, Trial,
};
use odemorph::names::NameParser;
use odemorph::pipeline;
use odemorph::plot;
use odemorph::progress;
use odemorph::report::{self, MissingJob};
use odemorph::settings::TrainFlags;
use rayon::prelude::*;

use super::train::{parse_shape_list, prepare_out_dir};

/// Arguments of `odemorph lasa-bench`.
/// The shapes of `--shapes`, parsed with the command line.
#[derive(Debug, Clone)]
struct ShapeList(Vec<Shape>);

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
    #[arg(long, value_parser = odemorph::settings::parse_seconds)]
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

/// The items of `given` in the order of `all`, without repeats.
fn in_order<T: Copy + PartialEq>(given: &[T], all: &[T]) -> Vec<T> {
    all.iter().copied().filter(|t| given.contains(t)).collect()
}

/// Runs `odemorph lasa-bench`.
pub fn run(args: &BenchArgs) -> Result<()> {
    let methods = in_order(&args.methods, &MethodKind::ALL);
    let protocols = in_order(&args.protocols, &Protocol::ALL);
    let preprocessing = args.preprocessing;
    if args.trials == 0 {
        bail!("--trials must be at least 1");
    }
    let shapes = args.shapes.0.clone();
    let ode = args.flags.resolve()?;
    ode.validate()?;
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
        ode,
        sdsef_points_per_demo: args.sdsef_points_per_demo,
        sdsef_release: SdsEfRelease::default(),
    };
    prepare_out_dir(&args.out)?;
    let config = format!(
        "# lasa-bench: methods {}, protocols {}, preprocessing {}, {} trial(s) from seed {}\n\
         # SDS-EF: {:?}\n# DMP: {:?}\n# ODE method:\n{}",
        names(&methods, |m| m.name()),
        names(&protocols, |p| p.name()),
        preprocessing.name(),
        args.trials,
        settings.ode.seed,
        settings.sdsef,
        settings.dmp,
        settings.ode.to_toml()
    );
    diffeo_ds::write_atomically(&args.out.join("config.toml"), config.as_bytes())?;
    progress::install_ctrlc();

    let benches: Vec<BenchShape> = shapes
        .iter()
        .map(|&s| BenchShape::load(s, preprocessing))
        .collect::<Result<_>>()?;
    let mut jobs = Vec::new();
    for &protocol in &protocols {
        for bench in &benches {
            for t in 0..args.trials as u64 {
                for &method in &methods {
                    jobs.push((protocol, bench, settings.ode.seed + t, method));
                }
            }
        }
    }
    let total = jobs.len();
    let done = Mutex::new(0usize);
    let start = Instant::now();
    let trial_dir = args.out.join("trials");
    std::fs::create_dir_all(&trial_dir)?;
    // Per job: the trial, or (report-only) the job with no saved trial, or an error.
    let results: Vec<Result<std::result::Result<Trial, MissingJob>>> = jobs
        .par_iter()
        .map(|&(protocol, bench, seed, method)| {
            let name = format!(
                "{}-{}-{}-seed{seed}",
                protocol.name(),
                method.name(),
                bench.shape.name()
            );
            let key = compare::trial_key(method, &settings, preprocessing);
            let file = format!("{name}.json");
            let saved = trial_dir.join(&file);
            let reuse = args.resume || args.report_only;
            // Saved trials are read only when they may be reused.
            let found = reuse
                .then(|| {
                    std::iter::once(saved.clone())
                        .chain(args.reuse_from.iter().map(|d| d.join("trials").join(&file)))
                        .find_map(|path| compare::load_trial(&path, &key))
                })
                .flatten();
            let trial = match found {
                Some(trial) => trial,
                None if args.report_only => {
                    return Ok(Err(MissingJob {
                        protocol,
                        method,
                        shape: bench.shape,
                        seed,
                    }));
                }
                None => {
                    if progress::interrupted() {
                        bail!("interrupted");
                    }
                    let run = compare::run_method(
                        bench,
                        method,
                        protocol,
                        seed,
                        &settings,
                        &progress::interrupted,
                    )
                    .with_context(|| name.clone())?;
                    let trial = Trial {
                        protocol,
                        method,
                        shape: bench.shape.name().into(),
                        seed,
                        key,
                        run,
                    };
                    let dir = args.out.join("rollouts").join(protocol.name());
                    std::fs::create_dir_all(&dir)?;
                    let eval = protocol.split(&bench.data)?.1;
                    let demos: Vec<Vec<[f64; 2]>> =
                        eval.demos.iter().map(|d| d.pos.clone()).collect();
                    pipeline::rollouts_csv_of(&trial.run.eval_demos, &demos, &trial.run.repros)
                        .write(&dir.join(format!(
                            "{}-{}-seed{seed}.csv",
                            trial.shape,
                            method.name()
                        )))?;
                    diffeo_ds::write_atomically(
                        &saved,
                        serde_json::to_string_pretty(&trial)?.as_bytes(),
                    )?;
                    trial
                }
            };
            let mut d = done.lock().unwrap_or_else(|e| e.into_inner());
            *d += 1;
            eprintln!(
                "[{}/{}] {name}: MSE {:.3e} SEA {:.3e} ({:.1} s)",
                *d, total, trial.run.mean.mse, trial.run.mean.sea, trial.run.fit_seconds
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
            Ok(Err(name)) => not_run.push(name),
            Err(e) => failures.push(format!("{e:#}")),
        }
    }
    let wall = (!args.report_only).then(|| start.elapsed().as_secs_f64());

    let mut md = report::introduction(preprocessing, args.trials, settings.ode.seed);
    for &protocol in &protocols {
        md.push_str(&report::protocol_table(
            protocol, &shapes, &methods, &trials,
        ));
        plot::write_figure(
            &args.out.join(format!("boxplot-{}", protocol.name())),
            (900, 900),
            &report::box_figure(protocol, &methods, &trials),
        )?;
    }
    md.push_str(&report::closing_notes(
        &trials,
        &failures,
        &not_run,
        shapes.len(),
        wall,
    ));
    report::per_demo_csv(&trials).write(&args.out.join("per_demo.csv"))?;
    diffeo_ds::write_atomically(&args.out.join("table.md"), md.as_bytes())?;
    diffeo_ds::write_atomically(
        &args.out.join("trials.json"),
        serde_json::to_string_pretty(&trials)?.as_bytes(),
    )?;
    print!("{md}");
    println!("wrote {}", args.out.display());
    if !failures.is_empty() {
        bail!(
            "{} of {total} jobs failed (the tables hold the others): {}",
            failures.len(),
            failures.join("; ")
        );
    }
    Ok(())
}

fn names<T>(items: &[T], name: fn(&T) -> &'static str) -> String {
    items.iter().map(name).collect::<Vec<_>>().join(",")
}
