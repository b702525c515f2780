//! What the experiments do to the data before learning: normalisation, subsampling, splits
//! by demonstration, and flattening to training pairs (x, ẋ).

use crate::data::{Demo, ShapeData};
use crate::error::LasaError;

/// The rule that finds recordings which start mid-motion ([`ShapeData::trim_start_transients`]).
///
/// Most LASA demonstrations start at rest and speed up. A few (WShape's 3rd, 4th and 6th,
/// GShape's 3rd and 6th, among others) start with the hand still moving from before the
/// recording: the speed falls to almost zero within a few dozen samples before the real motion
/// begins. Those first samples move at up to about twice the demonstration's median speed
/// (WShape's 3rd recording: 1.96×), and the evaluation's rollouts start from the first sample.
/// The defaults (`window` 50 samples, 5 % of a LASA recording; `ratio` 10) flag 10 of the 210
/// recordings, and never one whose first sample is at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartTransient {
    /// How many first samples are searched for the slowest one.
    pub window: usize,
    /// The first sample must be at least this many times faster than the slowest.
    pub ratio: f64,
}

impl Default for StartTransient {
    fn default() -> Self {
        Self {
            window: 50,
            ratio: 10.0,
        }
    }
}

/// Data mapped into [−0.5, 0.5]² by one uniform scale, with the scale kept so results map
/// back to millimetres.
///
/// With target x* (the mean end point of the demonstrations, (0, 0) for LASA) and
/// `scale` = 2 · max_{n,k,i} |x_{k,n,i} − x*_i| (mm per normalised unit):
///
/// x̃ = (x − x*) / scale,  ẋ̃ = ẋ / scale,  ẍ̃ = ẍ / scale,
///
/// so every normalised coordinate lies in [−0.5, 0.5], the target sits at the origin, the
/// aspect ratio is kept (one scale for both axes and all demonstrations of the shape) and
/// times are unchanged. [`Normalized::to_mm`] inverts the map; a length or an RMS error maps
/// back by × `scale`, an area or a squared error by × `scale²`.
#[derive(Debug, Clone, PartialEq)]
pub struct Normalized {
    /// The normalised data (lengths in normalised units).
    pub data: ShapeData,
    /// Millimetres per normalised unit.
    pub scale: f64,
    /// The target in mm (subtracted before scaling).
    pub origin: [f64; 2],
}

impl Normalized {
    /// Maps a normalised position back to mm: `origin + scale · p`.
    pub fn to_mm(&self, p: [f64; 2]) -> [f64; 2] {
        [
            self.origin[0] + self.scale * p[0],
            self.origin[1] + self.scale * p[1],
        ]
    }

    /// Maps a position in mm to normalised units: `(p − origin) / scale`.
    pub fn from_mm(&self, p: [f64; 2]) -> [f64; 2] {
        [
            (p[0] - self.origin[0]) / self.scale,
            (p[1] - self.origin[1]) / self.scale,
        ]
    }

    /// Maps a normalised velocity (or any difference of positions) back to mm/s: `scale · v`.
    pub fn vel_to_mm(&self, v: [f64; 2]) -> [f64; 2] {
        [self.scale * v[0], self.scale * v[1]]
    }
}

/// How to split a shape's demonstrations into training and test sets.
///
/// Indices are 0-based positions in [`ShapeData::demos`] (the paper's "demos 1–4" are
/// `First(4)`, i.e. indices 0..4).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DemoSplit {
    /// Every demonstration trains, the test set is empty (the paper's protocol).
    All,
    /// The first `k` demonstrations train, the rest test.
    First(usize),
    /// The listed demonstrations train (in the given order), the rest test (in file order).
    Train(Vec<usize>),
}

/// Training and test demonstrations of one shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    /// Demonstrations to learn from.
    pub train: ShapeData,
    /// Held-out demonstrations (possibly none).
    pub test: ShapeData,
}

impl ShapeData {
    /// Number of demonstrations.
    pub fn n_demos(&self) -> usize {
        self.demos.len()
    }

    /// Total number of samples over all demonstrations.
    pub fn n_samples(&self) -> usize {
        self.demos.iter().map(Demo::len).sum()
    }

    /// The target x*: the mean of the demonstrations' end points ((0, 0) for LASA), or
    /// `None` if there is no sample.
    pub fn target(&self) -> Option<[f64; 2]> {
        let ends: Vec<[f64; 2]> = self.demos.iter().filter_map(Demo::end).collect();
        if ends.is_empty() {
            return None;
        }
        let n = ends.len() as f64;
        let sum = ends
            .iter()
            .fold([0.0, 0.0], |s, e| [s[0] + e[0], s[1] + e[1]]);
        Some([sum[0] / n, sum[1] / n])
    }

    /// The axis-aligned bounding box of all positions, `(min, max)`, or `None` if there is
    /// no sample.
    pub fn bounds(&self) -> Option<([f64; 2], [f64; 2])> {
        let mut points = self.demos.iter().flat_map(|d| d.pos.iter());
        let first = *points.next()?;
        Some(points.fold((first, first), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        }))
    }

    /// Normalises to [−0.5, 0.5]² with one uniform scale; see [`Normalized`] for the map.
    ///
    /// # Errors
    /// [`LasaError::Degenerate`] if there is no sample, a value is not finite, or every
    /// position coincides with the target (no scale exists).
    pub fn normalize(&self) -> Result<Normalized, LasaError> {
        let degenerate = |problem: &str| LasaError::Degenerate {
            shape: self.shape,
            problem: problem.to_owned(),
        };
        let origin = self.target().ok_or_else(|| degenerate("no samples"))?;
        let mut max_abs = 0.0_f64;
        for d in &self.demos {
            for v in d.pos.iter().chain(&d.vel).chain(&d.acc).flatten() {
                if !v.is_finite() {
                    return Err(degenerate("a non-finite value"));
                }
            }
            for p in &d.pos {
                max_abs = max_abs
                    .max((p[0] - origin[0]).abs())
                    .max((p[1] - origin[1]).abs());
            }
        }
        if max_abs == 0.0 || !max_abs.is_finite() {
            return Err(degenerate("all positions coincide with the target"));
        }
        let scale = 2.0 * max_abs;
        let shift = |p: &[f64; 2]| [(p[0] - origin[0]) / scale, (p[1] - origin[1]) / scale];
        let div = |p: &[f64; 2]| [p[0] / scale, p[1] / scale];
        let demos = self
            .demos
            .iter()
            .map(|d| Demo {
                pos: d.pos.iter().map(shift).collect(),
                vel: d.vel.iter().map(div).collect(),
                acc: d.acc.iter().map(div).collect(),
                t: d.t.clone(),
                dt: d.dt,
            })
            .collect();
        Ok(Normalized {
            data: ShapeData {
                shape: self.shape,
                dt: self.dt,
                demos,
            },
            scale,
            origin,
        })
    }

    /// Checks that every demonstration's `pos`, `vel`, `acc` and `t` have the same length
    /// (always true for loaded data; hand-built data may get it wrong).
    ///
    /// # Errors
    /// [`LasaError::InvalidArgument`] naming the first inconsistent demonstration.
    pub fn check_lengths(&self) -> Result<(), LasaError> {
        for (i, d) in self.demos.iter().enumerate() {
            let n = d.pos.len();
            if d.vel.len() != n || d.acc.len() != n || d.t.len() != n {
                return Err(LasaError::InvalidArgument(format!(
                    "demonstration {i}: pos has {n} samples but vel {}, acc {}, t {}",
                    d.vel.len(),
                    d.acc.len(),
                    d.t.len()
                )));
            }
        }
        Ok(())
    }

    /// Keeps every `k`-th sample of each demonstration (indices 0, k, 2k, …); `dt` of the
    /// shape and of every demonstration is multiplied by `k`. `k = 1` is the identity.
    ///
    /// # Errors
    /// [`LasaError::InvalidArgument`] if `k == 0` or [`ShapeData::check_lengths`] fails.
    pub fn subsample_every(&self, k: usize) -> Result<ShapeData, LasaError> {
        self.check_lengths()?;
        if k == 0 {
            return Err(LasaError::InvalidArgument(
                "subsampling step must be at least 1".into(),
            ));
        }
        let demos = self
            .demos
            .iter()
            .map(|d| {
                let idx: Vec<usize> = (0..d.len()).step_by(k).collect();
                pick(d, &idx, d.dt * k as f64)
            })
            .collect();
        Ok(ShapeData {
            shape: self.shape,
            dt: self.dt * k as f64,
            demos,
        })
    }

    /// Keeps `n` evenly spread samples of each demonstration, always including the first
    /// and the last: index round(i (T − 1) / (n − 1)) for i = 0..n. A demonstration's `dt`
    /// is multiplied by (T − 1)/(n − 1) (its mean step after subsampling), the shape's `dt`
    /// by the mean of those factors.
    ///
    /// # Errors
    /// [`LasaError::InvalidArgument`] if `n < 2`, a demonstration has fewer than `n`
    /// samples, or [`ShapeData::check_lengths`] fails.
    pub fn subsample_to(&self, n: usize) -> Result<ShapeData, LasaError> {
        self.check_lengths()?;
        if n < 2 {
            return Err(LasaError::InvalidArgument(format!(
                "need at least 2 points per demonstration, asked for {n}"
            )));
        }
        if let Some((i, d)) = self.demos.iter().enumerate().find(|(_, d)| d.len() < n) {
            return Err(LasaError::InvalidArgument(format!(
                "demonstration {i} has {} samples, fewer than the {n} requested",
                d.len()
            )));
        }
        let mut factor_sum = 0.0;
        let demos: Vec<Demo> = self
            .demos
            .iter()
            .map(|d| {
                let last = d.len() - 1;
                let idx: Vec<usize> = (0..n).map(|i| (i * last + (n - 1) / 2) / (n - 1)).collect();
                let factor = last as f64 / (n - 1) as f64;
                factor_sum += factor;
                pick(d, &idx, d.dt * factor)
            })
            .collect();
        let mean_factor = if demos.is_empty() {
            1.0
        } else {
            factor_sum / demos.len() as f64
        };
        Ok(ShapeData {
            shape: self.shape,
            dt: self.dt * mean_factor,
            demos,
        })
    }

    /// Drops the transient that some recordings begin with (see [`StartTransient`]): where a
    /// demonstration's first sample moves at least `ratio` times faster than the slowest of its
    /// first `window` samples, the samples before that slowest one are removed and the times
    /// shifted so the demonstration starts at `t = 0`. Other demonstrations are unchanged.
    ///
    /// Returns the data and the number of samples removed from each demonstration.
    ///
    /// # Errors
    /// [`LasaError::InvalidArgument`] if `window < 2`, `ratio` is not a finite number above 1,
    /// or [`ShapeData::check_lengths`] fails.
    ///
    /// ```
    /// use lasa_data::{Shape, StartTransient};
    /// let raw = lasa_data::load(Shape::WShape)?;
    /// let (trimmed, removed) = raw.trim_start_transients(&StartTransient::default())?;
    /// assert_eq!(removed[2], 11); // WShape's third recording starts mid-motion
    /// assert_eq!(removed[0], 0);
    /// assert_eq!(trimmed.demos[2].pos[0], raw.demos[2].pos[11]);
    /// # Ok::<(), lasa_data::LasaError>(())
    /// ```
    pub fn trim_start_transients(
        &self,
        rule: &StartTransient,
    ) -> Result<(ShapeData, Vec<usize>), LasaError> {
        self.check_lengths()?;
        if rule.window < 2 || !(rule.ratio.is_finite() && rule.ratio > 1.0) {
            return Err(LasaError::InvalidArgument(format!(
                "start-transient rule needs a window of at least 2 samples and a finite ratio \
                 above 1, got window {} and ratio {}",
                rule.window, rule.ratio
            )));
        }
        let speed = |v: &[f64; 2]| v[0].hypot(v[1]);
        let mut removed = Vec::with_capacity(self.demos.len());
        let demos =
            self.demos
                .iter()
                .map(|d| {
                    let head = &d.vel[..rule.window.min(d.len())];
                    let (slowest, min_speed) = head.iter().map(speed).enumerate().fold(
                        (0, f64::INFINITY),
                        |best, (k, s)| {
                            if s < best.1 { (k, s) } else { best }
                        },
                    );
                    let cut = match head.first() {
                        Some(first) if slowest > 0 && speed(first) >= rule.ratio * min_speed => {
                            slowest
                        }
                        _ => 0,
                    };
                    removed.push(cut);
                    let idx: Vec<usize> = (cut..d.len()).collect();
                    let mut kept = pick(d, &idx, d.dt);
                    let t0 = kept.t.first().copied().unwrap_or(0.0);
                    kept.t.iter_mut().for_each(|t| *t -= t0);
                    kept
                })
                .collect();
        Ok((
            ShapeData {
                shape: self.shape,
                dt: self.dt,
                demos,
            },
            removed,
        ))
    }

    /// The demonstrations at the given 0-based indices, in the given order.
    ///
    /// # Errors
    /// [`LasaError::InvalidArgument`] if an index is out of range.
    pub fn select(&self, indices: &[usize]) -> Result<ShapeData, LasaError> {
        let demos = indices
            .iter()
            .map(|&i| {
                self.demos.get(i).cloned().ok_or_else(|| {
                    LasaError::InvalidArgument(format!(
                        "demonstration index {i} out of range (0..{})",
                        self.demos.len()
                    ))
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(ShapeData {
            shape: self.shape,
            dt: self.dt,
            demos,
        })
    }

    /// Splits the demonstrations into training and test sets.
    ///
    /// # Errors
    /// [`LasaError::InvalidArgument`] if the training set would be empty, or an index is out
    /// of range or repeated.
    pub fn split(&self, how: &DemoSplit) -> Result<Split, LasaError> {
        let n = self.demos.len();
        let train: Vec<usize> = match how {
            DemoSplit::All => (0..n).collect(),
            DemoSplit::First(k) => {
                if *k > n {
                    return Err(LasaError::InvalidArgument(format!(
                        "cannot train on the first {k} of {n} demonstrations"
                    )));
                }
                (0..*k).collect()
            }
            DemoSplit::Train(idx) => idx.clone(),
        };
        if train.is_empty() {
            return Err(LasaError::InvalidArgument(
                "the training set is empty".into(),
            ));
        }
        let mut used = vec![false; n];
        for &i in &train {
            match used.get_mut(i) {
                None => {
                    return Err(LasaError::InvalidArgument(format!(
                        "demonstration index {i} out of range (0..{n})"
                    )));
                }
                Some(true) => {
                    return Err(LasaError::InvalidArgument(format!(
                        "demonstration index {i} listed twice"
                    )));
                }
                Some(u) => *u = true,
            }
        }
        let test: Vec<usize> = (0..n).filter(|&i| !used[i]).collect();
        Ok(Split {
            train: self.select(&train)?,
            test: self.select(&test)?,
        })
    }

    /// All samples of all demonstrations as training pairs (x, ẋ), demonstrations
    /// concatenated in order. (Positions and velocities are gathered separately: for
    /// hand-built data, see [`ShapeData::check_lengths`].)
    pub fn training_pairs(&self) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
        let x = self
            .demos
            .iter()
            .flat_map(|d| d.pos.iter().copied())
            .collect();
        let xdot = self
            .demos
            .iter()
            .flat_map(|d| d.vel.iter().copied())
            .collect();
        (x, xdot)
    }

    /// [`ShapeData::training_pairs`] flattened row-major: two `N × 2` matrices as
    /// `[x0, y0, x1, y1, …]` and `[ẋ0, ẏ0, …]`, ready for a batched matrix.
    ///
    /// ```
    /// # use lasa_data::{Demo, Shape, ShapeData};
    /// let demo = Demo {
    ///     pos: vec![[1.0, 2.0], [0.0, 0.0]],
    ///     vel: vec![[-1.0, -2.0], [0.0, 0.0]],
    ///     acc: vec![[0.0; 2]; 2],
    ///     t: vec![0.0, 1.0],
    ///     dt: 1.0,
    /// };
    /// let data = ShapeData { shape: Shape::Line, dt: 1.0, demos: vec![demo] };
    /// let (x, xdot) = data.training_pairs_flat();
    /// assert_eq!(x, [1.0, 2.0, 0.0, 0.0]);
    /// assert_eq!(xdot, [-1.0, -2.0, 0.0, 0.0]);
    /// ```
    pub fn training_pairs_flat(&self) -> (Vec<f64>, Vec<f64>) {
        let (x, xdot) = self.training_pairs();
        (x.into_flattened(), xdot.into_flattened())
    }
}

/// The samples of `d` at `idx`, with time step `dt`.
fn pick(d: &Demo, idx: &[usize], dt: f64) -> Demo {
    Demo {
        pos: idx.iter().map(|&i| d.pos[i]).collect(),
        vel: idx.iter().map(|&i| d.vel[i]).collect(),
        acc: idx.iter().map(|&i| d.acc[i]).collect(),
        t: idx.iter().map(|&i| d.t[i]).collect(),
        dt,
    }
}
