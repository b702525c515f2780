//! `odemorph train`: train on one LASA shape or on recorded demonstrations and write model,
//! config, metrics, rollouts and (for planar data) the field figure.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use diffeo_ds::DiffeoDs;
use lasa_bench::plot::{self, FieldFigure, FieldPanel, ProjectionFigure};
use lasa_data::EndTolerance;
use learn::demos::{Demonstrations, FileOptions, FrameChoice};
use learn::pipeline::{self, Evaluation};
use learn::progress::{self, Bar};
use learn::settings::{AttemptSelection, TrainFlags};

/// Arguments of `odemorph train`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("data").required(true).args(["shape", "demos"])))]
pub struct TrainArgs {
    /// LASA shape name (e.g. Sshape, GShape, Multi_Models_1).
    #[arg(long)]
    shape: Option<lasa_data::Shape>,
    /// Recorded demonstrations: CSV files (header `t` then one column per coordinate), `.npy`
    /// arrays (T × (1 + d), time first) or folders of them; 2 to 7 coordinates.
    #[arg(long, num_args = 1..)]
    demos: Vec<PathBuf>,
    /// What the files' coordinates mean (default: from the CSV header).
    #[arg(long, value_enum, default_value_t = FrameChoice::Auto)]
    frame: FrameChoice,
    /// How far apart the demonstrations' end points may be, as a fraction of their extent.
    #[arg(long, allow_negative_numbers = true, default_value_t = EndTolerance::DEFAULT_FRACTION)]
    end_tolerance: f64,
    /// Output directory (default: runs/SHAPE, or runs/ and the first file's or folder's name).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    flags: TrainFlags,
}

/// The demonstrations of `train`'s or `eval`'s arguments.
///
/// # Errors
/// Bad files (one line naming the file and the line), an unknown shape.
pub fn load_demonstrations(
    shape: Option<lasa_data::Shape>,
    demos: &[PathBuf],
    options: &FileOptions,
) -> Result<Demonstrations> {
    match shape {
        Some(shape) => Demonstrations::lasa(shape),
        None => Demonstrations::from_files(demos, options),
    }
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
    let mut settings = args.flags.resolve()?;
    // The data first: a bad file is an error before anything is written.
    let options = FileOptions {
        frame: args.frame,
        end_tolerance: EndTolerance::new(args.end_tolerance).context("--end-tolerance")?,
    };
    let demos = load_demonstrations(args.shape, &args.demos, &options)?;
    let dim = demos.set.dim;
    if dim != 2 && settings.attempts.select_by == AttemptSelection::RolloutArea {
        eprintln!(
            "note: attempts.select_by = \"rollout-area\" needs planar data; the attempts on these \
             {dim}-D demonstrations are compared by their rollouts' MSE (select_by = \"rollout\")"
        );
        settings.attempts.select_by = AttemptSelection::Rollout;
    }
    // `--threads N` sizes the run: the gradient's shards (one attempt) or the attempts side by
    // side (several), while the batch queries of the rollout monitor and the evaluation share
    // rayon's global pool of N workers.
    rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads)
        .build_global()
        .context("could not start the thread pool")?;
    let out = args.out.clone().unwrap_or_else(|| default_out(args));
    prepare_out_dir(&out)?;
    diffeo_ds::write_atomically(&out.join("config.toml"), settings.to_toml().as_bytes())?;
    let label = demos.label();
    let resampled = demos.set.demos.iter().filter(|d| d.resampled).count();
    if resampled > 0 {
        eprintln!(
            "note: {resampled} of {} demonstrations had uneven time steps and were resampled \
             linearly to their mean step",
            demos.set.len()
        );
    }

    let mut bar = Bar::new(format!("train {label}"));
    let started = std::time::Instant::now();
    let trained = pipeline::train_demos(&demos, &settings, |attempt, p| {
        bar.observe_attempt(attempt, settings.attempts.count, p)
    });
    bar.finish();
    let wall = started.elapsed().as_secs_f64();
    let trained = trained?;
    if trained.report.interrupted() {
        eprintln!(
            "interrupted after {} iterations; saving the best model so far",
            trained.report.iterations_run
        );
    }
    let model_path = out.join("model.json");
    trained.model.save(&model_path)?;

    let data = demos.in_model_units(trained.model.normalization.as_ref())?;
    let mut eval = pipeline::evaluate(&trained.model.ds, &demos, &data, true)?;
    eval.metrics.training = Some(trained.report.clone());
    write_outputs(&out, &trained.model.ds, &eval)?;
    let m = &eval.metrics;
    outln!(
        "{label}: kept attempt {} (seed {}): {} iterations, loss {:.3e} -> {:.3e}; {:.1} s of training, {:.1} s wall",
        trained.report.kept_attempt + 1,
        pipeline::attempt_seed(settings.seed, trained.report.kept_attempt),
        trained.report.iterations_run,
        trained.report.initial_loss,
        trained.report.final_loss,
        trained.report.seconds,
        wall,
    )?;
    outln!("{}", summary_line(m))?;
    outln!("wrote {}", out.display())?;
    Ok(())
}

/// The default output directory: runs/SHAPE, or runs/ and the first path's file stem.
fn default_out(args: &TrainArgs) -> PathBuf {
    let name = match (args.shape, args.demos.first()) {
        (Some(shape), _) => shape.name().to_string(),
        (None, Some(path)) => path
            .file_stem()
            .map_or_else(|| "demos".into(), |s| s.to_string_lossy().into_owned()),
        (None, None) => "demos".into(),
    };
    PathBuf::from("runs").join(name)
}

/// One line of mean metrics in model and data units (SEA for planar data only).
pub fn summary_line(m: &pipeline::MetricsFile) -> String {
    let (n, t) = (&m.normalized.mean, &m.task.mean);
    // A unit of several parts, `m, rad`, is squared as `(m, rad)²`.
    let u = if m.unit.contains(',') {
        format!("({})", m.unit)
    } else {
        m.unit.clone()
    };
    let sea = if m.dim == 2 {
        format!(", SEA {:.4e} = {:.4e} {u}²", n.sea, t.sea)
    } else {
        String::new()
    };
    format!(
        "mean over {} demos: MSE {:.4e} (normalised) = {:.4e} {u}²{sea}, DTW {:.4e} = {:.4e} {u}, endpoint {:.2e} = {:.4e} {u}",
        m.normalized.per_demo.len(),
        n.mse,
        t.mse,
        n.dtw,
        t.dtw,
        n.endpoint_error,
        t.endpoint_error
    )
}

/// Writes `metrics.json`, `rollouts.csv` and the figure into `out`: `field.png`/`field.svg`
/// for planar data, `paths.png`/`paths.svg` (projections on coordinate pairs) otherwise.
pub fn write_outputs(out: &Path, ds: &DiffeoDs, eval: &Evaluation) -> Result<()> {
    let json = serde_json::to_string_pretty(&eval.metrics)?;
    diffeo_ds::write_atomically(&out.join("metrics.json"), json.as_bytes())?;
    pipeline::rollouts_csv(eval).write(&out.join("rollouts.csv"))?;
    if eval.dim == 2 {
        field_figure(ds, eval, &out.join("field"))?;
    } else {
        let fig = ProjectionFigure {
            title: format!(
                "{}: demonstrations and reproductions (model units), MSE {:.2e}",
                eval.metrics.data, eval.metrics.normalized.mean.mse
            ),
            dim: eval.dim,
            columns: &eval.columns,
            demos: &eval.demos,
            repros: &eval.repros,
            target: ds.target(),
        };
        plot::write_figure(&out.join("paths"), (1500, 560), &fig)?;
    }
    Ok(())
}

/// Renders the Fig. 5-style picture of the learned field with demos and reproductions.
pub fn field_figure(ds: &DiffeoDs, eval: &Evaluation, stem: &Path) -> Result<()> {
    let fig = FieldFigure {
        title: format!(
            "{}: learned field, MSE {:.2e}, SEA {:.2e} (normalised)",
            eval.metrics.data, eval.metrics.normalized.mean.mse, eval.metrics.normalized.mean.sea
        ),
        panel: FieldPanel::of_model(ds, eval.demos_2d(), eval.repros_2d())?,
    };
    plot::write_figure(stem, (900, 760), &fig)?;
    Ok(())
}
