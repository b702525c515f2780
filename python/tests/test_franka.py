"""odemorph.franka on the simulator (franky-sim, a MuJoCo FR3 behind libfranka's protocol):
FR3 kinematics against the simulator's own bodies, the refusal of models that do not fit, the
dry run, and one Fig. 7 trial per scenario of a motion recorded, learned and executed.

The simulator stack is the package's `sim` extra. Without it these tests are skipped, except
under `ODEMORPH_REQUIRE_SIM=1` (CI installs the extra and sets it), where they fail instead.
"""

import importlib.util
import os
import subprocess
import sys

import numpy as np
import pytest

import odemorph
import odemorph.panda as kin

SIM_MISSING = [m for m in ("franky_sim", "pylibfranka", "mujoco") if importlib.util.find_spec(m) is None]
if SIM_MISSING and os.environ.get("ODEMORPH_REQUIRE_SIM") == "1":
    raise ImportError("ODEMORPH_REQUIRE_SIM=1 but the sim extra is missing: %s" % SIM_MISSING)
needs_sim = pytest.mark.skipif(
    bool(SIM_MISSING),
    reason="the simulator stack (pip install ./python[sim]) is not installed: %s" % SIM_MISSING,
)
# The tests' motions run the simulator at 2 wall-clock ms per simulated ms. The simulated arm is
# the same (1 ms per step); a late client only looks half as late. At pace 1 one simulator step
# takes about 0.85 ms of a core here; on a loaded CI machine a stall of the test process of more
# than 5 ms ended a push trial with a missed deadline (the loop's designed stop) before it
# converged.
# The missed-deadline stop itself is tested below with a 30 ms stall.
MOTION_PACE = 2.0


def rotation_angle(a, b):
    """The angle (rad) of the rotation between two rotation matrices (atan2 form: accurate
    near 0, where arccos of the trace is not)."""
    r = a.T @ b
    sin = np.linalg.norm([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / 2.0
    return float(np.arctan2(sin, (np.trace(r) - 1.0) / 2.0))


def test_robot_is_parsed_once_with_a_clear_error():
    q = [0.0, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]
    t_panda, _ = kin.fk(q)
    t_fr3, _ = kin.fk(q, robot="fr3")
    # One DH table: the same pose; the limits differ.
    assert np.array_equal(t_panda, t_fr3)
    assert not np.array_equal(kin.limits("panda")["q_max"], kin.limits("fr3")["q_max"])
    assert kin.limits("fr3")["dq_max"][4] == 5.26
    with pytest.raises(ValueError, match="valid: panda, fr3"):
        kin.fk(q, robot="FR3 ")
    with pytest.raises(ValueError, match="valid: panda, fr3"):
        kin.limits("ur5")


@needs_sim
def test_fr3_fk_matches_the_simulator_bodies_and_its_tcp():
    import mujoco
    from franky_sim.mujoco_simulator import MujocoSimulator

    lim = kin.limits("fr3")
    rng = np.random.default_rng(35)
    # The hand body sits at the flange turned by −π/4 about z (franka_description).
    c, s = np.cos(-np.pi / 4), np.sin(-np.pi / 4)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    with MujocoSimulator() as sim:
        robot = sim.add_robot()
        sim.start()
        model = sim.model
        data = mujoco.MjData(model)
        bodies = [model.body("robot0_fr3_link%d" % i).id for i in range(1, 8)]
        hand = model.body("robot0_hand").id
        worst_p, worst_r, worst_hand_r = 0.0, 0.0, 0.0
        for _ in range(60):
            q = rng.uniform(lim["q_min"], lim["q_max"])
            data.qpos[robot._qpos_addrs] = q
            mujoco.mj_kinematics(model, data)
            frames = kin.link_frames(q, robot="fr3")
            for i, b in enumerate(bodies):
                worst_p = max(worst_p, np.linalg.norm(data.xpos[b] - frames[i][:3, 3]))
                worst_r = max(worst_r, rotation_angle(data.xmat[b].reshape(3, 3), frames[i][:3, :3]))
            worst_p = max(worst_p, np.linalg.norm(data.xpos[hand] - frames[7][:3, 3]))
            worst_hand_r = max(
                worst_hand_r, rotation_angle(data.xmat[hand].reshape(3, 3), frames[7][:3, :3] @ rz)
            )
            # What the state stream reports as O_T_EE: the simulator's TCP (pinocchio).
            tcp = robot.kinematics(q)
            t_hand, _ = kin.fk(q, tcp=True, robot="fr3")
            worst_p = max(worst_p, np.linalg.norm(tcp.translation - t_hand[:3, 3]))
            worst_r = max(worst_r, rotation_angle(tcp.rotation, t_hand[:3, :3]))
    assert worst_p < 1e-6, worst_p
    assert worst_r < 1e-9, worst_r
    # The MJCF writes the hand's quaternion with 7 digits (0.9238795, −0.3826834).
    assert worst_hand_r < 1e-7, worst_hand_r


def test_a_model_that_does_not_fit_the_arm_is_refused(sshape_model, tmp_path):
    from odemorph.franka import Controller

    path = tmp_path / "sshape.json"
    sshape_model.save(str(path))
    with pytest.raises(ValueError, match="does not record its frame"):
        Controller(str(path))
    with pytest.raises(ValueError, match="must be 3-D, this one is 2-D"):
        Controller(str(path), frame="cartesian")
    with pytest.raises(ValueError, match="valid: joint, cartesian"):
        Controller(str(path), mode="torque", frame="cartesian")
    # The command line refuses it before anything connects.
    out = subprocess.run(
        [sys.executable, "-m", "odemorph.franka", "run", "--host", "192.0.2.1", "--model", str(path)],
        capture_output=True, text=True, env={**os.environ},
    )
    assert out.returncode == 2 and "does not record its frame" in out.stderr, out.stderr


@pytest.fixture(scope="module")
def learned(cli, tmp_path_factory):
    """The paper's workflow on the simulator: record a demonstration from the state stream,
    learn a pose model with the CLI, return (model path, demo path)."""
    out = tmp_path_factory.mktemp("franka")
    demo = out / "demo.csv"
    rec = subprocess.run(
        [sys.executable, "-m", "odemorph.franka", "record", "--sim", "--out", str(demo)],
        capture_output=True, text=True, timeout=300,
    )
    assert rec.returncode == 0, rec.stderr
    rows = np.loadtxt(demo, delimiter=",", skiprows=1)
    assert rows.shape[1] == 8 and len(rows) > 400
    # The recorder's flange poses are unit quaternions kept in one hemisphere.
    assert np.allclose(np.linalg.norm(rows[:, 4:], axis=1), 1.0, atol=1e-12)
    assert np.all(np.sum(rows[1:, 4:] * rows[:-1, 4:], axis=1) > 0)
    subprocess.run(
        [str(cli), "train", "--demos", str(demo), "--out", str(out / "model"),
         "--iters", "400", "--attempts", "1", "--threads", "2"],
        check=True, capture_output=True, timeout=900,
    )
    return out / "model" / "model.json", demo


@needs_sim
def test_dry_run_prints_finite_commands_and_does_not_move_the_arm(learned):
    from odemorph.franka import Controller
    from odemorph.franka.client import dry_run
    from odemorph.franka.record import DEMO_START_Q
    from odemorph.franka.sim import SimProcess, SimSettings

    model, _ = learned
    with SimProcess(SimSettings(initial_q=DEMO_START_Q)) as sim:
        commands = dry_run(sim.hostname, Controller(str(model), acceleration_fraction=0.5), ticks=10)
        log = sim.stop()
    c = np.array(commands)
    assert c.shape == (10, 7) and np.isfinite(c).all()
    # From rest, the limiter ramps the command up: |Δq̇| per tick ≤ 0.5 · q̈_max · 1 ms.
    ddq_max = kin.limits("fr3")["ddq_max"]
    steps = np.abs(np.diff(np.vstack([np.zeros(7), c]), axis=0))
    assert np.all(steps <= 0.5 * ddq_max * 1e-3 + 1e-12)
    assert np.linalg.norm(c[-1]) > np.linalg.norm(c[0]) > 0
    # Nothing was commanded: the simulated arm stayed where it was (no motion ever started).
    assert not log.moving.any()
    assert np.max(np.abs(log.q - log.q[0])) < 1e-3


@needs_sim
@pytest.mark.parametrize("scenario", ["reproduce", "new-start", "push"])
def test_fig7_trial_reaches_the_target_within_the_limits(learned, scenario):
    from odemorph.franka import Controller
    from odemorph.franka.__main__ import _start_q_from_demo
    from odemorph.franka.client import LoopSettings
    from odemorph.franka.fig7 import plan_trials, run_trial

    model, demo = learned
    start_q = _start_q_from_demo(demo)
    trial = next(t for t in plan_trials(start_q, 1, seed=7) if t.scenario == scenario)
    entry, result, sim_log = run_trial(
        trial,
        lambda: Controller(str(model), acceleration_fraction=0.5, jerk_fraction=0.5, max_linear_speed=0.25),
        LoopSettings(max_seconds=25.0),
        pace=MOTION_PACE,
    )
    assert entry["control_errors"] == 0, entry["control_error_messages"]
    assert entry["controller_errors"] == []
    assert entry["final_error_m"] < 5e-3, entry
    assert entry["converged"], entry["stop_reason"]
    ratios = entry["command_limit_ratios"]
    assert ratios["velocity"] < 1.0, ratios
    assert ratios["acceleration"] <= 0.5 + 1e-6 and ratios["jerk"] <= 0.5 + 1e-6, ratios
    assert entry["position_margin_rad"] > 0.0
    # The simulator's own log agrees with the stream on where the arm ended (the hand body is
    # the flange turned about its axis, so the two positions coincide).
    assert np.linalg.norm(sim_log.hand_p[-1] - result.log.flange_p[-1]) < 1e-3
    if scenario == "push":
        pushed = np.count_nonzero(np.linalg.norm(sim_log.force, axis=1))
        assert abs(pushed - 1e3 * trial.pushes[0].duration_s) <= 2


class _Faulty:
    """The real controller, with one fault injected at tick `at`: a stall of the loop
    (`stall_s`, so libfranka's next period shows the missed deadlines) or a NaN command."""

    def __init__(self, inner, at, stall_s=0.0, nan=False):
        self._inner, self._at, self._stall_s, self._nan, self.ticks = inner, at, stall_s, nan, 0

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def tick(self, q, dq, out, period=None):
        self._inner.tick(q, dq, out, period)
        self.ticks += 1
        if self.ticks == self._at:
            if self._stall_s:
                import time

                time.sleep(self._stall_s)
            if self._nan:
                out[2] = np.nan


@needs_sim
@pytest.mark.parametrize("fault", ["missed-deadline", "nan-command"])
def test_a_fault_ends_in_a_stop_ramp_and_no_non_finite_command(learned, fault):
    from odemorph.franka import Controller
    from odemorph.franka.client import LoopSettings, run_motion
    from odemorph.franka.record import DEMO_START_Q
    from odemorph.franka.sim import SimProcess, SimSettings

    model, _ = learned
    inner = Controller(str(model), acceleration_fraction=0.5, jerk_fraction=0.5, max_linear_speed=0.25)
    faulty = _Faulty(inner, at=1500, stall_s=0.03 if fault == "missed-deadline" else 0.0, nan=fault == "nan-command")
    with SimProcess(SimSettings(initial_q=DEMO_START_Q, pace=MOTION_PACE)) as sim:
        result = run_motion(sim.hostname, faulty, LoopSettings(max_seconds=10.0))
        sim.stop()
    log = result.log
    expected = {"missed-deadline": "missed-deadline", "nan-command": "controller-error"}[fault]
    assert result.stop_reason.value == expected
    assert result.control_errors == []
    # Every command written was finite, and the motion ended at rest.
    assert np.isfinite(log.command).all()
    assert np.all(log.command[-1] == 0.0)
    # The stop was a ramp: the moving arm's command fell to zero over several ticks, each step
    # between consecutive commands (1 ms apart at the robot) within the limiter's bound.
    k = 1500 if fault == "nan-command" else 1501
    assert np.linalg.norm(log.command[k - 2]) > 0.01
    ramp = log.command[k - 2 :]
    assert len(ramp) > 5
    assert np.all(np.abs(np.diff(ramp, axis=0)) / 1e-3 <= 0.5 * kin.limits("fr3")["ddq_max"] * (1 + 1e-6))
