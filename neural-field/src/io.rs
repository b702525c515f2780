//! Saving and loading networks: a validated serde form and a versioned standalone file.

use crate::network::{Network, NetworkError, NetworkSpec};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The format version written by [`Network::save`].
pub const FORMAT_VERSION: u32 = 1;

/// The file's `format` tag.
pub const FORMAT_NAME: &str = "neural-field/network";

/// Errors of [`Network::save`] / [`Network::load`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SaveError {
    /// Reading or writing the file failed.
    #[error("I/O error on {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause (the [`source`](std::error::Error::source), not repeated in the message).
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid JSON of the expected shape (truncated or corrupt).
    #[error("corrupt network file: {0}")]
    Corrupt(String),
    /// The file is of another format.
    #[error("not a neural-field network file (format tag {0:?})")]
    WrongFormat(String),
    /// The file has a version this build does not read.
    #[error("unsupported format version {found} (this build reads {FORMAT_VERSION})")]
    UnsupportedVersion {
        /// The file's version.
        found: u32,
    },
    /// The parameters do not fit the stored architecture, or are not finite.
    #[error(transparent)]
    Invalid(#[from] NetworkError),
}

/// The serde form of a [`Network`]: spec, parameters and spectral-norm vectors. Deserialising a
/// `Network` goes through this and validates (parameter count against the architecture, finite
/// values), so a `Network` can sit inside another crate's serde model struct.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SavedNetwork {
    /// The architecture and initialisation spec.
    pub spec: NetworkSpec,
    /// The flat parameters.
    pub params: Vec<f64>,
    /// Power-iteration vectors (empty without spectral normalisation).
    #[serde(default)]
    pub spectral_vectors: Vec<(Vec<f64>, Vec<f64>)>,
}

impl From<&Network> for SavedNetwork {
    fn from(net: &Network) -> Self {
        Self {
            spec: *net.spec(),
            params: net.params().to_vec(),
            spectral_vectors: net.spectral_vectors().to_vec(),
        }
    }
}

impl TryFrom<SavedNetwork> for Network {
    type Error = NetworkError;
    fn try_from(s: SavedNetwork) -> Result<Self, NetworkError> {
        let vecs = if s.spec.spectral_norm.is_some() {
            Some(s.spectral_vectors)
        } else {
            None
        };
        Network::from_parts(s.spec, &s.params, vecs)
    }
}

impl Serialize for Network {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        SavedNetwork::from(self).serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Network {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let saved = SavedNetwork::deserialize(deserializer)?;
        Network::try_from(saved).map_err(serde::de::Error::custom)
    }
}

#[derive(Serialize, Deserialize)]
struct FileHeader {
    format: String,
    version: u32,
}

#[derive(Serialize)]
struct FileOut<'a> {
    format: &'a str,
    version: u32,
    network: SavedNetwork,
}

#[derive(Deserialize)]
struct FileIn {
    network: SavedNetwork,
}

impl Network {
    /// Writes the network as a versioned JSON file, atomically (a temporary file in the same
    /// directory, then a rename). f64 values round-trip exactly.
    ///
    /// # Errors
    /// [`SaveError::Io`] if writing or renaming fails.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), SaveError> {
        let path = path.as_ref();
        let out = FileOut {
            format: FORMAT_NAME,
            version: FORMAT_VERSION,
            network: SavedNetwork::from(self),
        };
        let text = serde_json::to_string(&out).map_err(|e| SaveError::Corrupt(e.to_string()))?;
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(format!(".tmp{}", std::process::id()));
        let tmp = PathBuf::from(tmp);
        let io = |source| SaveError::Io {
            path: path.to_path_buf(),
            source,
        };
        std::fs::write(&tmp, text).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            io(e)
        })
    }

    /// Reads a file written by [`Network::save`].
    ///
    /// # Errors
    /// [`SaveError::Io`], [`SaveError::Corrupt`] (truncated / not JSON / missing fields),
    /// [`SaveError::WrongFormat`], [`SaveError::UnsupportedVersion`], or
    /// [`SaveError::Invalid`] when the parameters do not fit the architecture.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, SaveError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SaveError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text)
    }

    /// Parses the text of a saved file (see [`Network::load`]).
    ///
    /// # Errors
    /// As [`Network::load`], without the I/O case.
    pub fn from_json(text: &str) -> Result<Self, SaveError> {
        let header: FileHeader =
            serde_json::from_str(text).map_err(|e| SaveError::Corrupt(e.to_string()))?;
        if header.format != FORMAT_NAME {
            return Err(SaveError::WrongFormat(header.format));
        }
        if header.version != FORMAT_VERSION {
            return Err(SaveError::UnsupportedVersion {
                found: header.version,
            });
        }
        let file: FileIn =
            serde_json::from_str(text).map_err(|e| SaveError::Corrupt(e.to_string()))?;
        Ok(Network::try_from(file.network)?)
    }
}
