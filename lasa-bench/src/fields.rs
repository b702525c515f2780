//! The learned fields of a sweep's saved models (`lasa-bench --save-models`), one
//! [`FieldPanel`] per shape, and their grid ([`FieldGrid`], paper Fig. 5 for every shape):
//! `odemorph fields-grid`.
//!
//! **Which model.** The model of `shape` is the ODE job `<protocol>-ode-<shape>-seed<s>` of a
//! sweep, `DIR/models/<job>.json`, for every directory and seed given ([`find_model`]). One
//! such file is the model. Several (the attempts of a best-of-N read off single runs, each
//! saved) are decided by the rule of `--select-by rollout-area` under the reproduction
//! protocol: the one whose trial, `DIR/trials/<job>.json`, has the smallest mean swept error
//! area. So the models of only the winning attempts, or of every attempt, give the same grid.
//!
//! **What is drawn.** The shape's data as the sweep trains on them (the project's
//! preprocessing, [`BenchShape::load`]): the protocol's scored demonstrations and the model's
//! rollouts from their starts (explicit Euler with each demonstration's dt and length, as the
//! trial scored them), over the field's streamlines and speed.

use std::path::{Path, PathBuf};

use diffeo_ds::{DataSource, DsError, SavedModel};
use lasa_data::Shape;
use learn::pipeline;

use crate::compare::{BenchShape, Job, MethodKind, Preprocessing, Protocol, Trial};
use crate::plot::{FieldGrid, FieldPanel};

/// Why a shape's model cannot be drawn.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FieldsError {
    /// None of the model files looked for exists.
    #[error("no model of {shape}: none of {} exists (train it with `lasa-bench --save-models`)", list(.tried))]
    MissingModel {
        /// The shape.
        shape: Shape,
        /// Every path looked at.
        tried: Vec<PathBuf>,
    },
    /// Several models of the shape and no trial to choose between them by.
    #[error("several models of {shape} ({}) and {} has no trial to choose by", list(.models), .missing.display())]
    Ambiguous {
        /// The shape.
        shape: Shape,
        /// Its model files.
        models: Vec<PathBuf>,
        /// The trial file that is missing or unreadable.
        missing: PathBuf,
    },
    /// The file is missing, unreadable, damaged or not a model.
    #[error("{}: cannot read the model: {source}", .path.display())]
    Unreadable {
        /// The model file.
        path: PathBuf,
        /// What the model file's reader said.
        #[source]
        source: DsError,
    },
    /// A model of another dimension than 2.
    #[error("{}: the model has dimension {dim}; a field panel is planar (d = 2)", .path.display())]
    NotPlanar {
        /// The model file.
        path: PathBuf,
        /// Its dimension.
        dim: usize,
    },
    /// A model that does not record its training data.
    #[error("{}: the model records no training data, so its shape cannot be checked (a sweep with the official preprocessing saves none)", .path.display())]
    NoRecord {
        /// The model file.
        path: PathBuf,
    },
    /// A model trained on another shape (or on recorded files).
    #[error("{}: the model was trained on {recorded}, not on {expected}", .path.display())]
    WrongShape {
        /// The model file.
        path: PathBuf,
        /// The shape its panel is for.
        expected: Shape,
        /// What its data record names.
        recorded: String,
    },
    /// A model of the right shape whose data or coordinates are not the sweep's.
    #[error("{}: the model's {what} differs from the project's preprocessing of {shape}", .path.display())]
    OtherData {
        /// The model file.
        path: PathBuf,
        /// The shape.
        shape: Shape,
        /// What differs: `data (sha256)` or `normalisation`.
        what: &'static str,
    },
}

/// Paths, comma-separated, for messages.
fn list(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The model file of `shape`'s ODE job under `protocol` among `dirs` × `seeds` (see the
/// module's notes: one file, or the one whose trial has the smallest mean SEA).
///
/// # Errors
/// [`FieldsError::MissingModel`] if there is none; [`FieldsError::Ambiguous`] if there are
/// several and one has no readable trial.
pub fn find_model(
    dirs: &[PathBuf],
    protocol: Protocol,
    seeds: &[u64],
    shape: Shape,
) -> Result<PathBuf, FieldsError> {
    let mut tried = Vec::new();
    let mut found = Vec::new();
    for dir in dirs {
        for &seed in seeds {
            let job = Job {
                protocol,
                method: MethodKind::Ode,
                shape,
                seed,
            };
            let path = dir.join("models").join(format!("{}.json", job.name()));
            if path.is_file() {
                found.push((
                    dir.join("trials").join(format!("{}.json", job.name())),
                    path,
                ));
            } else {
                tried.push(path);
            }
        }
    }
    match found.len() {
        0 => Err(FieldsError::MissingModel { shape, tried }),
        1 => Ok(found.remove(0).1),
        _ => {
            let models: Vec<PathBuf> = found.iter().map(|(_, m)| m.clone()).collect();
            let mut best: Option<(f64, PathBuf)> = None;
            for (trial, model) in found {
                let sea = read_trial(&trial).map(|t| t.run.mean.sea).ok_or_else(|| {
                    FieldsError::Ambiguous {
                        shape,
                        models: models.clone(),
                        missing: trial.clone(),
                    }
                })?;
                // The first of equal areas is kept, as the attempts' selection keeps it.
                if best.as_ref().is_none_or(|(b, _)| sea < *b) {
                    best = Some((sea, model));
                }
            }
            Ok(best.map(|(_, m)| m).unwrap_or_default())
        }
    }
}

/// The trial saved at `path`, whatever its key.
fn read_trial(path: &Path) -> Option<Trial> {
    serde_json::from_slice(&std::fs::read(path).ok()?).ok()
}

/// Loads the model at `path` and checks that it is a planar model of `bench`'s shape,
/// trained on `bench`'s data in their coordinates (the data record's source and sha256, and
/// the normalisation).
///
/// # Errors
/// [`FieldsError::Unreadable`], [`FieldsError::NotPlanar`], [`FieldsError::NoRecord`],
/// [`FieldsError::WrongShape`], [`FieldsError::OtherData`].
pub fn load_model(path: &Path, bench: &BenchShape) -> Result<SavedModel, FieldsError> {
    let model = SavedModel::load(path).map_err(|source| FieldsError::Unreadable {
        path: path.to_path_buf(),
        source,
    })?;
    let at = || path.to_path_buf();
    if model.ds.dim() != 2 {
        return Err(FieldsError::NotPlanar {
            path: at(),
            dim: model.ds.dim(),
        });
    }
    let Some(record) = &model.data else {
        return Err(FieldsError::NoRecord { path: at() });
    };
    let shape = bench.shape;
    match &record.source {
        DataSource::Lasa { shape: name } if name == shape.name() => {}
        DataSource::Lasa { shape: name } => {
            return Err(FieldsError::WrongShape {
                path: at(),
                expected: shape,
                recorded: format!("the LASA shape {name}"),
            });
        }
        DataSource::Files { .. } => {
            return Err(FieldsError::WrongShape {
                path: at(),
                expected: shape,
                recorded: format!("files ({})", learn::demos::describe(&record.source)),
            });
        }
    }
    let other = |what| FieldsError::OtherData {
        path: at(),
        shape,
        what,
    };
    let Some((normalization, expected)) = &bench.model_frame else {
        return Err(other("normalisation"));
    };
    if record.sha256 != expected.sha256 {
        return Err(other("data (sha256)"));
    }
    if model.normalization.as_ref() != Some(normalization) {
        return Err(other("normalisation"));
    }
    Ok(model)
}

/// The panel of `model` on `bench` under `protocol`: the scored demonstrations and the
/// model's rollouts from their starts over its field.
///
/// # Errors
/// Too few demonstrations for the protocol; a failed rollout or field evaluation.
pub fn panel(
    model: &SavedModel,
    bench: &BenchShape,
    protocol: Protocol,
) -> anyhow::Result<FieldPanel> {
    let (_, eval) = protocol.split(&bench.data)?;
    let repros = eval
        .demos
        .iter()
        .map(|d| pipeline::rollout_2d(&model.ds, d.pos[0], d.dt, d.pos.len() - 1))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let demos = eval.demos.iter().map(|d| d.pos.clone()).collect();
    FieldPanel::of_model(&model.ds, demos, repros)
}

/// The grid of the fields of `shapes` (in that order, titled by name) from the models in
/// `dirs` × `seeds` ([`find_model`], [`load_model`], [`panel`]), under `title`.
///
/// # Errors
/// The first shape whose model is missing, ambiguous or wrong ([`FieldsError`], in the
/// chain), or whose panel fails.
pub fn grid(
    dirs: &[PathBuf],
    protocol: Protocol,
    seeds: &[u64],
    shapes: &[Shape],
    title: String,
) -> anyhow::Result<FieldGrid> {
    let mut panels = Vec::with_capacity(shapes.len());
    for &shape in shapes {
        let bench = BenchShape::load(shape, Preprocessing::Project)?;
        let path = find_model(dirs, protocol, seeds, shape)?;
        let model = load_model(&path, &bench)?;
        let panel = panel(&model, &bench, protocol)
            .map_err(|e| e.context(format!("drawing {}", path.display())))?;
        panels.push((shape.name().to_owned(), panel));
    }
    Ok(FieldGrid { title, panels })
}
