//! Tape and tape-free paths agree; save/load reproduces outputs bit for bit; init and
//! Lipschitz properties.

use crate::common::{random_matrix, rng};
use crate::network_grads::specs;
use neural_field::{
    Activation, Architecture, Init, Matrix, Network, NetworkError, NetworkSpec, SaveError,
    SpectralNorm, Tape, Workspace,
};
use rand::Rng;

#[test]
fn tape_and_tape_free_paths_agree_to_1e_12() {
    for spec in specs() {
        let net = Network::new(spec).unwrap();
        let mut g = rng(spec.seed + 50);
        for b in [1usize, 3, 20] {
            let x = random_matrix(&mut g, b, 2, -1.5, 1.5);
            let tans = vec![
                random_matrix(&mut g, b, 2, -1.0, 1.0),
                random_matrix(&mut g, b, 2, -1.0, 1.0),
            ];
            let t = 0.45;
            let mut tape = Tape::new();
            let p = net.params_on_tape(&mut tape);
            let xv = tape.constant(x.clone());
            let tv: Vec<_> = tans.iter().map(|m| tape.constant(m.clone())).collect();
            let (v, dv) = net.forward_tape(&mut tape, &p, xv, t, &tv);
            let mut ws = Workspace::new(&net);
            // Batched.
            let mut vb = Matrix::zeros(b, 2);
            let mut tb = vec![Matrix::zeros(b, 2), Matrix::zeros(b, 2)];
            net.eval_batch(&x, t, &tans, &mut vb, &mut tb, &mut ws);
            let diff = |a: &[f64], c: &[f64]| {
                a.iter()
                    .zip(c)
                    .fold(0.0_f64, |m, (p, q)| m.max((p - q).abs()))
            };
            assert!(diff(vb.as_slice(), tape.value(v).as_slice()) <= 1e-12);
            for i in 0..2 {
                assert!(diff(tb[i].as_slice(), tape.value(dv[i]).as_slice()) <= 1e-12);
            }
            // Single point, with tangents and the full Jacobian.
            for r in 0..b {
                let mut vo = [0.0; 2];
                let tin: Vec<f64> = tans.iter().flat_map(|m| m.row(r).to_vec()).collect();
                let mut tout = [0.0; 4];
                net.eval_with_tangents(x.row(r), t, &tin, &mut vo, &mut tout, &mut ws);
                assert!(
                    diff(&vo, tape.value(v).row(r)) <= 1e-12,
                    "{:?}",
                    spec.architecture
                );
                for i in 0..2 {
                    assert!(diff(&tout[2 * i..2 * i + 2], tape.value(dv[i]).row(r)) <= 1e-12);
                }
                let mut jac = [0.0; 4];
                net.jacobian(x.row(r), t, &mut jac, &mut ws);
                // Dv·T₀ = J T₀.
                let t0 = tans[0].row(r);
                let jt = [
                    jac[0] * t0[0] + jac[1] * t0[1],
                    jac[2] * t0[0] + jac[3] * t0[1],
                ];
                assert!(diff(&jt, tape.value(dv[0]).row(r)) <= 1e-12);
            }
        }
    }
}

#[test]
fn jacobian_on_the_tape_equals_the_tape_free_jacobian() {
    for spec in specs() {
        let net = Network::new(spec).unwrap();
        let x = random_matrix(&mut rng(spec.seed + 9), 5, 2, -1.0, 1.0);
        let mut tape = Tape::new();
        let p = net.params_on_tape(&mut tape);
        let xv = tape.constant(x.clone());
        let (_, jac) = net.jacobian_tape(&mut tape, &p, xv, 0.8);
        let mut ws = Workspace::new(&net);
        for r in 0..5 {
            let mut j = [0.0; 4];
            net.jacobian(x.row(r), 0.8, &mut j, &mut ws);
            for (a, b) in j.iter().zip(tape.value(jac).row(r)) {
                assert!((a - b).abs() <= 1e-12, "{a} vs {b}");
            }
        }
    }
}

#[test]
fn zero_field_init_gives_v_identically_zero() {
    let spec = NetworkSpec {
        init: Init::ZeroField,
        ..NetworkSpec::mlp(3, 2, 16, Activation::Tanh)
    };
    let net = Network::new(spec).unwrap();
    let mut ws = Workspace::new(&net);
    let mut g = rng(3);
    for _ in 0..10 {
        let x: Vec<f64> = (0..3).map(|_| g.random_range(-2.0..2.0)).collect();
        let (mut v, mut jac) = ([1.0; 3], [1.0; 9]);
        net.eval(&x, 0.5, &mut v, &mut ws);
        net.jacobian(&x, 0.5, &mut jac, &mut ws);
        assert!(v.iter().chain(&jac).all(|a| a.abs() < 1e-300));
    }
}

#[test]
fn save_load_round_trip_is_bit_for_bit() {
    let dir = std::env::temp_dir().join(format!("neural-field-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (k, spec) in specs().into_iter().enumerate() {
        let mut net = Network::new(spec).unwrap();
        // Perturb so the file holds non-initial values.
        let p: Vec<f64> = net
            .params()
            .iter()
            .map(|x| x * 1.000_000_1 + 1e-9)
            .collect();
        net.set_params(&p);
        net.update_spectral_norm();
        let path = dir.join(format!("net{k}.json"));
        net.save(&path).unwrap();
        let back = Network::load(&path).unwrap();
        assert_eq!(back.spec(), net.spec());
        let mut ws = Workspace::new(&net);
        let mut g = rng(k as u64);
        for _ in 0..5 {
            let x = [g.random_range(-1.0..1.0), g.random_range(-1.0..1.0)];
            let (mut j1, mut j2) = ([0.0; 4], [0.0; 4]);
            let (mut v1, mut v2) = ([0.0; 2], [0.0; 2]);
            net.eval(&x, 0.1, &mut v1, &mut ws);
            back.eval(&x, 0.1, &mut v2, &mut ws);
            net.jacobian(&x, 0.1, &mut j1, &mut ws);
            back.jacobian(&x, 0.1, &mut j2, &mut ws);
            for (a, b) in v1.iter().chain(&j1).zip(v2.iter().chain(&j2)) {
                assert_eq!(a.to_bits(), b.to_bits());
            }
        }
        // Embedded in another serde struct.
        #[derive(serde::Serialize, serde::Deserialize)]
        struct Model {
            name: String,
            field: Network,
        }
        let text = serde_json::to_string(&Model {
            name: "m".into(),
            field: net.clone(),
        })
        .unwrap();
        let m: Model = serde_json::from_str(&text).unwrap();
        assert!(
            m.field
                .params()
                .iter()
                .zip(net.params())
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_files_are_typed_errors() {
    let net = Network::new(NetworkSpec::mlp(2, 2, 4, Activation::Tanh)).unwrap();
    let dir = std::env::temp_dir().join(format!("neural-field-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("net.json");
    net.save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let truncated = &text[..text.len() / 2];
    assert!(matches!(
        Network::from_json(truncated),
        Err(SaveError::Corrupt(_))
    ));
    assert!(matches!(
        Network::from_json("{\"format\": 3}"),
        Err(SaveError::Corrupt(_))
    ));
    let v2 = text.replacen("\"version\":1", "\"version\":2", 1);
    assert!(matches!(
        Network::from_json(&v2),
        Err(SaveError::UnsupportedVersion { found: 2 })
    ));
    let other = text.replacen("neural-field/network", "something-else", 1);
    assert!(matches!(
        Network::from_json(&other),
        Err(SaveError::WrongFormat(_))
    ));
    // Another architecture with these parameters: a width-5 spec, width-4 values.
    let arch = text.replacen("\"width\":4", "\"width\":5", 1);
    assert!(matches!(
        Network::from_json(&arch),
        Err(SaveError::Invalid(NetworkError::ParamCount { .. }))
    ));
    assert!(matches!(
        Network::load(dir.join("missing.json")),
        Err(SaveError::Io { .. })
    ));
    let spec = *net.spec();
    let mut p = net.params().to_vec();
    p[3] = f64::NAN;
    assert!(matches!(
        Network::from_parts(spec, &p, None),
        Err(NetworkError::NonFinite { index: 3 })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn invalid_specs_are_rejected() {
    let bad = NetworkSpec::mlp(0, 2, 4, Activation::Tanh);
    assert!(matches!(
        Network::new(bad),
        Err(NetworkError::InvalidSpec(_))
    ));
    let bad = NetworkSpec {
        architecture: Architecture::ResNet {
            blocks: 0,
            width: 4,
        },
        ..NetworkSpec::mlp(2, 1, 1, Activation::Tanh)
    };
    assert!(Network::new(bad).is_err());
}

/// max over random pairs of ‖v(t, x) − v(t, y)‖ / ‖x − y‖.
fn empirical_lipschitz(net: &Network, seed: u64) -> f64 {
    let mut g = rng(seed);
    let mut ws = Workspace::new(net);
    let mut best = 0.0_f64;
    for _ in 0..2000 {
        let x = [g.random_range(-2.0..2.0), g.random_range(-2.0..2.0)];
        let y = [
            x[0] + g.random_range(-0.5..0.5),
            x[1] + g.random_range(-0.5..0.5),
        ];
        let (mut vx, mut vy) = ([0.0; 2], [0.0; 2]);
        net.eval(&x, 0.5, &mut vx, &mut ws);
        net.eval(&y, 0.5, &mut vy, &mut ws);
        let num = ((vx[0] - vy[0]).powi(2) + (vx[1] - vy[1]).powi(2)).sqrt();
        let den = ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2)).sqrt();
        best = best.max(num / den);
    }
    best
}

#[test]
fn lipschitz_bound_holds_and_spectral_norm_caps_it() {
    for spec in specs() {
        let net = Network::new(spec).unwrap();
        let bound = net.lipschitz_bound();
        let emp = empirical_lipschitz(&net, spec.seed);
        assert!(
            emp <= bound,
            "{:?}: empirical {emp} > bound {bound}",
            spec.architecture
        );
    }
    // Spectral normalisation with c = 0.5 on a 3-layer MLP: after converged power iteration
    // each layer's σ_max ≤ 0.5 (+ power-iteration slack), so the bound is ≈ 0.5³.
    let spec = NetworkSpec {
        spectral_norm: Some(SpectralNorm {
            coefficient: 0.5,
            iterations: 200,
        }),
        seed: 9,
        ..NetworkSpec::mlp(2, 2, 16, Activation::Tanh)
    };
    let net = Network::new(spec).unwrap();
    let plain = Network::new(NetworkSpec {
        spectral_norm: None,
        ..spec
    })
    .unwrap();
    let b = net.lipschitz_bound();
    assert!(b <= 0.125 * (1.0 + 1e-6), "bound {b}");
    assert!(plain.lipschitz_bound() > b);
}

#[test]
fn paper_architectures_have_the_expected_parameter_counts_and_evaluate() {
    // d = 2, input row [x, t] of 3 entries, width 512.
    let w = 512;
    let cases = [
        // FC-3: 3·w + w, then 2 × (w² + w), then 2w + 2.
        (
            Architecture::Mlp {
                hidden_layers: 3,
                width: w,
            },
            3 * w + w + 2 * (w * w + w) + 2 * w + 2,
        ),
        // ResNet-8: input projection 3w + w, 8 × (w² + w), output 2w + 2.
        (
            Architecture::ResNet {
                blocks: 8,
                width: w,
            },
            3 * w + w + 8 * (w * w + w) + 2 * w + 2,
        ),
        // ResNet-10 with layer norm: each block adds γ and β (2w).
        (
            Architecture::ResNetLn {
                blocks: 10,
                width: w,
            },
            3 * w + w + 10 * (w * w + 3 * w) + 2 * w + 2,
        ),
    ];
    for (architecture, expected) in cases {
        let spec = NetworkSpec {
            architecture,
            ..NetworkSpec::mlp(2, 1, 1, Activation::Tanh)
        };
        let net = Network::new(spec).unwrap();
        assert_eq!(net.num_params(), expected, "{architecture:?}");
        let mut ws = Workspace::new(&net);
        let mut jac = [0.0; 4];
        net.jacobian(&[0.2, -0.1], 0.5, &mut jac, &mut ws);
        assert!(jac.iter().all(|x| x.is_finite()));
    }
}

/// A network with p ≠ d outputs, with and without the time input: every tape-free path agrees
/// with the tape, and the p × d Jacobian equals central differences of the output.
#[test]
fn a_network_with_its_own_output_dimension_agrees_on_every_path() {
    let mlp = Architecture::Mlp {
        hidden_layers: 2,
        width: 7,
    };
    let resnet = Architecture::ResNetLn {
        blocks: 1,
        width: 5,
    };
    for (arch, time_input) in [(mlp, true), (resnet, true), (mlp, false), (resnet, false)] {
        let (d, p) = (2, 3);
        let net = Network::new(NetworkSpec {
            architecture: arch,
            output_dim: Some(p),
            time_input,
            ..NetworkSpec::mlp(d, 1, 1, Activation::Tanh)
        })
        .unwrap();
        assert_eq!(net.output_dim(), p);
        let with_time = Network::new(NetworkSpec {
            time_input: true,
            ..*net.spec()
        })
        .unwrap();
        let width = match arch {
            Architecture::Mlp { width, .. } | Architecture::ResNetLn { width, .. } => width,
            Architecture::ResNet { width, .. } => width,
        };
        // Without the time input the first weight lacks its time row.
        let missing = if time_input { 0 } else { width };
        assert_eq!(net.num_params() + missing, with_time.num_params());
        let mut g = rng(71);
        let b = 4;
        let x = random_matrix(&mut g, b, d, -1.0, 1.0);
        if !time_input {
            let mut ws = Workspace::new(&net);
            let (mut early, mut late) = (vec![0.0; p], vec![0.0; p]);
            net.eval(x.row(0), 0.1, &mut early, &mut ws);
            net.eval(x.row(0), 0.9, &mut late, &mut ws);
            assert_eq!(early, late, "no time input, no dependence on t");
        }
        let tan = random_matrix(&mut g, b, d, -1.0, 1.0);
        let t = 0.3;
        let mut tape = Tape::new();
        let params = net.params_on_tape(&mut tape);
        let (xv, tv) = (tape.constant(x.clone()), tape.constant(tan.clone()));
        let (v, dv) = net.forward_tape(&mut tape, &params, xv, t, &[tv]);
        assert_eq!(tape.value(v).shape(), (b, p));
        let mut ws = Workspace::new(&net);
        let (mut vb, mut tb) = (Matrix::zeros(b, p), vec![Matrix::zeros(b, p)]);
        net.eval_batch(&x, t, std::slice::from_ref(&tan), &mut vb, &mut tb, &mut ws);
        let mut stacked_in = x.as_slice().to_vec();
        stacked_in.extend_from_slice(tan.as_slice());
        let mut stacked_out = vec![0.0; 2 * b * p];
        net.eval_stacked(b, t, &stacked_in, &mut stacked_out, &mut ws);
        let close = |a: &[f64], c: &[f64]| a.iter().zip(c).all(|(u, w)| (u - w).abs() <= 1e-12);
        assert!(close(vb.as_slice(), tape.value(v).as_slice()));
        assert!(close(tb[0].as_slice(), tape.value(dv[0]).as_slice()));
        assert!(close(&stacked_out[..b * p], vb.as_slice()));
        assert!(close(&stacked_out[b * p..], tb[0].as_slice()));
        for row in 0..b {
            let (mut one, mut tan_out) = (vec![0.0; p], vec![0.0; p]);
            net.eval_with_tangents(x.row(row), t, tan.row(row), &mut one, &mut tan_out, &mut ws);
            assert!(close(&one, vb.row(row)) && close(&tan_out, tb[0].row(row)));
            let mut jac = vec![0.0; p * d];
            net.jacobian(x.row(row), t, &mut jac, &mut ws);
            for c in 0..d {
                let h = 1e-6;
                let (mut up, mut down) = (x.row(row).to_vec(), x.row(row).to_vec());
                up[c] += h;
                down[c] -= h;
                let (mut vu, mut vd) = (vec![0.0; p], vec![0.0; p]);
                net.eval(&up, t, &mut vu, &mut ws);
                net.eval(&down, t, &mut vd, &mut ws);
                for r in 0..p {
                    let fd = (vu[r] - vd[r]) / (2.0 * h);
                    assert!((jac[r * d + c] - fd).abs() <= 1e-7, "{arch:?} J[{r}][{c}]");
                }
            }
        }
    }
}
