//! Forward tangents vs finite differences of v, and the key test: parameter gradients of a
//! loss containing Dv vs finite differences over parameters.

use crate::common::{random_matrix, rel_err, rng};
use neural_field::{
    Activation, Architecture, Matrix, Network, NetworkSpec, SpectralNorm, Tape, Workspace,
};

/// Small specs covering every architecture, several activations and spectral norm.
pub fn specs() -> Vec<NetworkSpec> {
    let base = |architecture, activation, seed| NetworkSpec {
        architecture,
        seed,
        ..NetworkSpec::mlp(2, 1, 1, activation)
    };
    vec![
        base(
            Architecture::Mlp {
                hidden_layers: 3,
                width: 8,
            },
            Activation::Tanh,
            1,
        ),
        base(
            Architecture::Mlp {
                hidden_layers: 2,
                width: 6,
            },
            Activation::Softplus,
            2,
        ),
        base(
            Architecture::Mlp {
                hidden_layers: 2,
                width: 6,
            },
            Activation::Sin,
            3,
        ),
        base(
            Architecture::ResNet {
                blocks: 3,
                width: 8,
            },
            Activation::Tanh,
            4,
        ),
        base(
            Architecture::ResNet {
                blocks: 2,
                width: 6,
            },
            Activation::Elu,
            5,
        ),
        base(
            Architecture::ResNetLn {
                blocks: 2,
                width: 8,
            },
            Activation::Tanh,
            6,
        ),
        base(
            Architecture::ResNetLn {
                blocks: 2,
                width: 5,
            },
            Activation::Swish,
            7,
        ),
        NetworkSpec {
            spectral_norm: Some(SpectralNorm {
                coefficient: 0.5,
                iterations: 3,
            }),
            ..base(
                Architecture::Mlp {
                    hidden_layers: 2,
                    width: 8,
                },
                Activation::Tanh,
                8,
            )
        },
    ]
}

fn v_of(net: &Network, x: &[f64], t: f64) -> Vec<f64> {
    let mut ws = Workspace::new(net);
    let mut v = vec![0.0; net.dim()];
    net.eval(x, t, &mut v, &mut ws);
    v
}

#[test]
fn forward_tangents_equal_finite_differences_of_v() {
    for spec in specs() {
        let net = Network::new(spec).unwrap();
        let mut g = rng(spec.seed);
        let (b, d) = (4, 2);
        let x = random_matrix(&mut g, b, d, -1.0, 1.0);
        let tans = [
            random_matrix(&mut g, b, d, -1.0, 1.0),
            random_matrix(&mut g, b, d, -1.0, 1.0),
        ];
        let t = 0.3;
        let mut tape = Tape::new();
        let p = net.params_on_tape(&mut tape);
        let xv = tape.constant(x.clone());
        let tv: Vec<_> = tans.iter().map(|m| tape.constant(m.clone())).collect();
        let (_, dv) = net.forward_tape(&mut tape, &p, xv, t, &tv);
        let h = 1e-6;
        let mut worst = 0.0_f64;
        for (i, tan) in tans.iter().enumerate() {
            for r in 0..b {
                let plus: Vec<f64> = x
                    .row(r)
                    .iter()
                    .zip(tan.row(r))
                    .map(|(a, u)| a + h * u)
                    .collect();
                let minus: Vec<f64> = x
                    .row(r)
                    .iter()
                    .zip(tan.row(r))
                    .map(|(a, u)| a - h * u)
                    .collect();
                let (vp, vm) = (v_of(&net, &plus, t), v_of(&net, &minus, t));
                for c in 0..d {
                    let fd = (vp[c] - vm[c]) / (2.0 * h);
                    worst = worst.max(rel_err(tape.value(dv[i]).get(r, c), fd));
                }
            }
        }
        assert!(
            worst < 1e-7,
            "{:?}: Dv·T vs FD relative error {worst:e}",
            spec.architecture
        );
    }
}

/// L(θ) = Σ_b ‖Dv(t, x_b)·u_b − w_b‖² + 0.1 Σ_b ‖v(t, x_b)‖², with Dv·u from the forward tangents.
fn key_loss(net: &Network, x: &Matrix, u: &Matrix, w: &Matrix, t: f64) -> (f64, Vec<f64>) {
    let mut tape = Tape::new();
    let p = net.params_on_tape(&mut tape);
    let xv = tape.constant(x.clone());
    let uv = tape.constant(u.clone());
    let wv = tape.constant(w.clone());
    let (v, dv) = net.forward_tape(&mut tape, &p, xv, t, &[uv]);
    let r = tape.sub(dv[0], wv);
    let r2 = tape.square(r);
    let l1 = tape.sum(r2);
    let v2 = tape.square(v);
    let l2 = tape.sum(v2);
    let loss = tape.lincomb(Some(l1), &[(0.1, l2)]);
    let grads = tape.backward(loss);
    (tape.value(loss).as_slice()[0], p.gradient(&grads))
}

#[test]
fn key_test_parameter_gradient_of_a_dv_loss_equals_finite_differences() {
    for spec in specs() {
        let mut net = Network::new(spec).unwrap();
        let mut g = rng(100 + spec.seed);
        let x = random_matrix(&mut g, 3, 2, -1.0, 1.0);
        let u = random_matrix(&mut g, 3, 2, -1.0, 1.0);
        let w = random_matrix(&mut g, 3, 2, -1.0, 1.0);
        let t = 0.7;
        let (_, grad) = key_loss(&net, &x, &u, &w, t);
        let theta = net.params().to_vec();
        let h = 1e-6;
        let mut worst = 0.0_f64;
        for i in 0..theta.len() {
            let mut p = theta.clone();
            p[i] = theta[i] + h;
            net.set_params(&p);
            let lp = key_loss(&net, &x, &u, &w, t).0;
            p[i] = theta[i] - h;
            net.set_params(&p);
            let lm = key_loss(&net, &x, &u, &w, t).0;
            worst = worst.max(rel_err(grad[i], (lp - lm) / (2.0 * h)));
        }
        net.set_params(&theta);
        assert!(
            worst < 1e-6,
            "{:?} ({:?}): ∂L/∂θ vs FD relative error {worst:e}",
            spec.architecture,
            spec.activation
        );
    }
}

#[test]
fn input_gradient_through_the_tangent_pass_equals_finite_differences() {
    // x as a leaf: ∂/∂x of Σ (Dv·u)² (mixed second derivatives in x).
    let net = Network::new(specs()[5]).unwrap();
    let mut g = rng(5);
    let x = random_matrix(&mut g, 2, 2, -1.0, 1.0);
    let u = random_matrix(&mut g, 2, 2, -1.0, 1.0);
    let f = |x: &Matrix| {
        let mut tape = Tape::new();
        let p = net.params_on_tape(&mut tape);
        let xv = tape.leaf(x.clone());
        let uv = tape.constant(u.clone());
        let (_, dv) = net.forward_tape(&mut tape, &p, xv, 0.2, &[uv]);
        let s = tape.square(dv[0]);
        let l = tape.sum(s);
        let gr = tape.backward(l);
        (tape.value(l).as_slice()[0], gr.get_or_zeros(xv))
    };
    let (_, gx) = f(&x);
    let h = 1e-6;
    for i in 0..x.len() {
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp.as_mut_slice()[i] += h;
        xm.as_mut_slice()[i] -= h;
        let fd = (f(&xp).0 - f(&xm).0) / (2.0 * h);
        assert!(
            rel_err(gx.as_slice()[i], fd) < 1e-6,
            "entry {i}: {} vs {fd}",
            gx.as_slice()[i]
        );
    }
}
