//! `odemorph upgrade-model`: re-save a version-1 model file (no checksum) as version 2.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use diffeo_ds::SavedModel;

/// Arguments of `odemorph upgrade-model`.
#[derive(Debug, Args)]
pub struct UpgradeArgs {
    /// A version-1 model file (written before model files had a checksum).
    #[arg(long)]
    model: PathBuf,
    /// Where to write the version-2 file (default: over the input, atomically).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs `odemorph upgrade-model`: loads the file without a checksum to verify (every other
/// check applies) and saves it with one.
pub fn run(args: &UpgradeArgs) -> Result<()> {
    let model = SavedModel::load_unverified_v1(&args.model)?;
    let out = args.out.as_ref().unwrap_or(&args.model);
    model.save(out)?;
    outln!(
        "wrote {} (model file version {}, with checksum)",
        out.display(),
        diffeo_ds::MODEL_VERSION
    )?;
    Ok(())
}
