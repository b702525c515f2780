//! The published kinematic model: modified (Craig) Denavit–Hartenberg parameters, the flange,
//! the Franka Hand TCP, and the joint and Cartesian limit tables of the Panda (FER) and the
//! Franka Research 3 (FR3).
//!
//! Sources (all numbers below were checked against them):
//! - DH table and flange: Franka Control Interface documentation, "Robot and interface
//!   specifications", section *Denavit–Hartenberg parameters*
//!   (<https://frankaemika.github.io/docs/control_parameters.html>), repeated for the FR3 in
//!   "Control Interface Specification and Robot Limits"
//!   (<https://frankarobotics.github.io/docs/robot_specifications.html>).
//! - Panda (FER) limits: same page, *Limits for Panda* (`control-parameters-joint-panda.csv`
//!   of the `frankaemika/docs` repository).
//! - FR3 limits: <https://frankarobotics.github.io/docs/robot_specifications.html>,
//!   *Limits for Franka Research 3* (`control-parameters-joint-fr3.csv` of the
//!   `frankarobotics/docs` repository).
//! - Franka Hand TCP: Franka's `franka_description` package
//!   (`end_effectors/franka_hand/franka_hand_arguments.xacro`: hand mounted at
//!   `rpy = (0, 0, −π/4)` on the flange, TCP at `xyz = (0, 0, 0.1034)` in the hand frame).

use std::f64::consts::FRAC_PI_4;

use nalgebra::{Rotation3, SVector, Translation3, Vector3};

use crate::Pose;
use crate::error::{KinError, check_finite};

/// Number of joints of the arm.
pub const JOINTS: usize = 7;

/// A joint-space vector (positions in rad, velocities in rad/s, …).
pub type JointVector = SVector<f64, JOINTS>;

/// Reads a joint vector from exactly 7 finite numbers (e.g. parsed from the command line).
///
/// ```
/// let q = franka_kin::joints_from_slice(&[0.0, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]).unwrap();
/// assert!((q[3] + 2.3).abs() < 1e-15);
/// assert!(franka_kin::joints_from_slice(&[0.0; 6]).is_err());
/// ```
///
/// # Errors
/// [`KinError::WrongLength`] or [`KinError::NonFinite`]. Limits are not checked here.
pub fn joints_from_slice(values: &[f64]) -> Result<JointVector, KinError> {
    if values.len() != JOINTS {
        return Err(KinError::WrongLength {
            what: "q",
            expected: JOINTS,
            got: values.len(),
        });
    }
    check_finite("q", values.iter())?;
    Ok(JointVector::from_column_slice(values))
}

/// One row of a modified (Craig) DH table: the transform from frame `i−1` to frame `i` is
/// `ᶦ⁻¹Tᵢ = Rot_x(α) · Trans_x(a) · Rot_z(θᵢ) · Trans_z(d)`.
///
/// `α` is always 0 or ±π/2 for the Panda, so its cosine and sine are stored exactly
/// (`cos(π/2)` in floating point is 6.1e-17, not 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhRow {
    /// Link length `a` (m), along the previous frame's x axis.
    pub a: f64,
    /// Link offset `d` (m), along the new z axis.
    pub d: f64,
    /// Link twist `α` (rad), about the previous frame's x axis.
    pub alpha: f64,
    /// `cos α`, exact.
    pub cos_alpha: f64,
    /// `sin α`, exact.
    pub sin_alpha: f64,
}

impl DhRow {
    const fn new(a: f64, d: f64, quarter_turns: i8) -> Self {
        let (alpha, cos_alpha, sin_alpha) = match quarter_turns {
            1 => (std::f64::consts::FRAC_PI_2, 0.0, 1.0),
            -1 => (-std::f64::consts::FRAC_PI_2, 0.0, -1.0),
            _ => (0.0, 1.0, 0.0),
        };
        Self {
            a,
            d,
            alpha,
            cos_alpha,
            sin_alpha,
        }
    }
}

/// The Panda's (and FR3's, identical) modified DH table, joints 1–7, from Franka's
/// documentation (*Denavit–Hartenberg parameters*):
///
/// | joint | a (m)   | d (m) | α (rad) |
/// |-------|---------|-------|---------|
/// | 1     | 0       | 0.333 | 0       |
/// | 2     | 0       | 0     | −π/2    |
/// | 3     | 0       | 0.316 | π/2     |
/// | 4     | 0.0825  | 0     | π/2     |
/// | 5     | −0.0825 | 0.384 | −π/2    |
/// | 6     | 0       | 0     | π/2     |
/// | 7     | 0.088   | 0     | π/2     |
pub const PANDA_DH: [DhRow; JOINTS] = [
    DhRow::new(0.0, 0.333, 0),
    DhRow::new(0.0, 0.0, -1),
    DhRow::new(0.0, 0.316, 1),
    DhRow::new(0.0825, 0.0, 1),
    DhRow::new(-0.0825, 0.384, -1),
    DhRow::new(0.0, 0.0, 1),
    DhRow::new(0.088, 0.0, 1),
];

/// The flange frame F sits at `d = 0.107 m` along joint 7's z axis (`a = 0`, `α = 0`,
/// `θ = 0`), per the DH table's *Flange* row.
pub const FLANGE_D: f64 = 0.107;

/// Franka Hand TCP offset along the hand's z axis (m), from `franka_description`.
pub const FRANKA_HAND_TCP_Z: f64 = 0.1034;

/// The "ready" configuration used by Franka's examples and MoveIt:
/// `q = (0, −π/4, 0, −3π/4, 0, π/2, π/4)`.
pub const READY_POSE: [f64; JOINTS] = [
    0.0,
    -FRAC_PI_4,
    0.0,
    -3.0 * FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    FRAC_PI_4,
];

/// Per-joint limits: positions, and bounds on the magnitude of velocity, acceleration and jerk.
///
/// Franka's necessary conditions are `q_min < q < q_max`, `|q̇| < q̇_max`, `|q̈| < q̈_max`,
/// `|q⃛| < q⃛_max`. This crate treats the position bounds as closed (a configuration exactly on
/// a limit is accepted).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limits `q_min` (rad).
    pub q_min: [f64; JOINTS],
    /// Upper position limits `q_max` (rad).
    pub q_max: [f64; JOINTS],
    /// Velocity limits `q̇_max` (rad/s).
    pub dq_max: [f64; JOINTS],
    /// Acceleration limits `q̈_max` (rad/s²).
    pub ddq_max: [f64; JOINTS],
    /// Jerk limits `q⃛_max` (rad/s³).
    pub dddq_max: [f64; JOINTS],
}

impl JointLimits {
    /// Panda / Franka Emika Robot (FER), *Limits for Panda* in Franka's
    /// "Robot and interface specifications".
    pub const PANDA: Self = Self {
        q_min: [
            -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
        ],
        q_max: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
        dq_max: [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100],
        ddq_max: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0],
        dddq_max: [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0],
    };

    /// Franka Research 3, *Limits for Franka Research 3* in Franka's
    /// "Control Interface Specification and Robot Limits" (system limits; Franka also
    /// suggests the tighter [`JointLimits::FR3_RECTANGULAR`] box for planners that need
    /// constant velocity limits).
    pub const FR3: Self = Self {
        q_min: [-2.9007, -1.8361, -2.9007, -3.0770, -2.8763, 0.4398, -3.0508],
        q_max: [2.9007, 1.8361, 2.9007, -0.1169, 2.8763, 4.6216, 3.0508],
        dq_max: [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26],
        ddq_max: [10.0; JOINTS],
        dddq_max: [5000.0; JOINTS],
    };

    /// FR3 "suggested position–velocity rectangular limits" from the same page, with the
    /// FR3 acceleration and jerk limits.
    pub const FR3_RECTANGULAR: Self = Self {
        q_min: [-2.3476, -1.5454, -2.4937, -2.7714, -2.5100, 0.7773, -2.7045],
        q_max: [2.3476, 1.5454, 2.4937, -0.4226, 2.5100, 4.2841, 2.7045],
        dq_max: [2.0, 1.0, 1.5, 1.25, 3.0, 1.5, 3.0],
        ddq_max: [10.0; JOINTS],
        dddq_max: [5000.0; JOINTS],
    };

    /// Checks the table itself: every entry finite, `q_min < q_max`, and the velocity,
    /// acceleration and jerk bounds positive. The built-in tables pass; call this on limits
    /// read from a file before handing them to [`Arm::with_limits`].
    ///
    /// # Errors
    /// [`KinError::InvalidParameter`] naming the first bad entry.
    pub fn validate(&self) -> Result<(), KinError> {
        for i in 0..JOINTS {
            let entries = [
                ("q_min", self.q_min[i]),
                ("q_max", self.q_max[i]),
                ("dq_max", self.dq_max[i]),
                ("ddq_max", self.ddq_max[i]),
                ("dddq_max", self.dddq_max[i]),
            ];
            for (name, value) in entries {
                if !value.is_finite() {
                    return Err(KinError::InvalidParameter {
                        name,
                        value,
                        requirement: "must be finite",
                    });
                }
            }
            if self.q_min[i] >= self.q_max[i] {
                return Err(KinError::InvalidParameter {
                    name: "q_min",
                    value: self.q_min[i],
                    requirement: "must be below q_max",
                });
            }
            for (name, value) in &entries[2..] {
                if *value <= 0.0 {
                    return Err(KinError::InvalidParameter {
                        name,
                        value: *value,
                        requirement: "must be > 0",
                    });
                }
            }
        }
        Ok(())
    }

    /// `true` when every joint lies in `[q_min, q_max]` (NaN is never inside).
    pub fn contains(&self, q: &JointVector) -> bool {
        (0..JOINTS).all(|i| q[i] >= self.q_min[i] && q[i] <= self.q_max[i])
    }

    /// Checks that `q` is finite and within the position limits.
    ///
    /// # Errors
    /// [`KinError::NonFinite`] or [`KinError::OutsideLimits`] naming the first bad joint.
    pub fn check(&self, q: &JointVector) -> Result<(), KinError> {
        check_finite("q", q.iter())?;
        for i in 0..JOINTS {
            if q[i] < self.q_min[i] || q[i] > self.q_max[i] {
                return Err(KinError::OutsideLimits {
                    joint: i,
                    value: q[i],
                    min: self.q_min[i],
                    max: self.q_max[i],
                });
            }
        }
        Ok(())
    }

    /// The joints of `q` outside `[q_min, q_max]` (NaN counts as outside).
    ///
    /// ```
    /// use franka_kin::{JointLimits, JointVector};
    /// let v = JointLimits::PANDA.violations(&JointVector::zeros()); // q4_max = −0.0698
    /// assert_eq!(v.joints().collect::<Vec<_>>(), vec![3]);
    /// ```
    pub fn violations(&self, q: &JointVector) -> LimitViolations {
        let mut mask = 0u8;
        for i in 0..JOINTS {
            if !(q[i] >= self.q_min[i] && q[i] <= self.q_max[i]) {
                mask |= 1 << i;
            }
        }
        LimitViolations(mask)
    }

    /// Mid-range configuration `(q_min + q_max) / 2`.
    pub fn center(&self) -> JointVector {
        JointVector::from_fn(|i, _| 0.5 * (self.q_min[i] + self.q_max[i]))
    }

    /// Range `q_max − q_min` per joint.
    pub fn range(&self) -> JointVector {
        JointVector::from_fn(|i, _| self.q_max[i] - self.q_min[i])
    }

    /// Clamps `q` into the position limits, joint by joint.
    pub fn clamp(&self, q: &JointVector) -> JointVector {
        JointVector::from_fn(|i, _| q[i].clamp(self.q_min[i], self.q_max[i]))
    }

    /// Smallest distance to a position limit over all joints, as a fraction of that joint's
    /// half range: 1 at the centre of every range, 0 on a limit, negative outside.
    pub fn margin(&self, q: &JointVector) -> f64 {
        (0..JOINTS)
            .map(|i| {
                let half = 0.5 * (self.q_max[i] - self.q_min[i]);
                (q[i] - self.q_min[i]).min(self.q_max[i] - q[i]) / half
            })
            .fold(f64::INFINITY, f64::min)
    }
}

/// The set of joints whose position lies outside its limits (empty when within limits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LimitViolations(u8);

impl LimitViolations {
    /// `true` when no joint violates its limits.
    pub fn is_empty(&self) -> bool {
        self.0 == 0
    }

    /// The violating joints, 0-based (joint 1 of the Franka documentation is index 0).
    pub fn joints(&self) -> impl Iterator<Item = usize> + use<> {
        let mask = self.0;
        (0..JOINTS).filter(move |i| mask & (1 << i) != 0)
    }
}

/// Bounds on one Cartesian quantity and its derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianBound {
    /// Velocity limit (m/s or rad/s).
    pub velocity: f64,
    /// Acceleration limit (m/s² or rad/s²).
    pub acceleration: f64,
    /// Jerk limit (m/s³ or rad/s³).
    pub jerk: f64,
}

/// Cartesian-space limits of the end effector (`ṗ_max`, `p̈_max`, `p⃛_max` in Franka's tables).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianLimits {
    /// Translation (m/s, m/s², m/s³).
    pub translation: CartesianBound,
    /// Rotation (rad/s, rad/s², rad/s³).
    pub rotation: CartesianBound,
    /// Elbow (rad/s, rad/s², rad/s³).
    pub elbow: CartesianBound,
}

impl CartesianLimits {
    /// Panda (FER), *Limits for Panda*.
    pub const PANDA: Self = Self {
        translation: CartesianBound {
            velocity: 1.7,
            acceleration: 13.0,
            jerk: 6500.0,
        },
        rotation: CartesianBound {
            velocity: 2.5,
            acceleration: 25.0,
            jerk: 12500.0,
        },
        elbow: CartesianBound {
            velocity: 2.1750,
            acceleration: 10.0,
            jerk: 5000.0,
        },
    };

    /// Scales a linear velocity (m/s) down, keeping its direction, so that its norm is at most
    /// `fraction · translation.velocity` (e.g. to clip a DS output before velocity IK).
    /// Non-finite input is returned unchanged (the velocity IK rejects it with a typed error).
    ///
    /// ```
    /// use franka_kin::CartesianLimits;
    /// use nalgebra::Vector3;
    /// let v = CartesianLimits::PANDA.clip_translation(Vector3::new(3.0, 0.0, 4.0), 1.0);
    /// assert!((v.norm() - 1.7).abs() < 1e-12 && (v.x / v.z - 0.75).abs() < 1e-12);
    /// ```
    pub fn clip_translation(&self, v: Vector3<f64>, fraction: f64) -> Vector3<f64> {
        let cap = (self.translation.velocity * fraction).max(0.0);
        let n = v.norm();
        if n > cap && n.is_finite() {
            v * (cap / n)
        } else {
            v
        }
    }

    /// Franka Research 3, *Limits for Franka Research 3*.
    pub const FR3: Self = Self {
        translation: CartesianBound {
            velocity: 3.0,
            acceleration: 9.0,
            jerk: 4500.0,
        },
        rotation: CartesianBound {
            velocity: 2.5,
            acceleration: 17.0,
            jerk: 8500.0,
        },
        elbow: CartesianBound {
            velocity: 2.620,
            acceleration: 10.0,
            jerk: 5000.0,
        },
    };
}

/// Which arm: they share the DH table but not the limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotModel {
    /// Franka Emika Panda, a.k.a. Franka Emika Robot (FER).
    Panda,
    /// Franka Research 3.
    Fr3,
}

impl RobotModel {
    /// The model's joint limits.
    pub fn joint_limits(self) -> JointLimits {
        match self {
            Self::Panda => JointLimits::PANDA,
            Self::Fr3 => JointLimits::FR3,
        }
    }

    /// The model's Cartesian limits.
    pub fn cartesian_limits(self) -> CartesianLimits {
        match self {
            Self::Panda => CartesianLimits::PANDA,
            Self::Fr3 => CartesianLimits::FR3,
        }
    }
}

/// The frame FK reports and the Jacobian refers to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tool {
    /// The flange frame F (`d = 0.107 m` after joint 7).
    Flange,
    /// The Franka Hand TCP: `Rot_z(−π/4)` about the flange z axis, then 0.1034 m along z.
    FrankaHand,
    /// Any fixed flange-to-tool transform `ᶠT_tool`.
    Custom(Pose),
}

impl Tool {
    /// The flange-to-tool transform `ᶠT_tool`.
    pub fn flange_to_tool(&self) -> Pose {
        match self {
            Self::Flange => Pose::identity(),
            Self::FrankaHand => Pose::from_parts(
                Translation3::new(0.0, 0.0, FRANKA_HAND_TCP_Z),
                Rotation3::from_axis_angle(&Vector3::z_axis(), -FRAC_PI_4),
            ),
            Self::Custom(t) => *t,
        }
    }
}

/// A Franka arm with a tool: the object every kinematic function hangs off.
///
/// ```
/// use franka_kin::{Arm, Tool, JointVector};
/// let arm = Arm::panda().with_tool(Tool::FrankaHand);
/// let pose = arm.forward_kinematics(&JointVector::from(franka_kin::READY_POSE)).unwrap();
/// assert!(pose.translation.vector.z > 0.4);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Arm {
    model: RobotModel,
    limits: JointLimits,
    tool: Tool,
    flange_to_tool: Pose,
}

impl Arm {
    /// An arm of the given model, with its documented limits, reporting the given tool frame.
    pub fn new(model: RobotModel, tool: Tool) -> Self {
        Self {
            model,
            limits: model.joint_limits(),
            tool,
            flange_to_tool: tool.flange_to_tool(),
        }
    }

    /// A Panda (FER) reporting the flange.
    pub fn panda() -> Self {
        Self::new(RobotModel::Panda, Tool::Flange)
    }

    /// An FR3 reporting the flange.
    pub fn fr3() -> Self {
        Self::new(RobotModel::Fr3, Tool::Flange)
    }

    /// The same arm reporting another tool frame.
    #[must_use]
    pub fn with_tool(mut self, tool: Tool) -> Self {
        self.tool = tool;
        self.flange_to_tool = tool.flange_to_tool();
        self
    }

    /// The same arm with other (e.g. tighter, or [`JointLimits::FR3_RECTANGULAR`]) limits.
    ///
    /// # Panics
    /// If `limits` fails [`JointLimits::validate`] (a malformed table is a programming error;
    /// validate tables read from data first).
    #[must_use]
    #[track_caller]
    pub fn with_limits(mut self, limits: JointLimits) -> Self {
        if let Err(e) = limits.validate() {
            panic!("Arm::with_limits: {e}");
        }
        self.limits = limits;
        self
    }

    /// Which robot this is.
    pub fn model(&self) -> RobotModel {
        self.model
    }

    /// The joint limits in force.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    /// The Cartesian limits of the model.
    pub fn cartesian_limits(&self) -> CartesianLimits {
        self.model.cartesian_limits()
    }

    /// The tool frame reported.
    pub fn tool(&self) -> Tool {
        self.tool
    }

    /// `ᶠT_tool` for the configured tool.
    pub fn flange_to_tool(&self) -> &Pose {
        &self.flange_to_tool
    }
}
