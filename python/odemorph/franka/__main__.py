"""`python -m odemorph.franka run|record|fig7`: see `--help` of each."""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np

from . import Controller
from .client import LoopSettings, StopReason


def _controller_factory(args):
    """A function making a fresh controller from the arguments (one per motion)."""

    def make():
        return Controller(
            str(args.model),
            robot=args.robot,
            mode=args.mode,
            max_linear_speed=args.max_speed,
            max_angular_speed=args.max_angular_speed,
            acceleration_fraction=args.acceleration_fraction,
            jerk_fraction=args.jerk_fraction,
        )

    make()  # refuse a wrong model before anything moves
    return make


def _loop_settings(args) -> LoopSettings:
    return LoopSettings(max_seconds=args.max_seconds, realtime=getattr(args, "realtime", False))


def _add_control_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sim-pace", type=float, default=1.0,
                   help="with --sim: wall-clock ms per simulated ms (1: real time)")
    p.add_argument("--robot", choices=("fr3", "panda"), default="fr3",
                   help="the arm's kinematics and limits (franky-sim is an FR3)")
    p.add_argument("--mode", choices=("joint", "cartesian"), default="joint",
                   help="joint: joint velocities from the velocity IK and the joint limiter (default); "
                        "cartesian: the flange twist through the Cartesian limiter")
    p.add_argument("--max-speed", type=float, default=0.25, help="flange speed clip (m/s)")
    p.add_argument("--max-angular-speed", type=float, default=1.0, help="angular speed clip (rad/s)")
    p.add_argument("--max-seconds", type=float, default=20.0, help="stop after this long")
    p.add_argument("--acceleration-fraction", type=float, default=0.5,
                   help="share of the joint (or Cartesian) acceleration limits the limiter allows")
    p.add_argument("--jerk-fraction", type=float, default=0.5,
                   help="share of the jerk limits the limiter allows")


def _start_q_from_demo(csv: pathlib.Path):
    """Joint angles at the demonstration's first pose (IK seeded at the recorder's start)."""
    from .. import panda
    from .record import DEMO_START_Q

    row = np.loadtxt(csv, delimiter=",", skiprows=1, max_rows=1)
    p, (w, x, y, z) = row[1:4], row[4:8]
    R = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return tuple(float(v) for v in panda.ik(T, q0=DEMO_START_Q, robot="fr3"))


def cmd_run(args) -> int:
    from .client import dry_run, run_motion
    from .sim import SimProcess, SimSettings
    from .record import DEMO_START_Q

    make = _controller_factory(args)
    sim = None
    host = args.host
    if args.sim:
        start = tuple(args.start_q) if args.start_q else DEMO_START_Q
        sim = SimProcess(SimSettings(initial_q=start, pace=args.sim_pace))
        host = sim.hostname
    if host is None:
        print("error: give --host HOST (the arm's address) or --sim", file=sys.stderr)
        return 2
    try:
        if args.dry_run:
            for k, c in enumerate(dry_run(host, make(), ticks=args.dry_run_ticks)):
                print("tick %3d: %s" % (k, " ".join("%+.6f" % v for v in c)))
            return 0
        r = run_motion(host, make(), _loop_settings(args), robot_model=args.robot)
    finally:
        if sim is not None:
            sim.stop()
    print(json.dumps({
        "stop_reason": r.stop_reason.value,
        "converged": r.converged,
        "final_error_m": r.final_position_error_m,
        "final_orientation_error_rad": r.final_orientation_error_rad,
        "control_errors": r.control_errors,
        "controller_errors": r.controller_errors,
        "missed_deadlines": r.missed_deadlines,
        "ticks": r.ticks,
    }, indent=1))
    return 0 if r.stop_reason is StopReason.CONVERGED else 1


def cmd_record(args) -> int:
    from .record import (ScriptedMotion, downsample, flange_poses, record_guided, record_scripted,
                         write_pose_csv)
    from .sim import SimProcess, SimSettings

    motion = ScriptedMotion()
    if args.sim:
        with SimProcess(SimSettings(initial_q=motion.start_q)) as sim:
            t, q = record_scripted(sim.hostname, motion)
    elif args.host:
        print("recording %.1f s: guide the arm now (Franka's guiding mode)" % args.seconds)
        t, q = record_guided(args.host, args.seconds)
    else:
        print("error: give --sim (a scripted motion on the simulator) or --host HOST", file=sys.stderr)
        return 2
    t, q = downsample(t, q, args.every)
    write_pose_csv(args.out, t, flange_poses(q))
    print("wrote %s: %d poses over %.2f s (every %d-th state of the 1 kHz stream)"
          % (args.out, len(t), t[-1], args.every))
    return 0


def _odemorph_cli() -> str:
    found = os.environ.get("ODEMORPH_BIN") or shutil.which("odemorph")
    if not found:
        raise SystemExit("error: the odemorph CLI was not found; set ODEMORPH_BIN or put it on PATH")
    return found


def cmd_fig7(args) -> int:
    from .fig7 import run_fig7

    if not args.sim or args.robot != "fr3":
        print("error: fig7 runs on the simulator (--sim, an FR3): it pushes the arm", file=sys.stderr)
        return 2
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    demo = pathlib.Path(args.demo) if args.demo else out / "demo.csv"
    if not args.demo:
        rec = argparse.Namespace(sim=True, host=None, seconds=0.0, out=demo, every=10)
        cmd_record(rec)
    if args.model is None:
        args.model = out / "model" / "model.json"
        cmd = [_odemorph_cli(), "train", "--demos", str(demo), "--out", str(out / "model")]
        print("+", " ".join(cmd))
        subprocess.run(cmd, check=True)
    make = _controller_factory(args)
    start_q = _start_q_from_demo(demo)
    s = run_fig7(out, make, start_q, trials=args.trials, seed=args.seed, settings=_loop_settings(args),
                 pace=args.sim_pace,
                 controller_settings={k: getattr(args, k) for k in (
                     "mode", "max_speed", "max_angular_speed", "acceleration_fraction", "jerk_fraction")}
                 | {"model": str(args.model), "demo": str(demo)},
                 demo_p=np.loadtxt(demo, delimiter=",", skiprows=1)[:, 1:4])
    print(json.dumps({k: v for k, v in s.items() if k != "trials"}, indent=1))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m odemorph.franka", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("run", help="run a learned motion on the arm (or the simulator)")
    p.add_argument("--host", help="the arm's FCI address (a real arm), e.g. 172.16.0.2")
    p.add_argument("--model", type=pathlib.Path, required=True, help="model.json (cartesian or pose)")
    p.add_argument("--sim", action="store_true", help="start franky-sim and run on it")
    p.add_argument("--start-q", type=float, nargs=7, help="the simulated arm's initial joint angles")
    p.add_argument("--dry-run", action="store_true", help="print the first commands; do not move")
    p.add_argument("--dry-run-ticks", type=int, default=10)
    p.add_argument("--realtime", action="store_true", help="require a realtime kernel (real arm)")
    _add_control_args(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("record", help="record a demonstration from the state stream")
    p.add_argument("--sim", action="store_true", help="the simulator follows a scripted motion")
    p.add_argument("--host", help="a real arm's FCI address: record while a person guides it")
    p.add_argument("--seconds", type=float, default=10.0, help="with --host: how long to record")
    p.add_argument("--out", type=pathlib.Path, required=True, help="pose CSV t,x,y,z,qw,qx,qy,qz")
    p.add_argument("--every", type=int, default=10, help="keep every n-th 1 kHz state (10: 100 Hz)")
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("fig7", help="the paper's Fig. 7 on the simulator")
    p.add_argument("--sim", action="store_true", help="required: the experiment runs on franky-sim")
    p.add_argument("--trials", type=int, default=10, help="trials per scenario")
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument("--model", type=pathlib.Path, help="default: record a demo and train one into OUT")
    p.add_argument("--demo", type=pathlib.Path, help="the demonstration CSV the model was trained on")
    p.add_argument("--seed", type=int, default=7)
    _add_control_args(p)
    p.set_defaults(func=cmd_fig7)

    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:
        print("error: %s" % e, file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
