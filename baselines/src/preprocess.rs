//! The official SDS-EF release's LASA preprocessing (`euclideanizing_flows/data_utils.py`),
//! reimplemented on row-major data as an option for the comparison.
//!
//! Per demonstration (positions only; the file's velocities are not used):
//! 1. subsample: keep every `downsample`-th sample (4) → T′ samples;
//! 2. smooth each axis with a Savitzky–Golay filter of polynomial order 3 and window
//!    w = 2⌊(25 T′/150)/2⌋ + 1 (the release's heuristic), edges handled as SciPy's
//!    `mode="interp"` (the polynomial fitted to the first/last window is evaluated there);
//! 3. cut `start_cut` (10) samples at the start and `end_cut` (5) at the end;
//! 4. trim: with forward-difference speeds ‖Δx‖/dt′, keep samples from the first to one past
//!    the last whose speed exceeds `tol_cutting` · 150 / T′ (tol 1), i.e. drop the resting
//!    parts;
//! 5. smooth again (same window);
//! 6. shift the demonstration so its last sample is the origin.
//!
//! Then over all demonstrations together, per axis: scaling = 1/(max − min), translation =
//! −min/(max − min) − 0.5, x ← x ⊙ scaling + translation, so each axis spans exactly
//! [−0.5, 0.5] (the aspect ratio is **not** kept) and every demonstration ends at
//! x* = translation. Velocities are forward differences (x_{k+1} − x_k)/dt′ with a zero
//! appended at the end, and dt′ = round(4 dt, 2 decimals) (0.02 s for LASA).

use serde::{Deserialize, Serialize};

use crate::demo::Demonstration;
use crate::error::BaselineError;

/// Settings of [`official_lasa_preprocessing`]; the defaults are the release's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OfficialPreprocessing {
    /// Keep every n-th sample (4).
    pub downsample: usize,
    /// Samples cut at the start after the first smoothing (10).
    pub start_cut: usize,
    /// Samples cut at the end after the first smoothing (5).
    pub end_cut: usize,
    /// Speed threshold factor of the trimming (1).
    pub tol_cutting: f64,
    /// Savitzky–Golay polynomial order (3).
    pub poly_order: usize,
}

impl Default for OfficialPreprocessing {
    fn default() -> Self {
        Self {
            downsample: 4,
            start_cut: 10,
            end_cut: 5,
            tol_cutting: 1.0,
            poly_order: 3,
        }
    }
}

/// Demonstrations after [`official_lasa_preprocessing`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Preprocessed {
    /// Dimension d.
    pub dim: usize,
    /// The new time step dt′ = round(downsample · dt, 2 decimals).
    pub dt: f64,
    /// Positions per demonstration, `Tₙ × d` row-major.
    pub positions: Vec<Vec<f64>>,
    /// Velocities per demonstration (forward differences, last row zero).
    pub velocities: Vec<Vec<f64>>,
    /// Per-axis scale applied after the shift (1/(max − min)).
    pub scaling: Vec<f64>,
    /// Per-axis translation applied after scaling; also the common goal x*.
    pub translation: Vec<f64>,
}

impl Preprocessed {
    /// The demonstrations as slices.
    pub fn demonstrations(&self) -> Vec<Demonstration<'_>> {
        self.positions
            .iter()
            .zip(&self.velocities)
            .map(|(p, v)| Demonstration::new(p, v, self.dt))
            .collect()
    }

    /// The common goal x* (every demonstration's last sample).
    pub fn goal(&self) -> &[f64] {
        &self.translation
    }
}

/// Savitzky–Golay smoothing of one sequence: at each sample, the least-squares polynomial of
/// degree `order` over a window of `window` samples (centred where possible, shifted inward at
/// the edges) evaluated at that sample.
///
/// # Errors
/// [`BaselineError::InvalidArgument`] if `window` is even, not larger than `order`, or longer
/// than the sequence.
pub fn savitzky_golay(
    values: &[f64],
    window: usize,
    order: usize,
) -> Result<Vec<f64>, BaselineError> {
    let n = values.len();
    if window.is_multiple_of(2) || window <= order || window > n {
        return Err(BaselineError::InvalidArgument(format!(
            "Savitzky–Golay window {window} (order {order}) for {n} samples"
        )));
    }
    let half = window / 2;
    let p = order + 1;
    let mut out = vec![0.0; n];
    for (i, o) in out.iter_mut().enumerate() {
        let w0 = i.saturating_sub(half).min(n - window);
        let centre = (w0 + half) as f64;
        let scale = half.max(1) as f64;
        // Normal equations in the local coordinate τ = (k − centre)/half ∈ [−1, 1].
        let mut a = vec![0.0; p * p];
        let mut b = vec![0.0; p];
        for (k, &value) in values.iter().enumerate().skip(w0).take(window) {
            let tau = (k as f64 - centre) / scale;
            let pw: Vec<f64> = (0..2 * p).map(|e| tau.powi(e as i32)).collect();
            for r in 0..p {
                b[r] += pw[r] * value;
                for c in 0..p {
                    a[r * p + c] += pw[r + c];
                }
            }
        }
        if neural_field::dense::solve(&a, &mut b, p).is_none() {
            return Err(BaselineError::Numerical(
                "Savitzky–Golay normal equations are singular".into(),
            ));
        }
        let tau = (i as f64 - centre) / scale;
        *o = b
            .iter()
            .enumerate()
            .map(|(e, c)| c * tau.powi(e as i32))
            .sum();
    }
    Ok(out)
}

fn smooth_rows(
    x: &[f64],
    dim: usize,
    window: usize,
    order: usize,
) -> Result<Vec<f64>, BaselineError> {
    let t = x.len() / dim;
    let mut out = vec![0.0; x.len()];
    for i in 0..dim {
        let axis: Vec<f64> = (0..t).map(|k| x[k * dim + i]).collect();
        for (k, v) in savitzky_golay(&axis, window, order)?
            .into_iter()
            .enumerate()
        {
            out[k * dim + i] = v;
        }
    }
    Ok(out)
}

/// The official release's LASA preprocessing (see the module docs), on raw row-major positions
/// (`Tₙ × d` per demonstration, e.g. LASA's mm) sampled every `dt`.
///
/// # Errors
/// [`BaselineError::InvalidArgument`] for no demonstrations, a bad `dt` or settings, or a
/// demonstration too short for the window, the cuts or the trimming;
/// [`BaselineError::InvalidDemo`] for a malformed or constant one.
pub fn official_lasa_preprocessing(
    positions: &[&[f64]],
    dim: usize,
    dt: f64,
    settings: &OfficialPreprocessing,
) -> Result<Preprocessed, BaselineError> {
    if positions.is_empty() || dim == 0 {
        return Err(BaselineError::InvalidArgument(
            "no demonstrations or zero dimension".into(),
        ));
    }
    if settings.downsample == 0
        || !(settings.tol_cutting.is_finite() && settings.tol_cutting >= 0.0)
    {
        return Err(BaselineError::InvalidConfig(
            "downsample must be ≥ 1 and tol_cutting ≥ 0".into(),
        ));
    }
    let new_dt = (dt * settings.downsample as f64 * 100.0).round() / 100.0;
    if !(dt.is_finite() && dt > 0.0 && new_dt > 0.0) {
        return Err(BaselineError::InvalidArgument(format!(
            "dt = {dt} (rounded subsampled dt {new_dt})"
        )));
    }
    let mut shifted = Vec::with_capacity(positions.len());
    for (n, pos) in positions.iter().enumerate() {
        let bad = |problem: String| BaselineError::InvalidDemo { demo: n, problem };
        if !pos.len().is_multiple_of(dim) || pos.iter().any(|v| !v.is_finite()) {
            return Err(bad("positions are not finite rows of d values".into()));
        }
        let sub: Vec<f64> = pos
            .chunks_exact(dim)
            .step_by(settings.downsample)
            .flatten()
            .copied()
            .collect();
        let t_sub = sub.len() / dim;
        let window = 2 * ((25.0 * t_sub as f64 / 150.0 / 2.0).floor() as usize) + 1;
        let smooth =
            smooth_rows(&sub, dim, window, settings.poly_order).map_err(|e| bad(e.to_string()))?;
        if t_sub <= settings.start_cut + settings.end_cut + 1 {
            return Err(bad(format!(
                "{t_sub} samples after subsampling, too few for the cuts"
            )));
        }
        let cut = &smooth[settings.start_cut * dim..(t_sub - settings.end_cut) * dim];
        let t_cut = cut.len() / dim;
        let thresh = settings.tol_cutting * 150.0 / t_sub as f64;
        let fast: Vec<usize> = (0..t_cut - 1)
            .filter(|&k| {
                let v2: f64 = (0..dim)
                    .map(|i| ((cut[(k + 1) * dim + i] - cut[k * dim + i]) / new_dt).powi(2))
                    .sum();
                v2.sqrt() > thresh
            })
            .collect();
        let (Some(&first), Some(&last)) = (fast.first(), fast.last()) else {
            return Err(bad(
                "no sample moves faster than the trimming threshold".into()
            ));
        };
        let trimmed = &cut[first * dim..(last + 2).min(t_cut) * dim];
        let mut again = smooth_rows(trimmed, dim, window, settings.poly_order)
            .map_err(|e| bad(e.to_string()))?;
        let end: Vec<f64> = again[again.len() - dim..].to_vec();
        again
            .chunks_exact_mut(dim)
            .for_each(|r| r.iter_mut().zip(&end).for_each(|(a, b)| *a -= b));
        shifted.push(again);
    }
    let mut scaling = vec![0.0; dim];
    let mut translation = vec![0.0; dim];
    for i in 0..dim {
        let (lo, hi) = shifted
            .iter()
            .flat_map(|d| d.chunks_exact(dim).map(move |r| r[i]))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        if hi - lo <= 0.0 {
            return Err(BaselineError::InvalidDemo {
                demo: 0,
                problem: format!("axis {i} is constant over all demonstrations"),
            });
        }
        scaling[i] = 1.0 / (hi - lo);
        translation[i] = -lo / (hi - lo) - 0.5;
    }
    let mut out_pos = Vec::new();
    let mut out_vel = Vec::new();
    for mut d in shifted {
        d.chunks_exact_mut(dim).for_each(|r| {
            r.iter_mut()
                .enumerate()
                .for_each(|(i, v)| *v = *v * scaling[i] + translation[i])
        });
        let t = d.len() / dim;
        let mut v = vec![0.0; d.len()];
        for k in 0..t - 1 {
            for i in 0..dim {
                v[k * dim + i] = (d[(k + 1) * dim + i] - d[k * dim + i]) / new_dt;
            }
        }
        out_pos.push(d);
        out_vel.push(v);
    }
    Ok(Preprocessed {
        dim,
        dt: new_dt,
        positions: out_pos,
        velocities: out_vel,
        scaling,
        translation,
    })
}
