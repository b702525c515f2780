//! `odemorph ablate solvers|arch|jacobian`: the paper's ablations (Fig. 1–4, computed by
//! [`lasa_bench::ablation`]), each written as a table (CSV, Markdown, JSON) and a plot.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::{Args, ValueEnum};
use lasa_bench::ablation::{self, JacobianAblation, Row};
use lasa_bench::plot::{self, BoxChart, BoxFigure, BoxGroup, LabelledPoint, ScatterFigure};
use serde::Serialize;

use super::train::prepare_out_dir;

/// Which ablation.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Which {
    /// Reconstruction error ‖φ⁻¹(φ(x)) − x‖ and time for every solver (Fig. 1–2).
    Solvers,
    /// FC-3, ResNet-8 and ResNet-LN: reconstruction error and inference time (Fig. 3); random
    /// networks, or the fields of the models given (`--model` once per model).
    Arch,
    /// Variational vs autograd Jacobian: eigenvalue/eigenvector discrepancy and time (Fig. 4).
    Jacobian,
}

/// Arguments of `odemorph ablate`.
#[derive(Debug, Args)]
pub struct AblateArgs {
    /// solvers, arch or jacobian.
    #[arg(value_enum)]
    which: Which,
    /// Use this trained model's field (default: a seeded random field); `arch` takes one
    /// `--model` per architecture compared.
    #[arg(long)]
    model: Vec<PathBuf>,
    /// Number of random query points in [−0.5, 0.5]².
    #[arg(long, default_value_t = 200)]
    points: usize,
    /// Width of the random networks.
    #[arg(long, default_value_t = 64)]
    width: usize,
    /// Fixed steps of the fixed-step solvers.
    #[arg(long, default_value_t = 10)]
    steps: usize,
    /// Relative tolerance of the adaptive solvers.
    #[arg(long, allow_negative_numbers = true, default_value_t = 1e-6)]
    rtol: f64,
    /// Absolute tolerance of the adaptive solvers.
    #[arg(long, allow_negative_numbers = true, default_value_t = 1e-8)]
    atol: f64,
    /// Seed of the random field and points.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output directory (default runs/ablate-WHICH).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs `odemorph ablate`.
pub fn run(args: &AblateArgs) -> Result<()> {
    if args.points == 0 {
        anyhow::bail!("--points must be at least 1");
    }
    let name = match args.which {
        Which::Solvers => "solvers",
        Which::Arch => "arch",
        Which::Jacobian => "jacobian",
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/ablate-{name}")));
    prepare_out_dir(&out)?;
    if args.model.len() > 1 && !matches!(args.which, Which::Arch) {
        anyhow::bail!("`ablate {name}` takes at most one --model");
    }
    let xs = ablation::query_points(args.points, args.seed);
    let (base_net, field_desc) = ablation::field(
        args.model.first().map(PathBuf::as_path),
        args.width,
        args.seed,
    )?;
    match args.which {
        Which::Solvers => {
            let rows = ablation::solvers(&base_net, &xs, args.steps, args.rtol, args.atol)?;
            write_rows(&out, &field_desc, args.points, &rows)?;
            write_scatter(
                &out,
                format!("Solver ablation: φ⁻¹∘φ round trip, {field_desc}"),
                "time per point, forward + inverse flow (s)",
                &rows,
                |r| r.seconds_per_point,
            )?;
        }
        Which::Arch => {
            let (rows, fields, title) = if args.model.is_empty() {
                let rows = ablation::architectures(&xs, args.width, args.steps, args.seed)?;
                let title = format!("random networks, width {}", args.width);
                (rows, "random networks (seeded)", title)
            } else {
                let rows = ablation::trained_architectures(&args.model, &xs, args.steps)?;
                (rows, "trained fields", "trained fields".to_string())
            };
            write_rows(&out, fields, args.points, &rows)?;
            write_scatter(
                &out,
                format!("Architecture ablation ({title}, rk4 × {})", args.steps),
                "inference time per point, f(x) tangent mode (s)",
                &rows,
                |r| r.seconds_per_f.unwrap_or(r.seconds_per_point),
            )?;
        }
        Which::Jacobian => {
            let flow = ablation::rk4_flow(base_net, args.steps)?;
            let a = ablation::jacobian(&flow, &xs, &field_desc)?;
            write_tables(&out, &a.markdown(), &a.csv(), &a.result)?;
            write_jacobian_figure(&out, a)?;
        }
    }
    outln!("wrote {}", out.display())?;
    Ok(())
}

/// Writes `table.csv`, `table.md` and `results.json` into `out` and prints the Markdown.
fn write_tables(
    out: &Path,
    md: &str,
    csv: &learn::csv_table::CsvTable,
    results: &impl Serialize,
) -> Result<()> {
    csv.write(&out.join("table.csv"))?;
    diffeo_ds::write_atomically(&out.join("table.md"), md.as_bytes())?;
    diffeo_ds::write_atomically(
        &out.join("results.json"),
        serde_json::to_string_pretty(results)?.as_bytes(),
    )?;
    out!("{md}")?;
    Ok(())
}

fn write_rows(out: &Path, field: &str, n: usize, rows: &[Row]) -> Result<()> {
    write_tables(
        out,
        &ablation::rows_markdown(field, n, rows),
        &ablation::rows_csv(rows),
        &rows,
    )
}

/// The error-against-time scatter of the solver and architecture ablations.
fn write_scatter(
    out: &Path,
    title: String,
    x_desc: &str,
    rows: &[Row],
    time: fn(&Row) -> f64,
) -> Result<()> {
    plot::write_figure(
        &out.join("plot"),
        (900, 700),
        &ScatterFigure {
            title,
            x_desc: x_desc.into(),
            y_desc: "mean reconstruction error ‖φ⁻¹(φ(x)) − x‖".into(),
            points: rows
                .iter()
                .map(|r| LabelledPoint {
                    label: r.name.clone(),
                    x: time(r),
                    y: r.mean_error,
                })
                .collect(),
        },
    )?;
    Ok(())
}

/// The box plot of the per-point Jacobian discrepancies.
fn write_jacobian_figure(out: &Path, a: JacobianAblation) -> Result<()> {
    // Exact zeros cannot sit on a log axis; floor them at the smallest positive double's scale.
    let floor = |v: Vec<f64>| v.into_iter().map(|x| x.max(1e-17)).collect::<Vec<_>>();
    let r = &a.result;
    let title = format!(
        "Variational vs autograd Jacobian ({} points); autograd/variational time {:.2}×",
        r.points, r.time_ratio_autograd_over_variational
    );
    plot::write_figure(
        &out.join("plot"),
        (900, 650),
        &BoxFigure(vec![BoxChart {
            title,
            y_desc: "discrepancy (per point)".into(),
            groups: vec![
                BoxGroup {
                    label: "eigenvalue rel. error".into(),
                    values: floor(a.eigenvalue_errors),
                },
                BoxGroup {
                    label: "eigenvector 1 − cos∠(u,v)".into(),
                    values: floor(a.eigenvector_discrepancies),
                },
                BoxGroup {
                    label: "‖ΔJ‖/‖J‖".into(),
                    values: floor(a.matrix_errors),
                },
            ],
        }]),
    )?;
    Ok(())
}
