//! The 30 LASA motion patterns, by name and by Khansari-Zadeh's index.

use std::fmt;
use std::str::FromStr;

/// One of the 30 motion patterns of the LASA handwriting dataset.
///
/// The discriminant order is the conventional numbering of Khansari-Zadeh & Billard (2011):
/// [`Shape::index`] runs from 1 ([`Shape::Angle`]) to 30 ([`Shape::MultiModels4`]).
/// [`Shape::name`] is the file stem of the original `.mat` file (`"Sshape"`, `"JShape_2"`, …).
///
/// ```
/// use lasa_data::Shape;
/// let s: Shape = "sshape".parse().unwrap(); // case-insensitive
/// assert_eq!(s, Shape::Sshape);
/// assert_eq!(s.index(), 17);
/// assert_eq!(Shape::from_index(17), Some(Shape::Sshape));
/// assert_eq!(s.name(), "Sshape");
/// assert!("Circle".parse::<Shape>().unwrap_err().to_string().contains("Sshape"));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[allow(missing_docs)] // the variant names are the dataset's pattern names
pub enum Shape {
    Angle,
    BendedLine,
    CShape,
    GShape,
    Heee,
    JShape,
    Khamesh,
    LShape,
    NShape,
    PShape,
    RShape,
    Saeghe,
    Sharpc,
    Sine,
    Snake,
    Spoon,
    Sshape,
    Trapezoid,
    Worm,
    WShape,
    Zshape,
    JShape2,
    Leaf1,
    Leaf2,
    DoubleBendedLine,
    Line,
    MultiModels1,
    MultiModels2,
    MultiModels3,
    MultiModels4,
}

impl Shape {
    /// All 30 shapes in index order (`ALL[i].index() == i + 1`).
    pub const ALL: [Shape; 30] = [
        Shape::Angle,
        Shape::BendedLine,
        Shape::CShape,
        Shape::GShape,
        Shape::Heee,
        Shape::JShape,
        Shape::Khamesh,
        Shape::LShape,
        Shape::NShape,
        Shape::PShape,
        Shape::RShape,
        Shape::Saeghe,
        Shape::Sharpc,
        Shape::Sine,
        Shape::Snake,
        Shape::Spoon,
        Shape::Sshape,
        Shape::Trapezoid,
        Shape::Worm,
        Shape::WShape,
        Shape::Zshape,
        Shape::JShape2,
        Shape::Leaf1,
        Shape::Leaf2,
        Shape::DoubleBendedLine,
        Shape::Line,
        Shape::MultiModels1,
        Shape::MultiModels2,
        Shape::MultiModels3,
        Shape::MultiModels4,
    ];

    /// The dataset's name for the shape, which is also the stem of its `.mat` file.
    pub fn name(self) -> &'static str {
        NAMES[self as usize]
    }

    /// The file name of the shape's original data (`"<name>.mat"`).
    pub fn file_name(self) -> String {
        format!("{}.mat", self.name())
    }

    /// Khansari-Zadeh's conventional index, 1..=30.
    pub fn index(self) -> usize {
        self as usize + 1
    }

    /// The shape with conventional index `index` (1..=30), or `None` outside that range.
    pub fn from_index(index: usize) -> Option<Shape> {
        index
            .checked_sub(1)
            .and_then(|i| Shape::ALL.get(i).copied())
    }

    /// `true` for the four multi-pattern sets (indices 27–30), whose demonstrations follow
    /// more than one pattern.
    pub fn is_multi_model(self) -> bool {
        self.index() >= 27
    }
}

/// The dataset's names (the stems of the original files), in index order; the bundled data
/// crates list their files in the same order under the same stems (a test checks it).
const NAMES: [&str; 30] = [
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

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The 30 names in index order.
fn all_names() -> Vec<&'static str> {
    Shape::ALL.iter().map(|s| s.name()).collect()
}

/// A string that names no LASA shape. Its message lists the valid names.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{name:?} is not a LASA shape; valid names are: {}", all_names().join(", "))]
pub struct ParseShapeError {
    /// The string that failed to parse.
    pub name: String,
}

impl FromStr for Shape {
    type Err = ParseShapeError;

    /// Parses a dataset name case-insensitively (`"sshape"`, `"JSHAPE_2"`, `"multi_models_1"`).
    /// An optional `.mat` suffix is accepted.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let trimmed = s.trim();
        let stem = trimmed
            .get(trimmed.len().saturating_sub(4)..)
            .filter(|ext| ext.eq_ignore_ascii_case(".mat"))
            .map_or(trimmed, |_| &trimmed[..trimmed.len() - 4]);
        Shape::ALL
            .into_iter()
            .find(|shape| shape.name().eq_ignore_ascii_case(stem))
            .ok_or_else(|| ParseShapeError { name: s.to_owned() })
    }
}
