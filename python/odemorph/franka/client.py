"""The 1 kHz control loop through libfranka's own protocol (the official `pylibfranka`
bindings): every tick reads the robot state, calls the Rust controller once and writes one
velocity command.

Safety, in this order, every tick:
- a state that is not finite (lost state) or a period longer than `max_period_s` (missed
  deadlines) switches to the stop ramp, which decelerates the command to zero within the
  limits before the motion is finished;
- a controller error (bad measurement, a pose outside the model's domain, a non-finite
  result) switches to the stop ramp too;
- a command that is not finite is never written (Python checks this as well as Rust): the
  loop switches to the stop ramp, and if a ramp command were not finite either it writes zero
  and finishes the motion;
- a libfranka error or reflex (`ControlException`) ends the motion; the loop calls the robot's
  automatic error recovery, records the error and counts it.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field

import numpy as np

from .._odemorph import Controller
from .. import panda

# libfranka's state stream and commands are 1 kHz.
TICK_S = 1e-3


class Phase(enum.Enum):
    """Where the loop is."""

    RUNNING = "running"
    STOPPING = "stopping"
    DONE = "done"


class StopReason(enum.Enum):
    """Why the motion ended."""

    CONVERGED = "converged"
    TIMEOUT = "timeout"
    LOST_STATE = "lost-state"
    MISSED_DEADLINE = "missed-deadline"
    CONTROLLER_ERROR = "controller-error"
    LIBFRANKA_ERROR = "libfranka-error"
    INTERRUPTED = "interrupted"


@dataclass(frozen=True)
class LoopSettings:
    """When the loop stops: converged once the position error stays below `tolerance_m` (and
    the orientation error below `tolerance_rad`) for `settle_ticks` ticks, or after
    `max_seconds`; a period above `max_period_s` counts as a missed deadline."""

    max_seconds: float = 20.0
    tolerance_m: float = 5e-4
    tolerance_rad: float = 0.01
    settle_ticks: int = 200
    max_period_s: float = 0.005
    realtime: bool = False


@dataclass
class StreamLog:
    """The state stream, one row per tick: time (s), q, dq, dq_d (rad, rad/s), the flange
    position (m), the command written, the flange twist it means (m/s, rad/s; J q̇ in joint
    mode) and the controller's errors."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    dq_d: np.ndarray
    flange_p: np.ndarray
    command: np.ndarray
    twist: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray

    @classmethod
    def empty(cls, n: int, command_len: int) -> "StreamLog":
        return cls(
            t=np.zeros(n),
            q=np.zeros((n, 7)),
            dq=np.zeros((n, 7)),
            dq_d=np.zeros((n, 7)),
            flange_p=np.zeros((n, 3)),
            command=np.zeros((n, command_len)),
            twist=np.zeros((n, 6)),
            position_error=np.zeros(n),
            orientation_error=np.zeros(n),
        )

    def trimmed(self, k: int) -> "StreamLog":
        return StreamLog(**{name: getattr(self, name)[:k].copy() for name in self.__dataclass_fields__})


@dataclass
class RunResult:
    """What one motion did."""

    stop_reason: StopReason
    converged: bool
    final_position_error_m: float
    final_orientation_error_rad: float
    control_errors: list[str] = field(default_factory=list)
    controller_errors: list[str] = field(default_factory=list)
    missed_deadlines: int = 0
    ticks: int = 0
    tick_latency_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    log: StreamLog | None = None


def _column_major(a) -> np.ndarray:
    return np.asarray(a, dtype=float).reshape(4, 4, order="F")


def flange_ee(F_T_NE) -> list[float]:
    """The NE_T_EE (column-major 16) that makes libfranka's end effector EE the flange, so
    Cartesian velocity commands and O_T_EE refer to the frame the models are learned in."""
    return list(np.linalg.inv(_column_major(F_T_NE)).flatten(order="F"))


def _all_finite(*arrays) -> bool:
    return all(bool(np.isfinite(a).all()) for a in arrays)


def run_motion(
    host: str,
    controller: Controller,
    settings: LoopSettings = LoopSettings(),
    robot_model: str = "fr3",
) -> RunResult:
    """Runs the learned motion on the arm at `host` (`robot_model` "fr3" or "panda", as the
    controller's) until it converges, times out or fails, and always ends in a stop (a ramp
    to zero, then `motion_finished`)."""
    import pylibfranka as plf

    robot = plf.Robot(
        host, plf.RealtimeConfig.kEnforce if settings.realtime else plf.RealtimeConfig.kIgnore
    )
    # Thresholds above the pushes a person gives a compliant arm (libfranka's defaults are lower).
    robot.set_collision_behavior([40.0] * 7, [60.0] * 7, [40.0] * 6, [60.0] * 6)
    cartesian = controller.mode == "cartesian"
    if cartesian:
        robot.set_EE(flange_ee(robot.read_once().F_T_NE))
    n_max = int(settings.max_seconds / TICK_S) + 20_000
    log = StreamLog.empty(n_max, controller.command_len)
    latency = np.zeros(n_max, dtype=np.int64)
    out = np.zeros(controller.command_len)
    result = RunResult(StopReason.TIMEOUT, False, float("nan"), float("nan"))
    controller.reset()
    if cartesian:
        handle = robot.start_cartesian_velocity_control(plf.ControllerMode.CartesianImpedance)
        make = plf.CartesianVelocities
    else:
        handle = robot.start_joint_velocity_control(plf.ControllerMode.JointImpedance)
        make = plf.JointVelocities
    phase, reason = Phase.RUNNING, None
    settled = 0
    t = 0.0
    k = 0
    q_last = None
    try:
        while phase is not Phase.DONE:
            state, period = handle.readOnce()
            dt = period.to_sec()
            t += dt
            q = np.asarray(state.q, dtype=float)
            dq = np.asarray(state.dq, dtype=float)
            if phase is Phase.RUNNING:
                if not _all_finite(q, dq):
                    phase, reason = Phase.STOPPING, StopReason.LOST_STATE
                elif k > 0 and dt > settings.max_period_s:
                    result.missed_deadlines += 1
                    phase, reason = Phase.STOPPING, StopReason.MISSED_DEADLINE
                elif t > settings.max_seconds:
                    phase, reason = Phase.STOPPING, StopReason.TIMEOUT
            if phase is Phase.RUNNING:
                t0 = time.perf_counter_ns()
                try:
                    # The limiter steps 1 ms per command whatever libfranka's period: the robot
                    # checks consecutive commands at its own 1 kHz, also after a late one.
                    controller.tick(q, dq if k == 0 else None, out)
                except (ValueError, RuntimeError) as e:
                    result.controller_errors.append(str(e))
                    phase, reason = Phase.STOPPING, StopReason.CONTROLLER_ERROR
                latency[k] = time.perf_counter_ns() - t0
                if phase is Phase.RUNNING:
                    if (
                        controller.position_error < settings.tolerance_m
                        and controller.orientation_error < settings.tolerance_rad
                    ):
                        settled += 1
                    else:
                        settled = 0
                    if settled >= settings.settle_ticks:
                        phase, reason = Phase.STOPPING, StopReason.CONVERGED
            if phase is Phase.RUNNING and not _all_finite(out):
                # Rust refuses non-finite commands; checked here again before anything is sent.
                result.controller_errors.append("non-finite command refused in Python")
                phase, reason = Phase.STOPPING, StopReason.CONTROLLER_ERROR
            if phase is Phase.STOPPING:
                q_ramp = q if _all_finite(q) else q_last
                try:
                    if q_ramp is None:
                        raise ValueError("no finite joint angles to ramp down from")
                    controller.stop_tick(q_ramp, out)
                except (ValueError, RuntimeError) as e:
                    result.controller_errors.append(str(e))
                    out[:] = np.nan
            finite = _all_finite(out)
            if not finite:
                # The last line of defence: a zero command that finishes the motion.
                result.controller_errors.append("non-finite stop command replaced by zero")
                out[:] = 0.0
            cmd = make(list(out))
            if not finite or (phase is Phase.STOPPING and controller.is_stopped):
                cmd = make([0.0] * controller.command_len)
                cmd.motion_finished = True
                phase = Phase.DONE
            if k < n_max:
                log.t[k] = t
                log.q[k] = q
                log.dq[k] = dq
                log.dq_d[k] = state.dq_d
                q_fk = q if _all_finite(q) else q_last
                if q_fk is not None:
                    log.flange_p[k] = panda.fk(q_fk, robot=robot_model)[0][:3, 3]
                log.command[k] = out
                log.twist[k] = controller.twist
                log.position_error[k] = controller.position_error
                log.orientation_error[k] = controller.orientation_error
            handle.writeOnce(cmd)
            q_last = q
            k += 1
    except plf.ControlException as e:
        result.control_errors.append(str(e))
        reason = StopReason.LIBFRANKA_ERROR
        try:
            robot.automatic_error_recovery()
        except Exception as recovery_error:  # reported, the run ends either way
            result.control_errors.append("recovery failed: %s" % recovery_error)
    except KeyboardInterrupt:
        reason = StopReason.INTERRUPTED
        raise
    finally:
        k_log = min(k, n_max)
        result.ticks = k
        result.log = log.trimmed(k_log)
        result.tick_latency_ns = latency[: min(k, n_max)][latency[: min(k, n_max)] > 0]
        result.stop_reason = reason or StopReason.TIMEOUT
    final = robot.read_once()
    qf = np.asarray(final.q, dtype=float)
    Tf = panda.fk(qf, robot=robot_model)[0]
    result.final_position_error_m = float(np.linalg.norm(Tf[:3, 3] - controller.target_position))
    result.final_orientation_error_rad = float(controller.orientation_error)
    result.converged = result.stop_reason is StopReason.CONVERGED
    return result


def dry_run(host: str, controller: Controller, ticks: int = 10) -> list[np.ndarray]:
    """The first `ticks` commands at the arm's current state, computed without starting a
    motion (the arm does not move; the limiter's ramp from rest shows)."""
    import pylibfranka as plf

    robot = plf.Robot(host, plf.RealtimeConfig.kIgnore)
    state = robot.read_once()
    q = np.asarray(state.q, dtype=float)
    dq = np.asarray(state.dq, dtype=float)
    if not _all_finite(q, dq):
        raise ValueError("the robot state is not finite")
    controller.reset()
    out = np.zeros(controller.command_len)
    commands = []
    for k in range(ticks):
        controller.tick(q, dq if k == 0 else None, out)
        if not _all_finite(out):
            raise RuntimeError("non-finite command")
        commands.append(out.copy())
    return commands
