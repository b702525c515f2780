//! The trajectory term: its closed-form rollout is the learned system's solution, its tape
//! value equals the f64 path, and its gradient equals finite differences.

use diffeo_ds::{
    DiffeoDs, DsError, Flow, JacobianMode, LatentDynamics, RolloutConfig, TimeStepper,
    TrainingData, trajectory_loss, trajectory_loss_and_gradient,
};

use crate::common::{mlp, rk4};

const BUDGET: usize = 64 << 20;

fn system(pinned: bool, gain: [f64; 2]) -> DiffeoDs {
    let target = vec![0.1, -0.1];
    let net = mlp(2, 2, 6, 11);
    let flow = if pinned {
        Flow::pinned(net, rk4(4), target.clone()).unwrap()
    } else {
        Flow::new(net, rk4(4)).unwrap()
    };
    let latent = LatentDynamics::new(2, vec![gain[0], 0.0, 0.0, gain[1]]).unwrap();
    DiffeoDs::new(flow, latent, target).unwrap()
}

/// Two "demonstrations": smooth curves sampled every `dt`, unrelated to the system.
fn curves(dt: f64, len: usize) -> TrainingData {
    let demo = |a: f64, b: f64| -> Vec<f64> {
        (0..len)
            .flat_map(|k| {
                let s = k as f64 / (len - 1) as f64;
                [a * (1.0 - s) + 0.1 * s, b * (1.0 - s) * (1.0 - s) - 0.1 * s]
            })
            .collect()
    };
    let (p1, p2) = (demo(0.5, 0.4), demo(-0.4, 0.3));
    let v = vec![0.0; 2 * len];
    TrainingData::from_demos(2, &[(&p1, &v, dt), (&p2, &v, dt)]).unwrap()
}

#[test]
fn the_closed_form_rollout_is_the_systems_own_solution() {
    // Demonstrations that are the system's own RK4-in-time rollouts (BackwardJacobian: the
    // exact push-forward of the numerical inverse map) have a trajectory loss at the level of
    // the flow solver's forward/backward mismatch (4 RK4 steps: about 1e-8 here). The same
    // paths labelled with a 20 % longer time step (right path, wrong timing) do not.
    let ds = system(false, [1.3, 0.7]);
    let (dt, steps) = (0.01, 300);
    let config = RolloutConfig {
        stepper: TimeStepper::Rk4,
        dt,
        steps,
        stop_radius: None,
        mode: JacobianMode::BackwardJacobian,
    };
    let own = |x0: &[f64]| ds.rollout(x0, &config).unwrap().states;
    let (a, b) = (own(&[0.5, 0.3]), own(&[-0.4, 0.2]));
    let v = vec![0.0; a.len()];
    let data = TrainingData::from_demos(2, &[(&a, &v, dt), (&b, &v, dt)]).unwrap();
    let rows: Vec<usize> = (0..data.len()).step_by(7).collect();
    let exact = trajectory_loss(&ds, &data, &rows, 0, 0.0).unwrap();
    assert!(exact < 1e-12, "own rollouts: trajectory loss {exact:e}");

    let slow = 1.2 * dt;
    let data = TrainingData::from_demos(2, &[(&a, &v, slow), (&b, &v, slow)]).unwrap();
    let wrong = trajectory_loss(&ds, &data, &rows, 0, 0.0).unwrap();
    assert!(
        wrong > 1e-6 && wrong > 1e6 * exact,
        "mistimed demonstrations scored {wrong:e} against {exact:e}"
    );
    // A matching window wider than the timing offset (at most 0.2 × 300 = 60 samples) scores
    // the path, not the timing: what is left is the distance to the nearest sample, below
    // the squared sample spacing (and where the longer labelled times take the system past
    // the end of the record).
    let spacing_sq = a
        .chunks_exact(2)
        .zip(a.chunks_exact(2).skip(1))
        .map(|(p, q)| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))
        .fold(0.0, f64::max);
    let windowed = trajectory_loss(&ds, &data, &rows, 70, 0.0).unwrap();
    assert!(
        windowed < spacing_sq && windowed < 0.05 * wrong,
        "windowed {windowed:e} against index-aligned {wrong:e}, spacing² {spacing_sq:e}"
    );
    // The path part alone (index-aligned part subtracted) scores the path like the widest
    // window: the nearest sample anywhere along the record.
    let with_path = trajectory_loss(&ds, &data, &rows, 0, 1.0).unwrap();
    let anywhere = trajectory_loss(&ds, &data, &rows, usize::MAX, 0.0).unwrap();
    assert!(
        ((with_path - wrong) - anywhere).abs() <= 1e-15 + 1e-12 * anywhere,
        "path part {:e} against the widest window {anywhere:e}",
        with_path - wrong
    );
    // A window never scores worse than index alignment, and too narrow a window helps less.
    let narrow = trajectory_loss(&ds, &data, &rows, 10, 0.0).unwrap();
    assert!(
        windowed <= narrow && narrow <= wrong,
        "{windowed:e} {narrow:e} {wrong:e}"
    );
}

#[test]
fn the_tape_value_equals_the_f64_path() {
    for (pinned, window, path) in [
        (false, 0, 0.0),
        (true, 0, 0.0),
        (false, 3, 0.0),
        (true, 0, 0.7),
    ] {
        let ds = system(pinned, [1.0, 1.0]);
        let data = curves(0.05, 40);
        let rows: Vec<usize> = (0..data.len()).step_by(3).collect();
        let (tape, _) =
            trajectory_loss_and_gradient(&ds, &data, &rows, window, path, BUDGET).unwrap();
        let f64_path = trajectory_loss(&ds, &data, &rows, window, path).unwrap();
        assert!(
            (tape - f64_path).abs() <= 1e-12 * f64_path,
            "pinned {pinned}: {tape} vs {f64_path}"
        );
    }
}

#[test]
fn the_trajectory_gradient_matches_finite_differences() {
    for (pinned, window, path) in [
        (false, 0, 0.0),
        (true, 0, 0.0),
        (false, 3, 0.0),
        (true, 3, 0.0),
        (true, 0, 0.7),
    ] {
        let ds = system(pinned, [1.5, 0.8]);
        let data = curves(0.05, 40);
        let rows: Vec<usize> = (0..data.len()).step_by(5).collect();
        let (_, grad) =
            trajectory_loss_and_gradient(&ds, &data, &rows, window, path, BUDGET).unwrap();
        // A tiny budget forces the recompute path; it must give the same bits.
        let (_, recomputed) =
            trajectory_loss_and_gradient(&ds, &data, &rows, window, path, 1).unwrap();
        assert!(
            grad.iter()
                .zip(&recomputed)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        let params = ds.flow().field().params().to_vec();
        let at = |p: &[f64]| {
            let mut ds = ds.clone();
            ds.flow_mut().field_mut().set_params(p);
            ds.refresh_latent_target().unwrap();
            trajectory_loss(&ds, &data, &rows, window, path).unwrap()
        };
        let h = 1e-6;
        for i in 0..params.len() {
            let (mut p, mut m) = (params.clone(), params.clone());
            p[i] += h;
            m[i] -= h;
            let fd = (at(&p) - at(&m)) / (2.0 * h);
            let err = (fd - grad[i]).abs() / (1e-7 + fd.abs().max(grad[i].abs()));
            assert!(
                err < 1e-5,
                "pinned {pinned}, window {window}, path {path}, param {i}: gradient {} vs finite difference {fd}",
                grad[i]
            );
        }
    }
}

#[test]
fn the_trajectory_term_rejects_what_it_cannot_integrate() {
    let data = curves(0.05, 10);
    let coupled = DiffeoDs::new(
        Flow::new(mlp(2, 1, 4, 1), rk4(2)).unwrap(),
        LatentDynamics::new(2, vec![1.0, 0.3, 0.3, 1.0]).unwrap(),
        vec![0.0, 0.0],
    )
    .unwrap();
    assert!(matches!(
        trajectory_loss(&coupled, &data, &[1, 2], 0, 0.0),
        Err(DsError::InvalidConfig(_))
    ));
    let ds = system(true, [1.0, 1.0]);
    let undated = TrainingData::new(2, vec![0.1, 0.2, 0.3, 0.4], vec![0.0; 4]).unwrap();
    assert!(matches!(
        trajectory_loss_and_gradient(&ds, &undated, &[1], 0, 0.0, BUDGET),
        Err(DsError::InvalidConfig(_))
    ));
    assert!(matches!(
        trajectory_loss(&ds, &data, &[99], 0, 0.0),
        Err(DsError::InvalidConfig(_))
    ));
}
