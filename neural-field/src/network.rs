//! Velocity-field networks v(t, x): ℝᵈ × [0, 1] → ℝᵈ fed the row `[x, t]`, with forward tangents.

use crate::activation::Activation;
use crate::few_rows::{self, FEW_ROWS, matmul_few_rows, on_worker, pack_panels};
use crate::matrix::Matrix;
use crate::tape::{Gradients, Tape, Var};
use faer::Accum;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicU64, Ordering};

/// The ε inside layer normalisation's √(σ² + ε).
pub const LAYER_NORM_EPS: f64 = 1e-5;

/// Network shape. Every variant maps the input row `[x, t]` (d + 1 entries) to ℝᵈ.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Architecture {
    /// FC-n: `hidden_layers` dense layers of `width` units with the activation, then a linear
    /// output layer. The paper's default is FC-3 × 512; the project's is 3 × 64.
    Mlp {
        /// Number of hidden (activated) layers, ≥ 1.
        hidden_layers: usize,
        /// Units per hidden layer, ≥ 1.
        width: usize,
    },
    /// ResNet-n: a linear input projection to `width`, `blocks` residual blocks
    /// h ← h + σ(h W + b), then a linear output layer (paper: ResNet-8 × 512, ResNet-10 × 512).
    ResNet {
        /// Number of residual blocks, ≥ 1.
        blocks: usize,
        /// Width of the residual stream, ≥ 1.
        width: usize,
    },
    /// ResNet-LN: as [`Architecture::ResNet`] with pre-normalised blocks
    /// h ← h + σ((LN(h) ⊙ γ + β) W + b), LN the row-wise layer norm (ε = 1e-5).
    ResNetLn {
        /// Number of residual blocks, ≥ 1.
        blocks: usize,
        /// Width of the residual stream, ≥ 2.
        width: usize,
    },
}

/// Parameter initialisation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Init {
    /// Every weight and bias ~ U(−1/√fan_in, 1/√fan_in) (seeded ChaCha8); LN gains 1, shifts 0.
    Default,
    /// As `Default`, but the output layer is zero: v ≡ 0, so the flow starts as the identity.
    ZeroField,
}

/// Spectral normalisation of every weight matrix: W ↦ W / max(1, σ̂(W) / c), where
/// σ̂ = uᵀ W v is the power-iteration estimate of the largest singular value with stored unit
/// vectors u, v (treated as constants by autodiff, as in Miyato et al. 2018).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpectralNorm {
    /// The per-layer bound c > 0 on σ̂.
    pub coefficient: f64,
    /// Power-iteration steps per [`Network::update_spectral_norm`] call (≥ 1).
    pub iterations: usize,
}

/// Everything that determines a network except its parameter values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetworkSpec {
    /// Shape.
    pub architecture: Architecture,
    /// Hidden activation.
    pub activation: Activation,
    /// State dimension d (input row `[x, t]` has d + 1 entries, output d).
    pub input_dim: usize,
    /// Seed of the initialisation.
    pub seed: u64,
    /// Initialisation scheme.
    pub init: Init,
    /// Optional spectral normalisation.
    pub spectral_norm: Option<SpectralNorm>,
}

impl NetworkSpec {
    /// An MLP spec with default init, seed 0 and no spectral normalisation.
    pub fn mlp(
        input_dim: usize,
        hidden_layers: usize,
        width: usize,
        activation: Activation,
    ) -> Self {
        Self {
            architecture: Architecture::Mlp {
                hidden_layers,
                width,
            },
            activation,
            input_dim,
            seed: 0,
            init: Init::Default,
            spectral_norm: None,
        }
    }
}

/// Errors building or restoring a network.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum NetworkError {
    /// A spec field is out of range.
    #[error("invalid network spec: {0}")]
    InvalidSpec(String),
    /// The parameter vector's length does not match the architecture.
    #[error("parameter count {found} does not match the architecture ({expected})")]
    ParamCount {
        /// What the architecture needs.
        expected: usize,
        /// What was supplied.
        found: usize,
    },
    /// A parameter is NaN or infinite.
    #[error("parameter {index} is not finite")]
    NonFinite {
        /// Flat index of the first offending entry.
        index: usize,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Tensor {
    offset: usize,
    rows: usize,
    cols: usize,
}

impl Tensor {
    fn len(self) -> usize {
        self.rows * self.cols
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Layer {
    /// z = h W + b, then σ if `act`.
    Dense { w: usize, b: usize, act: bool },
    /// h ← h + σ(h W + b).
    Residual { w: usize, b: usize },
    /// h ← h + σ((LN(h) ⊙ γ + β) W + b).
    ResidualLn {
        gamma: usize,
        beta: usize,
        w: usize,
        b: usize,
    },
}

fn layout(spec: &NetworkSpec) -> Result<(Vec<Tensor>, Vec<Layer>), NetworkError> {
    let d = spec.input_dim;
    if d == 0 {
        return Err(NetworkError::InvalidSpec("input_dim must be ≥ 1".into()));
    }
    if let Some(sn) = spec.spectral_norm
        && (!(sn.coefficient > 0.0 && sn.coefficient.is_finite()) || sn.iterations == 0)
    {
        return Err(NetworkError::InvalidSpec(
            "spectral norm needs coefficient > 0 and iterations ≥ 1".into(),
        ));
    }
    let mut tensors = Vec::new();
    let mut offset = 0;
    let mut add = |rows: usize, cols: usize| {
        tensors.push(Tensor { offset, rows, cols });
        offset += rows * cols;
        tensors.len() - 1
    };
    let mut layers = Vec::new();
    match spec.architecture {
        Architecture::Mlp {
            hidden_layers,
            width,
        } => {
            if hidden_layers == 0 || width == 0 {
                return Err(NetworkError::InvalidSpec(
                    "MLP needs hidden_layers ≥ 1 and width ≥ 1".into(),
                ));
            }
            let mut fan_in = d + 1;
            for _ in 0..hidden_layers {
                let (w, b) = (add(fan_in, width), add(1, width));
                layers.push(Layer::Dense { w, b, act: true });
                fan_in = width;
            }
            let (w, b) = (add(width, d), add(1, d));
            layers.push(Layer::Dense { w, b, act: false });
        }
        Architecture::ResNet { blocks, width } | Architecture::ResNetLn { blocks, width } => {
            let ln = matches!(spec.architecture, Architecture::ResNetLn { .. });
            if blocks == 0 || width == 0 || (ln && width < 2) {
                return Err(NetworkError::InvalidSpec(
                    "ResNet needs blocks ≥ 1 and width ≥ 1 (≥ 2 with layer norm)".into(),
                ));
            }
            let (w, b) = (add(d + 1, width), add(1, width));
            layers.push(Layer::Dense { w, b, act: false });
            for _ in 0..blocks {
                if ln {
                    let (gamma, beta) = (add(1, width), add(1, width));
                    let (w, b) = (add(width, width), add(1, width));
                    layers.push(Layer::ResidualLn { gamma, beta, w, b });
                } else {
                    let (w, b) = (add(width, width), add(1, width));
                    layers.push(Layer::Residual { w, b });
                }
            }
            let (w, b) = (add(width, d), add(1, d));
            layers.push(Layer::Dense { w, b, act: false });
        }
    }
    Ok((tensors, layers))
}

/// Indices of the weight matrices (the tensors spectral normalisation acts on).
fn weight_indices(layers: &[Layer]) -> Vec<usize> {
    layers
        .iter()
        .map(|l| match *l {
            Layer::Dense { w, .. } | Layer::Residual { w, .. } | Layer::ResidualLn { w, .. } => w,
        })
        .collect()
}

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
                .into_iter()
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
                let widx = weight_indices(&net.layers);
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

    /// Runs `iterations` power-iteration steps per weight matrix from the stored vectors and
    /// refreshes the normalised weights (a no-op without spectral normalisation). Call it after
    /// each optimiser step when training with spectral normalisation.
    pub fn update_spectral_norm(&mut self) {
        let Some(sn) = self.spec.spectral_norm else {
            return;
        };
        for (k, i) in weight_indices(&self.layers).into_iter().enumerate() {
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

    /// An identifier of the current effective parameters: it changes whenever they do (every
    /// [`Network::set_params`] or spectral-norm update draws a new one, unique within the
    /// process), and clones share it. Equal versions therefore mean equal parameters, so
    /// callers can cache values computed from the network.
    pub fn version(&self) -> u64 {
        self.version
    }

    fn refresh_effective(&mut self) {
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
        for (k, i) in weight_indices(&self.layers).into_iter().enumerate() {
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

    fn tensor(&self, i: usize) -> &[f64] {
        let t = self.tensors[i];
        &self.effective[t.offset..t.offset + t.len()]
    }

    /// Puts the parameters on `tape` as leaves (one per tensor), with spectral normalisation
    /// applied on the tape when enabled.
    pub fn params_on_tape(&self, tape: &mut Tape) -> NetParams {
        let leaves: Vec<Var> = self
            .tensors
            .iter()
            .map(|t| {
                tape.leaf(Matrix::from_slice(
                    t.rows,
                    t.cols,
                    &self.params[t.offset..t.offset + t.len()],
                ))
            })
            .collect();
        let mut effective = leaves.clone();
        if let Some(sn) = self.spec.spectral_norm {
            for (k, i) in weight_indices(&self.layers).into_iter().enumerate() {
                let t = self.tensors[i];
                let (u, v) = &self.sn_vectors[k];
                let w = &self.params[t.offset..t.offset + t.len()];
                if sigma_hat(w, u, v) > sn.coefficient {
                    let mut uv = Matrix::zeros(t.rows, t.cols);
                    for (r, ur) in u.iter().enumerate() {
                        for (x, vc) in uv.row_mut(r).iter_mut().zip(v) {
                            *x = ur * vc;
                        }
                    }
                    let uv = tape.constant(uv);
                    let prod = tape.mul(leaves[i], uv);
                    let sigma = tape.sum(prod);
                    let inv = tape.powf_unchecked(sigma, -1.0);
                    let s = tape.affine(inv, sn.coefficient, 0.0);
                    effective[i] = tape.scale_by(leaves[i], s);
                }
            }
        }
        NetParams { leaves, effective }
    }

    /// The field and its forward tangents on the tape.
    ///
    /// `x` is `B × d`; each tangent `Tᵢ` is `B × d`. Returns `v` (`B × d`, row b = v(t, x_b)) and
    /// `dv[i]` (`B × d`, row b = Dv(t, x_b) · `Tᵢ[b]`, the spatial Jacobian only). Primal and
    /// tangent rows are stacked so each layer is one matrix product; reverse mode through the
    /// result gives parameter gradients of losses containing Dv (reverse over forward).
    ///
    /// # Panics
    /// If the shapes do not match the network's dimension.
    #[track_caller]
    pub fn forward_tape(
        &self,
        tape: &mut Tape,
        p: &NetParams,
        x: Var,
        t: f64,
        tangents: &[Var],
    ) -> (Var, Vec<Var>) {
        let d = self.spec.input_dim;
        let b = tape.value(x).rows();
        assert_eq!(tape.value(x).cols(), d, "forward_tape: x must be B×{d}");
        for tv in tangents {
            assert_eq!(
                tape.value(*tv).shape(),
                (b, d),
                "forward_tape: tangents must be B×d"
            );
        }
        let k = tangents.len();
        let tcol = tape.constant(Matrix::filled(b, 1, t));
        let mut s = tape.stack_cols(&[x, tcol]);
        if k > 0 {
            let zcol = tape.constant(Matrix::zeros(b, 1));
            let mut blocks = vec![s];
            for tv in tangents {
                blocks.push(tape.stack_cols(&[*tv, zcol]));
            }
            s = tape.stack_rows(&blocks);
        }
        let act = self.spec.activation;
        let e = &p.effective;
        for layer in &self.layers {
            match *layer {
                Layer::Dense {
                    w,
                    b: bias,
                    act: has_act,
                } => {
                    let z = tape.linear(s, e[w], e[bias], b);
                    s = if has_act {
                        tape.activation_jvp(z, act, b)
                    } else {
                        z
                    };
                }
                Layer::Residual { w, b: bias } => {
                    let z = tape.linear(s, e[w], e[bias], b);
                    let a = tape.activation_jvp(z, act, b);
                    s = tape.add(s, a);
                }
                Layer::ResidualLn {
                    gamma,
                    beta,
                    w,
                    b: bias,
                } => {
                    let n = layer_norm_jvp(tape, s, b, k);
                    let u = tape.mul_row(n, e[gamma]);
                    let u = tape.add_bias_rows(u, e[beta], 0..b);
                    let z = tape.linear(u, e[w], e[bias], b);
                    let a = tape.activation_jvp(z, act, b);
                    s = tape.add(s, a);
                }
            }
        }
        if k == 0 {
            return (s, Vec::new());
        }
        let v = tape.slice_rows(s, 0, b);
        let dv = (1..=k).map(|i| tape.slice_rows(s, i * b, b)).collect();
        (v, dv)
    }

    /// The field and its full input Jacobian on the tape: returns `v` (`B × d`) and `jac`
    /// (`B × d²`, row b = Dv(t, x_b) row-major), ready for the per-row d × d ops
    /// ([`Tape::rows_matvec`], [`Tape::rows_solve`], …). Uses the d unit tangents eᵢ (column i
    /// of Dv is Dv·eᵢ) and one per-row transpose.
    ///
    /// # Panics
    /// If `x` is not `B × d`.
    #[track_caller]
    pub fn jacobian_tape(&self, tape: &mut Tape, p: &NetParams, x: Var, t: f64) -> (Var, Var) {
        let d = self.spec.input_dim;
        let b = tape.value(x).rows();
        let units: Vec<Var> = (0..d)
            .map(|i| {
                let mut e = Matrix::zeros(b, d);
                for r in 0..b {
                    e.set(r, i, 1.0);
                }
                tape.constant(e)
            })
            .collect();
        let (v, cols) = self.forward_tape(tape, p, x, t, &units);
        // stack_cols gives row b = [Dv e₀, Dv e₁, …] = (Dv)ᵀ row-major.
        let jt = tape.stack_cols(&cols);
        (v, tape.rows_transpose(jt))
    }

    /// v(t, x) for one point into `v_out` (length d), no allocation after the workspace warms up.
    ///
    /// # Panics
    /// If `x` or `v_out` is not of length d.
    #[track_caller]
    pub fn eval(&self, x: &[f64], t: f64, v_out: &mut [f64], ws: &mut Workspace) {
        self.eval_with_tangents(x, t, &[], v_out, &mut [], ws);
    }

    /// v(t, x) and Dv(t, x)·Tᵢ for k tangents (`tangents` and `tangents_out` are k × d
    /// row-major).
    ///
    /// # Panics
    /// If the buffer lengths do not match.
    #[track_caller]
    pub fn eval_with_tangents(
        &self,
        x: &[f64],
        t: f64,
        tangents: &[f64],
        v_out: &mut [f64],
        tangents_out: &mut [f64],
        ws: &mut Workspace,
    ) {
        let d = self.spec.input_dim;
        assert!(
            x.len() == d && v_out.len() == d,
            "eval: x and v_out must have length {d}"
        );
        assert!(
            tangents.len().is_multiple_of(d) && tangents_out.len() == tangents.len(),
            "eval: tangents must be k×{d}"
        );
        let k = tangents.len() / d;
        self.run(
            1,
            k,
            t,
            |blk, _, buf| {
                if blk == 0 {
                    buf[..d].copy_from_slice(x);
                } else {
                    buf[..d].copy_from_slice(&tangents[(blk - 1) * d..blk * d]);
                }
            },
            ws,
        );
        let out = &ws.cur[..(1 + k) * d];
        v_out.copy_from_slice(&out[..d]);
        tangents_out.copy_from_slice(&out[d..]);
    }

    /// v and tangents for `b` points at once on a block-major stack: `input` holds
    /// `[X; T₁; …; T_k]`, each block `b × d` row-major (for one point, `[x, t₁, …, t_k]`), and
    /// `output` receives `[V; Dv·T₁; …; Dv·T_k]` in the same layout. One matrix product per
    /// layer for the whole stack; no allocation after the workspace warms up.
    ///
    /// # Panics
    /// If `input` is not `(1 + k)·b·d` long for some k, or `output` differs in length.
    #[track_caller]
    pub fn eval_stacked(
        &self,
        b: usize,
        t: f64,
        input: &[f64],
        output: &mut [f64],
        ws: &mut Workspace,
    ) {
        let d = self.spec.input_dim;
        assert!(
            b > 0 && input.len().is_multiple_of(b * d) && output.len() == input.len(),
            "eval_stacked: input and output must be (1 + k)·{b}·{d} long"
        );
        let k = input.len() / (b * d) - 1;
        self.run(
            b,
            k,
            t,
            |blk, row, buf| {
                let at = (blk * b + row) * d;
                buf[..d].copy_from_slice(&input[at..at + d]);
            },
            ws,
        );
        output.copy_from_slice(&ws.cur[..input.len()]);
    }

    /// The input Jacobian Dv(t, x) (d × d row-major) into `jac_out`.
    ///
    /// # Panics
    /// If `x.len() != d` or `jac_out.len() != d²`.
    #[track_caller]
    pub fn jacobian(&self, x: &[f64], t: f64, jac_out: &mut [f64], ws: &mut Workspace) {
        let d = self.spec.input_dim;
        assert!(
            x.len() == d && jac_out.len() == d * d,
            "jacobian: x must have length d and jac_out d²"
        );
        self.run(
            1,
            d,
            t,
            |blk, _, buf| {
                if blk == 0 {
                    buf[..d].copy_from_slice(x);
                } else {
                    buf[..d].fill(0.0);
                    buf[blk - 1] = 1.0;
                }
            },
            ws,
        );
        // Row i of the tangent block is Dv eᵢ = column i of Dv.
        for i in 0..d {
            for r in 0..d {
                jac_out[r * d + i] = ws.cur[(1 + i) * d + r];
            }
        }
    }

    /// Batched tape-free evaluation: `x` is `B × d`; writes v into `v_out` (`B × d`) and
    /// Dv·Tᵢ into `tangents_out[i]` for each `tangents[i]` (`B × d`). Products go through faer.
    ///
    /// # Panics
    /// On shape mismatches.
    #[track_caller]
    pub fn eval_batch(
        &self,
        x: &Matrix,
        t: f64,
        tangents: &[Matrix],
        v_out: &mut Matrix,
        tangents_out: &mut [Matrix],
        ws: &mut Workspace,
    ) {
        let d = self.spec.input_dim;
        let b = x.rows();
        assert_eq!(x.cols(), d, "eval_batch: x must be B×{d}");
        assert_eq!(v_out.shape(), (b, d), "eval_batch: v_out must be B×d");
        assert_eq!(
            tangents.len(),
            tangents_out.len(),
            "eval_batch: one output per tangent"
        );
        for (ti, to) in tangents.iter().zip(tangents_out.iter()) {
            assert!(
                ti.shape() == (b, d) && to.shape() == (b, d),
                "eval_batch: tangents must be B×d"
            );
        }
        let k = tangents.len();
        self.run(
            b,
            k,
            t,
            |blk, row, buf| {
                let src = if blk == 0 { x } else { &tangents[blk - 1] };
                buf[..d].copy_from_slice(src.row(row));
            },
            ws,
        );
        let out = &ws.cur[..(1 + k) * b * d];
        v_out.as_mut_slice().copy_from_slice(&out[..b * d]);
        for (i, to) in tangents_out.iter_mut().enumerate() {
            to.as_mut_slice()
                .copy_from_slice(&out[(i + 1) * b * d..(i + 2) * b * d]);
        }
    }

    /// The shared tape-free forward pass over `(1 + k)·b` stacked rows; `fill(block, row, buf)`
    /// writes the first d entries of input row `row` of `block` (the time column is added here).
    /// On return `ws.cur` holds the `(1 + k)·b × d` output.
    fn run(
        &self,
        b: usize,
        k: usize,
        t: f64,
        fill: impl Fn(usize, usize, &mut [f64]) + Sync,
        ws: &mut Workspace,
    ) {
        if (1 + k) * b <= FEW_ROWS && self.splits_layers() {
            on_worker(|| self.run_layers(b, k, t, &fill, ws));
        } else {
            self.run_layers(b, k, t, fill, ws);
        }
    }

    /// Whether evaluating one point (with up to two tangents) splits some layer over rayon's
    /// threads: true for layers of more than 2¹⁷ weights (ResNet 10 × 512), false for the
    /// small default networks. Such an evaluation runs on a rayon worker, moved there when
    /// called from another thread; a caller making many evaluations in a row (an ODE solve)
    /// should move the whole loop once with [`on_worker`](crate::on_worker), since each move
    /// blocks the calling thread on a wake-up.
    pub fn splits_layers(&self) -> bool {
        weight_indices(&self.layers)
            .into_iter()
            .any(|i| few_rows::splits(self.tensors[i].rows, self.tensors[i].cols))
    }

    /// [`Network::run`] on the current thread.
    fn run_layers(
        &self,
        b: usize,
        k: usize,
        t: f64,
        fill: impl Fn(usize, usize, &mut [f64]),
        ws: &mut Workspace,
    ) {
        let d = self.spec.input_dim;
        let m = (1 + k) * b;
        ws.reserve(m * self.max_width.max(d + 1));
        let Workspace {
            cur,
            next,
            tmp,
            stats,
            derivs,
        } = ws;
        let mut width = d + 1;
        for blk in 0..=k {
            for row in 0..b {
                let r = &mut cur[(blk * b + row) * width..(blk * b + row + 1) * width];
                fill(blk, row, r);
                r[d] = if blk == 0 { t } else { 0.0 };
            }
        }
        let act = self.spec.activation;
        for layer in &self.layers {
            match *layer {
                Layer::Dense {
                    w,
                    b: bias,
                    act: has_act,
                } => {
                    let tw = self.tensors[w];
                    self.affine_rows(&cur[..m * width], m, b, w, bias, &mut next[..m * tw.cols]);
                    if has_act {
                        act_jvp_in_place(&mut next[..m * tw.cols], b * tw.cols, act, derivs);
                    }
                    width = tw.cols;
                    std::mem::swap(cur, next);
                }
                Layer::Residual { w, b: bias } => {
                    let n = m * width;
                    self.affine_rows(&cur[..n], m, b, w, bias, &mut next[..n]);
                    act_jvp_in_place(&mut next[..n], b * width, act, derivs);
                    cur[..n]
                        .iter_mut()
                        .zip(&next[..n])
                        .for_each(|(h, a)| *h += a);
                }
                Layer::ResidualLn {
                    gamma,
                    beta,
                    w,
                    b: bias,
                } => {
                    let n = m * width;
                    layer_norm_jvp_f64(&cur[..n], b, k, width, &mut tmp[..n], stats);
                    let (g, be) = (self.tensor(gamma), self.tensor(beta));
                    for (ri, row) in tmp[..n].chunks_exact_mut(width).enumerate() {
                        row.iter_mut().zip(g).for_each(|(x, gg)| *x *= gg);
                        if ri < b {
                            row.iter_mut().zip(be).for_each(|(x, bb)| *x += bb);
                        }
                    }
                    self.affine_rows(&tmp[..n], m, b, w, bias, &mut next[..n]);
                    act_jvp_in_place(&mut next[..n], b * width, act, derivs);
                    cur[..n]
                        .iter_mut()
                        .zip(&next[..n])
                        .for_each(|(h, a)| *h += a);
                }
            }
        }
    }

    /// `out = inp · W` (m rows) and the bias on the first `b` rows.
    fn affine_rows(&self, inp: &[f64], m: usize, b: usize, w: usize, bias: usize, out: &mut [f64]) {
        let tw = self.tensors[w];
        let wv = self.tensor(w);
        if m <= FEW_ROWS {
            let panels = &self.panels[tw.offset..tw.offset + tw.len()];
            matmul_few_rows(inp, m, tw.rows, panels, tw.cols, out);
        } else {
            let a = faer::MatRef::from_row_major_slice(inp, m, tw.rows);
            let wm = faer::MatRef::from_row_major_slice(wv, tw.rows, tw.cols);
            let o = faer::MatMut::from_row_major_slice_mut(out, m, tw.cols);
            faer::linalg::matmul::matmul(o, Accum::Replace, a, wm, 1.0, faer::Par::Seq);
            crate::matrix::clear_upper_vector_state();
        }
        let bv = self.tensor(bias);
        for row in out[..b * tw.cols].chunks_exact_mut(tw.cols) {
            row.iter_mut().zip(bv).for_each(|(x, y)| *x += y);
        }
    }
}

/// In place on `(1+k)` stacked blocks of `bn` entries: block 0 ← σ(Z), block i ← σ′(Z) ⊙ Żᵢ.
fn act_jvp_in_place(buf: &mut [f64], bn: usize, act: Activation, d1: &mut Vec<f64>) {
    let (head, tail) = buf.split_at_mut(bn);
    if tail.is_empty() {
        act.apply(head);
        return;
    }
    d1.resize(bn, 0.0);
    act.apply_d1(head, d1);
    for blk in tail.chunks_exact_mut(bn) {
        blk.iter_mut().zip(d1.iter()).for_each(|(a, d)| *a *= d);
    }
}

/// Tape-free layer norm with tangents (see [`layer_norm_jvp`]); `stats` is scratch.
fn layer_norm_jvp_f64(
    src: &[f64],
    b: usize,
    k: usize,
    width: usize,
    out: &mut [f64],
    stats: &mut Vec<f64>,
) {
    let n = width as f64;
    stats.clear();
    for row in 0..b {
        let h = &src[row * width..(row + 1) * width];
        let mu = h.iter().sum::<f64>() / n;
        let var = h.iter().map(|x| (x - mu) * (x - mu)).sum::<f64>() / n;
        let r = (var + LAYER_NORM_EPS).powf(-0.5);
        stats.push(r);
        out[row * width..(row + 1) * width]
            .iter_mut()
            .zip(h)
            .for_each(|(o, x)| *o = (x - mu) * r);
    }
    for blk in 1..=k {
        for row in 0..b {
            let r = stats[row];
            let (nh, rest) = out.split_at_mut(blk * b * width);
            let nh = &nh[row * width..(row + 1) * width];
            let o = &mut rest[row * width..(row + 1) * width];
            let dh = &src[(blk * b + row) * width..(blk * b + row + 1) * width];
            let mdh = dh.iter().sum::<f64>() / n;
            let m = nh.iter().zip(dh).map(|(a, x)| a * (x - mdh)).sum::<f64>() / n;
            o.iter_mut()
                .zip(dh)
                .zip(nh)
                .for_each(|((o, x), a)| *o = ((x - mdh) - a * m) * r);
        }
    }
}

/// Layer norm with forward tangents on a stack of `1 + k` blocks of `b` rows, from ordinary
/// differentiable ops: with c = h − μ(h), r = (mean(c²) + ε)^{−1/2}, n = c r, the tangent is
/// ṅ = r (ċ − n · mean(n ⊙ ċ)), ċ = ḣ − mean(ḣ).
fn layer_norm_jvp(tape: &mut Tape, s: Var, b: usize, k: usize) -> Var {
    if k == 0 {
        return tape.layer_norm(s, LAYER_NORM_EPS);
    }
    let center = |tape: &mut Tape, h: Var| {
        let mu = tape.row_mean(h);
        let neg = tape.scale(mu, -1.0);
        tape.add_col(h, neg)
    };
    let h = tape.slice_rows(s, 0, b);
    let c = center(tape, h);
    let c2 = tape.square(c);
    let var = tape.row_mean(c2);
    let ve = tape.affine(var, 1.0, LAYER_NORM_EPS);
    let r = tape.powf_unchecked(ve, -0.5);
    let n = tape.scale_rows(c, r);
    let mut blocks = vec![n];
    for i in 1..=k {
        let dh = tape.slice_rows(s, i * b, b);
        let dc = center(tape, dh);
        let ndc = tape.mul(n, dc);
        let m = tape.row_mean(ndc);
        let nm = tape.scale_rows(n, m);
        let diff = tape.sub(dc, nm);
        blocks.push(tape.scale_rows(diff, r));
    }
    tape.stack_rows(&blocks)
}

fn sigma_hat(w: &[f64], u: &[f64], v: &[f64]) -> f64 {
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

fn normalised(mut x: Vec<f64>) -> Vec<f64> {
    normalise(&mut x);
    x
}

/// A network's parameters on a tape: one leaf per tensor (and the normalised weights).
#[derive(Clone, Debug)]
pub struct NetParams {
    leaves: Vec<Var>,
    effective: Vec<Var>,
}

impl NetParams {
    /// The leaf of each parameter tensor, in flat-parameter order.
    pub fn leaves(&self) -> &[Var] {
        &self.leaves
    }

    /// The flat parameter gradient (same order as [`Network::params`]); zeros where the
    /// seeds do not reach.
    pub fn gradient(&self, grads: &Gradients) -> Vec<f64> {
        let mut out = Vec::new();
        for &l in &self.leaves {
            out.extend_from_slice(grads.get_or_zeros(l).as_slice());
        }
        out
    }

    /// Adds the flat parameter gradient into `acc` (for accumulating over checkpointed steps).
    ///
    /// # Panics
    /// If `acc` has the wrong length.
    #[track_caller]
    pub fn accumulate_gradient(&self, grads: &Gradients, acc: &mut [f64]) {
        let mut off = 0;
        for &l in &self.leaves {
            let g = grads.get_or_zeros(l);
            let dst = &mut acc[off..off + g.len()];
            dst.iter_mut().zip(g.as_slice()).for_each(|(a, b)| *a += b);
            off += g.len();
        }
        assert_eq!(off, acc.len(), "accumulate_gradient: wrong length");
    }
}

/// Reusable scratch buffers for the tape-free path (grown on first use, then reused).
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    cur: Vec<f64>,
    next: Vec<f64>,
    tmp: Vec<f64>,
    stats: Vec<f64>,
    /// σ′ of the primal rows of the current layer.
    derivs: Vec<f64>,
}

impl Workspace {
    /// Buffers sized for single-point evaluation with up to d tangents.
    pub fn new(net: &Network) -> Self {
        let mut ws = Self::default();
        ws.reserve((1 + net.dim()) * net.max_width.max(net.dim() + 1));
        ws.stats.reserve(1);
        ws
    }

    fn reserve(&mut self, n: usize) {
        for b in [&mut self.cur, &mut self.next, &mut self.tmp] {
            if b.len() < n {
                b.resize(n, 0.0);
            }
        }
    }
}
