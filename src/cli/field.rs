//! `odemorph field`: f(x) of a saved model at one point, as JSON.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use diffeo_ds::{JacobianMode, SavedModel};
use serde::Serialize;

/// Arguments of `odemorph field`.
#[derive(Debug, Args)]
pub struct FieldArgs {
    /// Model file.
    #[arg(long)]
    model: PathBuf,
    /// The query point in model (normalised) coordinates, comma-separated: x1,x2,...
    #[arg(
        long,
        allow_hyphen_values = true,
        value_delimiter = ',',
        required = true
    )]
    x: Vec<f64>,
    /// How the push-forward is computed: variational, tangent, backward-jacobian, autograd.
    #[arg(long, default_value = "tangent")]
    mode: JacobianMode,
}

#[derive(Serialize)]
struct FieldOut<'a> {
    x: &'a [f64],
    f: Vec<f64>,
    mode: &'a str,
    lyapunov: f64,
}

/// Runs `odemorph field`.
pub fn run(args: &FieldArgs) -> Result<()> {
    let mode = args.mode;
    let model = SavedModel::load(&args.model)?;
    let f = model
        .ds
        .velocity(&args.x, mode)
        .with_context(|| format!("evaluating f at {:?}", args.x))?;
    let (v, _) = model.ds.lyapunov(&args.x)?;
    let out = FieldOut {
        x: &args.x,
        f,
        mode: mode.name(),
        lyapunov: v,
    };
    outln!("{}", serde_json::to_string(&out)?)?;
    Ok(())
}
