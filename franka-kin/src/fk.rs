//! Forward kinematics, link frames, the geometric Jacobian and manipulability.
//!
//! With the modified DH convention, frame `i` is attached to link `i` with its z axis along
//! joint `i`'s rotation axis:
//!
//! `⁰Tᵢ = ⁰Tᵢ₋₁ · Rot_x(αᵢ) · Trans_x(aᵢ) · Rot_z(qᵢ) · Trans_z(dᵢ)`,
//!
//! then `⁰T_F = ⁰T₇ · Trans_z(0.107)` (flange) and `⁰T_tool = ⁰T_F · ᶠT_tool`.
//!
//! The geometric Jacobian of the tool point `p` in the base frame has, for joint `i` with axis
//! `zᵢ` (third column of `⁰Rᵢ`) through the origin `oᵢ` of frame `i`, the column
//! `[zᵢ × (p − oᵢ); zᵢ]` — linear velocity rows first, angular velocity rows last, so that the
//! twist `[v; ω] = J(q) q̇`.
//!
//! FK and the Jacobian are plain functions of `q`: they evaluate any finite configuration, also
//! outside the joint limits (e.g. the zero pose, where joint 4 is past its upper limit), and
//! report which joints violate the limits. Limits are enforced where motion is commanded: the
//! position IK, the velocity IK and the controllers built on them.
//!
//! Everything here works on fixed-size stack types: no heap allocation.

use nalgebra::{Matrix3, Rotation3, SMatrix, Translation3, Vector3};

use crate::Pose;
use crate::error::{KinError, check_finite};
use crate::model::{Arm, FLANGE_D, JOINTS, JointVector, LimitViolations, PANDA_DH};
use crate::pose::pose_to_row_major;

/// The 6×7 geometric Jacobian `J(q)` in the base frame, linear rows first.
pub type Jacobian = SMatrix<f64, 6, JOINTS>;

/// Pose and Jacobian of the tool at one configuration (what a control tick needs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// `⁰T_tool(q)`.
    pub pose: Pose,
    /// `J(q)`, 6×7, base frame, linear rows first, reference point at the tool origin.
    pub jacobian: Jacobian,
    /// The joints of `q` outside the arm's position limits (empty within limits).
    pub violations: LimitViolations,
}

impl Kinematics {
    /// Plain arrays for scripting/JSON: see [`FkArrays`].
    pub fn to_arrays(&self) -> FkArrays {
        let mut j = [[0.0; JOINTS]; 6];
        for (r, row) in j.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = self.jacobian[(r, c)];
            }
        }
        FkArrays {
            t: pose_to_row_major(&self.pose),
            j,
            within_limits: self.violations.is_empty(),
            violations: self.violations,
        }
    }

    /// `true` when every joint of `q` lies within the arm's position limits.
    pub fn within_limits(&self) -> bool {
        self.violations.is_empty()
    }
}

/// FK and Jacobian as plain arrays, the shape of the CLI's JSON `{"T": [...], "J": [...]}`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkArrays {
    /// The 4×4 homogeneous transform, row-major (16 numbers).
    pub t: [f64; 16],
    /// The Jacobian, 6 rows of 7.
    pub j: [[f64; JOINTS]; 6],
    /// Every joint within its position limits.
    pub within_limits: bool,
    /// The joints outside their limits.
    pub violations: LimitViolations,
}

/// Every frame along the chain, base-frame poses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkFrames {
    /// `⁰Tᵢ` for i = 1..7 (index 0 is frame 1); joint `i` rotates about this frame's z axis.
    pub joints: [Pose; JOINTS],
    /// `⁰T_F`, the flange.
    pub flange: Pose,
    /// `⁰T_tool`, the configured tool (equal to the flange for [`crate::Tool::Flange`]).
    pub tool: Pose,
}

/// Rotations and origins of frames 1..7 and of the tool, computed without checks.
pub(crate) struct Chain {
    pub(crate) r: [Matrix3<f64>; JOINTS],
    pub(crate) p: [Vector3<f64>; JOINTS],
    pub(crate) flange_r: Matrix3<f64>,
    pub(crate) flange_p: Vector3<f64>,
    pub(crate) tool_r: Matrix3<f64>,
    pub(crate) tool_p: Vector3<f64>,
}

fn to_pose(r: &Matrix3<f64>, p: &Vector3<f64>) -> Pose {
    Pose::from_parts(Translation3::from(*p), Rotation3::from_matrix_unchecked(*r))
}

impl Arm {
    /// The chain for a configuration already known to be finite.
    pub(crate) fn chain(&self, q: &JointVector) -> Chain {
        let mut r = [Matrix3::identity(); JOINTS];
        let mut p = [Vector3::zeros(); JOINTS];
        let mut rot = Matrix3::<f64>::identity();
        let mut pos = Vector3::<f64>::zeros();
        for (i, row) in PANDA_DH.iter().enumerate() {
            let (s, c) = q[i].sin_cos();
            let x = rot.column(0).into_owned();
            let y = rot.column(1).into_owned();
            let z = rot.column(2).into_owned();
            // Rot_x(α): new y' = cα y + sα z, new z' = −sα y + cα z; then Rot_z(q).
            let u = y * row.cos_alpha + z * row.sin_alpha;
            let new_z = z * row.cos_alpha - y * row.sin_alpha;
            let new_x = x * c + u * s;
            let new_y = u * c - x * s;
            pos += x * row.a + new_z * row.d;
            rot = Matrix3::from_columns(&[new_x, new_y, new_z]);
            r[i] = rot;
            p[i] = pos;
        }
        let flange_r = rot;
        let flange_p = pos + rot.column(2) * FLANGE_D;
        let ft = self.flange_to_tool();
        let tool_r = flange_r * ft.rotation.matrix();
        let tool_p = flange_p + flange_r * ft.translation.vector;
        Chain {
            r,
            p,
            flange_r,
            flange_p,
            tool_r,
            tool_p,
        }
    }

    /// The Jacobian of a chain, reference point at the tool origin.
    pub(crate) fn chain_jacobian(chain: &Chain) -> Jacobian {
        let mut j = Jacobian::zeros();
        for i in 0..JOINTS {
            let z = chain.r[i].column(2).into_owned();
            let v = z.cross(&(chain.tool_p - chain.p[i]));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        j
    }

    /// Forward kinematics `⁰T_tool(q)` of the configured tool.
    ///
    /// ```
    /// use franka_kin::{Arm, JointVector};
    /// let q = JointVector::from([0.0, 0.0, 0.0, -0.0698, 0.0, 0.0, 0.0]);
    /// let t = Arm::panda().forward_kinematics(&q).unwrap();
    /// assert!(t.translation.vector.z > 0.9); // nearly stretched upwards
    /// // q = 0 is past q4_max = −0.0698 but still has a pose: the flange at (0.088, 0, 0.926).
    /// let zero = Arm::panda().forward_kinematics(&JointVector::zeros()).unwrap();
    /// assert!((zero.translation.vector.z - 0.926).abs() < 1e-12);
    /// ```
    ///
    /// # Errors
    /// [`KinError::NonFinite`].
    pub fn forward_kinematics(&self, q: &JointVector) -> Result<Pose, KinError> {
        check_finite("q", q.iter())?;
        let c = self.chain(q);
        Ok(to_pose(&c.tool_r, &c.tool_p))
    }

    /// All frames: joints 1..7, flange and tool.
    ///
    /// # Errors
    /// [`KinError::NonFinite`].
    pub fn link_frames(&self, q: &JointVector) -> Result<LinkFrames, KinError> {
        check_finite("q", q.iter())?;
        let c = self.chain(q);
        Ok(LinkFrames {
            joints: std::array::from_fn(|i| to_pose(&c.r[i], &c.p[i])),
            flange: to_pose(&c.flange_r, &c.flange_p),
            tool: to_pose(&c.tool_r, &c.tool_p),
        })
    }

    /// The geometric Jacobian `J(q)` (6×7, base frame, linear rows first) of the tool point.
    ///
    /// # Errors
    /// [`KinError::NonFinite`].
    pub fn jacobian(&self, q: &JointVector) -> Result<Jacobian, KinError> {
        check_finite("q", q.iter())?;
        Ok(Self::chain_jacobian(&self.chain(q)))
    }

    /// Pose and Jacobian from one pass along the chain (the per-tick call), with the joints
    /// that violate the position limits.
    ///
    /// # Errors
    /// [`KinError::NonFinite`].
    pub fn kinematics(&self, q: &JointVector) -> Result<Kinematics, KinError> {
        check_finite("q", q.iter())?;
        let c = self.chain(q);
        Ok(Kinematics {
            pose: to_pose(&c.tool_r, &c.tool_p),
            jacobian: Self::chain_jacobian(&c),
            violations: self.limits().violations(q),
        })
    }

    /// Yoshikawa's manipulability `w(q) = √det(J Jᵀ)` (0 at a singularity).
    ///
    /// # Errors
    /// [`KinError::NonFinite`].
    pub fn manipulability(&self, q: &JointVector) -> Result<f64, KinError> {
        let j = self.jacobian(q)?;
        Ok((j * j.transpose()).determinant().max(0.0).sqrt())
    }

    /// FK + Jacobian as plain arrays (row-major `T`, 6 rows of 7 for `J`), ready for JSON.
    ///
    /// # Errors
    /// [`KinError::NonFinite`].
    pub fn fk_arrays(&self, q: &JointVector) -> Result<FkArrays, KinError> {
        Ok(self.kinematics(q)?.to_arrays())
    }
}
