//! Rollouts of a trained model from the demonstrations' starts, their scores and the files
//! that record them.

use anyhow::{Context, Result, bail};
use diffeo_ds::{DiffeoDs, JacobianMode, RolloutConfig, TrainReport};
use lasa_data::NormalizedSet;
use serde::{Deserialize, Serialize};

use crate::csv_table::CsvTable;
use crate::demos::Demonstrations;

/// Rolls a 2-D model out from `start` with `steps` explicit Euler steps of `dt` (the evaluation
/// protocol); the result has `steps + 1` states.
///
/// # Errors
/// A failed or early-stopped rollout.
pub fn rollout_2d(ds: &DiffeoDs, start: [f64; 2], dt: f64, steps: usize) -> Result<Vec<[f64; 2]>> {
    let path = ds
        .rollout(
            &start,
            &RolloutConfig {
                mode: JacobianMode::Tangent,
                ..RolloutConfig::euler(dt, steps)
            },
        )
        .context("rolling out the model")?;
    let repro: Vec<[f64; 2]> = (0..path.len())
        .map(|i| [path.state(i)[0], path.state(i)[1]])
        .collect();
    if repro.len() != steps + 1 {
        bail!(
            "rollout stopped after {} of {} states",
            repro.len(),
            steps + 1
        );
    }
    Ok(repro)
}

/// Rolls a model of any dimension out from `start` as [`rollout_2d`] does; the states
/// row-major, `(steps + 1) × d`.
///
/// # Errors
/// A failed or early-stopped rollout.
pub fn rollout_flat(ds: &DiffeoDs, start: &[f64], dt: f64, steps: usize) -> Result<Vec<f64>> {
    let path = ds
        .rollout(
            start,
            &RolloutConfig {
                mode: JacobianMode::Tangent,
                ..RolloutConfig::euler(dt, steps)
            },
        )
        .context("rolling out the model")?;
    if path.len() != steps + 1 {
        bail!(
            "rollout stopped after {} of {} states",
            path.len(),
            steps + 1
        );
    }
    Ok((0..path.len())
        .flat_map(|i| path.state(i).to_vec())
        .collect())
}

/// A metric that may be absent: NaN in memory, `null` in JSON (serde_json writes a NaN as
/// `null`; this reads it back).
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Metrics of one reproduction against its demonstration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DemoMetrics {
    /// Mean squared error (eq. 14).
    pub mse: f64,
    /// Swept error area (eq. 15); planar data only (NaN, `null` in JSON, otherwise).
    #[serde(deserialize_with = "nan_if_null")]
    pub sea: f64,
    /// DTW distance divided by the warping-path length.
    pub dtw: f64,
    /// Distance between the last points.
    pub endpoint_error: f64,
}

impl DemoMetrics {
    /// Scores `repro` against `demo` (index-aligned, same length).
    ///
    /// # Errors
    /// Lengths differ or values are not finite.
    pub fn score(demo: &[[f64; 2]], repro: &[[f64; 2]]) -> Result<Self> {
        Ok(Self {
            mse: eval_metrics::mse(demo, repro)?,
            sea: eval_metrics::swept_error_area(demo, repro)?,
            dtw: eval_metrics::dtw(demo, repro)?.mean(),
            endpoint_error: eval_metrics::endpoint_error(demo, repro)?,
        })
    }

    /// Scores `repro` against `demo`, both `T × dim` row-major: the swept error area only for
    /// `dim = 2` (NaN otherwise), the other metrics in any dimension. For 2-D data the same
    /// numbers as [`DemoMetrics::score`].
    ///
    /// # Errors
    /// Lengths differ or values are not finite.
    pub fn score_flat(demo: &[f64], repro: &[f64], dim: usize) -> Result<Self> {
        let a = eval_metrics::TrajectoryRef::new(demo, dim)?;
        let b = eval_metrics::TrajectoryRef::new(repro, dim)?;
        Ok(Self {
            mse: eval_metrics::mse(a, b)?,
            sea: if dim == 2 {
                eval_metrics::swept_error_area(a, b)?
            } else {
                f64::NAN
            },
            dtw: eval_metrics::dtw(a, b)?.mean(),
            endpoint_error: eval_metrics::endpoint_error(a, b)?,
        })
    }

    /// The same metrics in task units: squared for MSE and SEA, linear for DTW and endpoint.
    pub fn scaled(&self, scale: f64) -> Self {
        Self {
            mse: self.mse * scale * scale,
            sea: self.sea * scale * scale,
            dtw: self.dtw * scale,
            endpoint_error: self.endpoint_error * scale,
        }
    }

    /// The mean over demonstrations.
    pub fn mean(all: &[DemoMetrics]) -> Self {
        let n = all.len().max(1) as f64;
        let sum = |f: fn(&DemoMetrics) -> f64| all.iter().map(f).sum::<f64>() / n;
        Self {
            mse: sum(|m| m.mse),
            sea: sum(|m| m.sea),
            dtw: sum(|m| m.dtw),
            endpoint_error: sum(|m| m.endpoint_error),
        }
    }
}

/// Per-demo and mean metrics in one unit system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricTable {
    /// One entry per demonstration.
    pub per_demo: Vec<DemoMetrics>,
    /// Their mean.
    pub mean: DemoMetrics,
}

/// What `metrics.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsFile {
    /// The data scored: the LASA shape's name, or the files.
    pub data: String,
    /// The LASA shape's name, for LASA data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape: Option<String>,
    /// Whether the data are the model's own training data (their sha256 is the recorded one).
    pub training_data: bool,
    /// The dimension d.
    pub dim: usize,
    /// Metrics in normalised model units.
    pub normalized: MetricTable,
    /// Metrics in the data's units (`unit`; squared for MSE and SEA).
    pub task: MetricTable,
    /// The data's unit (`mm` for LASA).
    pub unit: String,
    /// The normalisation scale (data units per model unit).
    pub scale: f64,
    /// Rollout integrator and step.
    pub rollout: String,
    /// What training did, when the file comes from `train`: the kept attempt's report, its
    /// `seconds` summed over every attempt (attempts that trained side by side overlap, so the
    /// run took less). Files written before the report was shared read too (see
    /// [`TrainReport`]).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub training: Option<TrainReport>,
}

/// Demonstrations, reproductions and their scores.
pub struct Evaluation {
    /// The dimension d.
    pub dim: usize,
    /// The coordinates' names.
    pub columns: Vec<String>,
    /// Demonstrations in model units, `T × d` row-major each.
    pub demos: Vec<Vec<f64>>,
    /// Reproductions from each demo's start, same length and time step.
    pub repros: Vec<Vec<f64>>,
    /// Scores.
    pub metrics: MetricsFile,
}

impl Evaluation {
    /// The demonstrations as planar points (2-D data).
    pub fn demos_2d(&self) -> Vec<Vec<[f64; 2]>> {
        planar(&self.demos)
    }

    /// The reproductions as planar points (2-D data).
    pub fn repros_2d(&self) -> Vec<Vec<[f64; 2]>> {
        planar(&self.repros)
    }
}

fn planar(paths: &[Vec<f64>]) -> Vec<Vec<[f64; 2]>> {
    paths
        .iter()
        .map(|p| p.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
        .collect()
}

/// Rolls the model out from every demonstration's start (Euler, the demo's dt, as many steps
/// as the demo has samples minus one) and scores each reproduction. `data` are in the model's
/// coordinates ([`Demonstrations::in_model_units`]), `training_data` says whether they are
/// the ones it records.
///
/// # Errors
/// Data of another dimension than the model; a failed rollout.
pub fn evaluate(
    ds: &DiffeoDs,
    demos: &Demonstrations,
    data: &NormalizedSet,
    training_data: bool,
) -> Result<Evaluation> {
    let set = &data.set;
    if ds.dim() != set.dim {
        bail!(
            "the model has dimension {} but the data ({}) have dimension {}",
            ds.dim(),
            demos.label(),
            set.dim
        );
    }
    let mut out_demos = Vec::new();
    let mut repros = Vec::new();
    let mut per_demo = Vec::new();
    let mut dt_used = 0.0;
    for demo in &set.demos {
        let steps = demo.len() - 1;
        dt_used = demo.dt;
        let repro = rollout_flat(ds, demo.start(), demo.dt, steps)?;
        per_demo.push(DemoMetrics::score_flat(&demo.pos, &repro, set.dim)?);
        out_demos.push(demo.pos.clone());
        repros.push(repro);
    }
    let scale = data.scale;
    let task: Vec<DemoMetrics> = per_demo.iter().map(|m| m.scaled(scale)).collect();
    let metrics = MetricsFile {
        data: demos.label(),
        shape: demos.shape().map(|s| s.name().to_string()),
        training_data,
        dim: set.dim,
        normalized: MetricTable {
            mean: DemoMetrics::mean(&per_demo),
            per_demo,
        },
        task: MetricTable {
            mean: DemoMetrics::mean(&task),
            per_demo: task,
        },
        unit: demos.unit().to_string(),
        scale,
        rollout: format!("euler, dt = {dt_used} s, from each demonstration's start"),
        training: None,
    };
    Ok(Evaluation {
        dim: set.dim,
        columns: set.columns.clone(),
        demos: out_demos,
        repros,
        metrics,
    })
}

/// `rollouts.csv`: `demo,step,demo_<c>…,repro_<c>…` for each coordinate c (LASA:
/// `demo,step,demo_x,demo_y,repro_x,repro_y`) in model units, full precision; `demo` is the
/// demonstration's index in the data.
pub fn rollouts_csv(eval: &Evaluation) -> CsvTable {
    let mut header: Vec<String> = vec!["demo".into(), "step".into()];
    header.extend(eval.columns.iter().map(|c| format!("demo_{c}")));
    header.extend(eval.columns.iter().map(|c| format!("repro_{c}")));
    let names: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut t = CsvTable::new(&names);
    let d = eval.dim;
    for (k, (demo, repro)) in eval.demos.iter().zip(&eval.repros).enumerate() {
        for (i, (p, q)) in demo.chunks_exact(d).zip(repro.chunks_exact(d)).enumerate() {
            let mut row = vec![k.to_string(), i.to_string()];
            row.extend(p.iter().chain(q).map(|v| format!("{v:?}")));
            t.push(row);
        }
    }
    t
}

/// [`rollouts_csv`] for planar demonstrations and reproductions, `ids[k]` naming pair k.
pub fn rollouts_csv_of(
    ids: &[usize],
    demos: &[Vec<[f64; 2]>],
    repros: &[Vec<[f64; 2]>],
) -> CsvTable {
    let mut t = CsvTable::new(&["demo", "step", "demo_x", "demo_y", "repro_x", "repro_y"]);
    for ((k, d), r) in ids.iter().zip(demos).zip(repros) {
        for (i, (p, q)) in d.iter().zip(r).enumerate() {
            t.push(vec![
                k.to_string(),
                i.to_string(),
                format!("{:?}", p[0]),
                format!("{:?}", p[1]),
                format!("{:?}", q[0]),
                format!("{:?}", q[1]),
            ]);
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use diffeo_ds::TerminationReason;

    #[test]
    fn a_metrics_file_written_before_the_report_was_shared_reads() {
        // `train`'s metrics.json as it was written with `TrainingSummary` (a 3-D run: no SEA).
        let m = r#"{"mse": 0.001, "sea": null, "dtw": 0.02, "endpoint_error": 0.003}"#;
        let json = format!(
            r#"{{"data": "a.csv, b.csv", "training_data": true, "dim": 3,
                "normalized": {{"per_demo": [{m}], "mean": {m}}},
                "task": {{"per_demo": [{m}], "mean": {m}}},
                "unit": "m", "scale": 0.5, "rollout": "euler, dt = 0.01 s",
                "training": {{"initial_loss": 0.5, "final_loss": 0.01, "iterations_run": 300,
                    "termination": "iterations", "seconds": 12.5,
                    "history": [[0, 0.4], [300, 0.02]], "kept_attempt": 1}}}}"#
        );
        let file: MetricsFile = serde_json::from_str(&json).unwrap();
        assert!(file.normalized.mean.sea.is_nan());
        let t = file.training.unwrap();
        assert_eq!(
            (t.final_loss, t.kept_attempt, t.iterations_run),
            (0.01, 1, 300)
        );
        assert_eq!(t.termination, TerminationReason::Iterations);
        assert_eq!(t.history, [(0, 0.4), (300, 0.02)]);
        // What it writes now reads back.
        let again = serde_json::to_string(&MetricsFile {
            training: Some(t.clone()),
            ..file
        })
        .unwrap();
        let back: MetricsFile = serde_json::from_str(&again).unwrap();
        assert_eq!(back.training.unwrap().history, t.history);
    }
}
