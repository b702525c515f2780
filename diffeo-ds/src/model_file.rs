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

/// A saved model: the dynamical system plus how its coordinates relate to the task's.
#[derive(Debug, Clone)]
pub struct SavedModel {
    /// The learned system.
    pub ds: DiffeoDs,
    /// Coordinates' normalisation, if the data were normalised.
    pub normalization: Option<Normalization>,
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
