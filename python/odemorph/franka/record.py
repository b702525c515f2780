"""Demonstrations from the robot's state stream: the flange pose of every 1 kHz state, written
as the pose CSV that `odemorph train --demos` reads (`t,x,y,z,qw,qx,qy,qz`; metres, unit
quaternion w first, base frame).

In the simulator the arm follows a scripted motion: a minimum-jerk path in joint space
between two configurations (with a small feedback term that corrects the simulated
friction's drift). On a real arm, the same recorder runs while a person guides the arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import panda

# A reach from the upper left to the front, 0.47 m apart (flange), with a 0.6 rad turn.
DEMO_START_Q = (-0.6, -0.2, 0.3, -2.3, 0.1, 2.1, 0.4)
DEMO_END_Q = (0.3, 0.3, -0.1, -1.9, 0.0, 2.2, 0.9)


@dataclass(frozen=True)
class ScriptedMotion:
    """Minimum-jerk joint path from `start_q` to `end_q` in `duration_s`, then `hold_s` at rest."""

    start_q: tuple[float, ...] = DEMO_START_Q
    end_q: tuple[float, ...] = DEMO_END_Q
    duration_s: float = 5.0
    hold_s: float = 0.5
    feedback_gain: float = 5.0

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles and velocities of the path at time `t`."""
        a, b = np.asarray(self.start_q), np.asarray(self.end_q)
        tau = min(max(t / self.duration_s, 0.0), 1.0)
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / self.duration_s
        return a + (b - a) * s, (b - a) * ds


def quaternion_from_matrix(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z), w ≥ 0, of a rotation matrix (Shepperd's method)."""
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0] * 4
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def flange_poses(q: np.ndarray) -> np.ndarray:
    """Rows (x, y, z, qw, qx, qy, qz) of the FR3 flange at each row of joint angles, the
    quaternions kept in one hemisphere (each flipped to its predecessor's)."""
    rows = np.zeros((len(q), 7))
    prev = None
    for i, qi in enumerate(q):
        T = panda.fk(qi, robot="fr3")[0]
        quat = quaternion_from_matrix(T[:3, :3])
        if prev is not None and np.dot(quat, prev) < 0:
            quat = -quat
        rows[i, :3] = T[:3, 3]
        rows[i, 3:] = quat
        prev = quat
    return rows


def write_pose_csv(path, t: np.ndarray, poses: np.ndarray) -> None:
    """Writes `t,x,y,z,qw,qx,qy,qz` with full double precision."""
    with open(path, "w") as f:
        f.write("t,x,y,z,qw,qx,qy,qz\n")
        for ti, row in zip(t, poses):
            f.write(",".join(repr(float(v)) for v in (ti, *row)) + "\n")


def record_scripted(host: str, motion: ScriptedMotion = ScriptedMotion()) -> tuple[np.ndarray, np.ndarray]:
    """Runs the scripted motion as a 1 kHz joint-velocity loop and returns the state stream's
    time (s) and joint angles (one row per tick, the arm's measured q)."""
    import pylibfranka as plf

    robot = plf.Robot(host, plf.RealtimeConfig.kIgnore)
    q0 = np.asarray(robot.read_once().q)
    if np.max(np.abs(q0 - motion.start_q)) > 0.01:
        raise ValueError(
            "the arm is not at the scripted start (max |q − start| = %.3f rad); move it there first"
            % np.max(np.abs(q0 - motion.start_q))
        )
    total = motion.duration_s + motion.hold_s
    n = int(round(total / 1e-3)) + 1
    ts, qs = np.zeros(n), np.zeros((n, 7))
    handle = robot.start_joint_velocity_control(plf.ControllerMode.JointImpedance)
    t = 0.0
    for k in range(n):
        state, period = handle.readOnce()
        t += period.to_sec()
        q = np.asarray(state.q)
        ts[k], qs[k] = t, q
        q_ref, dq_ref = motion.reference(t)
        # The feedback fades in and out over 0.2 s so that the command starts and ends smoothly.
        ramp = min(1.0, max(0.0, min(t, motion.duration_s - t) / 0.2))
        dq_cmd = dq_ref + ramp * motion.feedback_gain * (q_ref - q)
        if not np.isfinite(dq_cmd).all():
            dq_cmd = np.zeros(7)
        cmd = plf.JointVelocities(list(dq_cmd if t < motion.duration_s else np.zeros(7)))
        if k == n - 1:
            cmd = plf.JointVelocities([0.0] * 7)
            cmd.motion_finished = True
        handle.writeOnce(cmd)
    return ts, qs


def record_guided(host: str, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Reads the state stream for `seconds` without commanding anything (a person guides the
    arm in Franka's guiding mode meanwhile) and returns its time (s, the robot's clock) and
    joint angles, one row per state read."""
    import pylibfranka as plf

    robot = plf.Robot(host, plf.RealtimeConfig.kIgnore)
    ts, qs = [], []
    t0 = None
    while True:
        state = robot.read_once()
        t = state.time.to_sec()
        t0 = t if t0 is None else t0
        if ts and t == ts[-1] + t0:
            continue  # the same state again
        ts.append(t - t0)
        qs.append(np.asarray(state.q, dtype=float))
        if ts[-1] >= seconds:
            return np.asarray(ts), np.asarray(qs)


def downsample(t: np.ndarray, q: np.ndarray, every: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Every `every`-th state (10: 100 Hz from the 1 kHz stream), the last one always kept."""
    idx = np.arange(0, len(t), every)
    if idx[-1] != len(t) - 1:
        idx = np.append(idx, len(t) - 1)
    # The stream's time is a sum of 1 ms periods: rounded to the microsecond.
    return np.round(t[idx] - t[0], 6), q[idx]
