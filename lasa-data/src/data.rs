//! The demonstrations of a LASA shape, as read from its file (see `load` for reading them).

use crate::shape::Shape;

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
