//! The model file: architecture, parameters, solver settings, latent gain, target and the data
//! normalisation in one versioned JSON document, written atomically.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use neural_field::Network;
use serde::{Deserialize, Serialize};

use crate::ds::{DiffeoDs, LatentDynamics};
use crate::flow::Flow;
use crate::{DsError, Integration};

/// The format tag written into every model file.
pub const MODEL_FORMAT: &str = "odemorph-diffeo-ds";
/// The current model file version.
pub const MODEL_VERSION: u32 = 1;

/// How normalised model coordinates map back to task units: x_task = scale · x_model + offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    /// Uniform scale (task units per model unit).
    pub scale: f64,
    /// Offset in task units (length d).
    pub offset: Vec<f64>,
    /// Name of the task unit (e.g. "mm").
    pub unit: String,
}

/// A saved model: the dynamical system plus how its coordinates relate to the task's.
#[derive(Debug, Clone)]
pub struct SavedModel {
    /// The learned system.
    pub ds: DiffeoDs,
    /// Coordinates' normalisation, if the data were normalised.
    pub normalization: Option<Normalization>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    format: String,
    version: u32,
    network: Network,
    integration: Integration,
    latent: LatentDynamics,
    target: Vec<f64>,
    /// The point a pinned flow fixes (absent for an unpinned one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pin: Option<Vec<f64>>,
    normalization: Option<Normalization>,
}

impl SavedModel {
    /// Writes the model to `path` atomically: a temporary file beside it, flushed and synced,
    /// then renamed over `path`, so an interrupted save never leaves a half-written model.
    ///
    /// # Errors
    /// [`DsError::Io`] if the file cannot be written.
    pub fn save(&self, path: &Path) -> Result<(), DsError> {
        let file = ModelFile {
            format: MODEL_FORMAT.to_string(),
            version: MODEL_VERSION,
            network: self.ds.flow().field().clone(),
            integration: self.ds.flow().integration(),
            latent: self.ds.latent().clone(),
            target: self.ds.target().to_vec(),
            pin: self.ds.flow().pin().map(<[f64]>::to_vec),
            normalization: self.normalization.clone(),
        };
        let json = serde_json::to_vec_pretty(&file).map_err(|e| DsError::ModelFile {
            path: path.to_path_buf(),
            reason: format!("cannot serialise: {e}"),
        })?;
        write_atomically(path, &json)
    }

    /// Reads and validates a model file.
    ///
    /// # Errors
    /// [`DsError::Io`] if unreadable; [`DsError::ModelFile`] for another format or version,
    /// corrupt or truncated JSON, or inconsistent contents (dimensions, non-finite values,
    /// a gain that is not positive definite).
    pub fn load(path: &Path) -> Result<Self, DsError> {
        let bytes = fs::read(path).map_err(|source| DsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let bad = |reason: String| DsError::ModelFile {
            path: path.to_path_buf(),
            reason,
        };
        let value: serde_json::Value = serde_json::from_slice(&bytes)
            .map_err(|e| bad(format!("not a model file (invalid JSON: {e})")))?;
        match value.get("format").and_then(|f| f.as_str()) {
            Some(MODEL_FORMAT) => {}
            other => {
                return Err(bad(format!(
                    "format is {other:?}, expected \"{MODEL_FORMAT}\" (is this an odemorph model?)"
                )));
            }
        }
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(v) if v == u64::from(MODEL_VERSION) => {}
            other => {
                return Err(bad(format!(
                    "model file version {other:?} is not supported; this build reads version {MODEL_VERSION}"
                )));
            }
        }
        let file: ModelFile =
            serde_json::from_value(value).map_err(|e| bad(format!("invalid contents: {e}")))?;
        let latent = LatentDynamics::new(file.latent.dim(), file.latent.gain().to_vec())
            .map_err(|e| bad(e.to_string()))?;
        let flow = match file.pin {
            Some(p) => Flow::pinned(file.network, file.integration, p),
            None => Flow::new(file.network, file.integration),
        }
        .map_err(|e| bad(e.to_string()))?;
        let ds = DiffeoDs::new(flow, latent, file.target).map_err(|e| bad(e.to_string()))?;
        if let Some(n) = &file.normalization
            && (!(n.scale.is_finite() && n.scale > 0.0)
                || n.offset.len() != ds.dim()
                || !n.offset.iter().all(|v| v.is_finite()))
        {
            return Err(bad(
                "normalization needs a positive scale and a finite offset of the model's dimension"
                    .into(),
            ));
        }
        Ok(Self {
            ds,
            normalization: file.normalization,
        })
    }
}

/// Writes `bytes` to `path` through a temporary sibling file and a rename.
///
/// # Errors
/// [`DsError::Io`] naming the file that failed.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), DsError> {
    let io = |p: &Path| {
        let p: PathBuf = p.to_path_buf();
        move |source| DsError::Io { path: p, source }
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(bytes).map_err(io(&tmp))?;
        f.sync_all().map_err(io(&tmp))?;
        fs::rename(&tmp, path).map_err(io(path))
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}
