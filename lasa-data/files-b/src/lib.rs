#![doc = include_str!("../README.md")]

use std::path::PathBuf;

/// The files held here, in LASA index order: (file stem, the original file's bytes, compiled
/// in, so that nothing is read from disk at run time).
pub static FILES: [(&str, &[u8]); 15] = [
    ("Spoon", include_bytes!("../data/Spoon.mat")),
    ("Sshape", include_bytes!("../data/Sshape.mat")),
    ("Trapezoid", include_bytes!("../data/Trapezoid.mat")),
    ("Worm", include_bytes!("../data/Worm.mat")),
    ("WShape", include_bytes!("../data/WShape.mat")),
    ("Zshape", include_bytes!("../data/Zshape.mat")),
    ("JShape_2", include_bytes!("../data/JShape_2.mat")),
    ("Leaf_1", include_bytes!("../data/Leaf_1.mat")),
    ("Leaf_2", include_bytes!("../data/Leaf_2.mat")),
    (
        "DoubleBendedLine",
        include_bytes!("../data/DoubleBendedLine.mat"),
    ),
    ("Line", include_bytes!("../data/Line.mat")),
    (
        "Multi_Models_1",
        include_bytes!("../data/Multi_Models_1.mat"),
    ),
    (
        "Multi_Models_2",
        include_bytes!("../data/Multi_Models_2.mat"),
    ),
    (
        "Multi_Models_3",
        include_bytes!("../data/Multi_Models_3.mat"),
    ),
    (
        "Multi_Models_4",
        include_bytes!("../data/Multi_Models_4.mat"),
    ),
];

/// The folder holding the original files in this crate's source tree (as downloaded by cargo).
///
/// ```
/// assert!(lasa_files_b::dir().join("Spoon.mat").is_file());
/// ```
pub fn dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data"))
}
