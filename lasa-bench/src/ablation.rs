//! The paper's ablations behind `odemorph ablate` (Fig. 1–4): what is computed on a field and
//! a set of random query points, and the tables (CSV, Markdown) that report it.
//!
//! - [`solvers`]: the round trip φ⁻¹(φ(x)) with every Runge–Kutta method (Fig. 1–2);
//! - [`architectures`]: FC-3, ResNet-8 and ResNet-LN, round trip and inference time (Fig. 3);
//! - [`jacobian`]: the variational Jacobian against the inverse of the reverse-mode Jacobian
//!   of the inverse flow, eigenvalues, eigenvectors and time (Fig. 4).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use diffeo_ds::neural_field::dense::{Complex, Lu, eigenvalues2, eigenvector2};
use diffeo_ds::neural_field::{Activation, Architecture, Network, NetworkSpec};
use diffeo_ds::ode_solvers::Method;
use diffeo_ds::{DiffeoDs, Flow, Integration, JacobianMode, LatentDynamics, SavedModel};
use serde::Serialize;

use learn::csv_table::CsvTable;
use learn::rng::{GOLDEN, SplitMix64};

/// `n` query points uniform in [−0.5, 0.5)², row-major, from a SplitMix64 stream of `seed`.
pub fn query_points(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64::new(seed ^ GOLDEN);
    (0..2 * n).map(|_| rng.unit() - 0.5).collect()
}

/// A seeded random 2-D tanh network of architecture `arch`.
///
/// # Errors
/// An invalid architecture (zero width or layers).
pub fn random_net(arch: Architecture, seed: u64) -> Result<Network> {
    Ok(Network::new(NetworkSpec {
        architecture: arch,
        seed,
        ..NetworkSpec::mlp(2, 1, 1, Activation::Tanh)
    })?)
}

/// The field an ablation runs on and its description in the tables: the velocity field of the
/// 2-D model saved at `model`, or else a seeded random MLP 3 × `width` (tanh).
///
/// # Errors
/// An unreadable model file or a model that is not 2-D.
pub fn field(model: Option<&Path>, width: usize, seed: u64) -> Result<(Network, String)> {
    match model {
        Some(p) => {
            let m = SavedModel::load(p)?;
            if m.ds.dim() != 2 {
                bail!(
                    "ablations use 2-D models; {} has dimension {}",
                    p.display(),
                    m.ds.dim()
                );
            }
            Ok((
                m.ds.flow().field().clone(),
                format!("field of {}", p.display()),
            ))
        }
        None => Ok((
            random_net(
                Architecture::Mlp {
                    hidden_layers: 3,
                    width,
                },
                seed,
            )?,
            format!("random MLP 3 × {width} tanh (seed {seed})"),
        )),
    }
}

/// The flow of `net` by RK4 with `steps` fixed steps (the architecture and Jacobian ablations).
///
/// # Errors
/// Zero steps.
pub fn rk4_flow(net: Network, steps: usize) -> Result<Flow> {
    Ok(Flow::new(
        net,
        Integration::Fixed {
            method: Method::Rk4,
            steps,
        },
    )?)
}

/// The round-trip error ‖φ⁻¹(φ(x)) − x‖ over a set of points and its cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reconstruction {
    /// Mean error.
    pub mean: f64,
    /// Largest error.
    pub max: f64,
    /// Wall-clock seconds per point of the forward and inverse flow.
    pub seconds_per_point: f64,
}

/// The round trip of `flow` on the row-major 2-D points `xs`.
///
/// # Errors
/// A failed forward or inverse flow.
pub fn reconstruction(flow: &Flow, xs: &[f64]) -> Result<Reconstruction> {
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
    Ok(Reconstruction {
        mean,
        max,
        seconds_per_point: secs,
    })
}

/// One row of the solver or architecture table (and of `results.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Solver or architecture.
    pub name: String,
    /// Its setting (tolerances, steps, width).
    pub setting: String,
    /// Mean round-trip error.
    pub mean_error: f64,
    /// Largest round-trip error.
    pub max_error: f64,
    /// Seconds per point of the round trip.
    pub seconds_per_point: f64,
    /// Seconds per point of f(x) in tangent mode (architectures only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seconds_per_f: Option<f64>,
}

/// The solver ablation: the round trip with every method of [`Method::ALL`] on `net`, the
/// adaptive ones at (`rtol`, `atol`), the fixed-step ones with `steps` steps.
///
/// # Errors
/// An invalid integration setting or a failed flow, naming the solver.
pub fn solvers(net: &Network, xs: &[f64], steps: usize, rtol: f64, atol: f64) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    for method in Method::ALL {
        let (integration, setting) = if method.is_adaptive() {
            (
                Integration::Adaptive { method, rtol, atol },
                format!("rtol {rtol:e}, atol {atol:e}"),
            )
        } else {
            (
                Integration::Fixed { method, steps },
                format!("{steps} steps"),
            )
        };
        let flow = Flow::new(net.clone(), integration)?;
        let r = reconstruction(&flow, xs).with_context(|| format!("solver {}", method.name()))?;
        rows.push(Row {
            name: method.name().into(),
            setting,
            mean_error: r.mean,
            max_error: r.max,
            seconds_per_point: r.seconds_per_point,
            seconds_per_f: None,
        });
    }
    Ok(rows)
}

/// The architecture ablation: random FC-3, ResNet-8 and ResNet-LN networks of `width` (seed
/// `seed`), RK4 with `steps` steps; the round trip and the time of f(x) in tangent mode.
///
/// # Errors
/// An invalid width or step count, or a failed flow.
pub fn architectures(xs: &[f64], width: usize, steps: usize, seed: u64) -> Result<Vec<Row>> {
    let archs = [
        Architecture::Mlp {
            hidden_layers: 3,
            width,
        },
        Architecture::ResNet { blocks: 8, width },
        Architecture::ResNetLn { blocks: 8, width },
    ];
    let setting = format!("width {width}, rk4 × {steps} steps, random init");
    archs
        .into_iter()
        .map(|arch| architecture_row(random_net(arch, seed)?, setting.clone(), xs, steps))
        .collect()
}

/// The architecture ablation on trained fields: one row per 2-D model file, its own network
/// by RK4 with `steps` steps.
///
/// # Errors
/// An unreadable model file, a model that is not 2-D, a failed flow.
pub fn trained_architectures(models: &[PathBuf], xs: &[f64], steps: usize) -> Result<Vec<Row>> {
    models
        .iter()
        .map(|path| {
            let (net, _) = field(Some(path), 0, 0)?;
            let setting = format!("trained ({}), rk4 × {steps} steps", path.display());
            architecture_row(net, setting, xs, steps)
        })
        .collect()
}

/// One row of the architecture ablation: `net`'s round trip and the time of f(x) in tangent
/// mode, named by its architecture.
fn architecture_row(net: Network, setting: String, xs: &[f64], steps: usize) -> Result<Row> {
    let name = architecture_name(net.spec().architecture);
    let flow = rk4_flow(net, steps)?;
    let r = reconstruction(&flow, xs)?;
    let ds = DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.0, 0.0])?;
    let t = Instant::now();
    ds.velocities(xs, JacobianMode::Tangent)?;
    let f_secs = t.elapsed().as_secs_f64() / (xs.len() / 2) as f64;
    Ok(Row {
        name,
        setting,
        mean_error: r.mean,
        max_error: r.max,
        seconds_per_point: r.seconds_per_point,
        seconds_per_f: Some(f_secs),
    })
}

/// The paper's name of an architecture: FC-3, ResNet-8, ResNet-LN-8, with the width.
fn architecture_name(arch: Architecture) -> String {
    match arch {
        Architecture::Mlp {
            hidden_layers,
            width,
        } => format!("FC-{hidden_layers} × {width}"),
        Architecture::ResNet { blocks, width } => format!("ResNet-{blocks} × {width}"),
        Architecture::ResNetLn { blocks, width } => format!("ResNet-LN-{blocks} × {width}"),
    }
}

/// The solver or architecture rows as `table.csv`.
pub fn rows_csv(rows: &[Row]) -> CsvTable {
    let mut csv = CsvTable::new(&[
        "name",
        "setting",
        "mean_error",
        "max_error",
        "seconds_per_point",
        "seconds_per_f",
    ]);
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
    }
    csv
}

/// The solver or architecture rows as `table.md`: a line naming the field and the `n` points,
/// then the table.
pub fn rows_markdown(field: &str, n: usize, rows: &[Row]) -> String {
    let mut md = format!(
        "{field}; {n} random points in [-0.5, 0.5]².\n\n| name | setting | mean ‖φ⁻¹(φ(x)) − x‖ | max | time / point (round trip) | f(x) time / point |\n|---|---|---|---|---|---|\n"
    );
    for r in rows {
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
    md
}

/// 1 − |⟨u, v⟩| for unit complex vectors (0 when they span the same line).
pub fn vec_discrepancy(u: &[Complex; 2], v: &[Complex; 2]) -> f64 {
    // ⟨u, v⟩ = Σ conj(u_i) v_i
    let (mut re, mut im) = (0.0, 0.0);
    for i in 0..2 {
        re += u[i].0 * v[i].0 + u[i].1 * v[i].1;
        im += u[i].0 * v[i].1 - u[i].1 * v[i].0;
    }
    (1.0 - re.hypot(im)).max(0.0)
}

/// The Jacobian ablation's summary (`results.json`).
#[derive(Debug, Clone, Serialize)]
pub struct JacobianResult {
    /// Description of the field.
    pub field: String,
    /// Number of points.
    pub points: usize,
    /// Mean over the points of the worse relative eigenvalue error.
    pub eigenvalue_rel_error_mean: f64,
    /// Largest relative eigenvalue error.
    pub eigenvalue_rel_error_max: f64,
    /// Mean over the points of the worse eigenvector discrepancy ([`vec_discrepancy`]).
    pub eigenvector_discrepancy_mean: f64,
    /// Largest eigenvector discrepancy.
    pub eigenvector_discrepancy_max: f64,
    /// Largest relative matrix error ‖ΔJ‖_F / ‖J‖_F.
    pub matrix_rel_error_max: f64,
    /// Seconds per point of the variational Jacobian J_1(y).
    pub seconds_variational_jacobian: f64,
    /// Seconds per point of the autograd Jacobian ∂ψ_1/∂x (with ψ_1 itself).
    pub seconds_autograd_jacobian: f64,
    /// `seconds_autograd_jacobian / seconds_variational_jacobian`.
    pub time_ratio_autograd_over_variational: f64,
    /// Seconds per point of f(x) in each [`JacobianMode`], by name.
    pub seconds_per_f: Vec<(String, f64)>,
}

/// The Jacobian ablation: its summary and the per-point discrepancies behind it.
#[derive(Debug, Clone)]
pub struct JacobianAblation {
    /// The summary.
    pub result: JacobianResult,
    /// Per point: the worse relative eigenvalue error.
    pub eigenvalue_errors: Vec<f64>,
    /// Per point: the worse eigenvector discrepancy.
    pub eigenvector_discrepancies: Vec<f64>,
    /// Per point: the relative matrix error ‖ΔJ‖_F / ‖J‖_F.
    pub matrix_errors: Vec<f64>,
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

/// The Jacobian ablation of `flow` (described as `field`) on the row-major 2-D points `xs`:
/// J_1(y) by the variational equation against (∂ψ_1/∂x)⁻¹ by reverse mode at y = ψ_1(x),
/// and the time of f(x) in every [`JacobianMode`].
///
/// # Errors
/// A failed flow or Jacobian.
pub fn jacobian(flow: &Flow, xs: &[f64], field: &str) -> Result<JacobianAblation> {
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
    let ds = DiffeoDs::new(flow.clone(), LatentDynamics::identity(2), vec![0.0, 0.0])?;
    let mut per_f = Vec::new();
    for mode in JacobianMode::ALL {
        let t = Instant::now();
        ds.velocities(xs, mode)?;
        per_f.push((
            mode.name().to_string(),
            t.elapsed().as_secs_f64() / n as f64,
        ));
    }
    let result = JacobianResult {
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
    Ok(JacobianAblation {
        result,
        eigenvalue_errors: ev,
        eigenvector_discrepancies: evec,
        matrix_errors: mat,
    })
}

impl JacobianAblation {
    /// `table.md`: the discrepancies (mean and max) and the times per point.
    pub fn markdown(&self) -> String {
        let r = &self.result;
        let mut md = format!(
            "{}; {} random points; J_1(y) by the variational equation vs (∂ψ_1/∂x)⁻¹ by reverse-mode autodiff.\n\n\
             | quantity | mean | max |\n|---|---|---|\n\
             | relative eigenvalue error | {:.2e} | {:.2e} |\n\
             | eigenvector discrepancy 1 − cos∠(u, v) | {:.2e} | {:.2e} |\n\
             | relative matrix error ‖ΔJ‖_F / ‖J‖_F | {:.2e} | {:.2e} |\n\n\
             | computation | time / point |\n|---|---|\n\
             | variational Jacobian J_1(y) | {:.1} µs |\n| autograd Jacobian ∂ψ_1/∂x (incl. ψ_1) | {:.1} µs |\n",
            r.field,
            r.points,
            r.eigenvalue_rel_error_mean,
            r.eigenvalue_rel_error_max,
            r.eigenvector_discrepancy_mean,
            r.eigenvector_discrepancy_max,
            mean(&self.matrix_errors),
            r.matrix_rel_error_max,
            r.seconds_variational_jacobian * 1e6,
            r.seconds_autograd_jacobian * 1e6
        );
        for (name, s) in &r.seconds_per_f {
            md.push_str(&format!("| f(x), {name} mode | {:.1} µs |\n", s * 1e6));
        }
        md
    }

    /// `table.csv`: one (quantity, value) row per time and discrepancy.
    pub fn csv(&self) -> CsvTable {
        let r = &self.result;
        let mut csv = CsvTable::new(&["quantity", "value"]);
        for (name, s) in &r.seconds_per_f {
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
            (
                "seconds_variational_jacobian",
                r.seconds_variational_jacobian,
            ),
            ("seconds_autograd_jacobian", r.seconds_autograd_jacobian),
        ] {
            csv.push(vec![name.into(), format!("{value:e}")]);
        }
        csv
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn query_points_are_seeded_and_in_the_box() {
        let a = query_points(50, 7);
        assert_eq!(a.len(), 100);
        assert!(a.iter().all(|x| (-0.5..0.5).contains(x)));
        assert_eq!(a, query_points(50, 7));
        assert_ne!(a, query_points(50, 8));
    }

    #[test]
    fn eigenvector_discrepancy_is_zero_on_one_line_and_one_when_orthogonal() {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let u = [(s, 0.0), (s, 0.0)];
        // The same line, scaled by the unit complex number i.
        let iu = [(0.0, s), (0.0, s)];
        assert!(vec_discrepancy(&u, &iu) < 1e-15);
        let w = [(s, 0.0), (-s, 0.0)];
        assert!((vec_discrepancy(&u, &w) - 1.0).abs() < 1e-15);
    }
}
