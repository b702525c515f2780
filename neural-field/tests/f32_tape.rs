//! The f32 tape: an MLP 3 × 64 tanh field with 2 tangents, its parameter gradient against
//! finite differences in f32 and against the f64 tape on the same inputs. (Measured: 8e-8
//! and 2e-7 of the largest gradient entry from f64 for tanh and softplus, 7e-6 from the
//! differences; the bounds leave 15–50× room.)

use crate::common::{random_matrix, rng};
use neural_field::{Activation, Matrix, Network, NetworkSpec, Real, Tape, Var};

const B: usize = 16;

/// L = Σ W₀ ⊙ v + Σ W₁ ⊙ Dv·T₁ + Σ W₂ ⊙ Dv·T₂ on a tape of `T` (inputs rounded to `T`):
/// the loss and its flat parameter gradient, both as f64.
fn loss_and_gradient<T: Real>(
    net: &Network,
    x: &Matrix,
    tans: &[Matrix],
    weights: &[Matrix],
) -> (f64, Vec<f64>) {
    let mut tape = Tape::<T>::default();
    let p = net.params_on_tape(&mut tape);
    let xv = tape.constant(x.cast());
    let tv: Vec<Var> = tans.iter().map(|t| tape.constant(t.cast())).collect();
    let (v, dv) = net.forward_tape(&mut tape, &p, xv, 0.3, &tv);
    let mut terms = Vec::new();
    for (out, w) in std::iter::once(v).chain(dv).zip(weights) {
        let wv = tape.constant(w.cast());
        let prod = tape.mul(out, wv);
        terms.push((T::ONE, tape.sum(prod)));
    }
    let loss = tape.lincomb(None, &terms);
    let grads = tape.backward(loss);
    (tape.value(loss).get(0, 0).to_f64(), p.gradient(&grads))
}

struct Case {
    net: Network,
    x: Matrix,
    tans: Vec<Matrix>,
    weights: Vec<Matrix>,
}

fn case(act: Activation) -> Case {
    let net = Network::new(NetworkSpec {
        seed: 7,
        ..NetworkSpec::mlp(2, 3, 64, act)
    })
    .unwrap();
    let mut r = rng(11);
    let x = random_matrix(&mut r, B, 2, -1.5, 1.5);
    let tans = (0..2)
        .map(|_| random_matrix(&mut r, B, 2, -1.0, 1.0))
        .collect();
    let weights = (0..3)
        .map(|_| random_matrix(&mut r, B, 2, -1.0, 1.0))
        .collect();
    Case {
        net,
        x,
        tans,
        weights,
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn f32_tape_gradient_matches_the_f64_tape() {
    for act in [Activation::Tanh, Activation::Softplus] {
        let c = case(act);
        let (l64, g64) = loss_and_gradient::<f64>(&c.net, &c.x, &c.tans, &c.weights);
        let (l32, g32) = loss_and_gradient::<f32>(&c.net, &c.x, &c.tans, &c.weights);
        assert_eq!(g64.len(), c.net.num_params());
        let scale = max_abs(&g64);
        assert!(
            scale > 1e-2,
            "{act}: gradient too small to compare ({scale:e})"
        );
        let worst = g64
            .iter()
            .zip(&g32)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            / scale;
        assert!(
            worst <= 1e-5,
            "{act}: f32 vs f64 gradient, relative {worst:e}"
        );
        let lrel = (l64 - l32).abs() / l64.abs().max(1.0);
        assert!(lrel <= 1e-6, "{act}: loss {l32} (f32) vs {l64} (f64)");
    }
}

#[test]
fn f32_tape_gradient_matches_f32_finite_differences() {
    let c = case(Activation::Tanh);
    let (_, g) = loss_and_gradient::<f32>(&c.net, &c.x, &c.tans, &c.weights);
    let scale = max_abs(&g);
    let params = c.net.params().to_vec();
    let mut net = c.net.clone();
    // A spread of parameters over every tensor; the step is large enough that f32 rounding
    // of the loss (~1e-6 relative) stays far below the difference.
    let h = 1e-2_f32;
    let mut worst = 0.0_f64;
    for i in (0..params.len()).step_by(61) {
        let (p32, mut plus, mut minus) = (params[i] as f32, params.clone(), params.clone());
        plus[i] = f64::from(p32 + h);
        minus[i] = f64::from(p32 - h);
        net.set_params(&plus);
        let lp = loss_and_gradient::<f32>(&net, &c.x, &c.tans, &c.weights).0;
        net.set_params(&minus);
        let lm = loss_and_gradient::<f32>(&net, &c.x, &c.tans, &c.weights).0;
        let fd = (lp - lm) / (plus[i] - minus[i]);
        worst = worst.max((fd - g[i]).abs() / scale);
    }
    assert!(
        worst <= 1e-4,
        "f32 gradient vs finite differences, relative {worst:e}"
    );
}
