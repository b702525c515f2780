//! The Cartesian twist limiter: velocity, acceleration and jerk of the linear and angular parts.
//!
//! Each part (a 3-vector v with bounds v_max, a_max, j_max, already reduced by the margin) moves
//! toward its desired value v_d in one period dt as follows:
//! 1. v_d is clipped to ‖v_d‖ ≤ v_max;
//! 2. the acceleration that would brake in time: along Δv = v_d − v_prev, of magnitude
//!    min(a_max, √(2 j_max ‖Δv‖), ‖Δv‖/dt) (the last term lands exactly on v_d);
//! 3. that acceleration moves at most j_max dt from the previous one (jerk), and is projected
//!    onto ‖a‖ ≤ a_max (a projection onto a ball that holds a_prev never lengthens the step, so
//!    the jerk bound survives);
//! 4. v = v_prev + a dt, and a last projection onto ‖v‖ ≤ v_max (the velocity bound wins over
//!    the others if they ever disagree).

use franka_kin::CartesianBound;

use crate::LimitMargins;

/// One 3-vector channel's state: the last commanded velocity and acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Channel {
    pub(crate) velocity: [f64; 3],
    pub(crate) acceleration: [f64; 3],
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn clip(v: [f64; 3], max: f64) -> [f64; 3] {
    let n = norm(v);
    if n > max { v.map(|c| c * (max / n)) } else { v }
}

impl Channel {
    /// Moves toward `desired` within `bound` reduced by `margins` over `dt`; returns the new velocity.
    pub(crate) fn step(
        &mut self,
        desired: [f64; 3],
        bound: &CartesianBound,
        margins: &LimitMargins,
        dt: f64,
    ) -> [f64; 3] {
        let (v_max, a_max, j_max) = (
            bound.velocity * margins.velocity_fraction,
            bound.acceleration * margins.acceleration_fraction,
            bound.jerk * margins.jerk_fraction,
        );
        let target = clip(desired, v_max);
        let dv: [f64; 3] = std::array::from_fn(|i| target[i] - self.velocity[i]);
        let gap = norm(dv);
        let a_want = if gap > 0.0 {
            let mag = a_max.min((2.0 * j_max * gap).sqrt()).min(gap / dt);
            dv.map(|c| c * (mag / gap))
        } else {
            [0.0; 3]
        };
        let da = clip(
            std::array::from_fn(|i| a_want[i] - self.acceleration[i]),
            j_max * dt,
        );
        let a = clip(std::array::from_fn(|i| self.acceleration[i] + da[i]), a_max);
        let v = clip(std::array::from_fn(|i| self.velocity[i] + a[i] * dt), v_max);
        self.acceleration = std::array::from_fn(|i| (v[i] - self.velocity[i]) / dt);
        self.velocity = v;
        v
    }
}
