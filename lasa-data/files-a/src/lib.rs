#![doc = include_str!("../README.md")]

use std::path::PathBuf;

/// The files held here, in LASA index order: (file stem, the original file's bytes, compiled
/// in, so that nothing is read from disk at run time).
pub static FILES: [(&str, &[u8]); 15] = [
    ("Angle", include_bytes!("../data/Angle.mat")),
    ("BendedLine", include_bytes!("../data/BendedLine.mat")),
    ("CShape", include_bytes!("../data/CShape.mat")),
    ("GShape", include_bytes!("../data/GShape.mat")),
    ("heee", include_bytes!("../data/heee.mat")),
    ("JShape", include_bytes!("../data/JShape.mat")),
    ("Khamesh", include_bytes!("../data/Khamesh.mat")),
    ("LShape", include_bytes!("../data/LShape.mat")),
    ("NShape", include_bytes!("../data/NShape.mat")),
    ("PShape", include_bytes!("../data/PShape.mat")),
    ("RShape", include_bytes!("../data/RShape.mat")),
    ("Saeghe", include_bytes!("../data/Saeghe.mat")),
    ("Sharpc", include_bytes!("../data/Sharpc.mat")),
    ("Sine", include_bytes!("../data/Sine.mat")),
    ("Snake", include_bytes!("../data/Snake.mat")),
];

/// The folder holding the original files in this crate's source tree (as downloaded by cargo).
///
/// ```
/// assert!(lasa_files_a::dir().join("Angle.mat").is_file());
/// ```
pub fn dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data"))
}
