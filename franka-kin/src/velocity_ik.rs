//! Velocity inverse kinematics: damped least squares with a singular-value damping schedule,
//! null-space objectives, and limit-respecting scaling that keeps the task direction.
//!
//! **Damped least squares.** For a task Jacobian `J` (3×7 position-only or 6×7 full) and a
//! commanded task velocity `ẋ`,
//!
//! `q̇_task = Jᵀ (J Jᵀ + λ² I)⁻¹ ẋ`,
//!
//! which minimises `‖J q̇ − ẋ‖² + λ² ‖q̇‖²`. Its gain along the i-th singular direction is
//! `σᵢ / (σᵢ² + λ²)`.
//!
//! **Damping schedule** (Nakamura & Hanafusa 1986; Maciejewski & Klein 1988; Chiaverini 1997):
//! with `σ_min` the smallest singular value of `J`,
//!
//! `λ² = 0` if `σ_min ≥ ε`, else `λ² = (1 − (σ_min/ε)²) λ_max²`,
//!
//! so away from singularities the solution is the exact pseudo-inverse one (`J q̇ = ẋ`), and
//! damping grows smoothly as `σ_min → 0`. When `λ_max ≥ ε` every singular direction then has
//! `σᵢ² + λ² ≥ ε²` or `σᵢ ≥ ε`, hence the bound `‖q̇_task‖ ≤ ‖ẋ‖ / ε` at *every* configuration,
//! singular or not.
//!
//! **Null space.** A secondary joint velocity `q̇₀` is projected with the same damped inverse,
//! `q̇_null = q̇₀ − Jᵀ (J Jᵀ + λ² I)⁻¹ J q̇₀`, so that `J q̇_null = λ² (J Jᵀ + λ² I)⁻¹ J q̇₀`:
//! exactly zero whenever `λ = 0`. `q̇₀` pulls toward a rest posture and pushes away from the
//! joint limits (see [`NullSpaceObjective`]).
//!
//! **Scaling.** [`JointLimits::scale_velocity`] finds the largest `s ∈ [0, 1]` such that `s q̇`
//! satisfies the velocity limits, the acceleration limits relative to the previous command
//! (`|s q̇ − q̇_prev| ≤ q̈_max dt`), the jerk limits relative to the previous acceleration
//! (`|(s q̇ − q̇_prev)/dt − q̈_prev| ≤ q⃛_max dt`), and keeps `q + s q̇ dt` inside the position
//! limits. A uniform factor keeps the task direction: `J (s q̇) = s ẋ`. When no uniform factor
//! fits (e.g. the jerk limit forbids stopping an acceleration at once), each joint is clamped to
//! its admissible interval instead.

use nalgebra::{Cholesky, SMatrix, SVector, Vector3, Vector6};

use crate::error::{KinError, check_finite};
use crate::fk::Jacobian;
use crate::model::{Arm, JOINTS, JointLimits, JointVector};

/// What the end effector should do this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Task {
    /// Linear velocity of the tool point only (m/s); orientation left free (4-D null space).
    Position(Vector3<f64>),
    /// Full twist `[v; ω]` (m/s, rad/s), linear first, base frame (1-D null space).
    Twist(Vector6<f64>),
}

impl Task {
    /// A full twist that moves the tool point at `v` while steering the orientation back to
    /// `desired` with gain `k` (1/s): `ω = k · log(R_desired Rᵀ)` — "orientation held" for a
    /// Cartesian position DS.
    ///
    /// ```
    /// use franka_kin::{Arm, JointVector, Task, READY_POSE};
    /// use nalgebra::Vector3;
    /// let pose = Arm::panda().forward_kinematics(&JointVector::from(READY_POSE)).unwrap();
    /// let t = Task::hold_orientation(Vector3::new(0.1, 0.0, 0.0), &pose, &pose.rotation, 5.0);
    /// let Task::Twist(x) = t else { unreachable!() };
    /// assert!(x.fixed_rows::<3>(3).norm() < 1e-15); // already at the desired orientation
    /// ```
    pub fn hold_orientation(
        v: Vector3<f64>,
        current: &crate::Pose,
        desired: &nalgebra::Rotation3<f64>,
        k: f64,
    ) -> Self {
        let w =
            crate::pose::rotation_log(&(desired.matrix() * current.rotation.matrix().transpose()))
                * k;
        Self::Twist(Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z))
    }
}

/// Parameters of the damping schedule `λ²(σ_min)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingSchedule {
    /// `ε`: damping switches on when the smallest singular value drops below it.
    pub sigma_threshold: f64,
    /// `λ_max`: damping at an exact singularity.
    pub max_damping: f64,
}

impl Default for DampingSchedule {
    /// `ε = λ_max = 0.05`, giving `‖q̇_task‖ ≤ 20 ‖ẋ‖` everywhere.
    fn default() -> Self {
        Self {
            sigma_threshold: 0.05,
            max_damping: 0.05,
        }
    }
}

impl DampingSchedule {
    /// `λ` for a given smallest singular value.
    pub fn damping(&self, sigma_min: f64) -> f64 {
        if sigma_min >= self.sigma_threshold {
            0.0
        } else {
            let r = sigma_min / self.sigma_threshold;
            self.max_damping * (1.0 - r * r).max(0.0).sqrt()
        }
    }

    fn validate(&self) -> Result<(), KinError> {
        if !(self.sigma_threshold.is_finite() && self.sigma_threshold > 0.0) {
            return Err(KinError::InvalidParameter {
                name: "sigma_threshold",
                value: self.sigma_threshold,
                requirement: "must be finite and > 0",
            });
        }
        if !(self.max_damping.is_finite() && self.max_damping > 0.0) {
            return Err(KinError::InvalidParameter {
                name: "max_damping",
                value: self.max_damping,
                requirement: "must be finite and > 0",
            });
        }
        Ok(())
    }
}

/// Secondary objective for the null space:
///
/// `q̇₀ = −k_rest (q − q_rest) + k_lim r(q)`,
///
/// where `r` is a bounded repulsion from the limits that is zero outside a band of width
/// `β·(q_max − q_min)` next to each limit and grows linearly to `±1` on the limit
/// (`rᵢ = (β − dᵢ⁻)/β` near the lower limit, `−(β − dᵢ⁺)/β` near the upper, with `d` the
/// normalised distance to the limit): the negative gradient of `½ Σ max(0, β − d)²/β`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NullSpaceObjective {
    /// Rest posture `q_rest` (rad).
    pub rest_posture: JointVector,
    /// `k_rest` (1/s).
    pub rest_gain: f64,
    /// `k_lim` (rad/s at the limit).
    pub limit_gain: f64,
    /// `β`, band width as a fraction of the joint range.
    pub limit_band: f64,
}

impl NullSpaceObjective {
    /// Pull toward `rest` with gain 1/s and repel from limits within 10 % of the range at
    /// 0.5 rad/s.
    pub fn toward(rest: JointVector) -> Self {
        Self {
            rest_posture: rest,
            rest_gain: 1.0,
            limit_gain: 0.5,
            limit_band: 0.1,
        }
    }

    /// `q̇₀(q)`.
    pub fn joint_velocity(&self, q: &JointVector, limits: &JointLimits) -> JointVector {
        JointVector::from_fn(|i, _| {
            let range = limits.q_max[i] - limits.q_min[i];
            let d_low = (q[i] - limits.q_min[i]) / range;
            let d_up = (limits.q_max[i] - q[i]) / range;
            let band = self.limit_band;
            let mut r = 0.0;
            if d_low < band {
                r += (band - d_low) / band;
            }
            if d_up < band {
                r -= (band - d_up) / band;
            }
            -self.rest_gain * (q[i] - self.rest_posture[i]) + self.limit_gain * r
        })
    }
}

/// Settings of one velocity-IK step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VelocityIkConfig {
    /// Damping schedule.
    pub damping: DampingSchedule,
    /// Optional null-space objective.
    pub null_space: Option<NullSpaceObjective>,
}

/// The result of one velocity-IK step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityIkStep {
    /// Joint velocity to command: `s (q̇_task + q̇_null)` (rad/s).
    pub dq: JointVector,
    /// Damped-least-squares task part `q̇_task`, before scaling.
    pub task_dq: JointVector,
    /// Projected null-space part `q̇_null`, before scaling.
    pub null_dq: JointVector,
    /// Smallest singular value of the task Jacobian.
    pub sigma_min: f64,
    /// Damping `λ` used.
    pub damping: f64,
    /// Uniform scale `s` applied, or `None` if no uniform scale could satisfy the limits and
    /// `dq` was clamped joint by joint (direction not preserved). `Some(1.0)` when unlimited.
    pub scale: Option<f64>,
}

/// Limits to respect when scaling one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepLimits {
    /// Control period (s), e.g. 0.001 at 1 kHz.
    pub dt: f64,
    /// Joint velocity commanded on the previous tick, for the acceleration limit (`None`
    /// skips the acceleration constraint).
    pub previous_dq: Option<JointVector>,
    /// Fraction of `q̇_max` allowed, in (0, 1].
    pub velocity_fraction: f64,
    /// Fraction of `q̈_max` allowed, in (0, 1].
    pub acceleration_fraction: f64,
    /// Joint acceleration `(q̇_prev − q̇_prev2)/dt` of the previous tick, for the jerk limit
    /// (`None` skips the jerk constraint; it needs `previous_dq` too).
    pub previous_ddq: Option<JointVector>,
    /// Fraction of `q⃛_max` allowed, in (0, 1].
    pub jerk_fraction: f64,
    /// Distance (rad) to keep from the position limits.
    pub position_margin: f64,
    /// Position-based velocity limits to apply on top of `q̇_max` (e.g.
    /// [`PositionBasedVelocityLimits::FR3`]); `None` for the constant limits only.
    pub position_based: Option<PositionBasedVelocityLimits>,
}

impl StepLimits {
    /// Full documented limits at period `dt`, no acceleration constraint, no margin.
    pub fn new(dt: f64) -> Self {
        Self {
            dt,
            previous_dq: None,
            velocity_fraction: 1.0,
            acceleration_fraction: 1.0,
            previous_ddq: None,
            jerk_fraction: 1.0,
            position_margin: 0.0,
            position_based: None,
        }
    }

    fn validate(&self) -> Result<(), KinError> {
        let checks: [(&'static str, f64, bool, &'static str); 5] = [
            (
                "jerk_fraction",
                self.jerk_fraction,
                self.jerk_fraction > 0.0 && self.jerk_fraction <= 1.0,
                "must lie in (0, 1]",
            ),
            ("dt", self.dt, self.dt > 0.0, "must be finite and > 0"),
            (
                "velocity_fraction",
                self.velocity_fraction,
                self.velocity_fraction > 0.0 && self.velocity_fraction <= 1.0,
                "must lie in (0, 1]",
            ),
            (
                "acceleration_fraction",
                self.acceleration_fraction,
                self.acceleration_fraction > 0.0 && self.acceleration_fraction <= 1.0,
                "must lie in (0, 1]",
            ),
            (
                "position_margin",
                self.position_margin,
                self.position_margin >= 0.0,
                "must be ≥ 0",
            ),
        ];
        for (name, value, ok, requirement) in checks {
            if !(value.is_finite() && ok) {
                return Err(KinError::InvalidParameter {
                    name,
                    value,
                    requirement,
                });
            }
        }
        if let Some(p) = &self.previous_dq {
            check_finite("previous_dq", p.iter())?;
        }
        if let Some(p) = &self.previous_ddq {
            check_finite("previous_ddq", p.iter())?;
        }
        Ok(())
    }
}

/// Franka's position-based joint velocity limits (FR3): near a position limit the admissible
/// velocity toward it shrinks so the joint can still brake at `q̈_dec`:
///
/// `q̇ᵢ,max(qᵢ) = min(q̇_max,ᵢ, max(0, −q̇_offset,ᵢ + √max(0, 2 q̈_dec,ᵢ (q_max,ᵢ − qᵢ))))`,
/// `q̇ᵢ,min(qᵢ) = max(−q̇_max,ᵢ, min(0, q̇_offset,ᵢ − √max(0, 2 q̈_dec,ᵢ (qᵢ − q_min,ᵢ))))`.
///
/// Source: "Control Interface Specification and Robot Limits", *Position-Based Velocity
/// Limits* (<https://frankarobotics.github.io/docs/robot_specifications.html>); constants from
/// the FR3 joint table (`q̇_offset`, `q̈_dec` rows).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionBasedVelocityLimits {
    /// `q̇_offset` per joint (rad/s).
    pub dq_offset: [f64; JOINTS],
    /// `q̈_dec` per joint (rad/s²).
    pub ddq_dec: [f64; JOINTS],
}

impl PositionBasedVelocityLimits {
    /// The FR3's constants.
    pub const FR3: Self = Self {
        dq_offset: [0.6599, 0.2517, 0.2000, 0.3533, 0.5757, 0.4878, 0.4628],
        ddq_dec: [6.0, 2.585, 3.5, 4.0, 17.0, 5.5, 17.0],
    };

    /// `(q̇_min(q), q̇_max(q))` for the given position limits and `q̇_max`.
    ///
    /// ```
    /// use franka_kin::{JointLimits, PositionBasedVelocityLimits as Pbv};
    /// let lim = JointLimits::FR3;
    /// let (lo, hi) = Pbv::FR3.bounds(&lim, &lim.center()).unwrap();
    /// assert!((hi[0] - 2.62).abs() < 1e-12 && (lo[0] + 2.62).abs() < 1e-12); // mid-range
    /// let (_, hi) = Pbv::FR3.bounds(&lim, &lim.clamp(&lim.center().add_scalar(10.0))).unwrap();
    /// assert!(hi.iter().all(|v| v.abs() < 1e-12)); // on the upper limits: cannot move up
    /// ```
    ///
    /// # Errors
    /// [`KinError::NonFinite`] for NaN/∞ in `q`.
    pub fn bounds(
        &self,
        limits: &JointLimits,
        q: &JointVector,
    ) -> Result<(JointVector, JointVector), KinError> {
        check_finite("q", q.iter())?;
        let upper = JointVector::from_fn(|i, _| {
            let brake = (2.0 * self.ddq_dec[i] * (limits.q_max[i] - q[i]))
                .max(0.0)
                .sqrt();
            limits.dq_max[i].min((brake - self.dq_offset[i]).max(0.0))
        });
        let lower = JointVector::from_fn(|i, _| {
            let brake = (2.0 * self.ddq_dec[i] * (q[i] - limits.q_min[i]))
                .max(0.0)
                .sqrt();
            (-limits.dq_max[i]).max((self.dq_offset[i] - brake).min(0.0))
        });
        Ok((lower, upper))
    }
}

/// A joint velocity after limit scaling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaledVelocity {
    /// The admissible joint velocity.
    pub dq: JointVector,
    /// `Some(s)` when `dq = s · q̇` with `s ∈ [0, 1]` (direction kept); `None` when the limits
    /// admitted no uniform factor and each joint was clamped to its admissible interval.
    pub scale: Option<f64>,
}

impl JointLimits {
    /// Scales `dq` uniformly so the step respects velocity, acceleration and position limits;
    /// see the [module docs](crate::velocity_ik) for the constraints. With `q` inside the limits and no
    /// acceleration constraint, `s = 0` is always admissible, so the direction is always kept.
    ///
    /// ```
    /// use franka_kin::{JointLimits, JointVector, StepLimits};
    /// let lim = JointLimits::PANDA;
    /// let q = lim.center();
    /// let dq = JointVector::from([4.35, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]); // 2× joint 1's limit
    /// let s = lim.scale_velocity(&q, &dq, &StepLimits::new(1e-3)).unwrap();
    /// assert!((s.scale.unwrap() - 0.5).abs() < 1e-12);
    /// ```
    ///
    /// # Errors
    /// [`KinError::NonFinite`] for NaN/∞ in `q` or `dq`, [`KinError::InvalidParameter`] for
    /// bad [`StepLimits`].
    pub fn scale_velocity(
        &self,
        q: &JointVector,
        dq: &JointVector,
        step: &StepLimits,
    ) -> Result<ScaledVelocity, KinError> {
        check_finite("q", q.iter())?;
        check_finite("dq", dq.iter())?;
        step.validate()?;
        let dt = step.dt;
        let pbv = step.position_based.map(|p| p.bounds(self, q)).transpose()?;
        // The safety box per joint: velocity limit (or the position-based one) and the
        // position limits one period ahead; it always contains 0 when q is inside the limits.
        let safe: [(f64, f64); JOINTS] = std::array::from_fn(|i| {
            let v = self.dq_max[i] * step.velocity_fraction;
            let (mut lo, mut hi) = (-v, v);
            if let Some((l, u)) = &pbv {
                lo = lo.max(l[i] * step.velocity_fraction);
                hi = hi.min(u[i] * step.velocity_fraction);
            }
            let pos_lo = ((self.q_min[i] + step.position_margin - q[i]) / dt).min(0.0);
            let pos_hi = ((self.q_max[i] - step.position_margin - q[i]) / dt).max(0.0);
            (lo.max(pos_lo), hi.min(pos_hi))
        });
        let mut boxes = safe;
        let (mut s_lo, mut s_hi) = (0.0_f64, 1.0_f64);
        for i in 0..JOINTS {
            let (mut lo, mut hi) = safe[i];
            if let Some(prev) = &step.previous_dq {
                let a = self.ddq_max[i] * step.acceleration_fraction;
                let (mut a_lo, mut a_hi) = (-a, a);
                if let Some(prev_a) = &step.previous_ddq {
                    let j = self.dddq_max[i] * step.jerk_fraction * dt;
                    a_lo = a_lo.max(prev_a[i] - j);
                    a_hi = a_hi.min(prev_a[i] + j);
                }
                lo = lo.max(prev[i] + a_lo * dt);
                hi = hi.min(prev[i] + a_hi * dt);
            }
            boxes[i] = (lo, hi);
            let c = dq[i];
            if c > 0.0 {
                s_lo = s_lo.max(lo / c);
                s_hi = s_hi.min(hi / c);
            } else if c < 0.0 {
                s_lo = s_lo.max(hi / c);
                s_hi = s_hi.min(lo / c);
            } else if lo > 0.0 || hi < 0.0 {
                s_lo = f64::INFINITY;
            }
        }
        if s_lo <= s_hi {
            return Ok(ScaledVelocity {
                dq: dq * s_hi,
                scale: Some(s_hi),
            });
        }
        // No uniform factor: clamp joint by joint. If the acceleration box misses the safety
        // box, the safety box wins (it holds the velocity and position limits).
        let clamped = JointVector::from_fn(|i, _| {
            let (lo, hi) = boxes[i];
            if lo <= hi {
                dq[i].clamp(lo, hi)
            } else {
                let prev = step.previous_dq.map_or(0.0, |p| p[i]);
                prev.clamp(safe[i].0, safe[i].1)
            }
        });
        Ok(ScaledVelocity {
            dq: clamped,
            scale: None,
        })
    }
}

/// Damped solve `Jᵀ (J Jᵀ + λ² I)⁻¹ ẋ` and null-space projection for an R-row task.
/// `None` if no damping up to 1e300 makes the system positive definite (only for absurd,
/// overflowing Jacobians).
fn dls_core<const R: usize>(
    j: &SMatrix<f64, R, JOINTS>,
    jjt: &SMatrix<f64, R, R>,
    xdot: &SVector<f64, R>,
    lambda: f64,
    dq0: Option<&JointVector>,
) -> Option<(JointVector, JointVector)> {
    let mut lambda2 = lambda * lambda;
    let mut chol = None;
    for _ in 0..400 {
        let mut a = *jjt;
        for k in 0..R {
            a[(k, k)] += lambda2;
        }
        if let Some(c) = Cholesky::new(a) {
            chol = Some(c);
            break;
        }
        // Only reachable for λ = 0 at a numerically singular J Jᵀ that the eigenvalue
        // estimate missed; add the smallest damping that makes it definite.
        lambda2 = if lambda2 > 0.0 { lambda2 * 10.0 } else { 1e-12 };
    }
    let chol = chol?;
    let task = j.transpose() * chol.solve(xdot);
    let null = match dq0 {
        Some(v0) => v0 - j.transpose() * chol.solve(&(j * v0)),
        None => JointVector::zeros(),
    };
    Some((task, null))
}

fn singular_system() -> KinError {
    KinError::InvalidParameter {
        name: "jacobian",
        value: f64::NAN,
        requirement: "J Jᵀ must be finite (the Jacobian is too large)",
    }
}

impl Arm {
    /// One velocity-IK step at `q`: FK + Jacobian, damped least squares, null space, and
    /// (when `step` is given) limit scaling. Allocation-free.
    ///
    /// ```
    /// use franka_kin::{Arm, JointVector, Task, VelocityIkConfig, StepLimits, READY_POSE};
    /// use nalgebra::Vector3;
    /// let arm = Arm::panda();
    /// let q = JointVector::from(READY_POSE);
    /// let v = Vector3::new(0.1, 0.0, -0.05);
    /// let out = arm
    ///     .velocity_ik(&q, &Task::Position(v), &VelocityIkConfig::default(), Some(&StepLimits::new(1e-3)))
    ///     .unwrap();
    /// let j = arm.jacobian(&q).unwrap();
    /// assert!(((j * out.dq).fixed_rows::<3>(0) - v).norm() < 1e-12);
    /// ```
    ///
    /// # Errors
    /// [`KinError::NonFinite`], [`KinError::OutsideLimits`] (for `q`), or
    /// [`KinError::InvalidParameter`] for a bad configuration.
    pub fn velocity_ik(
        &self,
        q: &JointVector,
        task: &Task,
        config: &VelocityIkConfig,
        step: Option<&StepLimits>,
    ) -> Result<VelocityIkStep, KinError> {
        let kin = self.kinematics(q)?;
        self.velocity_ik_with_jacobian(q, &kin.jacobian, task, config, step)
    }

    /// As [`Arm::velocity_ik`], reusing a Jacobian already computed this tick (e.g. by
    /// [`Arm::kinematics`]).
    ///
    /// # Errors
    /// As [`Arm::velocity_ik`].
    pub fn velocity_ik_with_jacobian(
        &self,
        q: &JointVector,
        jacobian: &Jacobian,
        task: &Task,
        config: &VelocityIkConfig,
        step: Option<&StepLimits>,
    ) -> Result<VelocityIkStep, KinError> {
        self.limits().check(q)?;
        check_finite("jacobian", jacobian.iter())?;
        config.damping.validate()?;
        let dq0 = match &config.null_space {
            Some(ns) => {
                check_finite("rest_posture", ns.rest_posture.iter())?;
                for (name, value) in [
                    ("rest_gain", ns.rest_gain),
                    ("limit_gain", ns.limit_gain),
                    ("limit_band", ns.limit_band),
                ] {
                    if !(value.is_finite() && value >= 0.0) {
                        return Err(KinError::InvalidParameter {
                            name,
                            value,
                            requirement: "must be finite and ≥ 0",
                        });
                    }
                }
                Some(ns.joint_velocity(q, self.limits()))
            }
            None => None,
        };
        let (task_dq, null_dq, sigma_min, lambda) = match task {
            Task::Position(v) => {
                check_finite("task", v.iter())?;
                let jp = jacobian.fixed_rows::<3>(0).into_owned();
                let jjt = jp * jp.transpose();
                if !jjt.iter().all(|v| v.is_finite()) {
                    return Err(singular_system());
                }
                let sigma_min = jjt.symmetric_eigenvalues().min().max(0.0).sqrt();
                let lambda = config.damping.damping(sigma_min);
                let (t, n) =
                    dls_core(&jp, &jjt, v, lambda, dq0.as_ref()).ok_or_else(singular_system)?;
                (t, n, sigma_min, lambda)
            }
            Task::Twist(x) => {
                check_finite("task", x.iter())?;
                let jjt = jacobian * jacobian.transpose();
                if !jjt.iter().all(|v| v.is_finite()) {
                    return Err(singular_system());
                }
                let sigma_min = jjt.symmetric_eigenvalues().min().max(0.0).sqrt();
                let lambda = config.damping.damping(sigma_min);
                let (t, n) = dls_core(jacobian, &jjt, x, lambda, dq0.as_ref())
                    .ok_or_else(singular_system)?;
                (t, n, sigma_min, lambda)
            }
        };
        let raw = task_dq + null_dq;
        let (dq, scale) = match step {
            Some(s) => {
                let scaled = self.limits().scale_velocity(q, &raw, s)?;
                (scaled.dq, scaled.scale)
            }
            None => (raw, Some(1.0)),
        };
        Ok(VelocityIkStep {
            dq,
            task_dq,
            null_dq,
            sigma_min,
            damping: lambda,
            scale,
        })
    }
}
