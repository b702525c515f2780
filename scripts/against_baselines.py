#!/usr/bin/env python3
"""A saved `lasa-bench` run of the ODE method at any seeds against SDS-EF (release) and the DMP.

    python3 scripts/against_baselines.py results/untuned --seeds 100,101

takes the run's directory and its seeds; the baselines are read from `results/sdsef-release`
and `results/compare3` (seed 0: the release trials, the deterministic DMP), from their
`trials/` or else their archives. For each protocol it prints, over the shapes where the run
has every seed, each metric's mean of the per-shape means over seeds against each baseline:
the ratio of the means, on how many shapes it is lower and the median ratio, then the ratio
per seed and the single seeds whose MSE exceeds 3 x SDS-EF's. `--per-shape` adds a row per
shape. Standard library only.
"""

import argparse
import statistics

from best_of import SHAPES, trial, versus

BASELINES = (("SDS-EF", "sdsef-release", "results/sdsef-release"), ("DMP", "dmp", "results/compare3"))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run")
    parser.add_argument("--seeds", required=True, help="S,S,... (the run's seeds)")
    parser.add_argument("--protocols", default="reproduction,generalisation")
    parser.add_argument("--shapes", default=",".join(SHAPES), help="A,B,... (default: all 30)")
    parser.add_argument("--per-shape", action="store_true")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    for protocol in args.protocols.split(","):
        rows = []
        for shape in args.shapes.split(","):
            ours = [trial(args.run, "ode", shape, s, protocol) for s in seeds]
            bases = [trial(d, m, shape, 0, protocol) for _, m, d in BASELINES]
            if None not in ours and None not in bases:
                rows.append((shape, ours, bases))
        if not rows:
            print(f"{protocol}: no shape has every seed and both baselines")
            continue
        print(f"{protocol}: {len(rows)} shapes, seeds {args.seeds}")
        for metric in ("mse", "sea"):
            ours = [statistics.mean(t[metric] for t in o) for _, o, _ in rows]
            for i, (label, *_) in enumerate(BASELINES):
                theirs = [b[i][metric] for *_, b in rows]
                print(f"  {metric} against {label}: {versus(ours, theirs)}")
            sdsef = sum(b[0][metric] for *_, b in rows)
            per_seed = [sum(o[k][metric] for _, o, _ in rows) / sdsef for k in range(len(seeds))]
            print(f"  {metric} / SDS-EF's per seed: " + ", ".join(f"{r:.3f}" for r in per_seed))
        over = [
            f"{shape} seed {s} ({t['mse'] / b[0]['mse']:.2f} x)"
            for shape, o, b in rows
            for s, t in zip(seeds, o)
            if t["mse"] > 3 * b[0]["mse"]
        ]
        print("  single seeds over 3 x SDS-EF's MSE: " + ("; ".join(over) or "none"))
        times = [t["fit_seconds"] for _, o, _ in rows for t in o]
        print(f"  fit time: {statistics.mean(times):.1f} ± {statistics.pstdev(times):.1f} s per job")
        if args.per_shape:
            print("  | shape | MSE | / SDS-EF | / DMP | SEA | / SDS-EF | / DMP |")
            print("  |---|---|---|---|---|---|---|")
            for shape, o, b in rows:
                cells = []
                for metric in ("mse", "sea"):
                    v = statistics.mean(t[metric] for t in o)
                    cells += [f"{v:.2e}", f"{v / b[0][metric]:.2f}", f"{v / b[1][metric]:.2f}"]
                print(f"  | {shape} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
