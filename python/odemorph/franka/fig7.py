"""The paper's Fig. 7 on the simulator: 3 scenarios × N trials of a learned reach.

- `reproduce`: from the demonstration's start;
- `new-start`: from starts drawn uniformly in a box about the demonstration's start (position
  offsets in `NEW_START_BOX_M`, the start orientation kept);
- `push`: from the demonstration's start, with one force pulse on the hand of 10–30 N (random
  horizontal direction) for 0.2–0.5 s, starting at a random time in [0.3, 1.5] s of the motion.

Limits are checked as ratios to the FR3's limits (franky-sim itself enforces none of them),
three ways: `command_limit_ratios` from the joint velocities the loop wrote, one per 1 ms tick
(joint mode; the limiter's output); `received_limit_ratios` from the state stream's `dq_d` (the
command as the simulated robot applied it: a command that reaches it late is held one step and
the next one then jumps); `measured_limit_ratios` from the stream's `dq` (the simulated servo's
response). Accelerations and jerks are differences over the time stamps.
"""

from __future__ import annotations

import json
import pathlib
from dataclasses import dataclass

import numpy as np

from .. import panda
from .client import LoopSettings, run_motion
from .sim import Push, SimProcess, SimSettings

SCENARIOS = ("reproduce", "new-start", "push")
NEW_START_BOX_M = ((-0.08, 0.08), (-0.08, 0.08), (-0.06, 0.06))
PUSH_FORCE_N = (10.0, 30.0)
PUSH_DURATION_S = (0.2, 0.5)
PUSH_START_S = (0.3, 1.5)


@dataclass(frozen=True)
class Trial:
    """One trial's start and pushes."""

    scenario: str
    index: int
    start_q: tuple[float, ...]
    start_offset_m: tuple[float, float, float]
    pushes: tuple[Push, ...]


def plan_trials(start_q, trials: int, seed: int = 7) -> list[Trial]:
    """The trials of all three scenarios, drawn from one seeded generator."""
    rng = np.random.default_rng(seed)
    T0 = panda.fk(start_q, robot="fr3")[0]
    plans = []
    for scenario in SCENARIOS:
        for i in range(trials):
            offset = (0.0, 0.0, 0.0)
            q = tuple(start_q)
            pushes: tuple[Push, ...] = ()
            if scenario == "new-start":
                offset = tuple(float(rng.uniform(lo, hi)) for lo, hi in NEW_START_BOX_M)
                T = T0.copy()
                T[:3, 3] += offset
                q = tuple(float(v) for v in panda.ik(T, q0=start_q, robot="fr3"))
            elif scenario == "push":
                angle = rng.uniform(0, 2 * np.pi)
                magnitude = rng.uniform(*PUSH_FORCE_N)
                force = (magnitude * np.cos(angle), magnitude * np.sin(angle), 0.0)
                pushes = (
                    Push(
                        start_s=float(rng.uniform(*PUSH_START_S)),
                        duration_s=float(rng.uniform(*PUSH_DURATION_S)),
                        force_n=tuple(float(f) for f in force),
                    ),
                )
            plans.append(Trial(scenario, i, q, offset, pushes))
    return plans


def limit_ratios(t: np.ndarray, dq: np.ndarray, robot: str = "fr3") -> dict[str, float]:
    """Max |q̇|, |q̈|, |q⃛| over the joints and ticks, as ratios to the limits (q̈ and q⃛ by
    differences over the stream's own time stamps)."""
    lim = panda.limits(robot)
    if len(t) < 4:
        return {"velocity": float("nan"), "acceleration": float("nan"), "jerk": float("nan")}
    h = np.diff(t)[:, None]
    h[h <= 0] = 1e-3
    ddq = np.diff(dq, axis=0) / h
    dddq = np.diff(ddq, axis=0) / h[1:]
    return {
        "velocity": float(np.max(np.abs(dq) / lim["dq_max"])),
        "acceleration": float(np.max(np.abs(ddq) / lim["ddq_max"])),
        "jerk": float(np.max(np.abs(dddq) / lim["dddq_max"])),
    }


def position_margin(q: np.ndarray, robot: str = "fr3") -> float:
    """The smallest distance (rad) of any joint to its position limits over the motion."""
    lim = panda.limits(robot)
    return float(np.min(np.minimum(q - lim["q_min"], lim["q_max"] - q)))


def run_trial(
    trial: Trial,
    make_controller,
    settings: LoopSettings,
    render_path: str | None = None,
    pace: float = 1.0,
) -> tuple[dict, object, object]:
    """Runs one trial in a fresh simulator; returns its summary entry, the stream log and the
    simulator's log. With `render_path`, the simulator writes a frame of the final state."""
    sim_settings = SimSettings(
        initial_q=trial.start_q, pushes=trial.pushes, render_path=render_path, pace=pace
    )
    with SimProcess(sim_settings) as sim:
        controller = make_controller()
        result = run_motion(sim.hostname, controller, settings)
        sim_log = sim.stop()
    log = result.log
    entry = {
        "scenario": trial.scenario,
        "trial": trial.index,
        "start_q": list(trial.start_q),
        "start_offset_m": list(trial.start_offset_m),
        "pushes": [p.__dict__ for p in trial.pushes],
        "final_error_m": result.final_position_error_m,
        "final_orientation_error_rad": result.final_orientation_error_rad,
        "converged": result.converged,
        "stop_reason": result.stop_reason.value,
        "control_errors": len(result.control_errors),
        "control_error_messages": result.control_errors,
        "controller_errors": result.controller_errors,
        "missed_deadlines": result.missed_deadlines,
        "duration_s": float(log.t[-1]) if len(log.t) else 0.0,
        "ticks": result.ticks,
        # Consecutive commands are 1 ms apart at the robot, whatever the client's period.
        "command_limit_ratios": limit_ratios(np.arange(len(log.t)) * 1e-3, log.command)
        if log.command.shape[1] == 7
        else None,
        "received_limit_ratios": limit_ratios(log.t, log.dq_d),
        "measured_limit_ratios": limit_ratios(log.t, log.dq),
        "position_margin_rad": position_margin(log.q),
        **tracking(log),
        "frame": pathlib.Path(render_path).name if render_path and not sim_log.render_error else None,
        "render_error": sim_log.render_error,
        "max_speed_m_s": float(
            np.max(np.linalg.norm(np.diff(log.flange_p, axis=0), axis=1) / 1e-3)
        )
        if len(log.t) > 1
        else 0.0,
    }
    return entry, result, sim_log


def tracking(log) -> dict[str, float]:
    """How the simulated arm followed the commands, from the state stream.

    - `applied_command_fraction` (joint mode): the share of ticks whose command the robot
      applied on the next tick (`dq_d` equal to the command, to float32 rounding); the rest
      arrived late and the previous command was held one more step;
    - `joint_tracking_rms_rad_s`: RMS of ‖q̇ − q̇_cmd‖ (the command of the tick before);
    - `flange_velocity_tracking_rms_m_s`: RMS of ‖ṗ − v_cmd‖, ṗ from the flange positions
      differenced over 10 ms, v_cmd the commanded flange velocity (J q̇_cmd in joint mode).
    """
    out: dict[str, float] = {}
    if len(log.t) < 30:
        return out
    if log.command.shape[1] == 7:
        applied = np.all(np.abs(log.dq_d[1:] - log.command[:-1]) <= 1e-6 * (1 + np.abs(log.command[:-1])), axis=1)
        out["applied_command_fraction"] = float(np.mean(applied))
        out["joint_tracking_rms_rad_s"] = float(np.sqrt(np.mean(np.sum((log.dq[1:] - log.command[:-1]) ** 2, axis=1))))
    k = 10
    v = (log.flange_p[k:] - log.flange_p[:-k]) / np.maximum(log.t[k:] - log.t[:-k], 1e-6)[:, None]
    v_cmd = 0.5 * (log.twist[k - 1 : -1, :3] + log.twist[: -k, :3])
    out["flange_velocity_tracking_rms_m_s"] = float(np.sqrt(np.mean(np.sum((v - v_cmd) ** 2, axis=1))))
    return out


def latency_stats(ns: np.ndarray) -> dict[str, float]:
    us = ns / 1e3
    return {
        "p50": float(np.percentile(us, 50)),
        "p99": float(np.percentile(us, 99)),
        "p99.9": float(np.percentile(us, 99.9)),
        "max": float(np.max(us)),
        "samples": int(len(us)),
    }


def plot(out: pathlib.Path, entries, results, demo_p: np.ndarray | None = None) -> list[str]:
    """Flange paths in three projections (pushes marked; the demonstration dashed) and speed
    over time, per scenario."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    projections = ((0, 1, "x", "y"), (0, 2, "x", "z"), (1, 2, "y", "z"))
    fig, axes = plt.subplots(len(SCENARIOS), 3, figsize=(13, 4 * len(SCENARIOS)))
    for row, scenario in enumerate(SCENARIOS):
        for e, r in zip(entries, results):
            if e["scenario"] != scenario:
                continue
            p = r.log.flange_p
            for col, (a, b, na, nb) in enumerate(projections):
                ax = axes[row, col]
                ax.plot(p[:, a], p[:, b], lw=0.8)
                ax.plot(p[0, a], p[0, b], "k.", ms=4)
                for push in e["pushes"]:
                    on = (r.log.t >= push["start_s"]) & (r.log.t < push["start_s"] + push["duration_s"])
                    ax.plot(p[on, a], p[on, b], "r", lw=2.5)
                ax.set_xlabel(na + " (m)")
                ax.set_ylabel(nb + " (m)")
                ax.set_aspect("equal", adjustable="datalim")
        target = results[0].log.flange_p[-1]
        for col, (a, b, _, _) in enumerate(projections):
            if demo_p is not None:
                axes[row, col].plot(demo_p[:, a], demo_p[:, b], "k--", lw=1)
            axes[row, col].plot(target[a], target[b], "g*", ms=10)
        axes[row, 0].set_title(scenario + " (red: push)")
    fig.tight_layout()
    path = out / "paths.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    files.append(path.name)

    fig, axes = plt.subplots(1, len(SCENARIOS), figsize=(15, 3.5), sharey=True)
    for col, scenario in enumerate(SCENARIOS):
        ax = axes[col]
        for e, r in zip(entries, results):
            if e["scenario"] != scenario:
                continue
            v = np.linalg.norm(np.diff(r.log.flange_p, axis=0), axis=1) / np.maximum(np.diff(r.log.t), 1e-6)
            ax.plot(r.log.t[1:], v, lw=0.8)
            for push in e["pushes"]:
                ax.axvspan(push["start_s"], push["start_s"] + push["duration_s"], color="r", alpha=0.15)
        ax.set_title(scenario)
        ax.set_xlabel("t (s)")
    axes[0].set_ylabel("flange speed (m/s)")
    fig.tight_layout()
    path = out / "speed.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    files.append(path.name)
    return files


def run_fig7(
    out: pathlib.Path,
    make_controller,
    start_q,
    trials: int = 10,
    seed: int = 7,
    settings: LoopSettings = LoopSettings(),
    progress=print,
    controller_settings: dict | None = None,
    demo_p: np.ndarray | None = None,
    pace: float = 1.0,
) -> dict:
    """Runs every trial, writes `out/summary.json` and the plots, and returns the summary."""
    out.mkdir(parents=True, exist_ok=True)
    entries, results, latencies = [], [], []
    for trial in plan_trials(start_q, trials, seed):
        # One rendered frame (the final state) per scenario, from its first trial.
        render = str(out / ("frame-%s.png" % trial.scenario)) if trial.index == 0 else None
        entry, result, _ = run_trial(trial, make_controller, settings, render, pace)
        entries.append(entry)
        results.append(result)
        latencies.append(result.tick_latency_ns)
        progress(
            "%-9s %2d: final error %.2f mm, %s, %d control errors, %.1f s"
            % (trial.scenario, trial.index, 1e3 * entry["final_error_m"], entry["stop_reason"],
               entry["control_errors"], entry["duration_s"])
        )
    errors = np.array([e["final_error_m"] for e in entries])
    summary = {
        "trials": entries,
        "tick_latency_us": latency_stats(np.concatenate(latencies)),
        "within_5mm": int(np.sum(errors <= 5e-3)),
        "within_1mm": int(np.sum(errors <= 1e-3)),
        "total": len(entries),
        "max_final_error_m": float(np.max(errors)),
        "control_errors": int(sum(e["control_errors"] for e in entries)),
        **{
            "max_" + which: {
                k: float(max(e[which][k] for e in entries)) for k in ("velocity", "acceleration", "jerk")
            }
            for which in ("command_limit_ratios", "received_limit_ratios", "measured_limit_ratios")
            if all(e[which] is not None for e in entries)
        },
        "min_position_margin_rad": float(min(e["position_margin_rad"] for e in entries)),
        "tracking": {
            key: {"mean": float(np.mean([e[key] for e in entries])), "max": float(np.max([e[key] for e in entries]))}
            for key in ("applied_command_fraction", "joint_tracking_rms_rad_s", "flange_velocity_tracking_rms_m_s")
            if all(key in e for e in entries)
        },
        "settings": {
            "seed": seed,
            "new_start_box_m": NEW_START_BOX_M,
            "push_force_n": PUSH_FORCE_N,
            "push_duration_s": PUSH_DURATION_S,
            "push_start_s": PUSH_START_S,
            "loop": settings.__dict__,
            "sim_pace": pace,
            "controller": controller_settings,
        },
    }
    try:
        summary["plots"] = plot(out, entries, results, demo_p)
        summary["frames"] = [e["frame"] for e in entries if e["frame"]]
    except ImportError as e:
        summary["plots"] = "not drawn: %s" % e
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary
