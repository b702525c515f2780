//! Adam fits a small regression problem; clipping and schedules.

use neural_field::{
    Activation, Adam, AdamConfig, LrSchedule, Matrix, Network, NetworkSpec, Tape, clip_grad_norm,
};

fn target(x: &[f64], t: f64) -> [f64; 2] {
    [(2.0 * x[0]).sin() * x[1].cos() + t, x[0] * x[1] - 0.5 * t]
}

#[test]
fn adam_drives_a_regression_loss_down_by_orders_of_magnitude() {
    let mut net = Network::new(NetworkSpec {
        seed: 4,
        ..NetworkSpec::mlp(2, 2, 32, Activation::Tanh)
    })
    .unwrap();
    let n = 64;
    // A 8×8 grid on [−1, 1]², t alternating between 0 and 1 by row.
    let mut xs = Vec::new();
    for i in 0..8 {
        for j in 0..8 {
            xs.extend([-1.0 + 2.0 * i as f64 / 7.0, -1.0 + 2.0 * j as f64 / 7.0]);
        }
    }
    let x = Matrix::from_vec(n, 2, xs);
    let t = 0.25;
    let mut y = Matrix::zeros(n, 2);
    for r in 0..n {
        let v = target(x.row(r), t);
        y.row_mut(r).copy_from_slice(&v);
    }
    let loss_grad = |net: &Network| {
        let mut tape = Tape::new();
        let p = net.params_on_tape(&mut tape);
        let xv = tape.constant(x.clone());
        let yv = tape.constant(y.clone());
        let (v, _) = net.forward_tape(&mut tape, &p, xv, t, &[]);
        let r = tape.sub(v, yv);
        let r2 = tape.square(r);
        let loss = tape.mean(r2);
        let g = tape.backward(loss);
        (tape.value(loss).as_slice()[0], p.gradient(&g))
    };
    let mut adam = Adam::new(AdamConfig {
        lr: 1e-2,
        ..AdamConfig::default()
    });
    let schedule = LrSchedule::Cosine {
        final_fraction: 1e-2,
    };
    let initial = loss_grad(&net).0;
    let mut params = net.params().to_vec();
    for step in 0..3000 {
        let (_, mut g) = loss_grad(&net);
        clip_grad_norm(&mut g, 10.0);
        adam.config.lr = schedule.lr(1e-2, step, 3001);
        adam.step(&mut params, &g);
        net.set_params(&params);
    }
    let last = loss_grad(&net).0;
    assert!(last < initial * 1e-3, "loss {initial:e} → {last:e}");
}

#[test]
fn clip_grad_norm_returns_the_pre_clip_norm_and_caps_it() {
    let mut g = [3.0, 4.0];
    let n = clip_grad_norm(&mut g, 1.0);
    assert!((n - 5.0).abs() < 1e-15);
    assert!((g[0] - 0.6).abs() < 1e-15 && (g[1] - 0.8).abs() < 1e-15);
    let mut small = [0.1, 0.0];
    clip_grad_norm(&mut small, 1.0);
    assert!((small[0] - 0.1).abs() < 1e-18);
}

#[test]
fn schedules_match_their_formulas() {
    let s = LrSchedule::Step {
        every: 10,
        factor: 0.5,
    };
    assert!((s.lr(1.0, 9, 100) - 1.0).abs() < 1e-15 && (s.lr(1.0, 25, 100) - 0.25).abs() < 1e-15);
    // A run of 101 steps: T = 100.
    let c = LrSchedule::Cosine {
        final_fraction: 0.1,
    };
    assert!((c.lr(1.0, 0, 101) - 1.0).abs() < 1e-15);
    assert!((c.lr(1.0, 50, 101) - 0.55).abs() < 1e-12);
    assert!((c.lr(1.0, 100, 101) - 0.1).abs() < 1e-15 && (c.lr(1.0, 500, 101) - 0.1).abs() < 1e-15);
    assert!((LrSchedule::Constant.lr(0.3, 7, 10) - 0.3).abs() < 1e-18);
}

#[test]
fn first_adam_step_moves_each_parameter_by_lr_against_the_gradient_sign() {
    // With bias correction, step 1 is θ − lr · g/(|g| + ε).
    let mut adam = Adam::new(AdamConfig {
        lr: 0.1,
        ..AdamConfig::default()
    });
    let mut p = [1.0, -2.0];
    adam.step(&mut p, &[0.5, -3.0]);
    assert!((p[0] - 0.9).abs() < 1e-7 && (p[1] + 1.9).abs() < 1e-7);
}
