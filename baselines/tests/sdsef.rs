//! SDS-EF: invertibility, Jacobian, equilibrium, convergence, gradients, training.

use baselines::{
    BaselineError, Demonstration, MotionModel, SdsEf, SdsEfConfig, fit_sdsef, training_data,
};
use baselines::{Progress, TerminationReason};
use lasa_data::Shape;
use proptest::prelude::*;
use std::ops::ControlFlow;

use crate::common::{FlatShape, Stream};

/// A model with non-trivial random coupling weights (ψ far from the identity).
fn random_model(config: &SdsEfConfig, goal: &[f64], seed: u64, amplitude: f64) -> SdsEf {
    let mut m = SdsEf::new(goal.len(), goal, config).unwrap();
    let mut s = Stream::new(seed);
    let p: Vec<f64> = m
        .params()
        .iter()
        .map(|p| p + amplitude * s.next())
        .collect();
    m.set_params(&p).unwrap();
    m
}

/// An observer that never stops training.
fn go_on(_: &Progress) -> ControlFlow<()> {
    ControlFlow::Continue(())
}

fn small_config() -> SdsEfConfig {
    SdsEfConfig {
        blocks: 4,
        features: 30,
        speed_width: 16,
        ..SdsEfConfig::default()
    }
}

#[test]
fn starts_as_the_identity() {
    let m = SdsEf::new(2, &[0.1, -0.2], &SdsEfConfig::default()).unwrap();
    let x = [0.3, 0.4];
    let (y, j) = m.psi_with_jacobian(&x);
    assert!(y.iter().zip(&x).all(|(a, b)| a.to_bits() == b.to_bits()));
    assert!(
        j.iter()
            .zip(&[1.0, 0.0, 0.0, 1.0])
            .all(|(a, b)| (a - b).abs() < 1e-15)
    );
    // f(x) = −speed · (x − x*)/‖x − x*‖ for ψ = id.
    let v = m.velocity(&x).unwrap();
    let s = m.speed(&x);
    let (dx, dy): (f64, f64) = (0.2, 0.6);
    let n = (dx * dx + dy * dy).sqrt();
    assert!((v[0] + s * dx / n).abs() < 1e-12 && (v[1] + s * dy / n).abs() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    #[test]
    fn psi_is_invertible_with_positive_det(seed in 0u64..1000, x0 in -1.0f64..1.0, x1 in -1.0f64..1.0) {
        let m = random_model(&SdsEfConfig { blocks: 10, features: 200, ..SdsEfConfig::default() }, &[0.0, 0.0], seed, 0.02);
        let x = [x0, x1];
        let y = m.psi(&x);
        let back = m.psi_inverse(&y);
        prop_assert!((back[0] - x0).abs() < 1e-10 && (back[1] - x1).abs() < 1e-10, "{back:?} vs {x:?}");
        let fwd = m.psi(&m.psi_inverse(&x));
        prop_assert!((fwd[0] - x0).abs() < 1e-10 && (fwd[1] - x1).abs() < 1e-10);
        let (_, j) = m.psi_with_jacobian(&x);
        let det = j[0] * j[3] - j[1] * j[2];
        let analytic = m.log_det_jacobian(&x).exp();
        prop_assert!(det > 0.0 && (det - analytic).abs() < 1e-10 * analytic, "det {det} vs exp(Σs) {analytic}");
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    let m = random_model(&SdsEfConfig::default(), &[0.0, 0.0], 7, 0.02);
    let x = [0.2, -0.35];
    let (_, j) = m.psi_with_jacobian(&x);
    let h = 1e-6;
    for c in 0..2 {
        let (mut xp, mut xm) = (x, x);
        xp[c] += h;
        xm[c] -= h;
        let (yp, ym) = (m.psi(&xp), m.psi(&xm));
        for r in 0..2 {
            let fd = (yp[r] - ym[r]) / (2.0 * h);
            assert!(
                (fd - j[r * 2 + c]).abs() < 1e-7 * (1.0 + fd.abs()),
                "J[{r},{c}] = {} vs {fd}",
                j[r * 2 + c]
            );
        }
    }
    // The map is far from the identity (the test would be vacuous otherwise).
    assert!(
        (j[0] - 1.0).abs() + j[1].abs() + j[2].abs() + (j[3] - 1.0).abs() > 0.1,
        "{j:?}"
    );
}

#[test]
fn equilibrium_is_exactly_the_goal() {
    let goal = [0.12, -0.3];
    let m = random_model(&SdsEfConfig::default(), &goal, 3, 0.02);
    let v = m.velocity(&goal).unwrap();
    assert!(v.iter().all(|c| c.abs() == 0.0), "f(x*) = {v:?}");
    let near = [goal[0] + 1e-3, goal[1]];
    assert!(m.velocity(&near).unwrap().iter().any(|c| c.abs() > 1e-3));
}

#[test]
fn rollouts_from_random_starts_converge() {
    let goal = [0.0, 0.0];
    let m = random_model(&SdsEfConfig::default(), &goal, 11, 0.02);
    let mut s = Stream::new(99);
    let dt = 0.01;
    for _ in 0..10 {
        let start = [s.next(), s.next()];
        let roll = m.rollout(&start, dt, 1500).unwrap();
        // V(x) = ‖ψ(x) − y*‖ decreases at every Euler step while the state is more than a few
        // step lengths from x* (the latent step is ≈ dt · speed along −(y − y*)/‖y − y*‖).
        let ystar = m.psi(&goal);
        let v_of = |x: &[f64]| {
            m.psi(x)
                .iter()
                .zip(&ystar)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let vs: Vec<f64> = roll.chunks(2).map(v_of).collect();
        for (k, w) in vs.windows(2).enumerate() {
            if w[0] > 0.1 {
                assert!(w[1] < w[0], "V rose at step {k}: {} → {}", w[0], w[1]);
            }
        }
        let end = &roll[roll.len() - 2..];
        let dist = (end[0] * end[0] + end[1] * end[1]).sqrt();
        // Unit latent speed with Euler: the state ends within one step (speed · dt) of x*,
        // where it chatters; bound the speed over the box by sampling.
        let vmax = (0..50)
            .map(|_| m.speed(&[s.next() * 0.1, s.next() * 0.1]))
            .fold(0.0, f64::max);
        let (_, j) = m.psi_with_jacobian(&goal);
        let jn = j.iter().map(|v| v * v).sum::<f64>().sqrt();
        let inv_norm = jn / (j[0] * j[3] - j[1] * j[2]).abs();
        assert!(
            dist < 3.0 * dt * vmax * inv_norm,
            "start {start:?}: ends {dist} from x*"
        );
        let v0 = m.psi(&start).iter().map(|v| v * v).sum::<f64>().sqrt();
        let y_end = m.psi(end);
        let v1 = y_end
            .iter()
            .zip(m.psi(&goal))
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(v1 < 0.05 * v0.max(0.1), "latent distance {v0} → {v1}");
    }
}

#[test]
fn tape_loss_matches_the_f64_path() {
    let goal = [0.0, 0.0];
    let cfg = SdsEfConfig {
        chunk_rows: 7,
        ..small_config()
    };
    let m = random_model(&cfg, &goal, 5, 0.1);
    let mut s = Stream::new(1);
    let pos: Vec<f64> = (0..40).map(|_| s.next() * 0.5).chain(goal).collect();
    let vel: Vec<f64> = (0..42).map(|_| s.next()).collect();
    let data = training_data(&[Demonstration::new(&pos, &vel, 0.01)], 2).unwrap();
    let (loss, _) = m.loss_and_gradient(&data).unwrap();
    let mut expect = 0.0;
    for (x, v) in pos.chunks(2).zip(vel.chunks(2)) {
        let f = m.velocity(x).unwrap();
        for i in 0..2 {
            let r: f64 = f[i] - v[i];
            expect += if r.abs() < 1.0 {
                0.5 * r * r
            } else {
                r.abs() - 0.5
            };
        }
    }
    expect /= 42.0;
    assert!(
        (loss - expect).abs() < 1e-12 * expect,
        "tape {loss} vs f64 {expect}"
    );
}

#[test]
fn gradient_matches_finite_differences() {
    let goal = [0.05, -0.1];
    let cfg = SdsEfConfig {
        blocks: 2,
        features: 6,
        speed_hidden_layers: 2,
        speed_width: 5,
        chunk_rows: 4,
        huber_beta: 0.3,
        ..SdsEfConfig::default()
    };
    let m = random_model(&cfg, &goal, 17, 0.3);
    let mut s = Stream::new(4);
    let pos: Vec<f64> = (0..20).map(|_| s.next() * 0.5).collect();
    let vel: Vec<f64> = (0..20).map(|_| s.next() * 0.5).collect();
    let data = training_data(&[Demonstration::new(&pos, &vel, 0.01)], 2).unwrap();
    let (_, grad) = m.loss_and_gradient(&data).unwrap();
    let p0 = m.params().to_vec();
    let h = 1e-6;
    let mut worst = 0.0_f64;
    for k in 0..p0.len() {
        let mut mp = m.clone();
        let mut pp = p0.clone();
        pp[k] += h;
        mp.set_params(&pp).unwrap();
        let lp = mp.loss_and_gradient(&data).unwrap().0;
        pp[k] -= 2.0 * h;
        mp.set_params(&pp).unwrap();
        let lm = mp.loss_and_gradient(&data).unwrap().0;
        let fd = (lp - lm) / (2.0 * h);
        worst = worst.max((fd - grad[k]).abs() / (1e-4 + fd.abs()));
    }
    assert!(worst < 1e-4, "worst relative gradient error {worst:e}");
    assert!(
        grad.iter().filter(|g| g.abs() > 1e-6).count() > p0.len() / 2,
        "gradient mostly zero"
    );
}

#[test]
fn short_training_on_a_lasa_shape_lowers_the_loss() {
    let data = FlatShape::load(Shape::GShape, Some(60));
    let cfg = SdsEfConfig {
        epochs: 40,
        lr: 1e-3,
        ..SdsEfConfig::default()
    };
    let t0 = std::time::Instant::now();
    let (model, report) = fit_sdsef(&data.demonstrations(), 2, &[0.0, 0.0], &cfg, go_on).unwrap();
    eprintln!(
        "SDS-EF 40 epochs on 420 points: {:.2} s, loss {:.5} → {:.5}",
        t0.elapsed().as_secs_f64(),
        report.initial_loss,
        report.best_loss
    );
    assert!(
        report.best_loss < 0.8 * report.initial_loss,
        "{:?}",
        report.history
    );
    // The kept model is the best one.
    let td = training_data(&data.demonstrations(), 2).unwrap();
    let (loss, _) = model.loss_and_gradient(&td).unwrap();
    assert!((loss - report.best_loss).abs() < 1e-12);
}

#[test]
fn bad_input_gives_typed_errors() {
    assert!(matches!(
        SdsEf::new(2, &[0.0], &SdsEfConfig::default()),
        Err(BaselineError::InvalidArgument(_))
    ));
    assert!(matches!(
        SdsEf::new(0, &[], &SdsEfConfig::default()),
        Err(BaselineError::InvalidConfig(_))
    ));
    // d = 8 was refused while the tape's per-row solve stopped at 7; it is a working model now.
    let wide = SdsEf::new(8, &[0.0; 8], &SdsEfConfig::default()).unwrap();
    let f = wide.velocity(&[0.1; 8]).unwrap();
    assert!(f.len() == 8 && f.iter().all(|v| v.is_finite()));
    assert!(matches!(
        SdsEf::new(
            2,
            &[0.0; 2],
            &SdsEfConfig {
                lr: -1.0,
                ..SdsEfConfig::default()
            }
        ),
        Err(BaselineError::InvalidConfig(_))
    ));
    let m = SdsEf::new(2, &[0.0; 2], &small_config()).unwrap();
    assert!(matches!(
        m.velocity(&[f64::NAN, 0.0]),
        Err(BaselineError::InvalidArgument(_))
    ));
    assert!(matches!(
        m.rollout(&[0.0, 0.0], 0.0, 3),
        Err(BaselineError::InvalidArgument(_))
    ));
    let mut m2 = m.clone();
    assert!(matches!(
        m2.set_params(&[0.0]),
        Err(BaselineError::InvalidArgument(_))
    ));
    assert!(matches!(
        training_data(&[], 2),
        Err(BaselineError::InvalidArgument(_))
    ));
}

#[test]
fn a_wall_clock_budget_stops_training_once_it_has_run_out() {
    let data = FlatShape::load(Shape::Sshape, Some(20));
    let cfg = SdsEfConfig {
        epochs: 100_000,
        budget_seconds: Some(1e-9),
        ..small_config()
    };
    let (_, report) = fit_sdsef(&data.demonstrations(), 2, &[0.0, 0.0], &cfg, go_on).unwrap();
    assert_eq!(report.termination, TerminationReason::Budget);
    // The budget has run out by the time the initial loss is known: no step is taken.
    assert_eq!(report.history.len(), 1, "{:?}", report.history);
    let bad = SdsEfConfig {
        budget_seconds: Some(0.0),
        ..small_config()
    };
    assert!(matches!(
        fit_sdsef(&data.demonstrations(), 2, &[0.0, 0.0], &bad, go_on),
        Err(BaselineError::InvalidConfig(_))
    ));
}

#[test]
fn an_observer_stops_training_after_the_epoch_it_breaks_at() {
    let data = FlatShape::load(Shape::Sshape, Some(20));
    let demos = data.demonstrations();
    let cfg = SdsEfConfig {
        epochs: 1000,
        ..small_config()
    };
    let k = 3;
    let mut seen = Vec::new();
    let (model, report) = fit_sdsef(&demos, 2, &[0.0, 0.0], &cfg, |p| {
        seen.push(p.iteration);
        if p.iteration == k {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    assert!(report.interrupted());
    assert_eq!(report.termination, TerminationReason::Interrupted);
    assert_eq!((report.iterations_run, seen), (k, vec![1, 2, 3]));
    // The losses of θ₀ … θ_{k−1}: θ_k is not scored, and the kept model is the best of those.
    assert_eq!(report.history.len(), k, "{:?}", report.history);
    assert!(report.history.iter().enumerate().all(|(i, h)| h.0 == i));
    assert_eq!(report.initial_loss.to_bits(), report.history[0].1.to_bits());
    let td = training_data(&demos, 2).unwrap();
    let (loss, _) = model.loss_and_gradient(&td).unwrap();
    assert_eq!(loss.to_bits(), report.best_loss.to_bits());
    // The same epochs as a run planned for k that finishes them: a finished fit, not a
    // stopped one, whatever its observer says at its last epoch.
    let short = SdsEfConfig { epochs: k, ..cfg };
    let (_, finished) = fit_sdsef(&demos, 2, &[0.0, 0.0], &short, |p| {
        if p.iteration == k {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    assert!(!finished.interrupted() && finished.iterations_run == k);
    assert_eq!(finished.termination, TerminationReason::Iterations);
    let bits = |h: &[(usize, f64)]| h.iter().map(|&(i, l)| (i, l.to_bits())).collect::<Vec<_>>();
    assert_eq!(bits(&finished.history[..k]), bits(&report.history));
}

#[test]
fn a_saved_model_loads_back_and_bad_files_are_refused() {
    let m = random_model(&small_config(), &[0.1, -0.2], 9, 0.05);
    let text = serde_json::to_string(&m).unwrap();
    let back: SdsEf = serde_json::from_str(&text).unwrap();
    assert_eq!(back, m);
    let (f, g) = (
        m.velocity(&[0.3, 0.2]).unwrap(),
        back.velocity(&[0.3, 0.2]).unwrap(),
    );
    assert!(f.iter().zip(&g).all(|(a, b)| a.to_bits() == b.to_bits()));
    // One parameter too few, and a projection of the wrong length: errors, not later panics.
    let mut saved: serde_json::Value = serde_json::from_str(&text).unwrap();
    saved["params"].as_array_mut().unwrap().pop();
    assert!(serde_json::from_value::<SdsEf>(saved).is_err());
    let mut saved: serde_json::Value = serde_json::from_str(&text).unwrap();
    saved["omega"][3].as_array_mut().unwrap().pop();
    let err = serde_json::from_value::<SdsEf>(saved).unwrap_err();
    assert!(err.to_string().contains("random projections"), "{err}");
}
