#![doc = include_str!("../README.md")]

use std::path::PathBuf;

/// The file stems held here (`<name>.mat`), in LASA index order.
pub const NAMES: [&str; 15] = [
    "Spoon",
    "Sshape",
    "Trapezoid",
    "Worm",
    "WShape",
    "Zshape",
    "JShape_2",
    "Leaf_1",
    "Leaf_2",
    "DoubleBendedLine",
    "Line",
    "Multi_Models_1",
    "Multi_Models_2",
    "Multi_Models_3",
    "Multi_Models_4",
];

/// The folder holding the files (in this crate's source tree, as downloaded by cargo).
///
/// ```
/// assert!(lasa_files_b::dir().join("Spoon.mat").is_file());
/// ```
pub fn dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data"))
}
