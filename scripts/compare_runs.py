#!/usr/bin/env python3
"""Two saved `lasa-bench` runs of the ODE method, shape by shape, against a baseline.

    python3 scripts/compare_runs.py generalisation results/best-of-3 results/path-1 \
        results/sdsef-release

takes the protocol, the run to report, the run to compare it with (the same seeds) and the
baseline's directory (`sdsef-release`, seed 0). Only shapes where both runs have every seed
count. It prints, for MSE and SEA, the mean over those shapes of each shape's mean over
seeds, each run's ratio to the baseline and on how many shapes it is lower, the change
from the second run to the first, and the largest single-seed MSE ratio to the baseline.
Standard library only.
"""

import sys

from best_of import SEEDS, SHAPES, trial


def main(protocol, first, second, baseline):
    rows = []
    for shape in SHAPES:
        a = [trial(first, "ode", shape, s, protocol) for s in range(SEEDS)]
        b = [trial(second, "ode", shape, s, protocol) for s in range(SEEDS)]
        base = trial(baseline, "sdsef-release", shape, 0, protocol)
        if None in a or None in b or base is None:
            continue
        rows.append((shape, a, b, base))
    n = len(rows)
    if n == 0:
        sys.exit("no shape has every trial in both runs")
    print(f"{protocol}: {n} shapes with all {SEEDS} seeds in both runs")
    for metric in ("mse", "sea"):
        ours = [sum(t[metric] for t in a) / SEEDS for _, a, _, _ in rows]
        other = [sum(t[metric] for t in b) / SEEDS for _, _, b, _ in rows]
        theirs = [base[metric] for *_, base in rows]
        for label, values in ((first, ours), (second, other)):
            lower = sum(v < t for v, t in zip(values, theirs))
            print(
                f"  {metric} {label}: {sum(values) / n:.3e} "
                f"({sum(values) / sum(theirs):.3f} x baseline, lower on {lower}/{n})"
            )
        print(f"  {metric} change {second} -> {first}: {sum(ours) / sum(other) - 1:+.1%}")
    worst = max(
        (t["mse"] / base["mse"], shape, s) for shape, a, _, base in rows for s, t in enumerate(a)
    )
    print(f"  worst single-seed mse ratio of {first}: {worst[0]:.2f} ({worst[1]}, seed {worst[2]})")
    times = [t["fit_seconds"] for _, a, _, _ in rows for t in a]
    print(f"  fit time of {first}: {sum(times) / len(times):.0f} s per job (mean)")


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    main(*sys.argv[1:])
