//! Demonstrations and loading them from disk.

use std::path::{Path, PathBuf};

use crate::error::LasaError;
use crate::mat5;
use crate::shape::Shape;

/// Name of the environment variable that overrides the bundled data directory.
pub const LASA_DIR_ENV: &str = "LASA_DIR";

/// One demonstration: `T` samples of a planar motion that ends at the target.
///
/// In data read from the files, positions are in mm, velocities in mm/s, accelerations in
/// mm/s² and times in s (after [`ShapeData::normalize`], lengths are in normalised units).
/// `pos[k]`, `vel[k]`, `acc[k]` and `t[k]` belong to the same sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Demo {
    /// Positions `[x, y]`.
    pub pos: Vec<[f64; 2]>,
    /// Velocities `[ẋ, ẏ]`.
    pub vel: Vec<[f64; 2]>,
    /// Accelerations `[ẍ, ÿ]`.
    pub acc: Vec<[f64; 2]>,
    /// Sample times.
    pub t: Vec<f64>,
    /// The demonstration's time step as stored in its file. LASA demonstrations are
    /// uniformly sampled: `t[k + 1] − t[k] = dt` up to round-off, `t[0] = 0`.
    pub dt: f64,
}

impl Demo {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// `true` if the demonstration has no samples (never the case for loaded data).
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// The last position (the demonstration's end point), or `None` if empty.
    pub fn end(&self) -> Option<[f64; 2]> {
        self.pos.last().copied()
    }

    /// Positions flattened row-major: `[x0, y0, x1, y1, …]` (a `T × 2` matrix).
    pub fn pos_flat(&self) -> Vec<f64> {
        self.pos.as_flattened().to_vec()
    }

    /// Velocities flattened row-major: `[ẋ0, ẏ0, ẋ1, ẏ1, …]`.
    pub fn vel_flat(&self) -> Vec<f64> {
        self.vel.as_flattened().to_vec()
    }

    /// Positions as a `T × 2` array (feature `ndarray`).
    #[cfg(feature = "ndarray")]
    pub fn pos_array(&self) -> ndarray::Array2<f64> {
        ndarray::Array2::from(self.pos.clone())
    }

    /// Velocities as a `T × 2` array (feature `ndarray`).
    #[cfg(feature = "ndarray")]
    pub fn vel_array(&self) -> ndarray::Array2<f64> {
        ndarray::Array2::from(self.vel.clone())
    }
}

/// All demonstrations of one shape.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeData {
    /// Which shape this is.
    pub shape: Shape,
    /// The file's `dt`: the mean time step over the demonstrations.
    pub dt: f64,
    /// The demonstrations, in file order (7 for every LASA shape).
    pub demos: Vec<Demo>,
}

/// The data directory bundled with this crate (`lasa-data/data`, the 30 original files).
pub fn bundled_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data"))
}

/// The directory [`load`] reads: `$LASA_DIR` if set and non-empty, else [`bundled_dir`].
pub fn data_dir() -> PathBuf {
    dir_from_env(std::env::var_os(LASA_DIR_ENV))
}

/// The directory named by the value of `LASA_DIR` (if any and non-empty), else the bundled one.
fn dir_from_env(value: Option<std::ffi::OsString>) -> PathBuf {
    match value {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => bundled_dir(),
    }
}

/// Loads one shape from [`data_dir`] (the bundled copy unless `LASA_DIR` is set).
///
/// # Errors
/// [`LasaError::Io`] if the file is missing or unreadable, [`LasaError::NotMat5`] if it is not
/// a readable MAT v5 file, [`LasaError::Layout`] if it does not hold LASA data.
pub fn load(shape: Shape) -> Result<ShapeData, LasaError> {
    load_from(data_dir(), shape)
}

/// Loads one shape from `<dir>/<name>.mat`.
///
/// # Errors
/// As [`load`].
pub fn load_from(dir: impl AsRef<Path>, shape: Shape) -> Result<ShapeData, LasaError> {
    load_file(dir.as_ref().join(shape.file_name()), shape)
}

/// Loads a LASA `.mat` file from an explicit path, labelling the result as `shape`.
///
/// # Errors
/// As [`load`].
pub fn load_file(path: impl AsRef<Path>, shape: Shape) -> Result<ShapeData, LasaError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| LasaError::Io {
        path: path.to_owned(),
        source,
    })?;
    mat5::parse(&bytes, shape, path)
}

/// Parses the bytes of a LASA `.mat` file held in memory. `path` only labels errors.
///
/// # Errors
/// [`LasaError::NotMat5`] or [`LasaError::Layout`], as [`load`]; never panics on any input.
pub fn parse_mat(
    bytes: &[u8],
    shape: Shape,
    path: impl AsRef<Path>,
) -> Result<ShapeData, LasaError> {
    mat5::parse(bytes, shape, path.as_ref())
}

/// Loads all 30 shapes from [`data_dir`], in index order.
///
/// # Errors
/// The first error of [`load`].
pub fn load_all() -> Result<Vec<ShapeData>, LasaError> {
    Shape::ALL.iter().map(|&s| load(s)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lasa_dir_overrides_the_bundled_copy() {
        assert_eq!(dir_from_env(None), bundled_dir());
        assert_eq!(dir_from_env(Some("".into())), bundled_dir());
        assert_eq!(dir_from_env(Some("/x/y".into())), PathBuf::from("/x/y"));
        assert!(bundled_dir().join("Sshape.mat").is_file());
    }
}
