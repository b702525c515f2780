//! `odemorph fields-grid`: the learned fields of many shapes in one PNG (paper Fig. 5 for
//! every LASA shape), drawn from the models a `lasa-bench --save-models` sweep saved.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use lasa_bench::compare::Protocol;
use lasa_bench::fields;
use lasa_bench::plot;
use lasa_bench::sweep::{ShapeList, parse_shape_list};
use learn::names::NameParser;

/// Arguments of `odemorph fields-grid`.
#[derive(Debug, Args)]
pub struct FieldsGridArgs {
    /// Output directories of `lasa-bench --save-models` runs, comma-separated: the model of a
    /// shape is `DIR/models/<protocol>-ode-<shape>-seed<S>.json` (and its trial
    /// `DIR/trials/…`, which decides between several).
    #[arg(long, value_delimiter = ',', required = true)]
    models: Vec<PathBuf>,
    /// The protocol whose models are drawn: `reproduction` or `generalisation`.
    #[arg(long, default_value = "reproduction", value_parser = NameParser::<Protocol>::new())]
    protocol: Protocol,
    /// The trial seeds, comma-separated: one seed, or the attempts of a best-of-N read off
    /// single runs (`0,1000003,2000006`); of several models of a shape, the one whose trial
    /// has the smallest mean SEA is drawn.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    seed: Vec<u64>,
    /// `all` or a comma-separated list of shape names, in panel order.
    #[arg(long, default_value = "all", value_parser = |text: &str| parse_shape_list(text).map(ShapeList))]
    shapes: ShapeList,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
    /// The figure's title (default: what it shows and the seeds).
    #[arg(long)]
    title: Option<String>,
}

/// Runs `odemorph fields-grid`.
pub fn run(args: &FieldsGridArgs) -> Result<()> {
    let seeds = args
        .seed
        .iter()
        .map(u64::to_string)
        .collect::<Vec<_>>()
        .join(", ");
    let title = args
        .title
        .clone()
        .unwrap_or_else(|| match args.seed.as_slice() {
            [seed] => format!(
                "Learned fields, {} protocol, seed {seed}",
                args.protocol.name()
            ),
            _ => format!(
                "Learned fields, {} protocol: per shape, of the runs from seeds {seeds}, the one \
             of the smallest swept error area",
                args.protocol.name()
            ),
        });
    let grid = fields::grid(
        &args.models,
        args.protocol,
        &args.seed,
        &args.shapes.0,
        title,
    )?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        super::train::prepare_out_dir(dir)?;
    }
    plot::write_png(&args.out, grid.size(), &grid)?;
    let (w, h) = grid.size();
    outln!(
        "wrote {} ({} panels, {w} × {h} px, {} bytes)",
        args.out.display(),
        grid.panels.len(),
        std::fs::metadata(&args.out)?.len()
    )?;
    Ok(())
}
