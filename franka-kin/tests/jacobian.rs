//! The geometric Jacobian against central finite differences of FK.

use franka_kin::{Arm, JointLimits, JointVector, Pose, Tool, rotation_log};
use nalgebra::{SVD, Vector6};
use proptest::prelude::*;

use crate::common::config_within;

/// Central difference of the pose: `[(p⁺ − p⁻)/2h; log(R⁺ R⁻ᵀ)/2h]`.
fn fd_column(arm: &Arm, q: &JointVector, i: usize, h: f64) -> Vector6<f64> {
    let mut qp = *q;
    let mut qm = *q;
    qp[i] += h;
    qm[i] -= h;
    let tp: Pose = arm.forward_kinematics(&qp).unwrap();
    let tm: Pose = arm.forward_kinematics(&qm).unwrap();
    let dp = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
    let dr = rotation_log(&(tp.rotation.matrix() * tm.rotation.matrix().transpose())) / (2.0 * h);
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// |J − J_fd|max ≤ 1e-7 over random configurations within the limits, flange and hand TCP.
    #[test]
    fn jacobian_matches_finite_differences(
        q in config_within(JointLimits::PANDA, 1e-3),
        hand in any::<bool>(),
    ) {
        let arm = if hand { Arm::panda().with_tool(Tool::FrankaHand) } else { Arm::panda() };
        let j = arm.jacobian(&q).unwrap();
        for i in 0..7 {
            let fd = fd_column(&arm, &q, i, 1e-6);
            let err = (j.column(i) - fd).abs().max();
            prop_assert!(err <= 1e-7, "column {} differs by {:e}", i, err);
        }
        // And the one-pass FK + J agrees with the separate calls exactly.
        let k = arm.kinematics(&q).unwrap();
        prop_assert_eq!(k.jacobian, j);
        prop_assert_eq!(k.pose, arm.forward_kinematics(&q).unwrap());
    }

    /// Manipulability √det(J Jᵀ) equals the product of J's singular values. Compared as
    /// squares, to the rounding bound of a 6 × 6 determinant: |det(A + E) − det(A)| ≲
    /// 6 ‖E‖ ‖A‖⁵ with ‖E‖ ≈ 6 ε ‖A‖, so ≈ 8e-15 ‖A‖⁶ for A = J Jᵀ (‖A‖ = σ_max²); a
    /// relative bound alone fails near singular poses, where det(J Jᵀ) is tiny.
    #[test]
    fn manipulability_is_product_of_singular_values(q in config_within(JointLimits::PANDA, 0.0)) {
        let arm = Arm::panda();
        let w = arm.manipulability(&q).unwrap();
        let sv = SVD::new(arm.jacobian(&q).unwrap(), false, false).singular_values;
        let prod: f64 = sv.iter().product();
        let scale = sv.max().powi(12);
        prop_assert!(
            (w * w - prod * prod).abs() <= 1e-10 * prod * prod + 1e-13 * scale,
            "w {} vs Πσ {}", w, prod
        );
    }
}

/// The arrays handed to scripting: row-major T (last row 0 0 0 1) and J row by row.
#[test]
fn fk_arrays_are_row_major() {
    let arm = Arm::panda();
    let q = JointVector::from(franka_kin::READY_POSE);
    let a = arm.fk_arrays(&q).unwrap();
    let k = arm.kinematics(&q).unwrap();
    let m = k.pose.to_homogeneous();
    for r in 0..4 {
        for c in 0..4 {
            assert_eq!(a.t[4 * r + c].to_bits(), m[(r, c)].to_bits());
        }
    }
    assert_eq!(&a.t[12..], &[0.0, 0.0, 0.0, 1.0]);
    for r in 0..6 {
        for c in 0..7 {
            assert_eq!(a.j[r][c].to_bits(), k.jacobian[(r, c)].to_bits());
        }
    }
    let back = franka_kin::pose_from_row_major(&a.t).unwrap();
    assert!((back.to_homogeneous() - m).abs().max() < 1e-15);
}
