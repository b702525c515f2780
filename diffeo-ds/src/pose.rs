//! Poses as a state a diffeomorphic DS can learn: position p and the rotation vector
//! r = Log(q*⁻¹ ⊗ q) of the orientation relative to the target orientation q*.
//!
//! **Quaternions** are unit `[w, x, y, z]` ([`Quaternion`]); q and −q are the same rotation. Every
//! sample is first flipped to q*'s hemisphere ([`flip_to_hemisphere`]: q·q* ≥ 0), so that the
//! relative rotation q*⁻¹ ⊗ q has w ≥ 0 and its angle θ = ‖r‖ lies in [0, π].
//!
//! **Maps.** Exp(r) = (cos(θ/2), sin(θ/2) r/θ) and Log(q) = 2 atan2(‖v‖, w) v/‖v‖ for q = (w, v),
//! with series near θ = 0. The log map is one-to-one on the open ball ‖r‖ < π; at θ = π (w = 0)
//! both r and −r name the rotation, so [`log`] and every map taking a rotation vector refuse
//! ‖r‖ ≥ π with [`PoseError::OutsideLogDomain`].
//!
//! **Velocities.** With R = R* Exp(r), d/dt Exp(r) = \[J_l(r) ṙ\]× Exp(r) = Exp(r) \[J_r(r) ṙ\]×, so the
//! angular velocity of the orientation is
//!
//! ω_base = R* J_l(r) ṙ (base frame),  ω_body = J_r(r) ṙ (the current frame R),
//!
//! with the left and right Jacobians of SO(3)
//!
//! J_l(r) = I + a(θ) \[r\]× + b(θ) \[r\]×²,  J_r(r) = J_l(−r),  a = (1 − cos θ)/θ², b = (θ − sin θ)/θ³,
//!
//! and their inverses J_l⁻¹(r) = I − ½ \[r\]× + c(θ) \[r\]×², c = 1/θ² − (1 + cos θ)/(2 θ sin θ).
//! J_l is invertible for θ < 2π, so the whole log domain θ < π is covered. Below θ = 0.1 the
//! coefficients come from their Taylor series (five terms, truncation below 1e-18), above it from
//! the closed forms (cancellation error below 1e-13 there).
//!
//! # Stability of the pose DS
//! A pose model is a [`DiffeoDs`] on ℝ⁶ whose state is s = (p, r) (in model coordinates
//! s_model = (s − offset)/scale) with equilibrium s* = (p*, 0). Its Lyapunov function
//! V(s) = (φ⁻¹(s) − y*)ᵀ K (φ⁻¹(s) − y*) has V̇ = −2 ‖K (y − y*)‖² < 0 away from s* — a statement
//! about ℝ⁶, where the DS is globally asymptotically stable. The orientation is a function of s
//! only where s is a faithful coordinate: inside D = ℝ³ × {‖r‖ < π}. So the guarantee for the
//! *pose* is: for every level c such that the sublevel set Ω_c = {s : V(s) < c} lies inside D,
//! every start in Ω_c stays in Ω_c (V never rises) and converges to s*, hence p → p* and
//! R = R* Exp(r) → R*. Ω_c is connected (it is the preimage of a ball under the diffeomorphism
//! φ⁻¹) and contains s*, so Ω_c ⊂ D exactly when c ≤ c* = inf {V(s) : ‖r‖ = π}.
//! Restricting positions to a box B as well (the workspace), Ω_c ⊂ B × {‖r‖ < π} when
//! c ≤ min V over the boundary of B × {‖r‖ ≤ π}; that minimum is what [`log_domain_level`]
//! estimates, by evaluating V on a grid of that boundary. A grid minimum can only be above
//! the true minimum, so a finer grid can only lower the level; use it with a margin
//! (e.g. accept a start when V(s₀) < 0.9 c).
//!
//! ```
//! use diffeo_ds::pose::{self, PoseFrame};
//! let target = PoseFrame::new([0.5, 0.0, 0.3], [0.0, 1.0, 0.0, 0.0]).unwrap();
//! let q = pose::exp([0.0, 0.0, 0.4]); // 0.4 rad about z, relative to nothing
//! let q = pose::multiply(target.orientation(), q);
//! let s = target.to_state([0.6, 0.1, 0.3], pose::negate(q)).unwrap(); // −q is the same rotation
//! assert!((s[5] - 0.4).abs() < 1e-15 && s[3].abs() < 1e-15);
//! let (p, back) = target.from_state(&s).unwrap();
//! assert!(pose::angle_between(back, q) < 1e-15 && (p[0] - 0.6).abs() < 1e-15);
//! ```

use std::f64::consts::PI;

use thiserror::Error;

use crate::{DiffeoDs, DsError, Normalization};

/// A quaternion `[w, x, y, z]`; the maps here take and return unit ones.
pub type Quaternion = [f64; 4];

/// A 3-vector (position, rotation vector, angular velocity).
pub type Vector3 = [f64; 3];

/// A 3 × 3 matrix, row-major rows.
pub type Matrix3 = [[f64; 3]; 3];

/// How far ‖q‖ may be from 1 before a quaternion is refused (a recorded quaternion printed
/// with six decimals is within 1e-5): within it, [`normalize`] rescales to unit length.
pub const UNIT_TOLERANCE: f64 = 1e-3;

/// Below this angle the Jacobians' coefficients come from their Taylor series.
const SERIES_ANGLE: f64 = 0.1;

/// What can go wrong with a pose.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum PoseError {
    /// A value was NaN or infinite.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// A quaternion's norm is not 1 (within [`UNIT_TOLERANCE`]).
    #[error("{what} is not a unit quaternion (norm {norm})")]
    NotUnit {
        /// Which input.
        what: &'static str,
        /// Its norm.
        norm: f64,
    },
    /// A rotation vector at or beyond the log map's domain ‖r‖ < π, where the orientation no
    /// longer has one coordinate.
    #[error("rotation vector of angle {angle} rad is outside the log map's domain (‖r‖ < π)")]
    OutsideLogDomain {
        /// ‖r‖ (rad).
        angle: f64,
    },
    /// A model or vector of the wrong dimension.
    #[error("{what}: expected length {expected}, got {got}")]
    DimensionMismatch {
        /// What was being checked.
        what: &'static str,
        /// The length needed.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A position box with a lower bound not below its upper bound, or another bad setting.
    #[error("invalid setting: {0}")]
    InvalidSetting(&'static str),
    /// Evaluating the DS failed.
    #[error("evaluating the DS")]
    Ds(#[from] DsError),
}

fn check_finite(what: &'static str, v: &[f64]) -> Result<(), PoseError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(PoseError::NonFinite { what })
    }
}

fn norm3(v: Vector3) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// q scaled to unit length.
///
/// # Errors
/// [`PoseError::NonFinite`], or [`PoseError::NotUnit`] if |‖q‖ − 1| > [`UNIT_TOLERANCE`].
pub fn normalize(q: Quaternion, what: &'static str) -> Result<Quaternion, PoseError> {
    check_finite(what, &q)?;
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if (n - 1.0).abs() > UNIT_TOLERANCE {
        return Err(PoseError::NotUnit { what, norm: n });
    }
    Ok(q.map(|c| c / n))
}

/// The Hamilton product a ⊗ b.
pub fn multiply(a: Quaternion, b: Quaternion) -> Quaternion {
    let [aw, ax, ay, az] = a;
    let [bw, bx, by, bz] = b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}

/// The conjugate (the inverse of a unit quaternion).
pub fn conjugate(q: Quaternion) -> Quaternion {
    [q[0], -q[1], -q[2], -q[3]]
}

/// −q (the same rotation).
pub fn negate(q: Quaternion) -> Quaternion {
    q.map(|c| -c)
}

/// q or −q, whichever lies in the hemisphere of `reference` (q · reference ≥ 0).
pub fn flip_to_hemisphere(q: Quaternion, reference: Quaternion) -> Quaternion {
    let dot: f64 = q.iter().zip(&reference).map(|(a, b)| a * b).sum();
    if dot < 0.0 { negate(q) } else { q }
}

/// The rotation angle between two unit quaternions, in [0, π] (either sign of each).
pub fn angle_between(a: Quaternion, b: Quaternion) -> f64 {
    let rel = multiply(conjugate(a), b);
    let s = norm3([rel[1], rel[2], rel[3]]);
    2.0 * s.atan2(rel[0].abs())
}

/// Exp: the unit quaternion of the rotation vector r (axis · angle), any angle.
pub fn exp(r: Vector3) -> Quaternion {
    let theta = norm3(r);
    let half = 0.5 * theta;
    // sin(θ/2)/θ, with its series near 0.
    let k = if theta < SERIES_ANGLE {
        let t2 = theta * theta;
        0.5 - t2 / 48.0 + t2 * t2 / 3840.0 - t2 * t2 * t2 / 645_120.0
    } else {
        half.sin() / theta
    };
    [half.cos(), k * r[0], k * r[1], k * r[2]]
}

/// Log: the rotation vector of a unit quaternion taken in its w ≥ 0 hemisphere, ‖r‖ ∈ [0, π).
///
/// # Errors
/// [`PoseError::NonFinite`]; [`PoseError::OutsideLogDomain`] at angle π (w = 0).
pub fn log(q: Quaternion) -> Result<Vector3, PoseError> {
    check_finite("quaternion", &q)?;
    let q = flip_to_hemisphere(q, [1.0, 0.0, 0.0, 0.0]);
    let v = [q[1], q[2], q[3]];
    let s = norm3(v);
    let angle = 2.0 * s.atan2(q[0]);
    if angle >= PI {
        return Err(PoseError::OutsideLogDomain { angle });
    }
    // 2 atan2(s, w)/s, with its series in s/w near 0 (w > 0 there).
    let k = if s < 1e-8 * q[0] {
        2.0 / q[0] * (1.0 - s * s / (3.0 * q[0] * q[0]))
    } else {
        angle / s
    };
    Ok(v.map(|c| k * c))
}

/// Refuses a rotation vector at or beyond the log domain; returns its angle.
fn check_rotation_vector(r: Vector3) -> Result<f64, PoseError> {
    check_finite("rotation vector", &r)?;
    let angle = norm3(r);
    if angle >= PI {
        return Err(PoseError::OutsideLogDomain { angle });
    }
    Ok(angle)
}

/// The rotation matrix of a unit quaternion.
pub fn rotation_matrix(q: Quaternion) -> Matrix3 {
    let [w, x, y, z] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// The unit quaternion (w ≥ 0) of a rotation matrix (Shepperd's method: the largest of the
/// four candidates, so every angle including π is accurate).
pub fn quaternion_from_matrix(m: &Matrix3) -> Quaternion {
    let tr = m[0][0] + m[1][1] + m[2][2];
    let q = if tr > m[0][0].max(m[1][1]).max(m[2][2]) {
        let s = 2.0 * (1.0 + tr).sqrt();
        [
            0.25 * s,
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
        ]
    } else if m[0][0] >= m[1][1] && m[0][0] >= m[2][2] {
        let s = 2.0 * (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt();
        [
            (m[2][1] - m[1][2]) / s,
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
        ]
    } else if m[1][1] >= m[2][2] {
        let s = 2.0 * (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt();
        [
            (m[0][2] - m[2][0]) / s,
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
        ]
    } else {
        let s = 2.0 * (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt();
        [
            (m[1][0] - m[0][1]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
        ]
    };
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    flip_to_hemisphere(q.map(|c| c / n), [1.0, 0.0, 0.0, 0.0])
}

/// The coefficients (a, b, c) of J_l = I + a \[r\]× + b \[r\]×² and J_l⁻¹ = I − ½ \[r\]× + c \[r\]×².
fn jacobian_coefficients(theta: f64) -> (f64, f64, f64) {
    if theta < SERIES_ANGLE {
        let t2 = theta * theta;
        let t4 = t2 * t2;
        let t6 = t4 * t2;
        let t8 = t4 * t4;
        (
            0.5 - t2 / 24.0 + t4 / 720.0 - t6 / 40_320.0 + t8 / 3_628_800.0,
            1.0 / 6.0 - t2 / 120.0 + t4 / 5040.0 - t6 / 362_880.0 + t8 / 39_916_800.0,
            1.0 / 12.0 + t2 / 720.0 + t4 / 30_240.0 + t6 / 1_209_600.0 + t8 / 47_900_160.0,
        )
    } else {
        let (s, c) = theta.sin_cos();
        let half = (0.5 * theta).sin();
        let t2 = theta * theta;
        (
            2.0 * half * half / t2,
            (theta - s) / (t2 * theta),
            1.0 / t2 - (1.0 + c) / (2.0 * theta * s),
        )
    }
}

/// (I + a \[r\]× + b \[r\]×²) v = v + a (r × v) + b (r × (r × v)).
fn apply(r: Vector3, a: f64, b: f64, v: Vector3) -> Vector3 {
    let rv = cross(r, v);
    let rrv = cross(r, rv);
    [0, 1, 2].map(|i| v[i] + a * rv[i] + b * rrv[i])
}

fn cross(a: Vector3, b: Vector3) -> Vector3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// J_l(r) v, the left Jacobian of SO(3) applied to v.
///
/// # Errors
/// [`PoseError::NonFinite`], [`PoseError::OutsideLogDomain`] for ‖r‖ ≥ π.
pub fn left_jacobian_times(r: Vector3, v: Vector3) -> Result<Vector3, PoseError> {
    let theta = check_rotation_vector(r)?;
    check_finite("vector", &v)?;
    let (a, b, _) = jacobian_coefficients(theta);
    Ok(apply(r, a, b, v))
}

/// J_r(r) v = J_l(−r) v, the right Jacobian of SO(3) applied to v.
///
/// # Errors
/// As [`left_jacobian_times`].
pub fn right_jacobian_times(r: Vector3, v: Vector3) -> Result<Vector3, PoseError> {
    left_jacobian_times(r.map(|c| -c), v)
}

/// J_l(r)⁻¹ v.
///
/// # Errors
/// As [`left_jacobian_times`].
pub fn left_jacobian_inverse_times(r: Vector3, v: Vector3) -> Result<Vector3, PoseError> {
    let theta = check_rotation_vector(r)?;
    check_finite("vector", &v)?;
    let (_, _, c) = jacobian_coefficients(theta);
    Ok(apply(r, -0.5, c, v))
}

/// J_r(r)⁻¹ v = J_l(−r)⁻¹ v.
///
/// # Errors
/// As [`left_jacobian_times`].
pub fn right_jacobian_inverse_times(r: Vector3, v: Vector3) -> Result<Vector3, PoseError> {
    left_jacobian_inverse_times(r.map(|c| -c), v)
}

/// J_l(r) as a matrix (row-major), for callers that need it whole.
///
/// # Errors
/// As [`left_jacobian_times`].
pub fn left_jacobian(r: Vector3) -> Result<Matrix3, PoseError> {
    let cols = [
        left_jacobian_times(r, [1.0, 0.0, 0.0])?,
        left_jacobian_times(r, [0.0, 1.0, 0.0])?,
        left_jacobian_times(r, [0.0, 0.0, 1.0])?,
    ];
    Ok(std::array::from_fn(|i| std::array::from_fn(|j| cols[j][i])))
}

fn mat_vec(m: &Matrix3, v: Vector3) -> Vector3 {
    m.map(|row| row[0] * v[0] + row[1] * v[1] + row[2] * v[2])
}

fn mat_t_vec(m: &Matrix3, v: Vector3) -> Vector3 {
    [0, 1, 2].map(|j| m[0][j] * v[0] + m[1][j] * v[1] + m[2][j] * v[2])
}

/// The pose state's frame: the target position p* and orientation q*, and the maps between a
/// pose (p, q) and the state s = (p, r), r = Log(q*⁻¹ ⊗ q), and between the state's rates and
/// linear and angular velocities. No map allocates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFrame {
    position: Vector3,
    orientation: Quaternion,
    /// R*, the rotation matrix of q*.
    rotation: Matrix3,
}

impl PoseFrame {
    /// The frame of the target pose (p*, q*); q* is normalised.
    ///
    /// # Errors
    /// [`PoseError::NonFinite`], [`PoseError::NotUnit`].
    pub fn new(position: Vector3, orientation: Quaternion) -> Result<Self, PoseError> {
        check_finite("target position", &position)?;
        let orientation = normalize(orientation, "target orientation")?;
        Ok(Self {
            position,
            orientation,
            rotation: rotation_matrix(orientation),
        })
    }

    /// p*.
    pub fn position(&self) -> Vector3 {
        self.position
    }

    /// q* (unit).
    pub fn orientation(&self) -> Quaternion {
        self.orientation
    }

    /// R* (row-major).
    pub fn rotation(&self) -> &Matrix3 {
        &self.rotation
    }

    /// The target state s* = (p*, 0).
    pub fn target_state(&self) -> [f64; 6] {
        let p = self.position;
        [p[0], p[1], p[2], 0.0, 0.0, 0.0]
    }

    /// r = Log(q*⁻¹ ⊗ q) after flipping q to q*'s hemisphere.
    ///
    /// # Errors
    /// [`PoseError::NonFinite`], [`PoseError::NotUnit`], [`PoseError::OutsideLogDomain`] for a
    /// rotation of exactly π from q*.
    pub fn rotation_vector(&self, q: Quaternion) -> Result<Vector3, PoseError> {
        let q = flip_to_hemisphere(normalize(q, "orientation")?, self.orientation);
        log(multiply(conjugate(self.orientation), q))
    }

    /// The state s = (p, Log(q*⁻¹ ⊗ q)) of the pose (p, q).
    ///
    /// # Errors
    /// As [`PoseFrame::rotation_vector`]; a non-finite position.
    pub fn to_state(&self, p: Vector3, q: Quaternion) -> Result<[f64; 6], PoseError> {
        check_finite("position", &p)?;
        let r = self.rotation_vector(q)?;
        Ok([p[0], p[1], p[2], r[0], r[1], r[2]])
    }

    /// The state of a pose given by its rotation matrix (row-major), e.g. from FK.
    ///
    /// # Errors
    /// As [`PoseFrame::to_state`].
    pub fn to_state_from_matrix(&self, p: Vector3, m: &Matrix3) -> Result<[f64; 6], PoseError> {
        check_finite("rotation matrix", m.as_flattened())?;
        self.to_state(p, quaternion_from_matrix(m))
    }

    /// The pose (p, q* ⊗ Exp(r)) of a state.
    ///
    /// # Errors
    /// [`PoseError::NonFinite`], [`PoseError::OutsideLogDomain`] for ‖r‖ ≥ π.
    pub fn from_state(&self, s: &[f64; 6]) -> Result<(Vector3, Quaternion), PoseError> {
        check_finite("state", s)?;
        let r = [s[3], s[4], s[5]];
        check_rotation_vector(r)?;
        Ok(([s[0], s[1], s[2]], multiply(self.orientation, exp(r))))
    }

    /// ω_base = R* J_l(r) ṙ: the base-frame angular velocity of the orientation when the state's
    /// rotation part moves at ṙ.
    ///
    /// # Errors
    /// [`PoseError::NonFinite`], [`PoseError::OutsideLogDomain`].
    pub fn angular_velocity_base(&self, r: Vector3, r_dot: Vector3) -> Result<Vector3, PoseError> {
        Ok(mat_vec(&self.rotation, left_jacobian_times(r, r_dot)?))
    }

    /// ω_body = J_r(r) ṙ: the same angular velocity in the current frame R = R* Exp(r).
    ///
    /// # Errors
    /// As [`PoseFrame::angular_velocity_base`].
    pub fn angular_velocity_body(&self, r: Vector3, r_dot: Vector3) -> Result<Vector3, PoseError> {
        right_jacobian_times(r, r_dot)
    }

    /// ṙ = J_l(r)⁻¹ R*ᵀ ω_base: the state rate of a measured base-frame angular velocity.
    ///
    /// # Errors
    /// As [`PoseFrame::angular_velocity_base`].
    pub fn rate_from_base(&self, r: Vector3, omega_base: Vector3) -> Result<Vector3, PoseError> {
        check_finite("angular velocity", &omega_base)?;
        left_jacobian_inverse_times(r, mat_t_vec(&self.rotation, omega_base))
    }

    /// ṙ = J_r(r)⁻¹ ω_body: the state rate of a measured body-frame angular velocity.
    ///
    /// # Errors
    /// As [`PoseFrame::angular_velocity_base`].
    pub fn rate_from_body(&self, r: Vector3, omega_body: Vector3) -> Result<Vector3, PoseError> {
        right_jacobian_inverse_times(r, omega_body)
    }

    /// The twist [v; ω_base] (linear first, base frame) of a state rate ṡ = (ṗ, ṙ) at s.
    ///
    /// # Errors
    /// As [`PoseFrame::angular_velocity_base`].
    pub fn twist(&self, s: &[f64; 6], s_dot: &[f64; 6]) -> Result<[f64; 6], PoseError> {
        check_finite("state rate", s_dot)?;
        let w = self.angular_velocity_base([s[3], s[4], s[5]], [s_dot[3], s_dot[4], s_dot[5]])?;
        Ok([s_dot[0], s_dot[1], s_dot[2], w[0], w[1], w[2]])
    }

    /// The state rate ṡ = (v, J_l(r)⁻¹ R*ᵀ ω) of a twist [v; ω_base] at s (demonstration
    /// velocities from measured twists).
    ///
    /// # Errors
    /// As [`PoseFrame::angular_velocity_base`].
    pub fn state_rate(&self, s: &[f64; 6], twist: &[f64; 6]) -> Result<[f64; 6], PoseError> {
        check_finite("twist", twist)?;
        let rd = self.rate_from_base([s[3], s[4], s[5]], [twist[3], twist[4], twist[5]])?;
        Ok([twist[0], twist[1], twist[2], rd[0], rd[1], rd[2]])
    }
}

/// The result of [`log_domain_level`].
#[derive(Debug, Clone, PartialEq)]
pub struct LogDomainLevel {
    /// The smallest V found on the boundary of B × {‖r‖ ≤ π}: the sublevel sets {V < c},
    /// c ≤ `level`, lie inside the box and the log domain (up to the grid's resolution).
    pub level: f64,
    /// The state (task units) where it was found.
    pub argmin: [f64; 6],
    /// How many boundary points were evaluated.
    pub evaluated: usize,
}

/// The largest level c for which {V < c} of a 6-D pose model stays inside the position box
/// `position_box` (`[lo, hi]` per axis, task units) and the log domain ‖r‖ < π, estimated by
/// evaluating V on a grid of the boundary of `box × {‖r‖ ≤ π}` (see the module docs): the
/// faces of the box × a grid of the rotation ball, and a grid of the box × the sphere ‖r‖ = π.
/// `resolution` = n points per axis (at least 2); the cost is n³ · 2n² (box × sphere) plus
/// (n³ − (n − 2)³) · about 0.52 n³ (box faces × ball) evaluations of φ⁻¹ (≈ 73 000 for n = 7).
///
/// `normalization` maps task states to model coordinates (s_model = (s − offset)/scale); `None`
/// means the model works in task units.
///
/// # Errors
/// A model that is not 6-D, a bad box or resolution, a failed inverse flow.
pub fn log_domain_level(
    ds: &DiffeoDs,
    normalization: Option<&Normalization>,
    position_box: [[f64; 2]; 3],
    resolution: usize,
) -> Result<LogDomainLevel, PoseError> {
    if ds.dim() != 6 {
        return Err(PoseError::DimensionMismatch {
            what: "pose model",
            expected: 6,
            got: ds.dim(),
        });
    }
    if resolution < 2 {
        return Err(PoseError::InvalidSetting("resolution must be at least 2"));
    }
    for [lo, hi] in position_box {
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(PoseError::InvalidSetting(
                "each axis of the position box needs finite lo < hi",
            ));
        }
    }
    let n = resolution;
    let grid = |k: usize, lo: f64, hi: f64| lo + (hi - lo) * k as f64 / (n - 1) as f64;
    let mut states: Vec<[f64; 6]> = Vec::new();
    // Directions on the sphere ‖r‖ = π: a latitude-longitude grid of n × 2n points.
    let sphere: Vec<Vector3> = (0..n)
        .flat_map(|i| {
            let polar = PI * i as f64 / (n - 1) as f64;
            (0..2 * n).map(move |j| {
                let az = PI * j as f64 / n as f64;
                [polar.sin() * az.cos(), polar.sin() * az.sin(), polar.cos()].map(|c| c * PI)
            })
        })
        .collect();
    let ball: Vec<Vector3> = (0..n * n * n)
        .map(|k| [k % n, (k / n) % n, k / (n * n)].map(|i| grid(i, -PI, PI)))
        .filter(|r| norm3(*r) <= PI)
        .collect();
    let boxed = |k: usize| {
        [k % n, (k / n) % n, k / (n * n)]
            .iter()
            .zip(&position_box)
            .map(|(&i, b)| grid(i, b[0], b[1]))
            .collect::<Vec<_>>()
    };
    for k in 0..n * n * n {
        let p = boxed(k);
        for r in &sphere {
            states.push([p[0], p[1], p[2], r[0], r[1], r[2]]);
        }
        let on_face = [k % n, (k / n) % n, k / (n * n)]
            .iter()
            .any(|&i| i == 0 || i == n - 1);
        if on_face {
            for r in &ball {
                states.push([p[0], p[1], p[2], r[0], r[1], r[2]]);
            }
        }
    }
    let (scale, offset) = match normalization {
        Some(nm) => (nm.scale, nm.offset.clone()),
        None => (1.0, vec![0.0; 6]),
    };
    if offset.len() != 6 {
        return Err(PoseError::DimensionMismatch {
            what: "normalization offset",
            expected: 6,
            got: offset.len(),
        });
    }
    let model: Vec<f64> = states
        .iter()
        .flat_map(|s| {
            (0..6)
                .map(|i| (s[i] - offset[i]) / scale)
                .collect::<Vec<_>>()
        })
        .collect();
    let ys = ds.flow().inverse_flow(&model)?;
    let (mut best, mut arg) = (f64::INFINITY, [0.0; 6]);
    for (y, s) in ys.chunks_exact(6).zip(&states) {
        let v = ds.latent().energy(y, ds.latent_target());
        if v < best {
            best = v;
            arg = *s;
        }
    }
    Ok(LogDomainLevel {
        level: best,
        argmin: arg,
        evaluated: states.len(),
    })
}
