#![doc = include_str!("../README.md")]

use std::path::PathBuf;

/// The file stems held here (`<name>.mat`), in LASA index order.
pub const NAMES: [&str; 15] = [
    "Angle",
    "BendedLine",
    "CShape",
    "GShape",
    "heee",
    "JShape",
    "Khamesh",
    "LShape",
    "NShape",
    "PShape",
    "RShape",
    "Saeghe",
    "Sharpc",
    "Sine",
    "Snake",
];

/// The folder holding the files (in this crate's source tree, as downloaded by cargo).
///
/// ```
/// assert!(lasa_files_a::dir().join("Angle.mat").is_file());
/// ```
pub fn dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data"))
}
