//! The pose state s = (p, Log(q*⁻¹ ⊗ q)): the maps' identities, the Jacobians against finite
//! differences, the hemisphere flip, the velocity maps against integrated orientations, and the
//! stability of a 6-D pose DS inside the log domain.

use std::f64::consts::PI;

use diffeo_ds::neural_field::{Activation, Architecture, Init, Network, NetworkSpec};
use diffeo_ds::ode_solvers::Method;
use diffeo_ds::pose::{self, PoseError, PoseFrame, Quaternion, Vector3};
use diffeo_ds::{DiffeoDs, Flow, Integration, LatentDynamics, RolloutConfig};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|c| c * c).sum::<f64>().sqrt()
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// A rotation vector of angle `angle` along the (normalised) direction `dir`.
fn along(dir: Vector3, angle: f64) -> Vector3 {
    let n = norm(&dir).max(1e-12);
    dir.map(|c| c / n * angle)
}

fn direction() -> impl Strategy<Value = Vector3> {
    proptest::array::uniform3(-1.0f64..1.0).prop_filter("not zero", |d| norm(d) > 1e-3)
}

fn unit_quaternion() -> impl Strategy<Value = Quaternion> {
    proptest::array::uniform4(-1.0f64..1.0)
        .prop_filter("not zero", |q| norm(q) > 1e-2)
        .prop_map(|q| {
            let n = norm(&q);
            q.map(|c| c / n)
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Log(Exp(r)) = r on the open ball ‖r‖ < π, including the series region near 0.
    #[test]
    fn log_of_exp_is_the_identity(dir in direction(), angle in prop_oneof![0.0f64..1e-6, 0.0f64..0.2, 0.0f64..3.1]) {
        let r = along(dir, angle);
        let back = pose::log(pose::exp(r)).unwrap();
        prop_assert!(dist(&back, &r) <= 1e-12 * (1.0 + angle), "{r:?} → {back:?}");
    }

    /// Exp(Log(q)) = ±q for unit quaternions (away from the angle π itself).
    #[test]
    fn exp_of_log_is_the_same_rotation(q in unit_quaternion()) {
        prop_assume!(q[0].abs() > 1e-9);
        let back = pose::exp(pose::log(q).unwrap());
        let same = pose::flip_to_hemisphere(back, q);
        prop_assert!(dist(&same, &q) <= 1e-14, "{q:?} → {back:?}");
        prop_assert!(pose::angle_between(back, q) <= 1e-7);
    }

    /// The left Jacobian is the derivative of Exp in the base frame:
    /// Log(Exp(r + h e) ⊗ Exp(r)⁻¹) = h J_l(r) e + O(h²); the right one in the body frame:
    /// Log(Exp(r)⁻¹ ⊗ Exp(r + h e)) = h J_r(r) e + O(h²) (central differences).
    #[test]
    fn jacobians_match_finite_differences_of_exp(dir in direction(), angle in prop_oneof![0.0f64..0.1, 0.0f64..3.0], e in direction()) {
        let r = along(dir, angle);
        let h = 1e-5;
        let shifted = |sign: f64| [0, 1, 2].map(|i| r[i] + sign * h * e[i]);
        let inv = pose::conjugate(pose::exp(r));
        let left = |s: f64| pose::log(pose::multiply(pose::exp(shifted(s)), inv)).unwrap();
        let right = |s: f64| pose::log(pose::multiply(inv, pose::exp(shifted(s)))).unwrap();
        let fd_left: Vector3 = [0, 1, 2].map(|i| (left(1.0)[i] - left(-1.0)[i]) / (2.0 * h));
        let fd_right: Vector3 = [0, 1, 2].map(|i| (right(1.0)[i] - right(-1.0)[i]) / (2.0 * h));
        let jl = pose::left_jacobian_times(r, e).unwrap();
        let jr = pose::right_jacobian_times(r, e).unwrap();
        prop_assert!(dist(&fd_left, &jl) <= 1e-8, "J_l {jl:?} vs {fd_left:?}");
        prop_assert!(dist(&fd_right, &jr) <= 1e-8, "J_r {jr:?} vs {fd_right:?}");
        // The matrix form agrees with the product form.
        let m = pose::left_jacobian(r).unwrap();
        let mv: Vector3 = m.map(|row| row[0] * e[0] + row[1] * e[1] + row[2] * e[2]);
        prop_assert!(dist(&mv, &jl) <= 1e-14);
    }

    /// The inverses undo the Jacobians everywhere in the log domain.
    #[test]
    fn jacobian_inverses_undo_the_jacobians(dir in direction(), angle in prop_oneof![0.0f64..0.1, 0.0f64..3.1], v in direction()) {
        let r = along(dir, angle);
        let jl = pose::left_jacobian_times(r, v).unwrap();
        let back = pose::left_jacobian_inverse_times(r, jl).unwrap();
        prop_assert!(dist(&back, &v) <= 1e-12, "{back:?} vs {v:?}");
        let jr = pose::right_jacobian_times(r, v).unwrap();
        let back = pose::right_jacobian_inverse_times(r, jr).unwrap();
        prop_assert!(dist(&back, &v) <= 1e-12);
    }

    /// The state does not depend on the sign of either quaternion, r has angle ≤ π, and the
    /// state maps back to the same pose.
    #[test]
    fn the_state_is_the_same_for_both_signs(target in unit_quaternion(), q in unit_quaternion(), p in proptest::array::uniform3(-1.0f64..1.0)) {
        let frame = PoseFrame::new([0.1, 0.2, 0.3], target).unwrap();
        let flipped = PoseFrame::new([0.1, 0.2, 0.3], pose::negate(target)).unwrap();
        let a = frame.to_state(p, q).unwrap();
        let b = frame.to_state(p, pose::negate(q)).unwrap();
        let c = flipped.to_state(p, q).unwrap();
        prop_assert!(dist(&a, &b) <= 1e-15 && dist(&a, &c) <= 1e-15, "{a:?} {b:?} {c:?}");
        let angle = norm(&a[3..]);
        prop_assert!(angle < PI);
        prop_assert!((angle - pose::angle_between(target, q)).abs() <= 1e-7);
        let (p2, q2) = frame.from_state(&a).unwrap();
        prop_assert!(dist(&p2, &p) == 0.0 && pose::angle_between(q2, q) <= 1e-7);
        // Shepperd's matrix conversion gives the same state.
        let m = pose::rotation_matrix(q);
        let d = frame.to_state_from_matrix(p, &m).unwrap();
        prop_assert!(dist(&a, &d) <= 1e-12, "{a:?} vs {d:?}");
    }
}

#[test]
fn the_hemisphere_flip_picks_the_short_way_round() {
    let target = pose::exp([0.0, 0.0, 3.0]);
    // 3.0 + 0.2 rad about z: the same as −3.08 rad, 0.2 rad from the target the short way.
    let q = pose::exp([0.0, 0.0, 3.2]);
    assert!(q.iter().zip(&target).map(|(a, b)| a * b).sum::<f64>() > 0.0);
    let far = pose::negate(q);
    let flipped = pose::flip_to_hemisphere(far, target);
    assert!(dist(&flipped, &q) == 0.0);
    let frame = PoseFrame::new([0.0; 3], target).unwrap();
    let s = frame.to_state([0.0; 3], far).unwrap();
    assert!(
        dist(&s[3..], &[0.0, 0.0, 0.2]) <= 1e-12,
        "{s:?}: the rotation vector takes the short way"
    );
}

#[test]
fn the_log_domain_ends_at_pi() {
    // A half turn: w = 0, both r and −r name it.
    assert!(matches!(
        pose::log([0.0, 1.0, 0.0, 0.0]),
        Err(PoseError::OutsideLogDomain { .. })
    ));
    let frame = PoseFrame::new([0.0; 3], [1.0, 0.0, 0.0, 0.0]).unwrap();
    for r in [[PI, 0.0, 0.0], [0.0, 3.0, 1.0]] {
        let s = [0.0, 0.0, 0.0, r[0], r[1], r[2]];
        assert!(matches!(
            frame.from_state(&s),
            Err(PoseError::OutsideLogDomain { .. })
        ));
        assert!(matches!(
            frame.angular_velocity_base(r, [1.0, 0.0, 0.0]),
            Err(PoseError::OutsideLogDomain { .. })
        ));
        assert!(matches!(
            frame.rate_from_base(r, [1.0, 0.0, 0.0]),
            Err(PoseError::OutsideLogDomain { .. })
        ));
    }
    assert!(
        frame
            .from_state(&[0.0, 0.0, 0.0, PI - 1e-9, 0.0, 0.0])
            .is_ok()
    );
}

#[test]
fn bad_input_is_a_typed_error() {
    assert!(matches!(
        PoseFrame::new([0.0; 3], [2.0, 0.0, 0.0, 0.0]),
        Err(PoseError::NotUnit { .. })
    ));
    assert!(matches!(
        PoseFrame::new([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]),
        Err(PoseError::NonFinite { .. })
    ));
    let frame = PoseFrame::new([0.0; 3], [1.0, 0.0, 0.0, 0.0]).unwrap();
    assert!(matches!(
        frame.to_state([0.0; 3], [f64::INFINITY, 0.0, 0.0, 0.0]),
        Err(PoseError::NonFinite { .. })
    ));
    assert!(matches!(
        frame.to_state([0.0; 3], [0.0; 4]),
        Err(PoseError::NotUnit { .. })
    ));
    assert!(matches!(
        frame.twist(&[0.0; 6], &[0.0, 0.0, 0.0, f64::NAN, 0.0, 0.0]),
        Err(PoseError::NonFinite { .. })
    ));
    // Slightly off-unit recorded quaternions are normalised, not refused.
    let s = frame
        .to_state([0.0; 3], [1.0 + 5e-4, 0.0, 0.0, 0.0])
        .unwrap();
    assert!(norm(&s) == 0.0);
}

/// RK4 on q̇ = ½ [0, ω_base] ⊗ q and q̇ = ½ q ⊗ [0, ω_body] along the straight state path
/// r(t) = r₀ + t c, with ω from the velocity maps, ends at q* ⊗ Exp(r(1)): the maps give the
/// angular velocity of the orientation the state names, and the inverse maps recover ṙ.
#[test]
fn angular_velocities_integrate_to_the_states_orientation() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for case in 0..20 {
        let rnd = |rng: &mut ChaCha8Rng| [0, 1, 2].map(|_| rng.random_range(-1.0..1.0));
        let target = pose::exp(rnd(&mut rng).map(|c| c * 2.0));
        let frame = PoseFrame::new([0.0; 3], target).unwrap();
        let r0 = rnd(&mut rng);
        let c = rnd(&mut rng);
        let r_at = |t: f64| [0, 1, 2].map(|i| r0[i] + t * c[i]);
        if norm(&r_at(1.0)) >= 3.0 || norm(&r0) >= 3.0 {
            continue;
        }
        let base = |t: f64, q: Quaternion| {
            let w = frame.angular_velocity_base(r_at(t), c).unwrap();
            pose::multiply([0.0, w[0], w[1], w[2]], q).map(|v| 0.5 * v)
        };
        let body = |t: f64, q: Quaternion| {
            let w = frame.angular_velocity_body(r_at(t), c).unwrap();
            pose::multiply(q, [0.0, w[0], w[1], w[2]]).map(|v| 0.5 * v)
        };
        let start = pose::multiply(target, pose::exp(r0));
        let end = pose::multiply(target, pose::exp(r_at(1.0)));
        for rhs in [&base as &dyn Fn(f64, Quaternion) -> Quaternion, &body] {
            let n = 200;
            let h = 1.0 / n as f64;
            let mut q = start;
            for k in 0..n {
                let t = k as f64 * h;
                let add =
                    |q: Quaternion, d: Quaternion, s: f64| [0, 1, 2, 3].map(|i| q[i] + s * d[i]);
                let k1 = rhs(t, q);
                let k2 = rhs(t + h / 2.0, add(q, k1, h / 2.0));
                let k3 = rhs(t + h / 2.0, add(q, k2, h / 2.0));
                let k4 = rhs(t + h, add(q, k3, h));
                q = [0, 1, 2, 3]
                    .map(|i| q[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
            }
            let err = pose::angle_between(q, end);
            assert!(
                err < 1e-9,
                "case {case}: integrated orientation off by {err} rad"
            );
        }
        // The inverse maps give back ṙ from either angular velocity.
        let r = r_at(0.5);
        let wb = frame.angular_velocity_base(r, c).unwrap();
        let wr = frame.angular_velocity_body(r, c).unwrap();
        assert!(dist(&frame.rate_from_base(r, wb).unwrap(), &c) < 1e-12);
        assert!(dist(&frame.rate_from_body(r, wr).unwrap(), &c) < 1e-12);
    }
}

/// A random 6-D pose DS with its flow pinned at the target state s* = (p*, 0).
fn pose_ds(seed: u64, target: [f64; 6]) -> DiffeoDs {
    let net = Network::new(NetworkSpec {
        architecture: Architecture::Mlp {
            hidden_layers: 2,
            width: 16,
        },
        activation: Activation::Tanh,
        input_dim: 6,
        seed,
        init: Init::Default,
        spectral_norm: None,
        output_dim: None,
        time_input: true,
    })
    .unwrap();
    let integration = Integration::Fixed {
        method: Method::Rk4,
        steps: 10,
    };
    let flow = Flow::pinned(net, integration, target.to_vec()).unwrap();
    DiffeoDs::new(flow, LatentDynamics::identity(6), target.to_vec()).unwrap()
}

/// The guarantee of the module docs, tested: random positions in a box and orientations up to
/// 2.6 rad from the target, kept when V(s₀) is below 0.9 of the largest level inside the box
/// and the log domain. From each, V falls at every Euler step, ‖r‖ stays below π, and the pose
/// converges: position within 1 mm and rotation angle within 0.01 rad of the target.
#[test]
fn pose_ds_converges_with_falling_lyapunov_function_inside_the_log_domain() {
    let target = PoseFrame::new([0.4, 0.0, 0.4], pose::exp([0.3, -0.2, 1.0])).unwrap();
    let s_star = target.target_state();
    // Starts within ±0.3 m; the box for the level is wide enough that the log domain binds.
    let half = 0.3;
    let position_box = [0, 1, 2].map(|i| [s_star[i] - 4.0, s_star[i] + 4.0]);
    let cfg = RolloutConfig {
        stop_radius: Some(1e-4),
        ..RolloutConfig::euler(0.05, 600)
    };
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut kept = 0;
    for seed in 0..3 {
        let ds = pose_ds(seed, s_star);
        let level = pose::log_domain_level(&ds, None, position_box, 5).unwrap();
        assert!(level.level.is_finite() && level.level > 0.0, "{level:?}");
        for k in 0..40 {
            let p = [0, 1, 2].map(|i| s_star[i] + rng.random_range(-half..half));
            let dir = [0, 1, 2].map(|_| rng.random_range(-1.0..1.0));
            let r = along(dir, rng.random_range(0.0..2.6));
            let q = pose::multiply(target.orientation(), pose::exp(r));
            let s0 = target.to_state(p, q).unwrap();
            let (v0, _) = ds.lyapunov(&s0).unwrap();
            if v0 >= 0.9 * level.level {
                continue;
            }
            kept += 1;
            let path = ds.rollout(&s0, &cfg).unwrap();
            assert!(
                path.reached_target,
                "seed {seed} start {k}: {:?}",
                path.last()
            );
            let mut v_prev = f64::INFINITY;
            for i in 0..path.len() {
                let s = path.state(i);
                let (v, _) = ds.lyapunov(s).unwrap();
                assert!(v < v_prev, "seed {seed} start {k}: V rose at step {i}");
                assert!(norm(&s[3..]) < PI, "left the log domain at step {i}");
                v_prev = v;
            }
            let last: [f64; 6] = path.last().try_into().unwrap();
            let (p_end, q_end) = target.from_state(&last).unwrap();
            assert!(dist(&p_end, &target.position()) <= 1e-3);
            assert!(pose::angle_between(q_end, target.orientation()) <= 0.01);
        }
    }
    assert!(
        kept >= 60,
        "only {kept} of 120 starts lay inside the guaranteed level"
    );
}

#[test]
fn the_level_is_refused_for_a_model_that_is_not_6_d() {
    let net = Network::new(NetworkSpec::mlp(3, 1, 8, Activation::Tanh)).unwrap();
    let flow = Flow::new(net, Integration::default()).unwrap();
    let ds = DiffeoDs::new(flow, LatentDynamics::identity(3), vec![0.0; 3]).unwrap();
    assert!(matches!(
        pose::log_domain_level(&ds, None, [[0.0, 1.0]; 3], 4),
        Err(PoseError::DimensionMismatch { .. })
    ));
}

/// For the identity flow V = ‖s − s*‖², so the level over a box that holds s* in its middle is
/// min(π², (half width)²): the grid meets both minima exactly.
#[test]
fn the_level_of_the_identity_flow_is_the_nearest_boundary() {
    let mut spec = NetworkSpec::mlp(6, 1, 8, Activation::Tanh);
    spec.init = Init::ZeroField;
    let flow = Flow::new(Network::new(spec).unwrap(), Integration::default()).unwrap();
    let ds = DiffeoDs::new(flow, LatentDynamics::identity(6), vec![0.0; 6]).unwrap();
    let wide = pose::log_domain_level(&ds, None, [[-5.0, 5.0]; 3], 5).unwrap();
    assert!((wide.level - PI * PI).abs() < 1e-12, "{wide:?}");
    let narrow = pose::log_domain_level(&ds, None, [[-1.0, 1.0]; 3], 5).unwrap();
    assert!((narrow.level - 1.0).abs() < 1e-12, "{narrow:?}");
}

/// Issue 32's goal on a trained model: a pose DS learned from three synthetic pose
/// demonstrations (quaternion paths, converted to s = (p, Log(q*⁻¹ ⊗ q)) as the CSV reader
/// does), then 1 000 random starts — positions within ±0.25 m and orientations up to 2.5 rad from
/// the target, kept when V(s₀) < 0.9 of the log-domain level — all converge to within 1 mm and
/// 1e-3 rad (hence ≤ 0.01 rad) with V falling at every step.
#[test]
fn a_trained_pose_ds_converges_from_a_thousand_random_starts() {
    use diffeo_ds::{Normalization, PathOutcome, TrainConfig, TrainingData, check_paths, train};

    let target = PoseFrame::new([0.5, 0.1, 0.3], pose::exp([2.8, 0.3, -0.2])).unwrap();
    let s_star = target.target_state();
    // Three demonstrations: minimum-jerk position paths, and orientations that turn about a
    // bent axis toward the target (so r(t) is not a straight line).
    let starts = [
        ([0.3, -0.1, 0.5], [0.8, -0.5, 0.3]),
        ([0.7, 0.3, 0.45], [-0.6, 0.4, 0.9]),
        ([0.45, -0.2, 0.1], [0.2, 1.0, -0.4]),
    ];
    let (n, duration) = (60, 4.0);
    let mut states: Vec<[f64; 6]> = Vec::new();
    for (p0, r0) in &starts {
        for i in 0..n {
            let t = i as f64 / (n - 1) as f64;
            let m = t * t * t * (10.0 - 15.0 * t + 6.0 * t * t);
            let p = [0, 1, 2].map(|j| p0[j] + (s_star[j] - p0[j]) * m);
            let bend = [0.0, 0.0, 0.6 * m * (1.0 - m)];
            let r = [0, 1, 2].map(|j| r0[j] * (1.0 - m) + bend[j]);
            let q = pose::multiply(target.orientation(), pose::exp(r));
            states.push(target.to_state(p, q).unwrap());
        }
    }
    // Normalise about the target (x_model = (s − s*)/scale) and difference the states.
    let scale = 2.0
        * states
            .iter()
            .flat_map(|s| (0..6).map(move |j| (s[j] - s_star[j]).abs()))
            .fold(0.0, f64::max);
    let h = duration / (n - 1) as f64;
    let (mut xs, mut vs) = (Vec::new(), Vec::new());
    for k in 0..starts.len() {
        let demo = &states[k * n..(k + 1) * n];
        for i in 0..n {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            for j in 0..6 {
                xs.push((demo[i][j] - s_star[j]) / scale);
                vs.push((demo[b][j] - demo[a][j]) / ((b - a) as f64 * h) / scale);
            }
        }
    }
    let data = TrainingData::new(6, xs, vs).unwrap();
    let mut ds = pose_ds(5, [0.0; 6]);
    let config = TrainConfig {
        iterations: 150,
        learning_rate: 1e-2,
        ..TrainConfig::default()
    };
    let report = train(&mut ds, &data, None, &config, |_| {
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    assert!(
        report.final_loss * 3.0 <= report.initial_loss,
        "training did not learn: {report:?}"
    );
    let normalization = Normalization {
        scale,
        offset: s_star.to_vec(),
        unit: "m, rad".into(),
    };
    let position_box = [0, 1, 2].map(|i| [s_star[i] - 2.0, s_star[i] + 2.0]);
    let level = pose::log_domain_level(&ds, Some(&normalization), position_box, 5).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let (mut model_starts, mut drawn) = (Vec::new(), 0);
    while model_starts.len() < 1000 * 6 {
        drawn += 1;
        let p = [0, 1, 2].map(|i| s_star[i] + rng.random_range(-0.25..0.25));
        let dir = [0, 1, 2].map(|_| rng.random_range(-1.0..1.0));
        let r = along(dir, rng.random_range(0.0..2.5));
        let s = target
            .to_state(p, pose::multiply(target.orientation(), pose::exp(r)))
            .unwrap();
        let x: Vec<f64> = (0..6).map(|j| (s[j] - s_star[j]) / scale).collect();
        if ds.lyapunov(&x).unwrap().0 < 0.9 * level.level {
            model_starts.extend(x);
        }
    }
    let cfg = RolloutConfig {
        stop_radius: Some(1e-3 / scale),
        ..RolloutConfig::euler(0.05, 2000)
    };
    println!(
        "trained pose DS: loss {:.3e} -> {:.3e}; level {:.3} (model units), {drawn} starts drawn for 1000 inside it",
        report.initial_loss, report.final_loss, level.level
    );
    let checks = check_paths(&ds, &model_starts, &cfg, 64).unwrap();
    assert_eq!(checks.len(), 1000);
    for (k, c) in checks.iter().enumerate() {
        assert_eq!(c.outcome, PathOutcome::Converged, "start {k}: {c:?}");
        assert!(c.lyapunov_decreasing && c.finite, "start {k}: {c:?}");
        // ‖s − s*‖ ≤ 1e-3 in task units bounds both the position (m) and the angle ‖r‖ (rad).
        assert!(c.final_distance * scale <= 1e-3, "start {k}: {c:?}");
    }
}
