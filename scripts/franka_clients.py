#!/usr/bin/env python3
"""Which libfranka client drives the learned motion better on franky-sim: the 1 kHz
pylibfranka loop of `odemorph.franka`, or franky-control's Cartesian velocity motions re-sent
(asynchronously) as the DS moves. Both run the same controller in Cartesian mode (the flange
twist; libfranka's EE set to the flange) from the same start, on a simulator in a child
process. Prints one JSON line per client: the DS update rate reached (controller calls per
simulated second), the flange-velocity tracking RMS ‖ṗ − v_cmd‖ (ṗ from the simulator's own
joint angles, 10 ms differences; v_cmd the latest update), the final error and the duration.

    python scripts/franka_clients.py MODEL.json DEMO.csv pylibfranka|franky

(one client per process: franky and pylibfranka cannot be imported into one).
"""

import json
import sys
import time

import numpy as np

from odemorph import panda
from odemorph.franka import Controller
from odemorph.franka.__main__ import _start_q_from_demo
from odemorph.franka.client import LoopSettings, flange_ee, run_motion
from odemorph.franka.sim import SimProcess, SimSettings


def controller(model):
    return Controller(model, mode="cartesian", max_linear_speed=0.25,
                      acceleration_fraction=0.5, jerk_fraction=0.5)


def run_franky(host, c, max_seconds=20.0):
    import franky

    robot = franky.Robot(host, realtime_config=franky.RealtimeConfig.Ignore)
    robot.set_ee(flange_ee(robot.state.F_T_NE.matrix.flatten(order="F")))
    out = np.zeros(6)
    updates, t_cmd, v_cmd = 0, [], []
    t0 = last = None
    settled = 0
    while True:
        st = robot.state
        ts = st.time.to_sec()
        if last is not None and ts == last:
            continue  # no new state yet
        q, dq = np.asarray(st.q), np.asarray(st.dq)
        c.tick(q, dq if t0 is None else None, out, None if last is None else ts - last)
        if t0 is None:
            t0 = ts
        last = ts
        robot.move(franky.CartesianVelocityMotion(franky.Twist(out[:3], out[3:]), duration=franky.Duration(100)),
                   asynchronous=True)
        updates += 1
        t_cmd.append(ts - t0)
        v_cmd.append(out[:3].copy())
        settled = settled + 1 if c.position_error < 5e-4 and c.orientation_error < 0.01 else 0
        if settled >= 200 or ts - t0 > max_seconds:
            break
    robot.move(franky.CartesianVelocityStopMotion())
    return updates, ts - t0, np.array(t_cmd), np.array(v_cmd)


def main():
    model, demo, client = sys.argv[1:4]
    start = _start_q_from_demo(demo)
    c = controller(model)
    with SimProcess(SimSettings(initial_q=start)) as sim:
        wall = time.perf_counter()
        if client == "franky":
            updates, duration, t_cmd, v_cmd = run_franky(sim.hostname, c)
        else:
            r = run_motion(sim.hostname, c, LoopSettings())
            updates, duration = r.ticks, float(r.log.t[-1])
            t_cmd, v_cmd = r.log.t, r.log.twist[:, :3]
        wall = time.perf_counter() - wall
        log = sim.stop()
    s = log.motion_start_step or 0
    q = log.q[s:]
    t = log.t[s:] - log.t[s]
    p = np.array([panda.fk(qi, robot="fr3")[0][:3, 3] for qi in q])
    k = 10
    v = (p[k:] - p[:-k]) / (t[k:] - t[:-k])[:, None]
    tm = 0.5 * (t[k:] + t[:-k])
    idx = np.clip(np.searchsorted(t_cmd, tm) - 1, 0, len(t_cmd) - 1)
    e = np.linalg.norm(v - v_cmd[idx], axis=1)
    final = float(np.linalg.norm(p[-1] - c.target_position))
    print(json.dumps({
        "client": client, "ds_updates_per_s": updates / duration, "updates": updates,
        "duration_s": duration, "wall_s": wall,
        "tracking_rms_m_s": float(np.sqrt(np.mean(e ** 2))), "tracking_max_m_s": float(e.max()),
        "final_error_m": final,
    }))


if __name__ == "__main__":
    main()
