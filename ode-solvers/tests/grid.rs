//! The fixed-step grid: exact ends, the backward grid is the forward one reversed, and the
//! solvers step on exactly its points.

use ode_solvers::{FixedStepper, FixedSteps, Method, StepGrid, solve_fixed};

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn unit_grid_is_i_over_n_both_ways() {
    for n in [1usize, 3, 7, 10, 33, 100] {
        let fwd = StepGrid::uniform(0.0, 1.0, n);
        let back = StepGrid::uniform(1.0, 0.0, n);
        assert_eq!(fwd.len(), n);
        for i in 0..=n {
            let ti = i as f64 / n as f64;
            assert_eq!(fwd.time(i).to_bits(), ti.to_bits(), "n {n}, i {i}");
            let tb = (n - i) as f64 / n as f64;
            assert_eq!(
                back.time(i).to_bits(),
                tb.to_bits(),
                "n {n}, i {i} (backward)"
            );
        }
        // Steps as (tᵢ, tᵢ₊₁ − tᵢ), the backward ones retracing the forward points.
        let f: Vec<(f64, f64)> = fwd.steps().collect();
        let b: Vec<(f64, f64)> = back.steps().collect();
        for k in 0..n {
            let (t, h) = b[k];
            let (tf, hf) = f[n - 1 - k];
            assert_eq!((t + h).to_bits(), tf.to_bits(), "n {n}, k {k}");
            assert_eq!(t.to_bits(), (tf + hf).to_bits(), "n {n}, k {k}");
        }
    }
}

#[test]
fn grids_are_exact_at_both_ends_and_mirror_on_any_span() {
    for (t0, t1) in [(0.3, 2.9), (-1.7, 4.1), (1e3, 1e3 + 0.1), (5.0, -3.25)] {
        for n in [1usize, 6, 49] {
            let fwd = StepGrid::uniform(t0, t1, n);
            let back = StepGrid::uniform(t1, t0, n);
            assert_eq!(fwd.time(0).to_bits(), f64::to_bits(t0));
            assert_eq!(fwd.time(n).to_bits(), f64::to_bits(t1));
            let mut b: Vec<f64> = back.points().collect();
            b.reverse();
            let f: Vec<f64> = fwd.points().collect();
            assert_eq!(bits(&f), bits(&b), "{t0} → {t1}, {n} steps");
            assert!(f.windows(2).all(|w| (w[1] - w[0]) * (t1 - t0) > 0.0));
        }
    }
    assert!(StepGrid::uniform(0.0, 1.0, 0).is_empty());
}

#[test]
fn size_grid_shortens_the_last_step() {
    let g = FixedSteps::Size(0.3).grid(0.0, 1.0).unwrap();
    assert_eq!(g.len(), 4);
    let p: Vec<f64> = g.points().collect();
    assert_eq!(bits(&p), bits(&[0.0, 0.3, 0.6, 0.8999999999999999, 1.0]));
    let g = FixedSteps::Size(0.1).grid(1.0, 0.0).unwrap();
    assert_eq!(g.len(), 10);
    assert_eq!(g.time(10).to_bits(), 0.0f64.to_bits());
    assert!(FixedSteps::Count(0).grid(0.0, 1.0).is_err());
    assert!(FixedSteps::Size(-1.0).grid(0.0, 1.0).is_err());
    assert!(FixedSteps::Count(3).grid(0.0, f64::NAN).is_err());
}

#[test]
fn fixed_solves_step_on_the_grid_points() {
    // The trajectory of a generic solve is the grid, and stepping by hand over the grid with
    // the in-place stepper reproduces the in-place solve bit for bit, both directions.
    let rhs = |t: f64, y: &[f64], dy: &mut [f64]| {
        dy[0] = y[1] + t;
        dy[1] = -y[0];
    };
    for m in Method::ALL {
        for (t0, t1) in [(0.0, 1.0), (1.0, 0.0), (0.25, 3.5)] {
            let n = 13;
            let grid = StepGrid::uniform(t0, t1, n);
            let sol = solve_fixed(
                &m.tableau(),
                |t, y: &Vec<f64>| {
                    let mut d = vec![0.0; 2];
                    rhs(t, y, &mut d);
                    d
                },
                t0,
                t1,
                vec![1.0, 0.5],
                FixedSteps::Count(n),
                true,
            )
            .unwrap();
            let traj = sol.trajectory.unwrap();
            assert_eq!(
                bits(&traj.t),
                bits(&grid.points().collect::<Vec<_>>()),
                "{m}"
            );

            let mut stepper = FixedStepper::new(m.tableau(), 2);
            let mut by_hand = vec![1.0, 0.5];
            for (t, h) in grid.steps() {
                stepper.step(rhs, t, &mut by_hand, h);
            }
            let mut solved = vec![1.0, 0.5];
            stepper
                .solve(rhs, t0, t1, &mut solved, FixedSteps::Count(n))
                .unwrap();
            assert_eq!(bits(&by_hand), bits(&solved), "{m}, {t0} → {t1}");
            assert_eq!(bits(&solved), bits(&sol.y), "{m}, {t0} → {t1}");
        }
    }
}
