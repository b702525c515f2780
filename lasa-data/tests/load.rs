use approx::assert_relative_eq;
use lasa_data::{LasaError, Shape, load, load_all, load_from};

#[test]
fn all_shapes_have_seven_demos_of_1000_samples_ending_at_origin() {
    let all = load_all().unwrap();
    assert_eq!(all.len(), 30);
    for (data, shape) in all.iter().zip(Shape::ALL) {
        assert_eq!(data.shape, shape);
        assert_eq!(data.demos.len(), 7, "{shape}");
        assert!(data.dt > 0.0);
        for d in &data.demos {
            assert_eq!(d.pos.len(), 1000, "{shape}");
            assert_eq!(d.vel.len(), 1000);
            assert_eq!(d.acc.len(), 1000);
            assert_eq!(d.t.len(), 1000);
            assert!(d.dt > 0.0);
            let end = d.end().unwrap();
            assert_eq!(
                end.map(f64::to_bits),
                [0.0_f64.to_bits(); 2],
                "{shape} ends at {end:?}"
            );
            // Uniform sampling from t = 0 with step dt; the motion stops at the target.
            assert_eq!(d.t[0].to_bits(), 0.0_f64.to_bits());
            for w in d.t.windows(2) {
                assert_relative_eq!(w[1] - w[0], d.dt, max_relative = 1e-9);
            }
            assert_eq!(
                d.vel[999].map(f64::to_bits),
                [0.0_f64.to_bits(); 2],
                "{shape}"
            );
            assert!(d.pos[0][0].abs() + d.pos[0][1].abs() > 1.0, "{shape}");
        }
        assert_eq!(data.target(), Some([0.0, 0.0]));
    }
}

#[test]
fn sshape_matches_known_values() {
    let s = load(Shape::Sshape).unwrap();
    assert_eq!(s.dt.to_bits(), 0.004622234108395177_f64.to_bits());
    let p0 = s.demos[0].pos[0];
    assert_eq!(p0[0].to_bits(), 36.71506530743163_f64.to_bits());
    assert_eq!(p0[1].to_bits(), 41.0344847553648_f64.to_bits());
}

#[test]
fn velocities_are_consistent_with_positions() {
    // The stored velocities are finite differences of the positions over the stored times:
    // check that (p[k+1] - p[k]) / (t[k+1] - t[k]) matches vel[k] well on average.
    let s = load(Shape::Sshape).unwrap();
    for d in &s.demos {
        let mut err = 0.0;
        let mut norm = 0.0;
        for k in 0..d.len() - 1 {
            let h = d.t[k + 1] - d.t[k];
            for i in 0..2 {
                let fd = (d.pos[k + 1][i] - d.pos[k][i]) / h;
                err += (fd - d.vel[k][i]).powi(2);
                norm += d.vel[k][i].powi(2);
            }
        }
        assert!(
            (err / norm).sqrt() < 0.05,
            "relative mismatch {}",
            (err / norm).sqrt()
        );
    }
}

#[test]
fn the_shape_dt_is_the_mean_demo_dt() {
    for shape in [Shape::Angle, Shape::Sshape, Shape::MultiModels4] {
        let s = load(shape).unwrap();
        let mean = s.demos.iter().map(|d| d.dt).sum::<f64>() / s.demos.len() as f64;
        assert_relative_eq!(s.dt, mean, max_relative = 1e-9);
    }
}

#[test]
fn explicit_directory_and_missing_file() {
    let dir = lasa_data::bundled_path(Shape::Worm)
        .parent()
        .unwrap()
        .to_owned();
    let a = load_from(&dir, Shape::Worm).unwrap();
    assert_eq!(a.shape, Shape::Worm);
    let err = load_from("/nonexistent/lasa", Shape::Worm).unwrap_err();
    match &err {
        LasaError::Io { path, .. } => assert!(path.ends_with("Worm.mat")),
        other => panic!("expected Io, got {other:?}"),
    }
    assert!(err.to_string().contains("Worm.mat"));
}
