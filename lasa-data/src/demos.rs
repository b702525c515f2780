//! Demonstrations of any dimension d (2 ≤ d ≤ 7), from LASA or from recorded files, and the
//! preprocessing every learner gets: start-transient trimming, the check that the
//! demonstrations share an end point, and normalisation by one uniform scale.

use std::fmt;
use std::path::PathBuf;

use sha2::{Digest, Sha256};

use crate::data::ShapeData;
use crate::error::LasaError;
#[cfg(feature = "bundled")]
use crate::load::source_bytes;
use crate::preprocess::StartTransient;
use crate::shape::Shape;

/// Fewest coordinates a demonstration may have.
pub const MIN_DIM: usize = 2;
/// Most coordinates a demonstration may have (a 7-joint arm).
pub const MAX_DIM: usize = 7;
/// Fewest samples a demonstration may have (a start, a middle and an end).
pub const MIN_SAMPLES: usize = 3;

/// One demonstration of a [`DemoSet`]: `T` samples in time order of a path in ℝᵈ, uniformly
/// sampled every `dt`, ending at (within the set's tolerance) the target.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Coordinates per sample.
    pub dim: usize,
    /// Sample times (s).
    pub t: Vec<f64>,
    /// Positions, `T × d` row-major.
    pub pos: Vec<f64>,
    /// Velocities, `T × d` row-major.
    pub vel: Vec<f64>,
    /// The time step (s).
    pub dt: f64,
    /// The recording's time steps varied, so its samples were linearly interpolated onto a
    /// uniform grid of as many samples ([`Trajectory::from_samples`]).
    pub resampled: bool,
}

/// Relative spread of the time steps below which a recording counts as uniformly sampled:
/// max_k |Δt_k − Δt̄| ≤ 10⁻³ Δt̄ (timestamps written with 3 significant digits of the step).
pub const UNIFORM_STEP_TOLERANCE: f64 = 1e-3;

impl Trajectory {
    /// A trajectory from sample times and positions (`T × dim` row-major, times strictly
    /// increasing, at least [`MIN_SAMPLES`], checked by the caller). The time step is the mean
    /// step Δt̄ = (t_last − t_0)/(T − 1); where the steps vary by more than
    /// [`UNIFORM_STEP_TOLERANCE`] of it, the positions are linearly interpolated at
    /// t_0 + k Δt̄ (k = 0..T). Velocities are finite differences: forward at the first sample,
    /// central inside, and zero at the last (a demonstration ends at rest at its target, where
    /// the learned system's velocity is zero).
    ///
    /// # Panics
    /// If `pos.len() != t.len() · dim` or there are fewer than 2 samples.
    #[track_caller]
    pub fn from_samples(dim: usize, t: Vec<f64>, pos: Vec<f64>) -> Self {
        assert!(
            t.len() >= 2 && pos.len() == t.len() * dim,
            "bad trajectory shape"
        );
        let n = t.len();
        let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
        let uniform = t
            .windows(2)
            .all(|w| ((w[1] - w[0]) - dt).abs() <= UNIFORM_STEP_TOLERANCE * dt);
        let (t, pos) = if uniform {
            (t, pos)
        } else {
            let grid: Vec<f64> = (0..n).map(|k| t[0] + k as f64 * dt).collect();
            let mut out = Vec::with_capacity(pos.len());
            let mut j = 0;
            for (k, &tk) in grid.iter().enumerate() {
                if k == n - 1 {
                    out.extend_from_slice(&pos[(n - 1) * dim..]);
                    continue;
                }
                while j + 2 < n && t[j + 1] <= tk {
                    j += 1;
                }
                let w = ((tk - t[j]) / (t[j + 1] - t[j])).clamp(0.0, 1.0);
                for i in 0..dim {
                    let (a, b) = (pos[j * dim + i], pos[(j + 1) * dim + i]);
                    out.push(a + w * (b - a));
                }
            }
            (grid, out)
        };
        let mut vel = vec![0.0; pos.len()];
        for k in 0..n - 1 {
            let (a, b, h) = if k == 0 {
                (0, 1, dt)
            } else {
                (k - 1, k + 1, 2.0 * dt)
            };
            for i in 0..dim {
                vel[k * dim + i] = (pos[b * dim + i] - pos[a * dim + i]) / h;
            }
        }
        Self {
            dim,
            t,
            pos,
            vel,
            dt,
            resampled: !uniform,
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// `true` if there is no sample (never for loaded data).
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Position `k`.
    pub fn point(&self, k: usize) -> &[f64] {
        &self.pos[k * self.dim..(k + 1) * self.dim]
    }

    /// The first position.
    pub fn start(&self) -> &[f64] {
        self.point(0)
    }

    /// The last position (the demonstration's end point).
    pub fn end(&self) -> &[f64] {
        self.point(self.len() - 1)
    }

    /// The samples `from..`, times unchanged.
    fn tail(&self, from: usize) -> Self {
        let d = self.dim;
        Self {
            dim: d,
            t: self.t[from..].to_vec(),
            pos: self.pos[from * d..].to_vec(),
            vel: self.vel[from * d..].to_vec(),
            dt: self.dt,
            resampled: self.resampled,
        }
    }
}

/// What the columns of a demonstration file mean, recognised from its header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Any other names: task coordinates in the data's own units.
    Task,
    /// `x, y, z`: a Cartesian position (m, the robot's base frame).
    Cartesian,
    /// `q1 … q7`: the joint angles of a 7-joint arm (rad).
    Joint,
    /// `x, y, z, qw, qx, qy, qz`: position (m) and unit quaternion (w first) of the hand.
    Pose,
}

impl Layout {
    /// The layout of coordinate columns named `names` (the header without `t`;
    /// case-insensitive).
    ///
    /// ```
    /// use lasa_data::Layout;
    /// let of = |s: &str| Layout::of_columns(&s.split(',').collect::<Vec<_>>());
    /// assert_eq!(of("x,y,z"), Layout::Cartesian);
    /// assert_eq!(of("q1,q2,q3,q4,q5,q6,q7"), Layout::Joint);
    /// assert_eq!(of("x,y,z,qw,qx,qy,qz"), Layout::Pose);
    /// assert_eq!(of("x,y"), Layout::Task);
    /// ```
    pub fn of_columns<S: AsRef<str>>(names: &[S]) -> Self {
        let lower: Vec<String> = names
            .iter()
            .map(|n| n.as_ref().trim().to_ascii_lowercase())
            .collect();
        let is = |want: &[&str]| {
            lower.len() == want.len() && lower.iter().zip(want).all(|(a, b)| a == b)
        };
        if is(&["x", "y", "z"]) {
            Layout::Cartesian
        } else if is(&["q1", "q2", "q3", "q4", "q5", "q6", "q7"]) {
            Layout::Joint
        } else if is(&["x", "y", "z", "qw", "qx", "qy", "qz"]) {
            Layout::Pose
        } else {
            Layout::Task
        }
    }
}

/// Where a set of demonstrations came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DemoSource {
    /// A LASA shape (its `.mat` file).
    Lasa(Shape),
    /// Recorded files, in training order.
    Files(Vec<PathBuf>),
}

/// The sha256 of raw data files, lower-case hex: each file in order fed as its byte length (a
/// little-endian `u64`) followed by its bytes, so that file boundaries count.
///
/// ```
/// let h = lasa_data::sha256_of_files([b"abc".as_slice()]);
/// assert_eq!(h.len(), 64);
/// assert_ne!(h, lasa_data::sha256_of_files([b"ab".as_slice(), b"c".as_slice()]));
/// ```
pub fn sha256_of_files<'a>(files: impl IntoIterator<Item = &'a [u8]>) -> String {
    let mut hasher = Sha256::new();
    for bytes in files {
        hasher.update((bytes.len() as u64).to_le_bytes());
        hasher.update(bytes);
    }
    hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// How far apart the demonstrations' end points may be, as a fraction of their extent (the
/// largest distance of any sample from their mean end point).
///
/// The learned system has one equilibrium, the mean end point, so a demonstration's
/// reproduction ends there rather than at its own end: the tolerance bounds that endpoint
/// error. The default, 2 %, accepts the scatter of a hand repeating a reach (about 1 cm over
/// a 0.5 m motion) and refuses demonstrations of different goals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndTolerance(f64);

impl EndTolerance {
    /// The default fraction, 0.02.
    pub const DEFAULT_FRACTION: f64 = 0.02;

    /// A tolerance of `fraction` of the extent.
    ///
    /// # Errors
    /// [`DemoError::InvalidArgument`] unless `fraction` is finite and ≥ 0.
    pub fn new(fraction: f64) -> Result<Self, DemoError> {
        if fraction.is_finite() && fraction >= 0.0 {
            Ok(Self(fraction))
        } else {
            Err(DemoError::InvalidArgument(format!(
                "the end-point tolerance must be a finite fraction ≥ 0, got {fraction}"
            )))
        }
    }

    /// The fraction of the extent.
    pub fn fraction(self) -> f64 {
        self.0
    }
}

impl Default for EndTolerance {
    fn default() -> Self {
        Self(Self::DEFAULT_FRACTION)
    }
}

/// A place in a demonstration file: a CSV line (1 = the header) or a `.npy` row (1 = the first).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Place {
    /// The file.
    pub path: PathBuf,
    /// The line (CSV) or row (`.npy`), from 1.
    pub line: usize,
    /// `true` for a `.npy` row.
    pub npy_row: bool,
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = if self.npy_row { "row" } else { "line" };
        write!(f, "{}, {what} {}", self.path.display(), self.line)
    }
}

/// Everything that can be wrong with a set of demonstrations. File errors name the file and,
/// where there is one, the line.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DemoError {
    /// No path was given.
    #[error("no demonstration files given")]
    NoPaths,
    /// A file or folder could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A folder holds no `.csv` or `.npy` file.
    #[error("{}: the folder holds no .csv or .npy file", path.display())]
    EmptyFolder {
        /// The folder.
        path: PathBuf,
    },
    /// A file is neither `.csv` nor `.npy`.
    #[error("{}: not a demonstration file (the name must end in .csv or .npy)", path.display())]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// A CSV header that does not parse.
    #[error("{at}: bad header: {problem}")]
    Header {
        /// Where.
        at: Place,
        /// What was wrong.
        problem: String,
    },
    /// A field that is not a number.
    #[error("{at}: column {column} (`{name}`): `{text}` is not a number")]
    NotANumber {
        /// Where.
        at: Place,
        /// The column, from 1.
        column: usize,
        /// Its name.
        name: String,
        /// The text found.
        text: String,
    },
    /// A NaN or infinite value.
    #[error("{at}: column {column} (`{name}`) is {value}; every value must be finite")]
    NonFinite {
        /// Where.
        at: Place,
        /// The column, from 1.
        column: usize,
        /// Its name.
        name: String,
        /// The value.
        value: f64,
    },
    /// A row with another number of values than the header has columns.
    #[error("{at}: {found} values, but the header has {expected} columns")]
    RowWidth {
        /// Where.
        at: Place,
        /// Columns in the header.
        expected: usize,
        /// Values in the row.
        found: usize,
    },
    /// A time that does not come strictly after the one before.
    #[error(
        "{at}: time {time} s does not come after {previous} s, the time before it; times must increase strictly"
    )]
    TimeNotIncreasing {
        /// Where.
        at: Place,
        /// The time before.
        previous: f64,
        /// This row's time.
        time: f64,
    },
    /// Fewer than [`MIN_SAMPLES`] samples.
    #[error("{}: {found} samples; a demonstration needs at least {MIN_SAMPLES}", path.display())]
    TooFewSamples {
        /// The file.
        path: PathBuf,
        /// Samples found.
        found: usize,
    },
    /// A dimension outside 2..=7.
    #[error("{}: {dim} coordinates after `t`; a demonstration has {MIN_DIM} to {MAX_DIM}", path.display())]
    DimensionOutOfRange {
        /// The file.
        path: PathBuf,
        /// Its coordinates.
        dim: usize,
    },
    /// Files of different dimensions.
    #[error("{} has {dim} coordinates but {} has {first_dim}; all demonstrations must have the same", path.display(), first.display())]
    DimensionsDiffer {
        /// The file that differs.
        path: PathBuf,
        /// Its coordinates.
        dim: usize,
        /// The first file.
        first: PathBuf,
        /// Its coordinates.
        first_dim: usize,
    },
    /// Files whose headers name different coordinates.
    #[error("{} has columns `{columns}` but {} has `{first_columns}`; all demonstrations must name the same coordinates", path.display(), first.display())]
    ColumnsDiffer {
        /// The file that differs.
        path: PathBuf,
        /// Its coordinate names.
        columns: String,
        /// The first file.
        first: PathBuf,
        /// Its coordinate names.
        first_columns: String,
    },
    /// A `.npy` file that is not a 2-D little-endian f64 array.
    #[error("{}: not a T × (1 + d) array of little-endian f64: {problem}", path.display())]
    Npy {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        problem: String,
    },
    /// A pose row whose quaternion is not of unit norm.
    #[error(
        "{at}: the quaternion (qw, qx, qy, qz) has norm {norm}; it must be 1 to within {QUATERNION_NORM_TOLERANCE}"
    )]
    NotUnitQuaternion {
        /// Where.
        at: Place,
        /// Its norm.
        norm: f64,
    },
    /// End points farther apart than the tolerance.
    #[error(
        "the demonstrations do not share an end point: {first} and {second} end {distance:.6} apart, more than the tolerance {tolerance:.6} ({fraction} × their extent {extent:.6}); give a larger end tolerance if they do share one"
    )]
    EndsDiffer {
        /// One demonstration of the farthest pair.
        first: String,
        /// The other.
        second: String,
        /// The distance between their ends (data units).
        distance: f64,
        /// The tolerance in data units.
        tolerance: f64,
        /// The tolerance as a fraction of the extent.
        fraction: f64,
        /// The extent (data units).
        extent: f64,
    },
    /// Data that cannot be normalised.
    #[error("cannot normalise the demonstrations: {0}")]
    Degenerate(String),
    /// A preprocessing parameter out of range.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A LASA file that could not be loaded.
    #[error(transparent)]
    Lasa(#[from] LasaError),
}

/// The rest threshold of [`DemoSet::trim_initial_rest`] for recorded files: samples within
/// 10⁻³ of the data's extent of the first one (0.5 mm on a 0.5 m reach) count as the hand
/// still at rest.
pub const INITIAL_REST_FRACTION: f64 = 1e-3;

/// Largest |‖q‖ − 1| a pose file's quaternion may have (rows are renormalised).
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Demonstrations of one skill: same dimension, a common end point (within a tolerance), and
/// what they came from.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoSet {
    /// Coordinates per sample, d.
    pub dim: usize,
    /// The coordinates' names (`x`, `y` for LASA).
    pub columns: Vec<String>,
    /// What the coordinates mean.
    pub layout: Layout,
    /// Where the data came from.
    pub source: DemoSource,
    /// sha256 of the raw data ([`sha256_of_files`]).
    pub sha256: String,
    /// The demonstrations.
    pub demos: Vec<Trajectory>,
    /// A name for each demonstration in messages (its file, or `Sshape demo 3`).
    pub labels: Vec<String>,
}

/// A [`DemoSet`] mapped into [−0.5, 0.5]ᵈ by one uniform scale, with the map back to data
/// units: x = origin + scale · x̃.
#[derive(Debug, Clone, PartialEq)]
pub struct NormalizedSet {
    /// The normalised demonstrations (ending at the origin, up to the end tolerance).
    pub set: DemoSet,
    /// Data units per normalised unit.
    pub scale: f64,
    /// The target x* in data units.
    pub origin: Vec<f64>,
}

/// Euclidean distance of two points.
fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

impl DemoSet {
    /// The largest distance of a sample from `point`.
    fn extent_about(&self, point: &[f64]) -> f64 {
        self.demos
            .iter()
            .flat_map(|d| d.pos.chunks_exact(self.dim))
            .map(|p| distance(p, point))
            .fold(0.0, f64::max)
    }

    /// The demonstrations of a LASA shape as [`crate::load`] reads them, with the sha256 of
    /// the `.mat` file's bytes. Needs the default feature `bundled`.
    ///
    /// # Errors
    /// As [`crate::load`].
    #[cfg(feature = "bundled")]
    pub fn lasa(shape: Shape) -> Result<Self, DemoError> {
        let (bytes, path) = source_bytes(shape)?;
        let data = crate::mat5::parse(&bytes, shape, &path)?;
        Ok(Self::from_shape_data(&data, sha256_of_files([&*bytes])))
    }

    /// The demonstrations of LASA data already loaded, labelled `sha256`.
    pub fn from_shape_data(data: &ShapeData, sha256: String) -> Self {
        let demos = data
            .demos
            .iter()
            .map(|d| Trajectory {
                dim: 2,
                t: d.t.clone(),
                pos: d.pos_flat(),
                vel: d.vel_flat(),
                dt: d.dt,
                resampled: false,
            })
            .collect();
        Self {
            dim: 2,
            columns: vec!["x".into(), "y".into()],
            layout: Layout::Task,
            source: DemoSource::Lasa(data.shape),
            sha256,
            demos,
            labels: (1..=data.demos.len())
                .map(|k| format!("{} demo {k}", data.shape))
                .collect(),
        }
    }

    /// Number of demonstrations.
    pub fn len(&self) -> usize {
        self.demos.len()
    }

    /// `true` without demonstrations.
    pub fn is_empty(&self) -> bool {
        self.demos.is_empty()
    }

    /// The mean of the demonstrations' end points, or `None` without demonstrations.
    pub fn target(&self) -> Option<Vec<f64>> {
        if self.demos.is_empty() {
            return None;
        }
        let mut sum = vec![0.0; self.dim];
        for d in &self.demos {
            for (s, e) in sum.iter_mut().zip(d.end()) {
                *s += e;
            }
        }
        let n = self.demos.len() as f64;
        Some(sum.iter().map(|s| s / n).collect())
    }

    /// Checks that the demonstrations share an end point: no two ends farther apart than
    /// `tolerance` × the extent (the largest distance of a sample from the mean end point).
    ///
    /// # Errors
    /// [`DemoError::EndsDiffer`] naming the two demonstrations whose ends are farthest apart.
    pub fn check_common_end(&self, tolerance: EndTolerance) -> Result<(), DemoError> {
        let Some(target) = self.target() else {
            return Ok(());
        };
        let extent = self.extent_about(&target);
        let mut worst = (0.0, 0, 0);
        for i in 0..self.demos.len() {
            for j in i + 1..self.demos.len() {
                let d = distance(self.demos[i].end(), self.demos[j].end());
                if d > worst.0 {
                    worst = (d, i, j);
                }
            }
        }
        let allowed = tolerance.fraction() * extent;
        if worst.0 > allowed {
            return Err(DemoError::EndsDiffer {
                first: self.labels[worst.1].clone(),
                second: self.labels[worst.2].clone(),
                distance: worst.0,
                tolerance: allowed,
                fraction: tolerance.fraction(),
                extent,
            });
        }
        Ok(())
    }

    /// Drops the transient that some recordings begin with, as
    /// [`ShapeData::trim_start_transients`] does (the same rule and, for LASA data, the same
    /// result): where a demonstration's first sample moves at least `ratio` times faster than
    /// the slowest of its first `window` samples (at most half of the demonstration), the
    /// samples before that slowest one are removed and the times shifted to start at 0.
    ///
    /// Returns the data and the number of samples removed from each demonstration.
    ///
    /// # Errors
    /// [`DemoError::InvalidArgument`] for a window below 2 or a ratio that is not a finite
    /// number above 1.
    pub fn trim_start_transients(
        &self,
        rule: &StartTransient,
    ) -> Result<(DemoSet, Vec<usize>), DemoError> {
        if rule.window < 2 || !(rule.ratio.is_finite() && rule.ratio > 1.0) {
            return Err(DemoError::InvalidArgument(format!(
                "start-transient rule needs a window of at least 2 samples and a finite ratio \
                 above 1, got window {} and ratio {}",
                rule.window, rule.ratio
            )));
        }
        let d = self.dim;
        // hypot chained from 0: for d = 2 exactly `vx.hypot(vy)`, LASA's speed.
        let speed = |v: &[f64]| v.iter().fold(0.0_f64, |a, &c| a.hypot(c));
        Ok(self.cut_starts(|demo| {
            let head = rule.window.min(demo.len() / 2);
            let speeds: Vec<f64> = demo.vel[..head * d].chunks_exact(d).map(speed).collect();
            let (slowest, min_speed) =
                speeds
                    .iter()
                    .enumerate()
                    .fold(
                        (0, f64::INFINITY),
                        |best, (k, &s)| {
                            if s < best.1 { (k, s) } else { best }
                        },
                    );
            match speeds.first() {
                Some(&first) if slowest > 0 && first >= rule.ratio * min_speed => slowest,
                _ => 0,
            }
        }))
    }

    /// Drops the rest a recording begins with: the samples before the last one that is still
    /// within `fraction` × the extent (the largest distance of a sample from the mean end point)
    /// of the first sample, so that each demonstration starts where its motion starts (times
    /// shifted to 0). Recorded demonstrations often begin with the hand held still; LASA's do
    /// not, and the LASA pipeline does not apply this. Every demonstration keeps at least
    /// [`MIN_SAMPLES`] samples.
    ///
    /// Returns the data and the number of samples removed from each demonstration.
    ///
    /// # Errors
    /// [`DemoError::InvalidArgument`] unless `fraction` is finite and in [0, 1).
    pub fn trim_initial_rest(&self, fraction: f64) -> Result<(DemoSet, Vec<usize>), DemoError> {
        if !(fraction.is_finite() && (0.0..1.0).contains(&fraction)) {
            return Err(DemoError::InvalidArgument(format!(
                "the rest threshold must be a fraction in [0, 1), got {fraction}"
            )));
        }
        let Some(target) = self.target() else {
            return Ok((self.clone(), Vec::new()));
        };
        let extent = self.extent_about(&target);
        let radius = fraction * extent;
        Ok(self.cut_starts(|demo| {
            let first = demo.start();
            let still = (0..demo.len())
                .take_while(|&k| distance(demo.point(k), first) <= radius)
                .count();
            still
                .saturating_sub(1)
                .min(demo.len().saturating_sub(MIN_SAMPLES))
        }))
    }

    /// Removes `cut(demo)` samples from the start of each demonstration and shifts its times to
    /// start at 0; returns the data and the number removed from each.
    fn cut_starts(&self, mut cut: impl FnMut(&Trajectory) -> usize) -> (DemoSet, Vec<usize>) {
        let mut removed = Vec::with_capacity(self.demos.len());
        let demos = self
            .demos
            .iter()
            .map(|demo| {
                let n = cut(demo);
                removed.push(n);
                let mut kept = demo.tail(n);
                let t0 = kept.t.first().copied().unwrap_or(0.0);
                kept.t.iter_mut().for_each(|t| *t -= t0);
                kept
            })
            .collect();
        (
            DemoSet {
                demos,
                ..self.clone()
            },
            removed,
        )
    }

    /// Normalises to [−0.5, 0.5]ᵈ with one uniform scale, as [`ShapeData::normalize`] does
    /// (bit for bit, for LASA data): origin x* = the mean end point, scale = 2 · max |x − x*|
    /// over every coordinate of every sample, x̃ = (x − x*)/scale, ẋ̃ = ẋ/scale.
    ///
    /// # Errors
    /// [`DemoError::Degenerate`] without samples, with a non-finite value, or when every
    /// position is the end point.
    pub fn normalize(&self) -> Result<NormalizedSet, DemoError> {
        let degenerate = |p: &str| DemoError::Degenerate(p.to_owned());
        let origin = self.target().ok_or_else(|| degenerate("no samples"))?;
        let d = self.dim;
        let mut max_abs = 0.0_f64;
        for demo in &self.demos {
            if !demo.pos.iter().chain(&demo.vel).all(|v| v.is_finite()) {
                return Err(degenerate("a non-finite value"));
            }
            for p in demo.pos.chunks_exact(d) {
                for (x, o) in p.iter().zip(&origin) {
                    max_abs = max_abs.max((x - o).abs());
                }
            }
        }
        if max_abs == 0.0 || !max_abs.is_finite() {
            return Err(degenerate(
                "the demonstrations do not move: every position is their end point",
            ));
        }
        let scale = 2.0 * max_abs;
        let demos = self
            .demos
            .iter()
            .map(|demo| Trajectory {
                pos: demo
                    .pos
                    .chunks_exact(d)
                    .flat_map(|p| p.iter().zip(&origin).map(|(x, o)| (x - o) / scale))
                    .collect(),
                vel: demo.vel.iter().map(|v| v / scale).collect(),
                ..demo.clone()
            })
            .collect();
        Ok(NormalizedSet {
            set: DemoSet {
                demos,
                ..self.clone()
            },
            scale,
            origin,
        })
    }
}

impl NormalizedSet {
    /// Maps a normalised position back to data units: `origin + scale · p`.
    pub fn to_data_units(&self, p: &[f64]) -> Vec<f64> {
        p.iter()
            .zip(&self.origin)
            .map(|(x, o)| o + self.scale * x)
            .collect()
    }
}
