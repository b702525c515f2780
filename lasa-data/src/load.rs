//! Loading LASA shapes: from the bundled copies (feature `bundled`), from `LASA_DIR`, or from
//! a given folder, file or bytes.

use std::path::Path;
#[cfg(feature = "bundled")]
use std::path::PathBuf;

use crate::data::ShapeData;
use crate::error::LasaError;
use crate::mat5;
use crate::shape::Shape;

/// Name of the environment variable that overrides the bundled data directory in `load`
/// (feature `bundled`).
pub const LASA_DIR_ENV: &str = "LASA_DIR";

/// One data crate's files: (file stem, bytes), in LASA index order.
#[cfg(feature = "bundled")]
type Files = &'static [(&'static str, &'static [u8])];

/// The data crate that holds `shape`: its files, its folder, and the shape's position there.
#[cfg(feature = "bundled")]
fn holder(shape: Shape) -> (Files, fn() -> PathBuf, usize) {
    let (i, first_half) = (shape as usize, lasa_files_a::FILES.len());
    if i < first_half {
        (&lasa_files_a::FILES, lasa_files_a::dir, i)
    } else {
        (&lasa_files_b::FILES, lasa_files_b::dir, i - first_half)
    }
}

/// The bytes of `shape`'s original `.mat` file, compiled into the binary (a program built from
/// this crate needs no data files at run time). Needs the default feature `bundled`.
///
/// ```
/// use lasa_data::{Shape, bundled_bytes, parse_mat};
/// let data = parse_mat(bundled_bytes(Shape::Sshape), Shape::Sshape, "Sshape.mat").unwrap();
/// assert_eq!(data.demos.len(), 7);
/// ```
#[cfg(feature = "bundled")]
pub fn bundled_bytes(shape: Shape) -> &'static [u8] {
    let (files, _, i) = holder(shape);
    files[i].1
}

/// Where the bundled copy of `shape`'s file sits in the data crates' source trees (the file
/// [`bundled_bytes`] holds; [`load`] does not read it). Needs the default feature `bundled`.
///
/// ```
/// use lasa_data::{Shape, bundled_path};
/// assert!(bundled_path(Shape::Sshape).ends_with("Sshape.mat"));
/// ```
#[cfg(feature = "bundled")]
pub fn bundled_path(shape: Shape) -> PathBuf {
    let (_, dir, _) = holder(shape);
    dir().join(shape.file_name())
}

/// The folder named by `LASA_DIR`, if set and non-empty.
#[cfg(feature = "bundled")]
fn lasa_dir() -> Option<PathBuf> {
    dir_from_env(std::env::var_os(LASA_DIR_ENV))
}

/// The folder named by a value of `LASA_DIR`: none when unset or empty.
#[cfg(feature = "bundled")]
fn dir_from_env(value: Option<std::ffi::OsString>) -> Option<PathBuf> {
    value.filter(|v| !v.is_empty()).map(PathBuf::from)
}

/// Loads one shape: from `$LASA_DIR/<name>.mat` if `LASA_DIR` is set and non-empty, else from
/// the bundled copy ([`bundled_bytes`]). Needs the default feature `bundled` (without it, read
/// a file with [`load_from`] or [`load_file`]).
///
/// # Errors
/// As [`load_file`].
#[cfg(feature = "bundled")]
pub fn load(shape: Shape) -> Result<ShapeData, LasaError> {
    let (bytes, path) = source_bytes(shape)?;
    mat5::parse(&bytes, shape, &path)
}

/// The bytes [`load`] parses for `shape` (`$LASA_DIR/<name>.mat` or the bundled copy) and the
/// path that names them.
///
/// # Errors
/// [`LasaError::Io`] if `LASA_DIR` is set and the file cannot be read.
#[cfg(feature = "bundled")]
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
/// As [`load_file`].
pub fn load_from(dir: impl AsRef<Path>, shape: Shape) -> Result<ShapeData, LasaError> {
    load_file(dir.as_ref().join(shape.file_name()), shape)
}

/// Loads a LASA `.mat` file from an explicit path, labelling the result as `shape`.
///
/// # Errors
/// [`LasaError::Io`] if the file is missing or unreadable, [`LasaError::NotMat5`] if it is not
/// a readable MAT v5 file, [`LasaError::Layout`] if it does not hold LASA data.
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
/// [`LasaError::NotMat5`] or [`LasaError::Layout`], as [`load_file`]; never panics on any
/// input.
pub fn parse_mat(
    bytes: &[u8],
    shape: Shape,
    path: impl AsRef<Path>,
) -> Result<ShapeData, LasaError> {
    mat5::parse(bytes, shape, path.as_ref())
}

/// Loads all 30 shapes as [`load`] does, in index order. Needs the default feature `bundled`.
///
/// # Errors
/// The first error of [`load`].
#[cfg(feature = "bundled")]
pub fn load_all() -> Result<Vec<ShapeData>, LasaError> {
    Shape::ALL.iter().map(|&s| load(s)).collect()
}

#[cfg(all(test, feature = "bundled"))]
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
            // The data crates name their files as `Shape::name` does, in the same order.
            let (files, _, i) = holder(shape);
            assert_eq!(files[i].0, shape.name());
            names.insert(shape.name());
        }
        assert_eq!(names.len(), 30);
    }
}
