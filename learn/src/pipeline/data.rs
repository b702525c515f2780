//! The data a model trains on: LASA shapes as the comparison reads them, and the training,
//! monitor and trajectory sets of a run.

use anyhow::{Context, Result};
use diffeo_ds::{Normalization, TrainingData};
use lasa_data::{DemoSet, Normalized, Shape, ShapeData};

use crate::settings::{MonitorKind, Sampling, TrainSettings};

/// A shape's data in model (normalised) coordinates with its map back to millimetres.
pub struct ShapeSet {
    /// The shape.
    pub shape: Shape,
    /// Normalised data (full resolution) with scale and origin.
    pub normalized: Normalized,
}

impl ShapeSet {
    /// Loads and normalises a bundled shape.
    ///
    /// # Errors
    /// A missing or damaged data file.
    pub fn load(shape: Shape) -> Result<Self> {
        let normalized = load_project_data(shape)?;
        Ok(Self { shape, normalized })
    }

    /// The normalisation record stored in the model file: x_mm = scale · x + origin.
    pub fn normalization(&self) -> Normalization {
        Normalization {
            scale: self.normalized.scale,
            offset: self.normalized.origin.to_vec(),
            unit: "mm".into(),
        }
    }

    /// The training data of `settings` from all demonstrations (see [`training_sets`]).
    ///
    /// # Errors
    /// Too many points for the demonstrations.
    pub fn training_sets(&self, settings: &TrainSettings) -> Result<TrainingSets> {
        training_sets(&self.normalized.data, settings)
    }
}

/// The project's preprocessing of a bundled shape, which every method gets: the recordings
/// that start mid-motion lose their first samples ([`lasa_data::StartTransient`], the default
/// rule), then the shape is normalised to [−0.5, 0.5]² ([`ShapeData::normalize`]).
///
/// # Errors
/// A missing or damaged data file.
pub fn load_project_data(shape: Shape) -> Result<Normalized> {
    let raw = lasa_data::load(shape).with_context(|| format!("loading shape {shape}"))?;
    let (trimmed, _) = raw
        .trim_start_transients(&Default::default())
        .with_context(|| format!("trimming the start transients of shape {shape}"))?;
    trimmed
        .normalize()
        .with_context(|| format!("normalising shape {shape}"))
}

/// What training sees: the pairs it samples from, and the full-resolution demonstrations
/// that the rollout monitor scores when they differ from the pairs.
pub struct TrainingSets {
    /// The pairs the minibatches are drawn from, grouped by demonstration.
    pub data: TrainingData,
    /// The full-resolution demonstrations for the rollout monitor (`fixed` sampling only).
    pub monitor: Option<TrainingData>,
}

/// Every demonstration of `data` at full resolution, with its dt.
///
/// # Errors
/// Empty or non-finite demonstrations.
pub fn demos_data(data: &ShapeData) -> Result<TrainingData> {
    set_data(&DemoSet::from_shape_data(data, String::new()))
}

/// Every demonstration of a demonstration set at full resolution, with its dt.
///
/// # Errors
/// Empty or non-finite demonstrations.
pub fn set_data(set: &DemoSet) -> Result<TrainingData> {
    let refs: Vec<(&[f64], &[f64], f64)> = set
        .demos
        .iter()
        .map(|d| (d.pos.as_slice(), d.vel.as_slice(), d.dt))
        .collect();
    Ok(TrainingData::from_demos(set.dim, &refs)?)
}

/// The training data of `settings` from the demonstrations `train`: all samples for
/// `stratified` sampling (each step draws from them), or `points_per_demo` evenly spaced ones
/// for `fixed`, with the full-resolution demonstrations for the rollout monitor.
///
/// # Errors
/// Too many points for the demonstrations; bad data.
pub fn training_sets(train: &ShapeData, settings: &TrainSettings) -> Result<TrainingSets> {
    training_sets_of(demos_data(train)?, settings)
}

/// [`training_sets`] for demonstrations of any dimension: `full` itself for `stratified`
/// sampling, else `points_per_demo` evenly spaced pairs per demonstration with `full` for the
/// rollout monitor.
///
/// # Errors
/// Too many points for the demonstrations.
pub fn training_sets_of(full: TrainingData, settings: &TrainSettings) -> Result<TrainingSets> {
    if settings.data.sampling == Sampling::Stratified {
        return Ok(TrainingSets {
            data: full,
            monitor: None,
        });
    }
    let sub = full.subsample_to(settings.data.points_per_demo)?;
    Ok(TrainingSets {
        data: sub,
        monitor: matches!(
            settings.monitor.criterion,
            MonitorKind::Rollout | MonitorKind::RolloutArea | MonitorKind::Solution
        )
        .then_some(full),
    })
}
