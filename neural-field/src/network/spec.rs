//! What determines a network besides its parameter values: the architecture, activation,
//! initialisation and spectral normalisation (`NetworkSpec`), and the tensor layout it implies.

use serde::{Deserialize, Serialize};

use crate::activation::Activation;

/// The ε inside layer normalisation's √(σ² + ε).
pub const LAYER_NORM_EPS: f64 = 1e-5;

/// Network shape. Every variant maps the input row `[x, t]` (d + 1 entries; `[x]` without
/// [`NetworkSpec::time_input`]) to ℝᵈ (or to ℝᵖ with [`NetworkSpec::output_dim`]).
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
    /// Power-iteration steps per [`Network::update_spectral_norm`](super::Network::update_spectral_norm) call (≥ 1).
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
    /// Output dimension p; `None` is d, a velocity field. A scalar function of the state (a
    /// learned speed, say) is `Some(1)` evaluated at a fixed t.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output_dim: Option<usize>,
    /// Whether the input row carries the time, `[x, t]` (true: a time-dependent field), or
    /// is `[x]` alone (a function of the state; the `t` of the evaluation calls is ignored).
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub time_input: bool,
}

fn yes() -> bool {
    true
}

fn is_true(b: &bool) -> bool {
    *b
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
            output_dim: None,
            time_input: true,
        }
    }

    /// The output dimension p (d unless [`NetworkSpec::output_dim`] says otherwise).
    pub fn outputs(&self) -> usize {
        self.output_dim.unwrap_or(self.input_dim)
    }

    /// The width of the input row: d + 1 with the time column, d without.
    pub fn input_width(&self) -> usize {
        self.input_dim + usize::from(self.time_input)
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
pub(super) struct Tensor {
    pub(super) offset: usize,
    pub(super) rows: usize,
    pub(super) cols: usize,
}

impl Tensor {
    pub(super) fn len(self) -> usize {
        self.rows * self.cols
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Layer {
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

pub(super) fn layout(spec: &NetworkSpec) -> Result<(Vec<Tensor>, Vec<Layer>), NetworkError> {
    let d = spec.input_dim;
    let p = spec.outputs();
    if d == 0 || p == 0 {
        return Err(NetworkError::InvalidSpec(
            "input_dim and output_dim must be ≥ 1".into(),
        ));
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
            let mut fan_in = spec.input_width();
            for _ in 0..hidden_layers {
                let (w, b) = (add(fan_in, width), add(1, width));
                layers.push(Layer::Dense { w, b, act: true });
                fan_in = width;
            }
            let (w, b) = (add(width, p), add(1, p));
            layers.push(Layer::Dense { w, b, act: false });
        }
        Architecture::ResNet { blocks, width } | Architecture::ResNetLn { blocks, width } => {
            let ln = matches!(spec.architecture, Architecture::ResNetLn { .. });
            if blocks == 0 || width == 0 || (ln && width < 2) {
                return Err(NetworkError::InvalidSpec(
                    "ResNet needs blocks ≥ 1 and width ≥ 1 (≥ 2 with layer norm)".into(),
                ));
            }
            let (w, b) = (add(spec.input_width(), width), add(1, width));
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
            let (w, b) = (add(width, p), add(1, p));
            layers.push(Layer::Dense { w, b, act: false });
        }
    }
    Ok((tensors, layers))
}

/// Indices of the weight matrices (the tensors spectral normalisation acts on), layer by layer.
pub(super) fn weight_indices(layers: &[Layer]) -> impl Iterator<Item = usize> + '_ {
    layers.iter().map(|l| match *l {
        Layer::Dense { w, .. } | Layer::Residual { w, .. } | Layer::ResidualLn { w, .. } => w,
    })
}
