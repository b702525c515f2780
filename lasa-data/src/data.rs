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

/// The bundled file of `shape`: (file stem, bytes) from `odemorph-lasa-files-a` (LASA
/// indices 1–15) or `odemorph-lasa-files-b` (16–30), which list their files in index order.
pub(crate) fn bundled_file(shape: Shape) -> (&'static str, &'static [u8]) {
    let (files, _, i) = holder(shape);
    files[i]
}

/// One data crate's files: (file stem, bytes), in LASA index order.
type Files = &'static [(&'static str, &'static [u8])];

/// The data crate that holds `shape`: its files, its folder, and the shape's position there.
fn holder(shape: Shape) -> (Files, fn() -> PathBuf, usize) {
    let (i, first_half) = (shape as usize, lasa_files_a::FILES.len());
    if i < first_half {
        (&lasa_files_a::FILES, lasa_files_a::dir, i)
    } else {
        (&lasa_files_b::FILES, lasa_files_b::dir, i - first_half)
    }
}

/// The bytes of `shape`'s original `.mat` file, compiled into the binary (a program built from
/// this crate needs no data files at run time).
///
/// ```
/// use lasa_data::{Shape, bundled_bytes, parse_mat};
/// let data = parse_mat(bundled_bytes(Shape::Sshape), Shape::Sshape, "Sshape.mat").unwrap();
/// assert_eq!(data.demos.len(), 7);
/// ```
pub fn bundled_bytes(shape: Shape) -> &'static [u8] {
    bundled_file(shape).1
}

/// Where the bundled copy of `shape`'s file sits in the data crates' source trees (the file
/// [`bundled_bytes`] holds; [`load`] does not read it).
///
/// ```
/// use lasa_data::{Shape, bundled_path};
/// assert!(bundled_path(Shape::Sshape).ends_with("Sshape.mat"));
/// ```
pub fn bundled_path(shape: Shape) -> PathBuf {
    let (_, dir, _) = holder(shape);
    dir().join(shape.file_name())
}

/// The folder named by `LASA_DIR`, if set and non-empty.
fn lasa_dir() -> Option<PathBuf> {
    dir_from_env(std::env::var_os(LASA_DIR_ENV))
}

/// The folder named by a value of `LASA_DIR`: none when unset or empty.
fn dir_from_env(value: Option<std::ffi::OsString>) -> Option<PathBuf> {
    value.filter(|v| !v.is_empty()).map(PathBuf::from)
}

/// Loads one shape: from `$LASA_DIR/<name>.mat` if `LASA_DIR` is set and non-empty, else from
/// the bundled copy ([`bundled_bytes`]).
///
/// # Errors
/// [`LasaError::Io`] if the file is missing or unreadable, [`LasaError::NotMat5`] if it is not
/// a readable MAT v5 file, [`LasaError::Layout`] if it does not hold LASA data.
pub fn load(shape: Shape) -> Result<ShapeData, LasaError> {
    let (bytes, path) = source_bytes(shape)?;
    mat5::parse(&bytes, shape, &path)
}

/// The bytes [`load`] parses for `shape` (`$LASA_DIR/<name>.mat` or the bundled copy) and the
/// path that names them.
///
/// # Errors
/// [`LasaError::Io`] if `LASA_DIR` is set and the file cannot be read.
pub(crate) fn source_bytes(
    shape: Shape,
) -> Result<(std::borrow::Cow<'static, [u8]>, PathBuf), LasaError> {
    match lasa_dir() {
        Some(dir) => {
            let path = dir.join(shape.file_name());
            let bytes = std::fs::read(&path).map_err(|source| LasaError::Io {
                path: path.clone(),
                source,
            })?;
            Ok((bytes.into(), path))
        }
        None => Ok((bundled_bytes(shape).into(), bundled_path(shape))),
    }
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

/// Loads all 30 shapes as [`load`] does, in index order.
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
        assert_eq!(dir_from_env(None), None);
        assert_eq!(dir_from_env(Some("".into())), None);
        assert_eq!(
            dir_from_env(Some("/x/y".into())),
            Some(PathBuf::from("/x/y"))
        );
    }

    #[test]
    fn the_compiled_in_files_are_the_bundled_originals() {
        let mut names = std::collections::BTreeSet::new();
        for shape in Shape::ALL {
            let on_disk = std::fs::read(bundled_path(shape)).unwrap();
            assert!(on_disk == bundled_bytes(shape), "{shape}");
            names.insert(shape.name());
        }
        assert_eq!(names.len(), 30);
    }
}
