//! The model file: architecture, parameters, solver settings, latent gain, target and the data
//! normalisation in one versioned JSON document, written atomically, with a checksum.
//!
//! **Checksum.** Version 2 stores `"checksum": "fnv1a64:<16 hex digits>"`, the 64-bit FNV-1a
//! hash of the model's canonical form: the file's content without the checksum, serialised as
//! compact JSON (every `f64` in its shortest round-trip form, so equal numbers give equal bytes).
//! [`SavedModel::load`] parses the file, recomputes the hash and refuses a mismatch with
//! [`DsError::ChecksumMismatch`]: a changed digit anywhere in the parameters, the target, the
//! gain, the solver settings or the normalisation is an error, not a different model. Edits that
//! do not change any value (white space, `1e-3` written `1E-3`) load the identical model.
//! FNV-1a changes its state bijectively with every byte, so two canonical forms of equal length
//! that differ in one byte always hash differently; other changes collide with probability
//! about 2⁻⁶⁴. It protects against damage, not against a deliberate forgery.
//!
//! **Data record.** A model records what it was trained on ([`DataRecord`]: the source, a
//! sha256 of the raw data, the dimension and the [`Frame`]) under the key `data`, covered by the
//! checksum like every other field. Version-2 files saved before the record existed have no
//! `data` key and load with `data: None` (their checksums are unchanged: an absent key is not
//! part of the canonical form); scoring such a model needs its data named explicitly.
//!
//! **Version 1** files (written before the checksum existed) are refused by [`SavedModel::load`]
//! with a message saying so: their numbers cannot be verified, and loading them silently is
//! exactly what the checksum is for. The explicit path is [`SavedModel::load_unverified_v1`]
//! (CLI: `odemorph upgrade-model --model FILE`), which reads one and lets it be saved again as
//! version 2.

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
/// The current model file version (2: with a checksum).
pub const MODEL_VERSION: u32 = 2;

/// The prefix of the checksum field's value.
const CHECKSUM_PREFIX: &str = "fnv1a64:";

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

/// A saved model: the dynamical system plus how its coordinates relate to the task's, and what
/// it was trained on.
#[derive(Debug, Clone)]
pub struct SavedModel {
    /// The learned system.
    pub ds: DiffeoDs,
    /// Coordinates' normalisation, if the data were normalised.
    pub normalization: Option<Normalization>,
    /// The training data's record (absent in files saved before models recorded their data,
    /// and for models trained on data without a source).
    pub data: Option<DataRecord>,
}

/// What a model was trained on, stored in the model file (key `data`, under the checksum).
///
/// ```json
/// "data": {"source": {"kind": "files", "names": ["demos/a.csv", "demos/b.csv"]},
///          "sha256": "…64 hex digits…", "dim": 6,
///          "frame": {"kind": "pose", "target_orientation": [1.0, 0.0, 0.0, 0.0]}}
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataRecord {
    /// Where the data came from.
    pub source: DataSource,
    /// sha256 of the raw data, 64 lower-case hex digits: each file in training order fed as its
    /// byte length (a little-endian u64) followed by its bytes (`lasa_data::sha256_of_files`).
    pub sha256: String,
    /// The model's state dimension (6 for a pose: position and rotation vector).
    pub dim: usize,
    /// What the model's coordinates mean.
    pub frame: Frame,
}

/// Where a model's training data came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum DataSource {
    /// A LASA shape, by its dataset name (`"Worm"`).
    Lasa {
        /// The shape's name.
        shape: String,
    },
    /// Recorded files, as given to training (folders expanded), in training order.
    Files {
        /// The files' paths.
        names: Vec<String>,
    },
}

/// What a model's coordinates (in task units, before normalisation) mean.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Frame {
    /// Task coordinates of any dimension in the data's own units (LASA: mm on the tablet).
    Task,
    /// A Cartesian position x, y, z in metres in the robot's base frame (d = 3).
    Cartesian,
    /// The joint angles q1 … q7 of a 7-joint arm in radians (d = 7).
    Joint,
    /// A hand pose as s = (p, r) (d = 6): position p in metres in the base frame and
    /// r = Log(q*⁻¹ ⊗ q) in radians, the rotation vector of the orientation q relative to the
    /// target orientation q*.
    Pose {
        /// q* as a unit quaternion (w, x, y, z).
        target_orientation: [f64; 4],
    },
}

impl Frame {
    /// The model dimension the frame needs, if it fixes one (3, 7, 6).
    pub fn required_dim(&self) -> Option<usize> {
        match self {
            Frame::Task => None,
            Frame::Cartesian => Some(3),
            Frame::Joint => Some(7),
            Frame::Pose { .. } => Some(6),
        }
    }

    /// The frame's name as the model file writes it.
    pub fn name(&self) -> &'static str {
        match self {
            Frame::Task => "task",
            Frame::Cartesian => "cartesian",
            Frame::Joint => "joint",
            Frame::Pose { .. } => "pose",
        }
    }
}

impl DataRecord {
    /// Checks the record against a model of dimension `dim`: the same dimension, one the frame
    /// allows, a 64-digit lower-case hex sha256, a finite unit target orientation.
    ///
    /// # Errors
    /// A message saying what does not fit.
    pub fn validate(&self, dim: usize) -> Result<(), String> {
        if self.dim != dim {
            return Err(format!(
                "the data record says dimension {} but the model has dimension {dim}",
                self.dim
            ));
        }
        if let Some(need) = self.frame.required_dim()
            && need != dim
        {
            return Err(format!(
                "a {} frame has dimension {need}, the model {dim}",
                self.frame.name()
            ));
        }
        if self.sha256.len() != 64
            || !self
                .sha256
                .bytes()
                .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
        {
            return Err("the data record's sha256 is not 64 lower-case hex digits".into());
        }
        if let Frame::Pose {
            target_orientation: q,
        } = &self.frame
        {
            let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
            if !(norm.is_finite() && (norm - 1.0).abs() <= 1e-9) {
                return Err(format!(
                    "the pose frame's target orientation {q:?} is not a unit quaternion"
                ));
            }
        }
        if let DataSource::Files { names } = &self.source
            && names.is_empty()
        {
            return Err("the data record names no file".into());
        }
        Ok(())
    }
}

/// What [`SavedModel::read`] checks besides the contents.
#[derive(Clone, Copy)]
enum Verify {
    /// Version 2: the checksum must be present and match.
    Checksum,
    /// Version 1: no checksum to check (the explicit legacy path).
    LegacyV1,
}

#[derive(Clone, Serialize, Deserialize)]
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
    /// σ of a learned speed s = exp(σ) (absent without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    speed: Option<Network>,
    normalization: Option<Normalization>,
    /// What the model was trained on (absent in files saved before models recorded it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    data: Option<DataRecord>,
    /// `fnv1a64:` and the hash of the canonical form (absent in version 1 and while hashing).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    checksum: Option<String>,
}

/// 64-bit FNV-1a (Fowler, Noll, Vo) of `bytes`.
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

impl ModelFile {
    /// The checksum field's value for this content (the checksum field itself left out).
    fn checksum(&self) -> Result<String, serde_json::Error> {
        let canonical = serde_json::to_vec(&ModelFile {
            checksum: None,
            ..self.clone()
        })?;
        Ok(format!("{CHECKSUM_PREFIX}{:016x}", fnv1a64(&canonical)))
    }
}

impl SavedModel {
    /// Writes the model to `path` atomically: a temporary file beside it, flushed and synced,
    /// then renamed over `path`, so an interrupted save never leaves a half-written model.
    ///
    /// # Errors
    /// [`DsError::Io`] if the file cannot be written.
    pub fn save(&self, path: &Path) -> Result<(), DsError> {
        let cannot = |e: serde_json::Error| DsError::ModelFile {
            path: path.to_path_buf(),
            reason: format!("cannot serialise: {e}"),
        };
        let mut file = ModelFile {
            format: MODEL_FORMAT.to_string(),
            version: MODEL_VERSION,
            network: self.ds.flow().field().clone(),
            integration: self.ds.flow().integration(),
            latent: self.ds.latent().clone(),
            target: self.ds.target().to_vec(),
            pin: self.ds.flow().pin().map(<[f64]>::to_vec),
            speed: self.ds.speed_network().cloned(),
            normalization: self.normalization.clone(),
            data: self.data.clone(),
            checksum: None,
        };
        file.checksum = Some(file.checksum().map_err(cannot)?);
        let json = serde_json::to_vec_pretty(&file).map_err(cannot)?;
        write_atomically(path, &json)
    }

    /// Reads a model file, verifies its checksum and validates it.
    ///
    /// # Errors
    /// [`DsError::Io`] if unreadable; [`DsError::ChecksumMismatch`] if the numbers are not the
    /// ones that were saved; [`DsError::ModelFile`] for another format or version (including
    /// version 1, which has no checksum: see [`SavedModel::load_unverified_v1`]), corrupt or
    /// truncated JSON, a missing checksum, or inconsistent contents (dimensions, non-finite
    /// values, a gain that is not positive definite).
    pub fn load(path: &Path) -> Result<Self, DsError> {
        Self::read(path, Verify::Checksum)
    }

    /// Reads a version-1 model file, which has no checksum, so its numbers cannot be verified
    /// (every other check of [`SavedModel::load`] applies). The explicit way to bring an old
    /// model forward: load it with this, check it, and [`SavedModel::save`] it as version 2.
    ///
    /// # Errors
    /// As [`SavedModel::load`]; a file of another version is refused.
    pub fn load_unverified_v1(path: &Path) -> Result<Self, DsError> {
        Self::read(path, Verify::LegacyV1)
    }

    fn read(path: &Path, verify: Verify) -> Result<Self, DsError> {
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
        let version = value.get("version").and_then(|v| v.as_u64());
        match (version, verify) {
            (Some(2), Verify::Checksum) | (Some(1), Verify::LegacyV1) => {}
            (Some(1), Verify::Checksum) => {
                return Err(bad(
                    "model file version 1 has no checksum, so its parameters cannot be verified; \
                     re-save it as version 2 with `odemorph upgrade-model --model FILE` \
                     (SavedModel::load_unverified_v1), or train it again"
                        .into(),
                ));
            }
            (other, Verify::LegacyV1) => {
                return Err(bad(format!(
                    "load_unverified_v1 reads version 1 only; this file is version {other:?}"
                )));
            }
            (other, Verify::Checksum) => {
                return Err(bad(format!(
                    "model file version {other:?} is not supported; this build reads version {MODEL_VERSION}"
                )));
            }
        }
        let file: ModelFile =
            serde_json::from_value(value).map_err(|e| bad(format!("invalid contents: {e}")))?;
        match (verify, &file.checksum) {
            (Verify::LegacyV1, None) => {}
            (Verify::LegacyV1, Some(_)) => {
                return Err(bad("a version-1 file has no checksum field".into()));
            }
            (Verify::Checksum, None) => {
                return Err(bad("the checksum field is missing".into()));
            }
            (Verify::Checksum, Some(stored)) => {
                let computed = file
                    .checksum()
                    .map_err(|e| bad(format!("cannot serialise: {e}")))?;
                if *stored != computed {
                    return Err(DsError::ChecksumMismatch {
                        path: path.to_path_buf(),
                        stored: stored.clone(),
                        computed,
                    });
                }
            }
        }
        let latent = LatentDynamics::new(file.latent.dim(), file.latent.gain().to_vec())
            .map_err(|e| bad(e.to_string()))?;
        let flow = match file.pin {
            Some(p) => Flow::pinned(file.network, file.integration, p),
            None => Flow::new(file.network, file.integration),
        }
        .map_err(|e| bad(e.to_string()))?;
        let mut ds = DiffeoDs::new(flow, latent, file.target).map_err(|e| bad(e.to_string()))?;
        if let Some(sigma) = file.speed {
            ds = ds.with_speed(sigma).map_err(|e| bad(e.to_string()))?;
        }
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
        if let Some(record) = &file.data {
            record
                .validate(ds.dim())
                .map_err(|e| bad(format!("data record: {e}")))?;
        }
        Ok(Self {
            ds,
            normalization: file.normalization,
            data: file.data,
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
