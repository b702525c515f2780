//! Position-IK statistics over 1 000 random reachable targets (FK of uniform random
//! configurations within the limits), solved from the default initial guess.
//!
//! `cargo run --release -p odemorph-franka-kin --example ik_stats [SEED]` (default seed 2026).

use std::time::Instant;

use franka_kin::{Arm, IkConfig, JointVector, Tool, pose_distance};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() {
    let n = 1000;
    let seed: u64 = std::env::args()
        .nth(1)
        .map_or(2026, |s| s.parse().expect("seed: an integer"));
    for tool in [Tool::Flange, Tool::FrankaHand] {
        let arm = Arm::panda().with_tool(tool);
        let lim = *arm.limits();
        let cfg = IkConfig::default();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut times = Vec::with_capacity(n);
        let (mut ok, mut restarts, mut iters) = (0usize, 0usize, Vec::with_capacity(n));
        let (mut worst_p, mut worst_r) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let q = JointVector::from_fn(|i, _| rng.random_range(lim.q_min[i]..lim.q_max[i]));
            let target = arm.forward_kinematics(&q).unwrap();
            let t0 = Instant::now();
            let res = arm.inverse_kinematics(&target, None, &cfg);
            times.push(t0.elapsed().as_secs_f64());
            if let Ok(sol) = res {
                let (dp, dr) = pose_distance(&arm.forward_kinematics(&sol.q).unwrap(), &target);
                if dp <= 1e-6 && dr <= 1e-6 && lim.contains(&sol.q) {
                    ok += 1;
                    worst_p = worst_p.max(dp);
                    worst_r = worst_r.max(dr);
                    restarts += sol.attempts - 1;
                    iters.push(sol.iterations);
                }
            }
        }
        times.sort_by(f64::total_cmp);
        iters.sort_unstable();
        let pct = |v: &[f64], p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        println!(
            "pose IK, {tool:?}: {ok}/{n} solved ({:.1} %), time median {:.1} µs, p90 {:.1} µs, max {:.1} µs; \
             iterations median {}, restarts {restarts} in all; worst error {worst_p:.1e} m, {worst_r:.1e} rad",
            100.0 * ok as f64 / n as f64,
            1e6 * pct(&times, 0.5),
            1e6 * pct(&times, 0.9),
            1e6 * times[n - 1],
            iters[iters.len() / 2],
        );
    }
    // Position-only targets, hand TCP.
    let arm = Arm::panda().with_tool(Tool::FrankaHand);
    let lim = *arm.limits();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut times = Vec::with_capacity(n);
    let mut ok = 0usize;
    for _ in 0..n {
        let q = JointVector::from_fn(|i, _| rng.random_range(lim.q_min[i]..lim.q_max[i]));
        let p = arm.forward_kinematics(&q).unwrap().translation.vector;
        let t0 = Instant::now();
        let res = arm.inverse_kinematics_position(&p, None, &IkConfig::default());
        times.push(t0.elapsed().as_secs_f64());
        if let Ok(sol) = res {
            let got = arm.forward_kinematics(&sol.q).unwrap().translation.vector;
            if (got - p).norm() <= 1e-6 && lim.contains(&sol.q) {
                ok += 1;
            }
        }
    }
    times.sort_by(f64::total_cmp);
    println!(
        "position-only IK, FrankaHand: {ok}/{n} solved, time median {:.1} µs, max {:.1} µs",
        1e6 * times[n / 2],
        1e6 * times[n - 1]
    );

    // Closed-form IK at the generating q7, hand TCP.
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut times = Vec::with_capacity(n);
    let (mut recovered, mut total) = (0usize, 0usize);
    for _ in 0..n {
        let q = JointVector::from_fn(|i, _| rng.random_range(lim.q_min[i]..lim.q_max[i]));
        let target = arm.forward_kinematics(&q).unwrap();
        let t0 = Instant::now();
        let sols = arm.analytic_ik(&target, q[6]).unwrap();
        times.push(t0.elapsed().as_secs_f64());
        total += sols.len();
        if sols.nearest(&q).is_some_and(|s| (s - q).abs().max() < 1e-8) {
            recovered += 1;
        }
    }
    times.sort_by(f64::total_cmp);
    println!(
        "analytic IK (q7 given), FrankaHand: generating q recovered {recovered}/{n}, \
         {:.2} solutions per target on average, time median {:.2} µs, max {:.1} µs",
        total as f64 / n as f64,
        1e6 * times[n / 2],
        1e6 * times[n - 1]
    );
}
