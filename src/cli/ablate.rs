//! `odemorph ablate solvers|arch|jacobian`: the paper's ablations (Fig. 1–4), each written as
//! a table (CSV, Markdown, JSON) and a plot.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use diffeo_ds::neural_field::dense::{Complex, Lu, eigenvalues2, eigenvector2};
use diffeo_ds::neural_field::{Activation, Architecture, Init, Network, NetworkSpec};
use diffeo_ds::ode_solvers::Method;
use diffeo_ds::{Flow, Integration, JacobianMode, SavedModel};
use odemorph::csv_table::CsvTable;
use odemorph::plot::{self, BoxGroup, Figure, LabelledPoint};
use odemorph::rng::SplitMix64;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;

use super::train::prepare_out_dir;

/// Which ablation.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Which {
    /// Reconstruction error ‖φ⁻¹(φ(x)) − x‖ and time for every solver (Fig. 1–2).
    Solvers,
    /// FC-3, ResNet-8 and ResNet-LN: reconstruction error and inference time (Fig. 3).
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
    /// Use this trained model's field (default: a seeded random field).
    #[arg(long)]
    model: Option<PathBuf>,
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

/// `n` query points uniform in [−0.5, 0.5)², from a SplitMix64 stream of `seed`.
fn points(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64::new(seed ^ odemorph::rng::GOLDEN);
    (0..2 * n).map(|_| rng.unit() - 0.5).collect()
}

fn random_net(arch: Architecture, seed: u64) -> Result<Network> {
    Ok(Network::new(NetworkSpec {
        architecture: arch,
        activation: Activation::Tanh,
        input_dim: 2,
        seed,
        init: Init::Default,
        spectral_norm: None,
    })?)
}

/// Mean and max of ‖φ⁻¹(φ(x)) − x‖ over the points, and seconds per point of the round trip.
fn reconstruction(flow: &Flow, xs: &[f64]) -> Result<(f64, f64, f64)> {
    let t = Instant::now();
    let y = flow.flow(xs)?;
    let back = flow.inverse_flow(&y)?;
    let secs = t.elapsed().as_secs_f64() / (xs.len() / 2) as f64;
    let errs: Vec<f64> = back
        .chunks_exact(2)
        .zip(xs.chunks_exact(2))
        .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
        .collect();
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    let max = errs.iter().copied().fold(0.0, f64::max);
    Ok((mean, max, secs))
}

#[derive(Serialize)]
struct Row {
    name: String,
    setting: String,
    mean_error: f64,
    max_error: f64,
    seconds_per_point: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    seconds_per_f: Option<f64>,
}

struct Scatter {
    title: String,
    x_desc: String,
    points: Vec<LabelledPoint>,
}

impl Figure for Scatter {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        plot::labelled_scatter(
            root,
            &self.title,
            &self.x_desc,
            "mean reconstruction error ‖φ⁻¹(φ(x)) − x‖",
            &self.points,
        )
    }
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
    let xs = points(args.points, args.seed);
    let base_net = match &args.model {
        Some(p) => {
            let m = SavedModel::load(p)?;
            if m.ds.dim() != 2 {
                anyhow::bail!(
                    "ablations use 2-D models; {} has dimension {}",
                    p.display(),
                    m.ds.dim()
                );
            }
            m.ds.flow().field().clone()
        }
        None => random_net(
            Architecture::Mlp {
                hidden_layers: 3,
                width: args.width,
            },
            args.seed,
        )?,
    };
    let field_desc = match &args.model {
        Some(p) => format!("field of {}", p.display()),
        None => format!("random MLP 3 × {} tanh (seed {})", args.width, args.seed),
    };
    match args.which {
        Which::Solvers => {
            let mut rows = Vec::new();
            for method in Method::ALL {
                let (integration, setting) = if method.is_adaptive() {
                    (
                        Integration::Adaptive {
                            method,
                            rtol: args.rtol,
                            atol: args.atol,
                        },
                        format!("rtol {:e}, atol {:e}", args.rtol, args.atol),
                    )
                } else {
                    (
                        Integration::Fixed {
                            method,
                            steps: args.steps,
                        },
                        format!("{} steps", args.steps),
                    )
                };
                let flow = Flow::new(base_net.clone(), integration)?;
                let (mean, max, secs) = reconstruction(&flow, &xs)
                    .with_context(|| format!("solver {}", method.name()))?;
                rows.push(Row {
                    name: method.name().into(),
                    setting,
                    mean_error: mean,
                    max_error: max,
                    seconds_per_point: secs,
                    seconds_per_f: None,
                });
            }
            write_rows(&out, &field_desc, args.points, &rows)?;
            plot::write_figure(
                &out.join("plot"),
                (900, 700),
                &Scatter {
                    title: format!("Solver ablation: φ⁻¹∘φ round trip, {field_desc}"),
                    x_desc: "time per point, forward + inverse flow (s)".into(),
                    points: rows
                        .iter()
                        .map(|r| LabelledPoint {
                            label: r.name.clone(),
                            x: r.seconds_per_point,
                            y: r.mean_error,
                        })
                        .collect(),
                },
            )?;
        }
        Which::Arch => {
            let archs = [
                (
                    "FC-3",
                    Architecture::Mlp {
                        hidden_layers: 3,
                        width: args.width,
                    },
                ),
                (
                    "ResNet-8",
                    Architecture::ResNet {
                        blocks: 8,
                        width: args.width,
                    },
                ),
                (
                    "ResNet-LN",
                    Architecture::ResNetLn {
                        blocks: 8,
                        width: args.width,
                    },
                ),
            ];
            let mut rows = Vec::new();
            for (label, arch) in archs {
                let net = random_net(arch, args.seed)?;
                let flow = Flow::new(
                    net,
                    Integration::Fixed {
                        method: Method::Rk4,
                        steps: args.steps,
                    },
                )?;
                let (mean, max, secs) = reconstruction(&flow, &xs)?;
                let ds = diffeo_ds::DiffeoDs::new(
                    flow,
                    diffeo_ds::LatentDynamics::identity(2),
                    vec![0.0, 0.0],
                )?;
                let t = Instant::now();
                ds.velocities(&xs, JacobianMode::Tangent)?;
                let f_secs = t.elapsed().as_secs_f64() / args.points as f64;
                rows.push(Row {
                    name: label.into(),
                    setting: format!(
                        "width {}, rk4 × {} steps, random init",
                        args.width, args.steps
                    ),
                    mean_error: mean,
                    max_error: max,
                    seconds_per_point: secs,
                    seconds_per_f: Some(f_secs),
                });
            }
            write_rows(&out, "random networks (seeded)", args.points, &rows)?;
            plot::write_figure(
                &out.join("plot"),
                (900, 700),
                &Scatter {
                    title: format!(
                        "Architecture ablation (width {}, rk4 × {})",
                        args.width, args.steps
                    ),
                    x_desc: "inference time per point, f(x) tangent mode (s)".into(),
                    points: rows
                        .iter()
                        .map(|r| LabelledPoint {
                            label: r.name.clone(),
                            x: r.seconds_per_f.unwrap_or(r.seconds_per_point),
                            y: r.mean_error,
                        })
                        .collect(),
                },
            )?;
        }
        Which::Jacobian => {
            let flow = Flow::new(
                base_net,
                Integration::Fixed {
                    method: Method::Rk4,
                    steps: args.steps,
                },
            )?;
            jacobian_ablation(&flow, &xs, &out, &field_desc)?;
        }
    }
    println!("wrote {}", out.display());
    Ok(())
}

fn write_rows(out: &std::path::Path, field: &str, n: usize, rows: &[Row]) -> Result<()> {
    let mut csv = CsvTable::new(&[
        "name",
        "setting",
        "mean_error",
        "max_error",
        "seconds_per_point",
        "seconds_per_f",
    ]);
    let mut md = format!(
        "{field}; {n} random points in [-0.5, 0.5]².\n\n| name | setting | mean ‖φ⁻¹(φ(x)) − x‖ | max | time / point (round trip) | f(x) time / point |\n|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let f = r
            .seconds_per_f
            .map(|s| format!("{s:e}"))
            .unwrap_or_default();
        csv.push(vec![
            r.name.clone(),
            r.setting.clone(),
            format!("{:e}", r.mean_error),
            format!("{:e}", r.max_error),
            format!("{:e}", r.seconds_per_point),
            f,
        ]);
        let fm = r
            .seconds_per_f
            .map(|s| format!("{:.1} µs", s * 1e6))
            .unwrap_or_else(|| "–".into());
        md.push_str(&format!(
            "| {} | {} | {:.2e} | {:.2e} | {:.1} µs | {fm} |\n",
            r.name,
            r.setting,
            r.mean_error,
            r.max_error,
            r.seconds_per_point * 1e6
        ));
    }
    csv.write(&out.join("table.csv"))?;
    diffeo_ds::write_atomically(&out.join("table.md"), md.as_bytes())?;
    diffeo_ds::write_atomically(
        &out.join("results.json"),
        serde_json::to_string_pretty(rows)?.as_bytes(),
    )?;
    print!("{md}");
    Ok(())
}

/// 1 − |⟨u, v⟩| for unit complex vectors (0 when they span the same line).
fn vec_discrepancy(u: &[Complex; 2], v: &[Complex; 2]) -> f64 {
    // ⟨u, v⟩ = Σ conj(u_i) v_i
    let (mut re, mut im) = (0.0, 0.0);
    for i in 0..2 {
        re += u[i].0 * v[i].0 + u[i].1 * v[i].1;
        im += u[i].0 * v[i].1 - u[i].1 * v[i].0;
    }
    (1.0 - re.hypot(im)).max(0.0)
}

#[derive(Serialize)]
struct JacobianResult {
    field: String,
    points: usize,
    eigenvalue_rel_error_mean: f64,
    eigenvalue_rel_error_max: f64,
    eigenvector_discrepancy_mean: f64,
    eigenvector_discrepancy_max: f64,
    matrix_rel_error_max: f64,
    seconds_variational_jacobian: f64,
    seconds_autograd_jacobian: f64,
    time_ratio_autograd_over_variational: f64,
    seconds_per_f: Vec<(String, f64)>,
}

struct JacFigure {
    groups: Vec<BoxGroup>,
    title: String,
}

impl Figure for JacFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        plot::box_panel(root, &self.title, "discrepancy (per point)", &self.groups)
    }
}

fn jacobian_ablation(flow: &Flow, xs: &[f64], out: &std::path::Path, field: &str) -> Result<()> {
    let n = xs.len() / 2;
    // Autograd: y = ψ_1(x) and K = ∂ψ_1/∂x by reverse mode; then J_1(y) = K⁻¹.
    let t = Instant::now();
    let auto: Vec<(Vec<f64>, Vec<f64>)> = xs
        .chunks_exact(2)
        .map(|x| diffeo_ds::inverse_flow_with_jacobian(flow, x))
        .collect::<Result<_, _>>()?;
    let t_auto = t.elapsed().as_secs_f64() / n as f64;
    // Variational: J_1(y) = ∂φ_1/∂y from dJ/dt = Dv J at the same y.
    let ys: Vec<f64> = auto.iter().flat_map(|(y, _)| y.iter().copied()).collect();
    let t = Instant::now();
    let var: Vec<Vec<f64>> = ys
        .chunks_exact(2)
        .map(|y| flow.jacobian(y).map(|j| j.jacobian))
        .collect::<Result<_, _>>()?;
    let t_var = t.elapsed().as_secs_f64() / n as f64;
    let (mut ev, mut evec, mut mat) = (Vec::new(), Vec::new(), Vec::new());
    for ((_, k), jv) in auto.iter().zip(&var) {
        let mut ja = [0.0; 4];
        Lu::new(k, 2).inverse_into(&mut ja);
        let (la, lv) = (eigenvalues2(&ja), eigenvalues2(jv));
        let mut worst_l: f64 = 0.0;
        let mut worst_v: f64 = 0.0;
        for i in 0..2 {
            let rel = (la[i].0 - lv[i].0).hypot(la[i].1 - lv[i].1) / la[i].0.hypot(la[i].1);
            worst_l = worst_l.max(rel);
            worst_v = worst_v.max(vec_discrepancy(
                &eigenvector2(&ja, la[i]),
                &eigenvector2(jv, lv[i]),
            ));
        }
        let num: f64 = ja
            .iter()
            .zip(jv)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        let den: f64 = ja.iter().map(|a| a * a).sum::<f64>().sqrt();
        ev.push(worst_l);
        evec.push(worst_v);
        mat.push(num / den);
    }
    let ds = diffeo_ds::DiffeoDs::new(
        flow.clone(),
        diffeo_ds::LatentDynamics::identity(2),
        vec![0.0, 0.0],
    )?;
    let mut per_f = Vec::new();
    for mode in JacobianMode::ALL {
        let t = Instant::now();
        ds.velocities(xs, mode)?;
        per_f.push((
            mode.name().to_string(),
            t.elapsed().as_secs_f64() / n as f64,
        ));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let r = JacobianResult {
        field: field.into(),
        points: n,
        eigenvalue_rel_error_mean: mean(&ev),
        eigenvalue_rel_error_max: max(&ev),
        eigenvector_discrepancy_mean: mean(&evec),
        eigenvector_discrepancy_max: max(&evec),
        matrix_rel_error_max: max(&mat),
        seconds_variational_jacobian: t_var,
        seconds_autograd_jacobian: t_auto,
        time_ratio_autograd_over_variational: t_auto / t_var,
        seconds_per_f: per_f,
    };
    let mut md = format!(
        "{field}; {n} random points; J_1(y) by the variational equation vs (∂ψ_1/∂x)⁻¹ by reverse-mode autodiff.\n\n\
         | quantity | mean | max |\n|---|---|---|\n\
         | relative eigenvalue error | {:.2e} | {:.2e} |\n\
         | eigenvector discrepancy 1 − cos∠(u, v) | {:.2e} | {:.2e} |\n\
         | relative matrix error ‖ΔJ‖_F / ‖J‖_F | {:.2e} | {:.2e} |\n\n\
         | computation | time / point |\n|---|---|\n\
         | variational Jacobian J_1(y) | {:.1} µs |\n| autograd Jacobian ∂ψ_1/∂x (incl. ψ_1) | {:.1} µs |\n",
        r.eigenvalue_rel_error_mean,
        r.eigenvalue_rel_error_max,
        r.eigenvector_discrepancy_mean,
        r.eigenvector_discrepancy_max,
        mean(&mat),
        r.matrix_rel_error_max,
        t_var * 1e6,
        t_auto * 1e6
    );
    let mut csv = CsvTable::new(&["quantity", "value"]);
    for (name, s) in &r.seconds_per_f {
        md.push_str(&format!("| f(x), {name} mode | {:.1} µs |\n", s * 1e6));
        csv.push(vec![format!("seconds_per_f_{name}"), format!("{s:e}")]);
    }
    for (name, value) in [
        ("eigenvalue_rel_error_mean", r.eigenvalue_rel_error_mean),
        ("eigenvalue_rel_error_max", r.eigenvalue_rel_error_max),
        (
            "eigenvector_discrepancy_mean",
            r.eigenvector_discrepancy_mean,
        ),
        ("eigenvector_discrepancy_max", r.eigenvector_discrepancy_max),
        ("matrix_rel_error_max", r.matrix_rel_error_max),
        ("seconds_variational_jacobian", t_var),
        ("seconds_autograd_jacobian", t_auto),
    ] {
        csv.push(vec![name.into(), format!("{value:e}")]);
    }
    csv.write(&out.join("table.csv"))?;
    diffeo_ds::write_atomically(&out.join("table.md"), md.as_bytes())?;
    diffeo_ds::write_atomically(
        &out.join("results.json"),
        serde_json::to_string_pretty(&r)?.as_bytes(),
    )?;
    print!("{md}");
    // Exact zeros cannot sit on a log axis; floor them at the smallest positive double's scale.
    let floor = |v: Vec<f64>| v.into_iter().map(|x| x.max(1e-17)).collect::<Vec<_>>();
    plot::write_figure(
        &out.join("plot"),
        (900, 650),
        &JacFigure {
            title: format!(
                "Variational vs autograd Jacobian ({n} points); autograd/variational time {:.2}×",
                t_auto / t_var
            ),
            groups: vec![
                BoxGroup {
                    label: "eigenvalue rel. error".into(),
                    values: floor(ev),
                },
                BoxGroup {
                    label: "eigenvector 1 − cos∠(u,v)".into(),
                    values: floor(evec),
                },
                BoxGroup {
                    label: "‖ΔJ‖/‖J‖".into(),
                    values: floor(mat),
                },
            ],
        },
    )?;
    Ok(())
}
