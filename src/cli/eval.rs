//! `odemorph eval`: metrics (and optionally rollouts and the figure) of a saved model, on
//! exactly the data it records, or on data named explicitly.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use diffeo_ds::SavedModel;
use learn::demos::{Demonstrations, FrameChoice};
use learn::pipeline;

use super::train::{prepare_out_dir, summary_line, write_outputs};

/// Arguments of `odemorph eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Model file written by `odemorph train`. Without --shape or --demos it is scored on the
    /// data it records (refused if they changed or it records none).
    #[arg(long)]
    model: PathBuf,
    /// Print the metrics as JSON (the `metrics.json` layout) on stdout.
    #[arg(long)]
    json: bool,
    /// Score on this LASA shape instead.
    #[arg(long, conflicts_with = "demos")]
    shape: Option<lasa_data::Shape>,
    /// Score on these demonstration files or folders instead (read in the model's frame).
    #[arg(long, num_args = 1..)]
    demos: Vec<PathBuf>,
    /// What the files' coordinates mean, for a model that records no frame.
    #[arg(long, value_enum, default_value_t = FrameChoice::Auto)]
    frame: FrameChoice,
    /// Also write metrics.json, rollouts.csv and (planar data) field.png/svg into this directory.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs `odemorph eval`.
pub fn run(args: &EvalArgs) -> Result<()> {
    let model = SavedModel::load(&args.model)?;
    let record = model.data.as_ref();
    let demos = match (args.shape, args.demos.is_empty()) {
        (Some(shape), _) => Demonstrations::lasa(shape)?,
        (None, false) => Demonstrations::files_like(&args.demos, record, args.frame)?,
        (None, true) => pipeline::recorded_data(&model, &args.model)?,
    };
    if model.ds.dim() != demos.set.dim {
        anyhow::bail!(
            "{}: the model has dimension {} but the data ({}) have dimension {}",
            args.model.display(),
            model.ds.dim(),
            demos.label(),
            demos.set.dim
        );
    }
    let own = record.is_some_and(|r| r.sha256 == demos.record.sha256);
    if !own {
        let trained_on = record.map_or_else(
            || "records no training data".to_string(),
            |r| format!("was trained on {}", learn::demos::describe(&r.source)),
        );
        eprintln!(
            "note: scoring on {}, which are not the model's training data (it {trained_on})",
            demos.label()
        );
    }
    let data = demos.in_model_units(model.normalization.as_ref())?;
    let eval = pipeline::evaluate(&model.ds, &demos, &data, own)?;
    if let Some(out) = &args.out {
        prepare_out_dir(out)?;
        write_outputs(out, &model.ds, &eval)?;
    }
    let m = &eval.metrics;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(m)?)?;
    } else {
        let whose = if own { "training data" } else { "other data" };
        outln!(
            "data {} ({whose}, {}-D, scale {:.6} {} per unit)",
            m.data,
            m.dim,
            m.scale,
            m.unit
        )?;
        let u = &m.unit;
        outln!("demo   MSE[{u}²]      SEA[{u}²]      DTW[{u}]   endpoint[{u}]")?;
        // The swept area is defined for planar data only.
        let sea = |v: f64| {
            if v.is_nan() {
                "-".to_string()
            } else {
                format!("{v:.6}")
            }
        };
        for (k, d) in m.task.per_demo.iter().enumerate() {
            outln!(
                "{k:4} {:13.6} {:>13} {:12.6} {:14.6}",
                d.mse,
                sea(d.sea),
                d.dtw,
                d.endpoint_error
            )?;
        }
        let d = &m.task.mean;
        outln!(
            "mean {:13.6} {:>13} {:12.6} {:14.6}",
            d.mse,
            sea(d.sea),
            d.dtw,
            d.endpoint_error
        )?;
        outln!("{}", summary_line(m))?;
    }
    Ok(())
}
