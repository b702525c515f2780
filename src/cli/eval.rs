//! `odemorph eval`: metrics (and optionally rollouts and the figure) of a saved model.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use diffeo_ds::SavedModel;
use odemorph::pipeline;

use super::train::{prepare_out_dir, write_outputs};

/// Arguments of `odemorph eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Model file written by `odemorph train`.
    #[arg(long)]
    model: PathBuf,
    /// Print the metrics as JSON (the `metrics.json` layout) on stdout.
    #[arg(long)]
    json: bool,
    /// The shape the model was trained on (default: found from the model's normalisation).
    #[arg(long)]
    shape: Option<lasa_data::Shape>,
    /// Also write metrics.json, rollouts.csv and field.png/svg into this directory.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs `odemorph eval`.
pub fn run(args: &EvalArgs) -> Result<()> {
    let hint = args.shape;
    let model = SavedModel::load(&args.model)?;
    let set = pipeline::shape_of_model(&model, &args.model, hint)?;
    let eval = pipeline::evaluate(&model.ds, &set)?;
    if let Some(out) = &args.out {
        prepare_out_dir(out)?;
        write_outputs(out, &model.ds, &eval)?;
    }
    let m = &eval.metrics;
    if args.json {
        println!("{}", serde_json::to_string_pretty(m)?);
    } else {
        println!("shape {} (scale {:.3} mm per unit)", m.shape, m.scale);
        println!("demo      MSE[mm²]      SEA[mm²]      DTW[mm]   endpoint[mm]");
        for (k, d) in m.mm.per_demo.iter().enumerate() {
            println!(
                "{k:4} {:13.4} {:13.4} {:12.4} {:14.4}",
                d.mse, d.sea, d.dtw, d.endpoint_error
            );
        }
        let d = &m.mm.mean;
        println!(
            "mean {:13.4} {:13.4} {:12.4} {:14.4}",
            d.mse, d.sea, d.dtw, d.endpoint_error
        );
    }
    Ok(())
}
