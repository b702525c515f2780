//! Spectral normalisation of the weights (power iteration, W / max(1, σ̂ / c)), the effective
//! parameters it produces, and the Lipschitz bound of the field.

use std::sync::atomic::Ordering;

use super::{LAYER_NORM_EPS, Layer, NEXT_VERSION, Network, weight_indices};
use crate::few_rows::pack_panels;
use crate::matrix::Matrix;

impl Network {
    /// Runs `iterations` power-iteration steps per weight matrix from the stored vectors and
    /// refreshes the normalised weights (a no-op without spectral normalisation). Call it after
    /// each optimiser step when training with spectral normalisation.
    pub fn update_spectral_norm(&mut self) {
        let Some(sn) = self.spec.spectral_norm else {
            return;
        };
        for (k, i) in weight_indices(&self.layers).enumerate() {
            let t = self.tensors[i];
            let w = &self.params[t.offset..t.offset + t.len()];
            let (u, v) = &mut self.sn_vectors[k];
            for _ in 0..sn.iterations {
                // v ← Wᵀu / ‖Wᵀu‖, u ← W v / ‖W v‖ (W is rows × cols).
                for (j, vj) in v.iter_mut().enumerate() {
                    *vj = (0..t.rows).map(|r| w[r * t.cols + j] * u[r]).sum();
                }
                normalise(v);
                for (r, ur) in u.iter_mut().enumerate() {
                    *ur = (0..t.cols).map(|j| w[r * t.cols + j] * v[j]).sum();
                }
                normalise(u);
            }
        }
        self.refresh_effective();
    }

    pub(super) fn refresh_effective(&mut self) {
        self.version = NEXT_VERSION.fetch_add(1, Ordering::Relaxed);
        self.effective.copy_from_slice(&self.params);
        self.normalise_spectrally();
        for i in weight_indices(&self.layers) {
            let t = self.tensors[i];
            let range = t.offset..t.offset + t.len();
            pack_panels(
                &self.effective[range.clone()],
                t.rows,
                t.cols,
                &mut self.panels[range],
            );
        }
    }

    /// `effective ← params` with each weight divided by max(1, σ̂ / c) (a no-op without
    /// spectral normalisation).
    fn normalise_spectrally(&mut self) {
        let Some(sn) = self.spec.spectral_norm else {
            return;
        };
        for (k, i) in weight_indices(&self.layers).enumerate() {
            let t = self.tensors[i];
            let w = &self.params[t.offset..t.offset + t.len()];
            let (u, v) = &self.sn_vectors[k];
            let sigma = sigma_hat(w, u, v);
            if sigma > sn.coefficient {
                let s = sn.coefficient * sigma.powf(-1.0) + 0.0;
                for (e, x) in self.effective[t.offset..t.offset + t.len()]
                    .iter_mut()
                    .zip(w)
                {
                    *e = s * x;
                }
            }
        }
    }

    /// An upper bound on the Lipschitz constant of x ↦ v(t, x), uniform in t, in the Euclidean
    /// norm: Π over layers of (activation Lipschitz × exact largest singular value of the
    /// (normalised) weight, via faer's SVD; only the x rows of the first weight), with residual
    /// blocks contributing 1 + L_block and each layer norm ‖γ‖_∞ / √ε.
    pub fn lipschitz_bound(&self) -> f64 {
        let lact = self.spec.activation.lipschitz();
        let d = self.spec.input_dim;
        let mut bound = 1.0;
        for (li, layer) in self.layers.iter().enumerate() {
            let norm = |w: usize, rows: Option<usize>| {
                let t = self.tensors[w];
                let r = rows.unwrap_or(t.rows);
                let m =
                    Matrix::from_slice(r, t.cols, &self.effective[t.offset..t.offset + r * t.cols]);
                let s = m
                    .as_faer()
                    .singular_values()
                    .map_or(f64::INFINITY, |s| s.first().copied().unwrap_or(0.0));
                crate::matrix::clear_upper_vector_state();
                s
            };
            match *layer {
                Layer::Dense { w, act, .. } => {
                    let s = norm(w, if li == 0 { Some(d) } else { None });
                    bound *= if act { lact * s } else { s };
                }
                Layer::Residual { w, .. } => bound *= 1.0 + lact * norm(w, None),
                Layer::ResidualLn { gamma, w, .. } => {
                    let t = self.tensors[gamma];
                    let g = self.effective[t.offset..t.offset + t.len()]
                        .iter()
                        .fold(0.0_f64, |m, x| m.max(x.abs()));
                    bound *= 1.0 + lact * norm(w, None) * g / LAYER_NORM_EPS.sqrt();
                }
            }
        }
        bound
    }
}

pub(super) fn sigma_hat(w: &[f64], u: &[f64], v: &[f64]) -> f64 {
    let cols = v.len();
    w.iter()
        .enumerate()
        .map(|(idx, x)| x * (u[idx / cols] * v[idx % cols]))
        .sum()
}

fn normalise(x: &mut [f64]) {
    let n = x.iter().map(|a| a * a).sum::<f64>().sqrt();
    if n > 0.0 {
        x.iter_mut().for_each(|a| *a /= n);
    }
}

pub(super) fn normalised(mut x: Vec<f64>) -> Vec<f64> {
    normalise(&mut x);
    x
}
