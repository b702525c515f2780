//! `odemorph train`: train on one LASA shape and write model, config, metrics, rollouts and the
//! field figure.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use diffeo_ds::{DiffeoDs, JacobianMode, TerminationReason};
use odemorph::pipeline::{self, Evaluation, ShapeSet, TrainingSummary};
use odemorph::plot::{self, FieldFigure};
use odemorph::progress::{self, Bar};
use odemorph::settings::TrainFlags;

/// Arguments of `odemorph train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// LASA shape name (e.g. Sshape, GShape, Multi_Models_1).
    #[arg(long)]
    shape: lasa_data::Shape,
    /// Output directory (default: runs/SHAPE).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    flags: TrainFlags,
}

/// Parses a shape name with the valid names in the error.
fn parse_shape(name: &str) -> Result<lasa_data::Shape> {
    name.parse::<lasa_data::Shape>()
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// The shapes of `--shapes`: `all`, or a comma-separated list of names.
///
/// # Errors
/// An unknown name (the message lists the valid ones).
pub fn parse_shape_list(text: &str) -> Result<Vec<lasa_data::Shape>> {
    if text.trim().eq_ignore_ascii_case("all") {
        return Ok(lasa_data::Shape::ALL.to_vec());
    }
    text.split(',').map(parse_shape).collect()
}

/// Creates `dir` and checks that files can be written into it.
pub fn prepare_out_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output directory {}", dir.display()))?;
    let probe = dir.join(format!(".odemorph-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .with_context(|| format!("output directory {} is not writable", dir.display()))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// Runs `odemorph train`.
pub fn run(args: &TrainArgs) -> Result<()> {
    progress::install_ctrlc();
    let shape = args.shape;
    let settings = args.flags.resolve()?;
    // `--threads N` sizes the run: the gradient's shards (one attempt) or the attempts side by
    // side (several), while the batch queries of the rollout monitor and the evaluation share
    // rayon's global pool of N workers.
    rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads)
        .build_global()
        .context("could not start the thread pool")?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(shape.name()));
    prepare_out_dir(&out)?;
    let set = ShapeSet::load(shape)?;
    diffeo_ds::write_atomically(&out.join("config.toml"), settings.to_toml().as_bytes())?;

    let mut bar = Bar::new(format!("train {}", shape.name()));
    let started = std::time::Instant::now();
    let trained = pipeline::train_shape(&set, &settings, |attempt, p| {
        bar.observe_attempt(attempt, settings.attempts, p)
    });
    bar.finish();
    let wall = started.elapsed().as_secs_f64();
    let trained = trained?;
    if trained.report.termination == TerminationReason::Interrupted {
        eprintln!(
            "interrupted after {} iterations; saving the best model so far",
            trained.report.iterations_run
        );
    }
    let model_path = out.join("model.json");
    trained.model.save(&model_path)?;

    let mut eval = pipeline::evaluate(&trained.model.ds, &set)?;
    eval.metrics.training = Some(TrainingSummary::from(&trained.report));
    write_outputs(&out, &trained.model.ds, &eval)?;
    let m = &eval.metrics;
    println!(
        "{}: kept attempt {} (seed {}): {} iterations, loss {:.3e} -> {:.3e}; {:.1} s of training, {:.1} s wall",
        shape.name(),
        trained.report.attempt + 1,
        pipeline::attempt_seed(settings.seed, trained.report.attempt),
        trained.report.iterations_run,
        trained.report.initial_loss,
        trained.report.final_train_loss,
        trained.report.seconds,
        wall,
    );
    println!(
        "mean over {} demos: MSE {:.4e} (normalised) = {:.1} mm², SEA {:.4e} = {:.1} mm², DTW {:.4e} = {:.2} mm, endpoint {:.2e} = {:.3} mm",
        m.normalized.per_demo.len(),
        m.normalized.mean.mse,
        m.mm.mean.mse,
        m.normalized.mean.sea,
        m.mm.mean.sea,
        m.normalized.mean.dtw,
        m.mm.mean.dtw,
        m.normalized.mean.endpoint_error,
        m.mm.mean.endpoint_error
    );
    println!("wrote {}", out.display());
    Ok(())
}

/// Writes `metrics.json`, `rollouts.csv` and `field.png`/`field.svg` into `out`.
pub fn write_outputs(out: &Path, ds: &DiffeoDs, eval: &Evaluation) -> Result<()> {
    let json = serde_json::to_string_pretty(&eval.metrics)?;
    diffeo_ds::write_atomically(&out.join("metrics.json"), json.as_bytes())?;
    pipeline::rollouts_csv(eval).write(&out.join("rollouts.csv"))?;
    field_figure(ds, eval, &out.join("field"))?;
    Ok(())
}

/// Renders the Fig. 5-style picture of the learned field with demos and reproductions.
pub fn field_figure(ds: &DiffeoDs, eval: &Evaluation, stem: &Path) -> Result<()> {
    let pts = eval.demos.iter().chain(&eval.repros).flatten();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in pts.chain(std::iter::once(&[0.0, 0.0])) {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-3);
    let margin = 0.12 * span;
    let bounds = (
        [lo[0] - margin, hi[0] + margin],
        [lo[1] - margin, hi[1] + margin],
    );
    let n = 80;
    let mut xs = Vec::with_capacity(2 * n * n);
    for j in 0..n {
        for i in 0..n {
            xs.push(bounds.0[0] + (bounds.0[1] - bounds.0[0]) * i as f64 / (n - 1) as f64);
            xs.push(bounds.1[0] + (bounds.1[1] - bounds.1[0]) * j as f64 / (n - 1) as f64);
        }
    }
    let f = ds
        .velocities(&xs, JacobianMode::Tangent)
        .context("evaluating the field on the plot grid")?;
    let grid: Vec<[f64; 2]> = f.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let fig = FieldFigure {
        title: format!(
            "{}: learned field, MSE {:.2e}, SEA {:.2e} (normalised)",
            eval.metrics.shape, eval.metrics.normalized.mean.mse, eval.metrics.normalized.mean.sea
        ),
        bounds,
        n,
        grid: &grid,
        demos: &eval.demos,
        repros: &eval.repros,
        target: [ds.target()[0], ds.target()[1]],
    };
    plot::write_figure(stem, (900, 760), &fig)?;
    Ok(())
}
