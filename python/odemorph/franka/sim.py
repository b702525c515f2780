"""The franky-sim simulator (a MuJoCo FR3 behind the libfranka network protocol) in a child
process, with scheduled pushes and a ground-truth log.

The simulator runs in its own process because a libfranka client blocks inside native calls
while holding the GIL (``pylibfranka.Robot(...)`` in the simulator's process never returns: the
simulator's thread cannot step), and because franky and pylibfranka cannot be imported into
one process. The child steps the simulation at `SimSettings.pace` wall-clock milliseconds per
step (1: the real arm's 1 kHz; slower if a step takes longer); simulated time is always 1 ms
per step.

Pushes are wrenches on the hand body (``data.xfrc_applied``) applied in the simulator's
pre-step callback, timed from the first step in which a motion runs.
"""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import dataclass, field

import numpy as np

HAND_BODY = "robot0_hand"


@dataclass(frozen=True)
class Push:
    """A force pulse on the hand body: `force_n` (N, base frame) for `duration_s` seconds,
    starting `start_s` seconds after the motion starts."""

    start_s: float
    duration_s: float
    force_n: tuple[float, float, float]

    def active(self, t: float) -> bool:
        return self.start_s <= t < self.start_s + self.duration_s


# franky-sim's default velocity gains kv = (450, 450, 350, 350, 200, 200, 200) N·m·s/rad drive
# joints 5–7 (armature 0.074 kg·m² each, plus little link inertia) near or past the bound
# kv·dt/I < 2 of an explicit 1 ms velocity loop (kv·dt/armature = 2.7): measured, joint 7
# chatters at 500 Hz (period 2, acceleration 15× the FR3's limit), even while the arm holds
# still. With 100 on joints 5–7 it does not, and the final errors of a learned reach are the
# same (0.455 vs 0.446 mm).
STABLE_JOINT_DAMPING = (450.0, 450.0, 350.0, 350.0, 100.0, 100.0, 100.0)


@dataclass(frozen=True)
class SimSettings:
    """How the child runs: the arm's initial joint angles, the pushes, the simulated joint
    servo's velocity gains (`None`: franky-sim's defaults), and `pace`, the wall-clock
    milliseconds per simulated millisecond (1: the arm's own 1 kHz; one step of franky-sim
    costs ≈ 0.85 ms of Python here, which leaves a client ≈ 0.15 ms per tick at pace 1, where a
    real arm leaves it most of the millisecond)."""

    initial_q: tuple[float, ...]
    pushes: tuple[Push, ...] = ()
    joint_damping_gains: tuple[float, ...] | None = STABLE_JOINT_DAMPING
    render_path: str | None = None
    pace: float = 1.0
    max_log_steps: int = 120_000


@dataclass
class SimLog:
    """Per simulation step (1 ms): time since start (s), joint angles and velocities (MuJoCo's
    double-precision qpos/qvel), the hand body's position, the push force applied, and whether
    a motion was running (the robot server's move state)."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    hand_p: np.ndarray
    force: np.ndarray
    moving: np.ndarray
    motion_start_step: int | None = field(default=None)
    render_error: str | None = field(default=None)


def _render(model, data, path: str) -> str | None:
    """Writes one offscreen frame of the scene (PNG) and returns None, or the reason it could
    not (no headless OpenGL: MuJoCo needs EGL or OSMesa)."""
    import mujoco

    try:
        renderer = mujoco.Renderer(model, 480, 640)
        camera = mujoco.MjvCamera()
        camera.lookat[:] = (0.35, 0.0, 0.35)
        camera.distance, camera.azimuth, camera.elevation = 1.6, 140.0, -20.0
        renderer.update_scene(data, camera)
        image = renderer.render()
        renderer.close()
    except Exception as e:  # reported in the summary, the trial stands
        return "offscreen rendering failed: %s" % e
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image

    matplotlib.image.imsave(path, image)
    return None


def _child(settings: SimSettings, conn) -> None:
    import os

    if settings.render_path is not None:
        os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco  # noqa: F401  (franky_sim imports it; fail here with a clear trace)
    from franky_sim import SimulationServer
    from franky_sim.mujoco_simulator import MujocoSimulator

    n = settings.max_log_steps
    log = dict(
        t=np.zeros(n),
        q=np.zeros((n, 7)),
        dq=np.zeros((n, 7)),
        hand_p=np.zeros((n, 3)),
        force=np.zeros((n, 3)),
        moving=np.zeros(n, dtype=bool),
    )
    state = {"step": 0, "start": None}
    with MujocoSimulator(enable_visualization=False) as sim:
        extra = {}
        if settings.joint_damping_gains is not None:
            extra["kv"] = tuple(settings.joint_damping_gains)
        robot = sim.add_robot(initial_q=tuple(settings.initial_q), **extra)
        with SimulationServer(sim) as server:
            model, data = sim.model, sim.data
            hand = model.body(HAND_BODY).id
            rs = server.robot_servers[0]

            def pre_step(_sim) -> None:
                k = state["step"]
                moving = rs.current_motion_id != 0
                if moving and state["start"] is None:
                    state["start"] = k
                f = np.zeros(3)
                if state["start"] is not None:
                    t_motion = (k - state["start"]) * 1e-3
                    for p in settings.pushes:
                        if p.active(t_motion):
                            f += p.force_n
                data.xfrc_applied[hand, :3] = f
                data.xfrc_applied[hand, 3:] = 0.0
                if k < n:
                    log["force"][k] = f
                    log["moving"][k] = moving

            def post_step(_sim) -> None:
                k = state["step"]
                if k < n:
                    log["t"][k] = k * 1e-3
                    log["q"][k] = [data.qpos[a] for a in robot._qpos_addrs]
                    log["dq"][k] = [data.qvel[a] for a in robot._dof_addrs]
                    log["hand_p"][k] = data.xpos[hand]
                state["step"] = k + 1

            sim.register_pre_step_callback(pre_step)
            sim.register_post_step_callback(post_step)
            conn.send(("ready", robot.hostname))
            while True:
                server.run_once(realtime=settings.pace)
                if state["step"] % 50 == 0 and conn.poll():
                    msg = conn.recv()
                    if msg == "stop":
                        break
            render_error = None
            if settings.render_path is not None:
                render_error = _render(model, data, settings.render_path)
    k = min(state["step"], n)
    conn.send(
        (
            "log",
            {key: v[:k].copy() for key, v in log.items()},
            state["start"],
            render_error,
        )
    )
    conn.close()


class SimProcess:
    """Starts franky-sim in a child process; use as a context manager. `hostname` is the
    address a libfranka client connects to; `stop()` ends the child and returns its log."""

    def __init__(self, settings: SimSettings, start_timeout_s: float = 60.0):
        ctx = mp.get_context("spawn")
        self._conn, child_conn = ctx.Pipe()
        self._proc = ctx.Process(target=_child, args=(settings, child_conn), daemon=True)
        self._proc.start()
        if not self._conn.poll(start_timeout_s):
            self._proc.kill()
            raise RuntimeError("the simulator did not start within %.0f s" % start_timeout_s)
        tag, self.hostname = self._conn.recv()
        assert tag == "ready"
        self._log: SimLog | None = None

    def stop(self) -> SimLog:
        if self._log is None:
            self._conn.send("stop")
            tag, arrays, start, render_error = self._conn.recv()
            self._proc.join(10)
            self._log = SimLog(**arrays, motion_start_step=start, render_error=render_error)
        return self._log

    def __enter__(self) -> "SimProcess":
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.stop()
        except Exception:
            self._proc.kill()
