#![allow(
    clippy::float_cmp,
    reason = "subsampling, splitting and flattening copy values: they must be bit-identical"
)]

use approx::assert_relative_eq;
use lasa_data::{Demo, DemoSplit, LasaError, Shape, ShapeData, StartTransient, load, load_all};

fn sshape() -> ShapeData {
    load(Shape::Sshape).unwrap()
}

#[test]
fn normalised_data_lies_in_the_unit_box_with_target_at_origin() {
    for data in load_all().unwrap() {
        let n = data.normalize().unwrap();
        let mut max_abs = 0.0_f64;
        for d in &n.data.demos {
            for p in &d.pos {
                assert!(
                    p[0].abs() <= 0.5 && p[1].abs() <= 0.5,
                    "{} {p:?}",
                    data.shape
                );
                max_abs = max_abs.max(p[0].abs()).max(p[1].abs());
            }
            assert_eq!(d.end(), Some([0.0, 0.0]));
        }
        // The box is filled along the widest direction.
        assert_eq!(max_abs.to_bits(), 0.5_f64.to_bits(), "{}", data.shape);
        assert_eq!(n.origin, [0.0, 0.0]);
    }
}

#[test]
fn normalisation_is_one_uniform_scale_and_inverts() {
    let data = sshape();
    let n = data.normalize().unwrap();
    assert!(n.scale > 1.0);
    let (lo, hi) = data.bounds().unwrap();
    let (nlo, nhi) = n.data.bounds().unwrap();
    // Aspect ratio kept.
    assert_relative_eq!(
        (hi[0] - lo[0]) / (hi[1] - lo[1]),
        (nhi[0] - nlo[0]) / (nhi[1] - nlo[1]),
        max_relative = 1e-12
    );
    for (d, nd) in data.demos.iter().zip(&n.data.demos) {
        assert_eq!(d.t, nd.t);
        assert_eq!(d.dt.to_bits(), nd.dt.to_bits());
        for k in 0..d.len() {
            let back = n.to_mm(nd.pos[k]);
            assert_relative_eq!(back[0], d.pos[k][0], epsilon = 1e-12, max_relative = 1e-14);
            assert_relative_eq!(back[1], d.pos[k][1], epsilon = 1e-12, max_relative = 1e-14);
            let fwd = n.from_mm(d.pos[k]);
            assert_relative_eq!(fwd[0], nd.pos[k][0], epsilon = 1e-15);
            let v = n.vel_to_mm(nd.vel[k]);
            assert_relative_eq!(v[0], d.vel[k][0], epsilon = 1e-12, max_relative = 1e-14);
            assert_relative_eq!(v[1], d.vel[k][1], epsilon = 1e-12, max_relative = 1e-14);
            for i in 0..2 {
                assert_relative_eq!(nd.acc[k][i] * n.scale, d.acc[k][i], max_relative = 1e-14);
            }
        }
    }
}

#[test]
fn degenerate_data_cannot_be_normalised() {
    let mut data = sshape();
    for d in &mut data.demos {
        d.pos.iter_mut().for_each(|p| *p = [0.0, 0.0]);
    }
    assert!(matches!(
        data.normalize(),
        Err(LasaError::Degenerate { .. })
    ));
    let mut data = sshape();
    data.demos[3].vel[10][1] = f64::NAN;
    assert!(matches!(
        data.normalize(),
        Err(LasaError::Degenerate { .. })
    ));
    data.demos.clear();
    assert!(matches!(
        data.normalize(),
        Err(LasaError::Degenerate { .. })
    ));
}

#[test]
fn subsample_every_kth_point() {
    let data = sshape();
    let s = data.subsample_every(10).unwrap();
    assert_eq!(s.n_samples(), 7 * 100);
    for (d, sd) in data.demos.iter().zip(&s.demos) {
        assert_eq!(sd.len(), 100);
        for (j, p) in sd.pos.iter().enumerate() {
            assert_eq!(*p, d.pos[10 * j]);
            assert_eq!(sd.vel[j], d.vel[10 * j]);
            assert_eq!(sd.t[j].to_bits(), d.t[10 * j].to_bits());
        }
        assert_relative_eq!(sd.dt, 10.0 * d.dt, max_relative = 1e-15);
    }
    assert_relative_eq!(s.dt, 10.0 * data.dt, max_relative = 1e-15);
    assert_eq!(data.subsample_every(1).unwrap(), data);
    assert_eq!(data.subsample_every(3).unwrap().demos[0].len(), 334);
    assert!(matches!(
        data.subsample_every(0),
        Err(LasaError::InvalidArgument(_))
    ));
}

#[test]
fn subsample_to_n_points_keeps_both_ends_evenly() {
    let data = sshape();
    let s = data.subsample_to(100).unwrap();
    for (d, sd) in data.demos.iter().zip(&s.demos) {
        assert_eq!(sd.len(), 100);
        assert_eq!(sd.pos[0], d.pos[0]);
        assert_eq!(sd.end(), Some([0.0, 0.0]));
        // 999 / 99 ≈ 10.09: every gap is 10 or 11 samples.
        let idx: Vec<usize> =
            sd.t.iter()
                .map(|t| d.t.iter().position(|x| x.to_bits() == t.to_bits()).unwrap())
                .collect();
        assert!(
            idx.windows(2)
                .all(|w| w[1] - w[0] == 10 || w[1] - w[0] == 11),
            "{idx:?}"
        );
        assert_relative_eq!(sd.dt, d.dt * 999.0 / 99.0, max_relative = 1e-15);
    }
    assert_eq!(data.subsample_to(1000).unwrap(), data);
    assert!(matches!(
        data.subsample_to(1),
        Err(LasaError::InvalidArgument(_))
    ));
    assert!(matches!(
        data.subsample_to(1001),
        Err(LasaError::InvalidArgument(_))
    ));
}

#[test]
fn splits_by_demonstration() {
    let data = sshape();
    let all = data.split(&DemoSplit::All).unwrap();
    assert_eq!((all.train.n_demos(), all.test.n_demos()), (7, 0));
    assert_eq!(all.train, data);

    let s = data.split(&DemoSplit::First(4)).unwrap();
    assert_eq!((s.train.n_demos(), s.test.n_demos()), (4, 3));
    assert_eq!(s.train.demos[..], data.demos[..4]);
    assert_eq!(s.test.demos[..], data.demos[4..]);

    let s = data.split(&DemoSplit::Train(vec![6, 0])).unwrap();
    assert_eq!(
        s.train.demos,
        vec![data.demos[6].clone(), data.demos[0].clone()]
    );
    assert_eq!(s.test.demos[..], data.demos[1..6]);

    for bad in [
        DemoSplit::First(0),
        DemoSplit::First(8),
        DemoSplit::Train(vec![]),
        DemoSplit::Train(vec![1, 1]),
        DemoSplit::Train(vec![7]),
    ] {
        assert!(
            matches!(data.split(&bad), Err(LasaError::InvalidArgument(_))),
            "{bad:?}"
        );
    }
    assert!(data.select(&[9]).is_err());
}

#[test]
fn training_pairs_concatenate_demos_row_major() {
    let data = sshape().subsample_every(10).unwrap();
    let (x, xdot) = data.training_pairs();
    let (xf, xdotf) = data.training_pairs_flat();
    assert_eq!((x.len(), xdot.len()), (700, 700));
    assert_eq!((xf.len(), xdotf.len()), (1400, 1400));
    for n in 0..7 {
        for k in 0..100 {
            let row = 100 * n + k;
            assert_eq!(x[row], data.demos[n].pos[k]);
            assert_eq!(xdot[row], data.demos[n].vel[k]);
            assert_eq!([xf[2 * row], xf[2 * row + 1]], data.demos[n].pos[k]);
            assert_eq!([xdotf[2 * row], xdotf[2 * row + 1]], data.demos[n].vel[k]);
        }
    }
    assert_eq!(data.demos[2].pos_flat(), xf[400..600]);
    assert_eq!(data.demos[2].vel_flat(), xdotf[400..600]);
}

/// A demonstration with the given speeds along x (positions integrate them at dt = 1).
fn demo_with_speeds(speeds: &[f64]) -> Demo {
    let mut x = 0.0;
    let pos = speeds
        .iter()
        .map(|s| {
            let p = [x, 0.0];
            x += s;
            p
        })
        .collect();
    Demo {
        pos,
        vel: speeds.iter().map(|&s| [s, 0.0]).collect(),
        acc: vec![[0.0, 0.0]; speeds.len()],
        t: (0..speeds.len()).map(|k| k as f64).collect(),
        dt: 1.0,
    }
}

#[test]
fn start_transients_are_cut_at_the_slowest_early_sample() {
    // Starts at 5, slows to 0.2 at index 3, then the motion proper: cut 3 samples.
    let moving = demo_with_speeds(&[5.0, 2.0, 0.5, 0.2, 1.0, 3.0, 3.0, 1.0]);
    // Starts at rest: untouched. Starts moving but never slows 10×: untouched.
    let at_rest = demo_with_speeds(&[0.0, 1.0, 2.0, 3.0, 2.0, 1.0, 0.5, 0.1]);
    let mild = demo_with_speeds(&[2.0, 1.0, 0.5, 1.0, 2.0, 3.0, 2.0, 1.0]);
    let data = ShapeData {
        shape: Shape::Line,
        dt: 1.0,
        demos: vec![moving.clone(), at_rest.clone(), mild.clone()],
    };
    let rule = StartTransient {
        window: 5,
        ratio: 10.0,
    };
    let (trimmed, removed) = data.trim_start_transients(&rule).unwrap();
    assert_eq!(removed, vec![3, 0, 0]);
    let cut = &trimmed.demos[0];
    assert_eq!(cut.pos, moving.pos[3..].to_vec());
    assert_eq!(cut.vel, moving.vel[3..].to_vec());
    assert_eq!(cut.t, vec![0.0, 1.0, 2.0, 3.0, 4.0]);
    assert_eq!(trimmed.demos[1], at_rest);
    assert_eq!(trimmed.demos[2], mild);
    // The window bounds the search: with 3 samples the slowest is index 2 (0.5), only 10×.
    let short = StartTransient { window: 3, ..rule };
    assert_eq!(data.trim_start_transients(&short).unwrap().1, vec![2, 0, 0]);

    for bad in [
        StartTransient { window: 1, ..rule },
        StartTransient { ratio: 1.0, ..rule },
        StartTransient {
            ratio: f64::NAN,
            ..rule
        },
    ] {
        assert!(matches!(
            data.trim_start_transients(&bad),
            Err(LasaError::InvalidArgument(_))
        ));
    }
}

#[test]
fn the_default_rule_flags_the_recordings_that_start_mid_motion() {
    let mut flagged = Vec::new();
    for data in load_all().unwrap() {
        let (trimmed, removed) = data
            .trim_start_transients(&StartTransient::default())
            .unwrap();
        for (i, (&r, d)) in removed.iter().zip(&data.demos).enumerate() {
            assert_eq!(trimmed.demos[i].len() + r, d.len());
            // A recording that starts at rest is never cut.
            if d.vel[0][0].hypot(d.vel[0][1]) == 0.0 {
                assert_eq!(r, 0);
            }
            if r > 0 {
                flagged.push(format!("{} {i}", data.shape));
            }
        }
    }
    flagged.sort();
    assert_eq!(
        flagged,
        [
            "GShape 2",
            "GShape 5",
            "Khamesh 1",
            "Line 0",
            "Multi_Models_3 2",
            "RShape 4",
            "WShape 2",
            "WShape 3",
            "WShape 5",
            "Worm 2"
        ]
    );
}
