//! Structural checks of every tableau.

use ode_solvers::{Method, Tableau, TableauError};

#[test]
fn rows_sum_to_nodes_and_weights_to_one() {
    for m in Method::ALL {
        let tab = m.tableau();
        let s = tab.stages();
        assert_eq!(tab.a().len(), s, "{m}");
        assert_eq!(tab.c().len(), s, "{m}");
        for (i, row) in tab.a().iter().enumerate() {
            assert_eq!(row.len(), i, "{m} row {i}");
            let sum: f64 = row.iter().sum();
            assert!(
                (sum - tab.c()[i]).abs() < 1e-14,
                "{m}: row {i} sums to {sum}, c = {}",
                tab.c()[i]
            );
        }
        let sb: f64 = tab.b().iter().sum();
        assert!((sb - 1.0).abs() < 1e-14, "{m}: Σb = {sb}");
        if let Some(e) = tab.b_err() {
            assert_eq!(e.len(), s);
            let se: f64 = e.iter().sum();
            assert!(se.abs() < 1e-14, "{m}: Σe = {se}");
        }
        assert_eq!(m.is_adaptive(), tab.is_adaptive(), "{m}");
        assert_eq!(tab.name(), m.name());
    }
}

#[test]
fn fsal_flag_matches_the_data() {
    for m in Method::ALL {
        let tab = m.tableau();
        let s = tab.stages();
        let data_fsal = (tab.c()[s - 1] - 1.0).abs() < 1e-15
            && tab.b()[s - 1].abs() < 1e-300
            && tab.a()[s - 1]
                .iter()
                .zip(tab.b())
                .all(|(a, b)| (a - b).abs() < 1e-15);
        assert_eq!(tab.is_fsal(), data_fsal, "{m}");
    }
    assert!(Tableau::dopri5().is_fsal() && Tableau::bosh3().is_fsal());
}

#[test]
fn stage_counts() {
    let stages: Vec<usize> = Method::ALL.iter().map(|m| m.tableau().stages()).collect();
    assert_eq!(stages, [1, 2, 2, 3, 4, 4, 2, 3, 4, 7, 13]);
}

#[test]
fn names_round_trip_and_unknown_lists_valid() {
    for m in Method::ALL {
        assert_eq!(m.name().parse::<Method>().unwrap(), m);
        assert_eq!(m.to_string(), m.name());
    }
    assert_eq!(
        "adaptive_heun".parse::<Method>().unwrap(),
        Method::AdaptiveHeun
    );
    let err = "rk45".parse::<Method>().unwrap_err().to_string();
    assert!(err.contains("rk45"), "{err}");
    for m in Method::ALL {
        assert!(err.contains(m.name()), "{err}");
    }
}

#[test]
fn fsal_and_adaptivity_are_derived_for_every_shipped_method() {
    use Method::*;
    for m in Method::ALL {
        let tab = m.tableau();
        let fsal = matches!(m, Bosh3 | Dopri5);
        let adaptive = matches!(m, AdaptiveHeun | Fehlberg2 | Bosh3 | Dopri5 | Dopri8);
        assert_eq!(tab.is_fsal(), fsal, "{m}: FSAL");
        assert_eq!(tab.is_adaptive(), adaptive, "{m}: adaptive");
        assert_eq!(m.is_adaptive(), adaptive, "{m}: Method::is_adaptive");
        // The same coefficients through the public constructor derive the same flags.
        let mut rebuilt = Tableau::new(
            tab.name(),
            tab.a().to_vec(),
            tab.b().to_vec(),
            tab.c().to_vec(),
            tab.order(),
        )
        .unwrap();
        assert_eq!(rebuilt.is_fsal(), fsal, "{m}: FSAL of Tableau::new");
        assert!(!rebuilt.is_adaptive(), "{m}: no b̂, not adaptive");
        if let (Some(e), Some(q)) = (tab.b_err(), tab.err_order()) {
            rebuilt = rebuilt.with_error_weights(e.to_vec(), q).unwrap();
            assert!(rebuilt.is_adaptive(), "{m}");
        }
        let rebuilt = rebuilt.with_interpolant(tab.interpolant().clone()).unwrap();
        assert_eq!(rebuilt, tab, "{m}: rebuilt tableau");
    }
    let adaptive: Vec<Method> = Method::adaptive().collect();
    assert_eq!(adaptive, [AdaptiveHeun, Fehlberg2, Bosh3, Dopri5, Dopri8]);
    assert_eq!(
        Method::adaptive_names(),
        "adaptive-heun, fehlberg2, bosh3, dopri5, dopri8"
    );
}

#[test]
fn method_all_lists_every_variant_once() {
    // An exhaustive match: a new variant fails to compile here until it is given an index.
    let index = |m: Method| match m {
        Method::Euler => 0,
        Method::Midpoint => 1,
        Method::Heun2 => 2,
        Method::Heun3 => 3,
        Method::Rk4 => 4,
        Method::Rk4Classic => 5,
        Method::AdaptiveHeun => 6,
        Method::Fehlberg2 => 7,
        Method::Bosh3 => 8,
        Method::Dopri5 => 9,
        Method::Dopri8 => 10,
    };
    let idx: Vec<usize> = Method::ALL.iter().map(|&m| index(m)).collect();
    assert_eq!(idx, (0..11).collect::<Vec<_>>());
}

#[test]
fn fsal_needs_the_last_row_to_equal_b() {
    // Bogacki–Shampine with a perturbed last row (and c adjusted to keep the row sum) is not FSAL.
    let bs = Tableau::bosh3();
    let mut a = bs.a().to_vec();
    a[3][0] += 1e-3;
    a[3][1] -= 1e-3;
    let t = Tableau::new("bs-perturbed", a, bs.b().to_vec(), bs.c().to_vec(), 3).unwrap();
    assert!(!t.is_fsal());
    // Last node not 1: not FSAL either (heun3's last stage is at 2/3).
    assert!(!Tableau::heun3().is_fsal());
}

#[test]
fn bad_tableaus_are_typed_errors_naming_the_problem() {
    let ok = || (vec![vec![], vec![0.5]], vec![0.0, 1.0], vec![0.0, 0.5]);
    let (a, b, c) = ok();
    assert!(Tableau::new("mid", a, b, c, 2).is_ok());

    // Shapes.
    let (_, b, c) = ok();
    let err = Tableau::new("t", vec![vec![]], b, c, 2).unwrap_err();
    assert!(
        matches!(
            err,
            TableauError::Shape {
                expected: 2,
                found: 1,
                ..
            }
        ),
        "{err:?}"
    );
    let (a, b, _) = ok();
    let err = Tableau::new("t", a, b, vec![0.0], 2).unwrap_err();
    assert!(
        matches!(&err, TableauError::Shape { what, .. } if what == "c"),
        "{err:?}"
    );
    assert!(
        err.to_string().contains("`t`") && err.to_string().contains('c'),
        "{err}"
    );
    let (_, b, c) = ok();
    let err = Tableau::new("t", vec![vec![], vec![0.25, 0.25]], b, c, 2).unwrap_err();
    assert!(
        matches!(&err, TableauError::Shape { what, expected: 1, found: 2, .. } if what == "A row 1"),
        "{err:?}"
    );
    let err = Tableau::new("t", vec![], vec![], vec![], 1).unwrap_err();
    assert!(matches!(err, TableauError::Shape { .. }), "{err:?}");

    // Row sum ≠ c.
    let (_, b, c) = ok();
    let err = Tableau::new("t", vec![vec![], vec![0.5 + 1e-10]], b, c, 2).unwrap_err();
    assert!(
        matches!(err, TableauError::RowSum { row: 1, c, .. } if c.to_bits() == 0.5f64.to_bits()),
        "{err:?}"
    );
    assert!(err.to_string().contains("row 1"), "{err}");
    // Within 1e-14 is accepted.
    let (_, b, c) = ok();
    assert!(Tableau::new("t", vec![vec![], vec![0.5 + 1e-16]], b, c, 2).is_ok());

    // Σb ≠ 1.
    let (a, _, c) = ok();
    let err = Tableau::new("t", a, vec![0.1, 0.8], c, 2).unwrap_err();
    assert!(
        matches!(err, TableauError::WeightSum { sum, .. } if (sum - 0.9).abs() < 1e-15),
        "{err:?}"
    );

    // Non-finite coefficients and order 0.
    let (a, _, c) = ok();
    let err = Tableau::new("t", a, vec![f64::NAN, 1.0], c, 2).unwrap_err();
    assert!(
        matches!(&err, TableauError::NonFinite { what, .. } if what == "b[0]"),
        "{err:?}"
    );
    let (a, b, c) = ok();
    let err = Tableau::new("t", a, b, c, 0).unwrap_err();
    assert!(matches!(err, TableauError::ZeroOrder { .. }), "{err:?}");

    // Embedded weights: wrong length, Σb̂ ≠ 1 (given directly or as error weights).
    let (a, b, c) = ok();
    let t = Tableau::new("t", a, b, c, 2).unwrap();
    let err = t.clone().with_embedded(&[1.0], 1).unwrap_err();
    assert!(
        matches!(&err, TableauError::Shape { what, .. } if what == "b̂"),
        "{err:?}"
    );
    let err = t.clone().with_embedded(&[0.5, 0.4], 1).unwrap_err();
    assert!(
        matches!(err, TableauError::EmbeddedWeightSum { sum, .. } if (sum - 0.9).abs() < 1e-15),
        "{err:?}"
    );
    assert!(err.to_string().contains("b̂"), "{err}");
    let err = t.clone().with_error_weights(vec![0.1, 0.0], 1).unwrap_err();
    assert!(
        matches!(err, TableauError::EmbeddedWeightSum { .. }),
        "{err:?}"
    );
    let err = t.clone().with_embedded(&[1.0, 0.0], 0).unwrap_err();
    assert!(matches!(err, TableauError::ZeroOrder { .. }), "{err:?}");
    let pair = t.clone().with_embedded(&[1.0, 0.0], 1).unwrap();
    assert!(pair.is_adaptive() && pair.err_order() == Some(1));
    assert_eq!(pair.b_err(), Some(&[-1.0, 1.0][..]));

    // Dormand–Prince dense output only on a 7-stage FSAL tableau.
    let d = match Tableau::dopri5().interpolant() {
        ode_solvers::Interpolant::Dopri5 { d } => *d,
        other => panic!("{other:?}"),
    };
    let err = t
        .with_interpolant(ode_solvers::Interpolant::Dopri5 { d })
        .unwrap_err();
    assert!(
        matches!(
            err,
            TableauError::Interpolant {
                stages: 2,
                fsal: false,
                ..
            }
        ),
        "{err:?}"
    );
}
