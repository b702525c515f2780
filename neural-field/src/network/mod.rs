//! Velocity-field networks v(t, x): ℝᵈ × [0, 1] → ℝᵈ fed the row `[x, t]`, with forward tangents.

use std::sync::atomic::AtomicU64;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod eval;
mod on_tape;
mod spec;
mod spectral;

pub use eval::Workspace;
pub use on_tape::NetParams;
pub use spec::{Architecture, Init, LAYER_NORM_EPS, NetworkError, NetworkSpec, SpectralNorm};
use spec::{Layer, Tensor, layout, weight_indices};
use spectral::normalised;

/// A velocity field v(t, x) as a small network, with parameters as one flat vector.
///
/// ```
/// use neural_field::{Activation, Network, NetworkSpec, Workspace};
/// let net = Network::new(NetworkSpec::mlp(2, 3, 64, Activation::Tanh)).unwrap();
/// let mut ws = Workspace::new(&net);
/// let (mut v, mut jac) = ([0.0; 2], [0.0; 4]);
/// net.eval(&[0.1, -0.2], 0.5, &mut v, &mut ws);
/// net.jacobian(&[0.1, -0.2], 0.5, &mut jac, &mut ws); // Dv, row-major 2×2
/// assert!(v.iter().chain(&jac).all(|x| x.is_finite()));
/// ```
#[derive(Clone, Debug)]
pub struct Network {
    spec: NetworkSpec,
    tensors: Vec<Tensor>,
    layers: Vec<Layer>,
    params: Vec<f64>,
    /// Parameters after spectral normalisation (equal to `params` without it).
    effective: Vec<f64>,
    /// The effective weight matrices as column panels for the few-row product (at each
    /// weight tensor's offset; other entries unused).
    panels: Vec<f64>,
    /// Power-iteration vectors (u, v) per weight matrix, in `weight_indices` order.
    sn_vectors: Vec<(Vec<f64>, Vec<f64>)>,
    max_width: usize,
    /// Identifies the effective parameter values (see [`Network::version`]).
    version: u64,
}

/// Source of [`Network::version`] values, unique within the process.
static NEXT_VERSION: AtomicU64 = AtomicU64::new(1);

impl Network {
    /// Builds and initialises a network from its spec.
    ///
    /// # Errors
    /// [`NetworkError::InvalidSpec`] for zero sizes or a bad spectral-norm setting.
    pub fn new(spec: NetworkSpec) -> Result<Self, NetworkError> {
        let (tensors, layers) = layout(&spec)?;
        let n: usize = tensors.iter().map(|t| t.len()).sum();
        let mut params = vec![0.0; n];
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        for layer in &layers {
            let (w, b) = match *layer {
                Layer::Dense { w, b, .. } | Layer::Residual { w, b } => (w, b),
                Layer::ResidualLn { gamma, w, b, .. } => {
                    let g = tensors[gamma];
                    params[g.offset..g.offset + g.len()].fill(1.0);
                    (w, b)
                }
            };
            let (tw, tb) = (tensors[w], tensors[b]);
            let bound = 1.0 / (tw.rows as f64).sqrt();
            for p in &mut params[tw.offset..tw.offset + tw.len()] {
                *p = rng.random_range(-bound..bound);
            }
            for p in &mut params[tb.offset..tb.offset + tb.len()] {
                *p = rng.random_range(-bound..bound);
            }
        }
        if spec.init == Init::ZeroField
            && let Some(Layer::Dense { w, b, .. }) = layers.last()
        {
            for t in [tensors[*w], tensors[*b]] {
                params[t.offset..t.offset + t.len()].fill(0.0);
            }
        }
        let max_width = tensors
            .iter()
            .map(|t| t.cols.max(t.rows))
            .max()
            .unwrap_or(1);
        let sn_vectors = if spec.spectral_norm.is_some() {
            weight_indices(&layers)
                .map(|i| {
                    let t = tensors[i];
                    let u: Vec<f64> = (0..t.rows).map(|_| rng.random_range(-1.0..1.0)).collect();
                    (normalised(u), vec![0.0; t.cols])
                })
                .collect()
        } else {
            Vec::new()
        };
        let mut net = Self {
            spec,
            tensors,
            layers,
            effective: params.clone(),
            panels: params.clone(),
            params,
            sn_vectors,
            max_width,
            version: 0,
        };
        net.update_spectral_norm();
        net.refresh_effective();
        Ok(net)
    }

    /// Restores a network from a spec and parameter values (and power-iteration vectors when
    /// the spec has spectral normalisation; `None` runs fresh power iterations).
    ///
    /// # Errors
    /// On an invalid spec, a wrong parameter count or non-finite values.
    pub fn from_parts(
        spec: NetworkSpec,
        params: &[f64],
        sn_vectors: Option<Vec<(Vec<f64>, Vec<f64>)>>,
    ) -> Result<Self, NetworkError> {
        let mut net = Self::new(spec)?;
        net.try_set_params(params)?;
        match sn_vectors {
            Some(vecs) if spec.spectral_norm.is_some() => {
                let widx: Vec<usize> = weight_indices(&net.layers).collect();
                let ok = vecs.len() == widx.len()
                    && vecs.iter().zip(&widx).all(|((u, v), &i)| {
                        u.len() == net.tensors[i].rows && v.len() == net.tensors[i].cols
                    })
                    && vecs
                        .iter()
                        .all(|(u, v)| u.iter().chain(v).all(|x| x.is_finite()));
                if !ok {
                    return Err(NetworkError::InvalidSpec(
                        "spectral-norm vectors do not match the architecture".into(),
                    ));
                }
                net.sn_vectors = vecs;
                net.refresh_effective();
            }
            _ => net.update_spectral_norm(),
        }
        Ok(net)
    }

    /// The spec this network was built from.
    pub fn spec(&self) -> &NetworkSpec {
        &self.spec
    }

    /// State dimension d.
    pub fn dim(&self) -> usize {
        self.spec.input_dim
    }

    /// The widest layer (its larger side): what sets the size of the activations per row.
    pub fn max_width(&self) -> usize {
        self.max_width
    }

    /// Output dimension p (d for a velocity field).
    pub fn output_dim(&self) -> usize {
        self.spec.outputs()
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// The flat parameter vector (tensor by tensor, each row-major; weights are fan_in × fan_out,
    /// biases 1 × fan_out, layer by layer from input to output).
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// The power-iteration vectors (u, v) of each weight matrix (empty without spectral norm).
    pub fn spectral_vectors(&self) -> &[(Vec<f64>, Vec<f64>)] {
        &self.sn_vectors
    }

    /// Replaces the parameters (spectral-norm vectors are kept; see
    /// [`Network::update_spectral_norm`]).
    ///
    /// # Panics
    /// If `params.len() != self.num_params()` (use [`Network::try_set_params`] for data).
    #[track_caller]
    pub fn set_params(&mut self, params: &[f64]) {
        assert_eq!(
            params.len(),
            self.params.len(),
            "set_params: wrong parameter count"
        );
        self.params.copy_from_slice(params);
        self.refresh_effective();
    }

    /// Replaces the parameters after checking their count and finiteness.
    ///
    /// # Errors
    /// [`NetworkError::ParamCount`] or [`NetworkError::NonFinite`].
    pub fn try_set_params(&mut self, params: &[f64]) -> Result<(), NetworkError> {
        if params.len() != self.params.len() {
            return Err(NetworkError::ParamCount {
                expected: self.params.len(),
                found: params.len(),
            });
        }
        if let Some(index) = params.iter().position(|x| !x.is_finite()) {
            return Err(NetworkError::NonFinite { index });
        }
        self.set_params(params);
        Ok(())
    }

    /// An identifier of the current effective parameters: it changes whenever they do (every
    /// [`Network::set_params`] or spectral-norm update draws a new one, unique within the
    /// process), and clones share it. Equal versions therefore mean equal parameters, so
    /// callers can cache values computed from the network.
    pub fn version(&self) -> u64 {
        self.version
    }

    fn tensor(&self, i: usize) -> &[f64] {
        let t = self.tensors[i];
        &self.effective[t.offset..t.offset + t.len()]
    }
}
