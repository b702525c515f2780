//! The optional learned speed: f(x) = s(x) J_1(y) f0(y) with s(x) = exp(σ(x)) > 0.
//!
//! σ is a [`Network`] with one output and no time input (a function of the state alone). A
//! positive scalar factor changes how fast the system moves along its paths but not the
//! paths, the equilibrium or the Lyapunov function: f(x*) = 0 still (y* makes f0 vanish), and
//! V̇ = −2 s(x) ‖K (y − y*)‖² < 0 away from x*, whatever σ's parameters are. The output layer
//! starts at zero, so s ≡ 1 and training starts from the system without a speed.

use neural_field::{Activation, Init, Matrix, Network, NetworkSpec, Tape, Workspace};

use crate::DsError;

/// The `t` passed to the speed network's evaluations (ignored: it has no time input).
const SPEED_TIME: f64 = 0.0;

/// A speed network σ: ℝᵈ → ℝ, an MLP of `hidden_layers` × `width` with a zero output layer
/// (s ≡ 1 at the start).
///
/// # Errors
/// [`DsError::InvalidConfig`] for zero sizes.
///
/// ```
/// use diffeo_ds::neural_field::Activation;
/// let sigma = diffeo_ds::speed_network(2, 2, 16, Activation::Tanh, 0).unwrap();
/// assert_eq!(sigma.output_dim(), 1);
/// ```
pub fn speed_network(
    dim: usize,
    hidden_layers: usize,
    width: usize,
    activation: Activation,
    seed: u64,
) -> Result<Network, DsError> {
    let spec = NetworkSpec {
        seed,
        init: Init::ZeroField,
        output_dim: Some(1),
        time_input: false,
        ..NetworkSpec::mlp(dim, hidden_layers, width, activation)
    };
    Network::new(spec).map_err(|e| DsError::InvalidConfig(format!("speed network: {e}")))
}

/// Checks that `net` maps ℝᵈ to ℝ.
pub(crate) fn check_speed_network(net: &Network, dim: usize) -> Result<(), DsError> {
    if net.dim() != dim || net.output_dim() != 1 || net.spec().time_input {
        return Err(DsError::InvalidConfig(format!(
            "a speed network maps ℝ^{dim} to ℝ without a time input; this one maps ℝ^{} to \
             ℝ^{}{}",
            net.dim(),
            net.output_dim(),
            if net.spec().time_input {
                " with one"
            } else {
                ""
            }
        )));
    }
    Ok(())
}

/// `out[i] ← s(xᵢ) = exp(σ(xᵢ))` for the `b` points of `xs` (b × d row-major).
pub(crate) fn speeds_into(net: &Network, xs: &[f64], out: &mut Vec<f64>, ws: &mut Workspace) {
    let b = xs.len() / net.dim();
    out.resize(b, 0.0);
    net.eval_stacked(b, SPEED_TIME, xs, out, ws);
    out.iter_mut().for_each(|s| *s = s.exp());
}

/// s at the rows of `xs` (b × d) and the gradient of Σᵢ aᵢ s(xᵢ) with respect to σ's
/// parameters, for the adjoints `a` of the speeds (one reverse sweep on a small tape).
pub(crate) fn speed_gradient(net: &Network, xs: &Matrix, adj_speed: &[f64]) -> Vec<f64> {
    let mut tape = Tape::new();
    let p = net.params_on_tape(&mut tape);
    let x = tape.constant(xs.clone());
    let (sigma, _) = net.forward_tape(&mut tape, &p, x, SPEED_TIME, &[]);
    // ∂(Σ aᵢ exp σᵢ)/∂σᵢ = aᵢ sᵢ.
    let seed: Vec<f64> = tape
        .value(sigma)
        .as_slice()
        .iter()
        .zip(adj_speed)
        .map(|(s, a)| a * s.exp())
        .collect();
    let grads = tape.backward_seeded(&[(sigma, Matrix::from_vec(seed.len(), 1, seed))]);
    p.gradient(&grads)
}
