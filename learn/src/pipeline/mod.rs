//! The pipeline: train the diffeomorphic DS on demonstrations ([`crate::demos`]: LASA or
//! recorded files), roll it out from every demonstration's start and score the reproductions;
//! and [`ShapeSet`], the LASA shapes as the comparison and the Python package read them.

mod attempts;
mod data;
mod score;

use std::ops::ControlFlow;
use std::path::Path;

use anyhow::{Result, bail};
use diffeo_ds::{DataRecord, Progress, SavedModel, TrainReport};
use lasa_data::Shape;

use crate::demos::Demonstrations;
use crate::settings::TrainSettings;

pub use attempts::{attempt_seed, threads_in_use, train_ds};
pub use data::{
    ShapeSet, TrainingSets, demos_data, load_project_data, set_data, training_sets,
    training_sets_of,
};
pub use score::{
    DemoMetrics, Evaluation, MetricTable, MetricsFile, evaluate, rollout_2d, rollout_flat,
    rollouts_csv, rollouts_csv_of,
};

/// A trained model and what training did.
pub struct Trained {
    /// The model with its normalisation.
    pub model: SavedModel,
    /// Training report.
    pub report: TrainReport,
}

/// Trains the DS on demonstrations (normalised first; the target x* is the origin of the
/// normalised data) and records them in the model. `observer` sees every iteration with the
/// attempt's index (Break stops; best kept).
///
/// # Errors
/// Invalid settings, data problems, divergence.
pub fn train_demos(
    demos: &Demonstrations,
    settings: &TrainSettings,
    observer: impl FnMut(usize, &Progress) -> ControlFlow<()> + Send,
) -> Result<Trained> {
    let (normalized, normalization) = demos.normalized()?;
    let sets = training_sets_of(set_data(&normalized.set)?, settings)?;
    let (ds, report) = train_ds(&sets, &vec![0.0; demos.set.dim], settings, observer)?;
    Ok(Trained {
        model: SavedModel {
            ds,
            normalization: Some(normalization),
            data: Some(demos.record.clone()),
        },
        report,
    })
}

/// The data a saved model records, read again and checked against the record: the same
/// sha256, and for LASA data the same normalisation.
///
/// # Errors
/// A model without a record (saved before models recorded their data); training files that
/// are missing or changed; a LASA file that changed.
pub fn recorded_data(model: &SavedModel, path: &Path) -> Result<Demonstrations> {
    let Some(record) = &model.data else {
        bail!(
            "{}: the model records no training data (it was saved before models recorded \
             them, or fitted from arrays), so there is nothing to score it against by default; \
             name the data explicitly with --shape NAME or --demos PATH",
            path.display()
        );
    };
    let demos = match &record.source {
        diffeo_ds::DataSource::Lasa { shape } => {
            let shape: Shape = shape
                .parse()
                .map_err(|e| anyhow::anyhow!("{}: data record: {e}", path.display()))?;
            Demonstrations::lasa(shape)?
        }
        diffeo_ds::DataSource::Files { names } => {
            let paths: Vec<std::path::PathBuf> = names.iter().map(Into::into).collect();
            if let Some(missing) = paths.iter().find(|p| !p.exists()) {
                bail!(
                    "{}: the model was trained on {}, but {} is not there (paths are as given \
                     to training, from the directory it ran in); run eval from there, or \
                     name the files with --demos PATH",
                    path.display(),
                    crate::demos::describe(&record.source),
                    missing.display()
                );
            }
            Demonstrations::files_like(&paths, Some(record), crate::demos::FrameChoice::Auto)?
        }
    };
    check_same_data(record, &demos, path)?;
    Ok(demos)
}

/// Refuses data whose sha256 is not the record's.
fn check_same_data(record: &DataRecord, demos: &Demonstrations, path: &Path) -> Result<()> {
    if demos.record.sha256 != record.sha256 {
        bail!(
            "{}: the training data ({}) have changed since the model was trained: sha256 {} \
             recorded, {} now; to score the model on the data as they are, pass them with \
             --demos PATH (or --shape NAME)",
            path.display(),
            crate::demos::describe(&record.source),
            record.sha256,
            demos.record.sha256
        );
    }
    Ok(())
}
