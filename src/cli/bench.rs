//! `odemorph lasa-bench`: train and evaluate the ODE method and the baselines (SDS-EF, DMP) on
//! many shapes × seeds under the reproduction and generalisation protocols; CSV and Markdown
//! tables, the exported rollouts and Fig. 6-style box plots.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use baselines::{DmpConfig, DmpScaling, SdsEfConfig};
use clap::Args;
use lasa_data::Shape;
use odemorph::compare::{self, BenchShape, CompareSettings, MethodKind, Preprocessing, Protocol};
use odemorph::csv_table::CsvTable;
use odemorph::pipeline::{self, DemoMetrics};
use odemorph::plot::{self, BoxGroup, Figure};
use odemorph::progress;
use odemorph::settings::TrainFlags;
use plotters::coord::Shift;
use plotters::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::train::{parse_shape, prepare_out_dir};

/// Arguments of `odemorph lasa-bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// `all` or a comma-separated list of shape names.
    #[arg(long, default_value = "all")]
    shapes: String,
    /// Seeds per shape (seed, seed + 1, …).
    #[arg(long, default_value_t = 1)]
    trials: usize,
    /// Methods to compare: any of `ode`, `sdsef`, `dmp`.
    #[arg(long, default_value = "ode")]
    methods: String,
    /// Protocols: any of `reproduction`, `generalisation`.
    #[arg(long, default_value = "reproduction,generalisation")]
    protocols: String,
    /// Data preprocessing for every method: `project` (the project's normalisation) or
    /// `official` (the SDS-EF release's pipeline).
    #[arg(long, default_value = "project")]
    preprocessing: String,
    /// SDS-EF: maximum Adam steps (the release allows 5000; see the README for the schedule).
    #[arg(long, default_value_t = 1000)]
    sdsef_epochs: usize,
    /// SDS-EF: Adam learning rate (the release's is 1e-4 over 5000 steps; 1e-3 suits the
    /// shorter default schedule, see the README).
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
    #[arg(long, default_value = "per-axis")]
    dmp_scaling: String,
    /// Output directory.
    #[arg(long, default_value = "runs/lasa-bench")]
    out: PathBuf,
    /// Reuse the trials already saved in `OUT/trials/` that were run with the same settings
    /// (an interrupted or partly failed benchmark goes on where it stopped).
    #[arg(long)]
    resume: bool,
    #[command(flatten)]
    flags: TrainFlags,
}

/// One method trained and evaluated on one (protocol, shape, seed).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Trial {
    protocol: Protocol,
    method: MethodKind,
    shape: String,
    seed: u64,
    /// The settings it was run with ([`method_key`]).
    key: String,
    #[serde(flatten)]
    run: compare::MethodRun,
}

/// Mean and standard deviation, by the project's one convention: the population standard
/// deviation of [`eval_metrics::summarize`] (NumPy's default, `ddof = 0`). NaN for an empty
/// or non-finite sample.
fn mean_std(v: &[f64]) -> (f64, f64) {
    eval_metrics::summarize(v).map_or((f64::NAN, f64::NAN), |s| (s.mean, s.std))
}

/// Parses a comma-separated list, dropping repeats and keeping the order of `all`.
fn parse_list<T: Copy + PartialEq>(
    text: &str,
    all: &[T],
    parse: fn(&str) -> Result<T>,
) -> Result<Vec<T>> {
    let given: Vec<T> = text.split(',').map(parse).collect::<Result<_>>()?;
    Ok(all.iter().copied().filter(|t| given.contains(t)).collect())
}

/// Reads one metric out of [`DemoMetrics`].
type Metric = fn(&DemoMetrics) -> f64;

/// The three reported metrics: name and accessor.
const METRICS: [(&str, Metric); 3] = [("MSE", |m| m.mse), ("SEA", |m| m.sea), ("DTW", |m| m.dtw)];

/// Runs `odemorph lasa-bench`.
pub fn run(args: &BenchArgs) -> Result<()> {
    let methods = parse_list(&args.methods, &MethodKind::ALL, MethodKind::parse)?;
    let protocols = parse_list(&args.protocols, &Protocol::ALL, Protocol::parse)?;
    let preprocessing = Preprocessing::parse(&args.preprocessing)?;
    if args.trials == 0 {
        bail!("--trials must be at least 1");
    }
    let shapes: Vec<Shape> = if args.shapes.eq_ignore_ascii_case("all") {
        Shape::ALL.to_vec()
    } else {
        args.shapes
            .split(',')
            .map(parse_shape)
            .collect::<Result<_>>()?
    };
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
            scaling: match args.dmp_scaling.as_str() {
                "per-axis" => DmpScaling::PerAxis,
                "unscaled" => DmpScaling::Unscaled,
                other => bail!("unknown DMP scaling `{other}`; valid: per-axis, unscaled"),
            },
            ..DmpConfig::default()
        },
        ode,
        sdsef_points_per_demo: args.sdsef_points_per_demo,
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
    let results: Vec<Result<Trial>> = jobs
        .par_iter()
        .map(|&(protocol, bench, seed, method)| {
            let name = format!(
                "{}-{}-{}-seed{seed}",
                protocol.name(),
                method.name(),
                bench.shape.name()
            );
            let key = method_key(method, &settings, preprocessing);
            let saved = trial_dir.join(format!("{name}.json"));
            let trial = match load_trial(&saved, &key).filter(|_| args.resume) {
                Some(trial) => trial,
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
            Ok(trial)
        })
        .collect();
    // A failed job does not discard the others: the tables are written from what succeeded,
    // the failures are listed, and the command fails at the end.
    let mut trials = Vec::new();
    let mut failures = Vec::new();
    for r in results {
        match r {
            Ok(t) => trials.push(t),
            Err(e) => failures.push(format!("{e:#}")),
        }
    }
    let wall = start.elapsed().as_secs_f64();

    let mut md = format!(
        "Preprocessing `{}`; normalised units (MSE, SEA: units²; DTW: units). {} trial(s) per \
         shape from seed {}; settings in config.toml. Each cell: mean over the scored \
         demonstrations{}.\n",
        preprocessing.name(),
        args.trials,
        settings.ode.seed,
        if args.trials > 1 {
            ", then mean ± std over trials"
        } else {
            ""
        }
    );
    for &protocol in &protocols {
        let of = |m: MethodKind| -> Vec<&Trial> {
            trials
                .iter()
                .filter(|t| t.protocol == protocol && t.method == m)
                .collect()
        };
        md.push_str(&protocol_table(
            protocol,
            &shapes,
            &methods,
            args.trials,
            &of,
        ));
        plot::write_figure(
            &args.out.join(format!("boxplot-{}", protocol.name())),
            (900, 900),
            &Boxes {
                protocol,
                mse: method_groups(&methods, &of, |m| m.mse),
                sea: method_groups(&methods, &of, |m| m.sea),
            },
        )?;
    }
    let stops: Vec<String> = trials
        .iter()
        .filter_map(|t| {
            t.run.nonfinite_at.map(|k| {
                format!(
                    "{} {} {} seed {} (step {k})",
                    t.protocol.name(),
                    t.method.label(),
                    t.shape,
                    t.seed
                )
            })
        })
        .collect();
    if !stops.is_empty() {
        let _ = writeln!(
            md,
            "\nTraining stopped on a non-finite loss, lowest-loss parameters kept: {}.",
            stops.join("; ")
        );
    }
    if !failures.is_empty() {
        let _ = writeln!(
            md,
            "\nFailed jobs (left out of every table): {}.",
            failures.join("; ")
        );
    }
    let _ = writeln!(md, "\nWall-clock time of the whole benchmark: {wall:.0} s.");

    let mut csv = CsvTable::new(&[
        "protocol",
        "method",
        "shape",
        "seed",
        "demo",
        "mse",
        "sea",
        "dtw",
        "endpoint_error",
        "fit_seconds",
        "final_loss",
    ]);
    for t in &trials {
        for (&k, m) in t.run.eval_demos.iter().zip(&t.run.per_demo) {
            csv.push(vec![
                t.protocol.name().into(),
                t.method.name().into(),
                t.shape.clone(),
                t.seed.to_string(),
                k.to_string(),
                format!("{:e}", m.mse),
                format!("{:e}", m.sea),
                format!("{:e}", m.dtw),
                format!("{:e}", m.endpoint_error),
                format!("{:.3}", t.run.fit_seconds),
                t.run.final_loss.map_or(String::new(), |l| format!("{l:e}")),
            ]);
        }
    }
    csv.write(&args.out.join("per_demo.csv"))?;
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

/// What a saved trial must have been run with to be reused by `--resume`: the method's own
/// settings and the preprocessing.
fn method_key(method: MethodKind, settings: &CompareSettings, pre: Preprocessing) -> String {
    let own = match method {
        MethodKind::Ode => settings.ode.to_toml(),
        MethodKind::SdsEf => format!(
            "{:?}; points_per_demo = {}",
            settings.sdsef, settings.sdsef_points_per_demo
        ),
        MethodKind::Dmp => format!("{:?}", settings.dmp),
    };
    format!("preprocessing = {}; {own}", pre.key())
}

/// A saved trial with this key, if there is one (unreadable or stale files are recomputed).
fn load_trial(path: &std::path::Path, key: &str) -> Option<Trial> {
    let text = std::fs::read_to_string(path).ok()?;
    let trial: Trial = serde_json::from_str(&text).ok()?;
    (trial.key == key).then_some(trial)
}

fn names<T>(items: &[T], name: fn(&T) -> &'static str) -> String {
    items.iter().map(name).collect::<Vec<_>>().join(",")
}

/// `m ± s`, or just `m` when there is a single value, or `failed` when there is none.
fn cell(values: &[f64]) -> String {
    let (m, s) = mean_std(values);
    if values.is_empty() {
        "failed".into()
    } else if values.len() > 1 {
        format!("{m:.2e} ± {s:.1e}")
    } else {
        format!("{m:.2e}")
    }
}

/// The Markdown section of one protocol: per shape and overall, relative improvements, times.
fn protocol_table<'a>(
    protocol: Protocol,
    shapes: &[Shape],
    methods: &[MethodKind],
    trials: usize,
    of: &dyn Fn(MethodKind) -> Vec<&'a Trial>,
) -> String {
    let mut md = format!(
        "\n## {} protocol\n\n{}.\n\n| shape |",
        capitalise(protocol.name()),
        protocol.description()
    );
    for (metric, _) in METRICS {
        for m in methods {
            let _ = write!(md, " {metric} {} |", m.label());
        }
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(METRICS.len() * methods.len()));
    md.push('\n');
    let shape_mean = |m: MethodKind, shape: Shape, f: Metric| -> Vec<f64> {
        of(m)
            .iter()
            .filter(|t| t.shape == shape.name())
            .map(|t| f(&t.run.mean))
            .collect()
    };
    for &shape in shapes {
        let _ = write!(md, "| {} |", shape.name());
        for (_, f) in METRICS {
            for &m in methods {
                let _ = write!(md, " {} |", cell(&shape_mean(m, shape, f)));
            }
        }
        md.push('\n');
    }
    // Overall: mean ± std over every (shape, seed) trial's mean.
    let overall =
        |m: MethodKind, f: Metric| -> Vec<f64> { of(m).iter().map(|t| f(&t.run.mean)).collect() };
    let _ = write!(md, "| **all {} shapes** |", shapes.len());
    for (_, f) in METRICS {
        for &m in methods {
            let (mean, std) = mean_std(&overall(m, f));
            let _ = write!(md, " **{mean:.2e}** ± {std:.1e} |");
        }
    }
    md.push_str("\n\n");
    if methods.contains(&MethodKind::Ode) && methods.len() > 1 {
        md.push_str(
            "Relative change of the ODE method's overall mean against each baseline, \
             (ODE − baseline) / baseline over the (shape, seed) runs both completed (negative: \
             ODE lower, i.e. better), and on how many of those shapes the ODE method's mean is \
             the lower one:\n\n| ODE vs |",
        );
        for (name, _) in METRICS {
            let _ = write!(md, " {name} |");
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(METRICS.len()));
        md.push('\n');
        for &b in methods.iter().filter(|&&m| m != MethodKind::Ode) {
            let _ = write!(md, "| {} |", b.label());
            // Only (shape, seed) pairs that both methods completed are compared.
            let (ours, theirs) = (of(MethodKind::Ode), of(b));
            let paired = |a: &[&Trial], other: &[&Trial], f: Metric| -> Vec<f64> {
                a.iter()
                    .filter(|t| other.iter().any(|u| u.shape == t.shape && u.seed == t.seed))
                    .map(|t| f(&t.run.mean))
                    .collect()
            };
            let both: Vec<Shape> = shapes
                .iter()
                .copied()
                .filter(|s| {
                    ours.iter().any(|t| t.shape == s.name())
                        && theirs.iter().any(|t| t.shape == s.name())
                })
                .collect();
            for (_, f) in METRICS {
                let (o, _) = mean_std(&paired(&ours, &theirs, f));
                let (t, _) = mean_std(&paired(&theirs, &ours, f));
                let wins = both
                    .iter()
                    .filter(|&&s| {
                        mean_std(&shape_mean(MethodKind::Ode, s, f)).0
                            < mean_std(&shape_mean(b, s, f)).0
                    })
                    .count();
                let _ = write!(
                    md,
                    " {:+.1} % (lower on {wins}/{}) |",
                    100.0 * (o - t) / t,
                    both.len()
                );
            }
            md.push('\n');
        }
        md.push('\n');
    }
    md.push_str("Fit time per shape and trial (training only, rollouts excluded):");
    for &m in methods {
        let secs: Vec<f64> = of(m).iter().map(|t| t.run.fit_seconds).collect();
        let (mean, std) = mean_std(&secs);
        let total: f64 = secs.iter().sum();
        let _ = write!(
            md,
            " {} {mean:.3} ± {std:.3} s (total {total:.0} s);",
            m.label()
        );
    }
    md.pop();
    let _ = writeln!(md, ". {trials} trial(s).");
    md
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

/// One box per method: the per-demonstration values over all shapes and seeds.
fn method_groups<'a>(
    methods: &[MethodKind],
    of: &dyn Fn(MethodKind) -> Vec<&'a Trial>,
    f: Metric,
) -> Vec<BoxGroup> {
    methods
        .iter()
        .map(|&m| BoxGroup {
            label: m.label().into(),
            values: of(m)
                .iter()
                .flat_map(|t| t.run.per_demo.iter().map(f))
                .collect(),
        })
        .collect()
}

struct Boxes {
    protocol: Protocol,
    mse: Vec<BoxGroup>,
    sea: Vec<BoxGroup>,
}

impl Figure for Boxes {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let panels = root.split_evenly((2, 1));
        let name = capitalise(self.protocol.name());
        plot::box_panel(
            &panels[0],
            &format!("LASA {name}: MSE per demonstration (all shapes and seeds)"),
            "MSE (normalised units²)",
            &self.mse,
        )?;
        plot::box_panel(
            &panels[1],
            &format!("LASA {name}: swept error area per demonstration"),
            "SEA (normalised units²)",
            &self.sea,
        )
    }
}
