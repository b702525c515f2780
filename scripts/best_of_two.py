#!/usr/bin/env python3
"""The reproduction score of `--attempts 2 --select-by rollout-area`, from saved single runs.

In the reproduction protocol the training demonstrations are the scored ones, so the swept
area that selects between two attempts is the SEA that `lasa-bench` saves for each single run.
Attempt 0 of seed s is the single run from seed s and attempt 1 the single run from seed
s + 1000003, so the kept attempt's trial is the single trial with the smaller mean SEA (checked
bit for bit against the tool on Sshape seed 0: `results/dev/attempts-2-area`).

    python3 scripts/best_of_two.py results/path-1 results/path-1-seeds-b results/sdsef-release

prints, per shape, the SEA of one seed (mean over both directories' seeds), of the better of
two (mean over the pairs) and the baseline's, then the all-shape means against the baseline.
Standard library only.
"""

import json
import statistics
import sys
from pathlib import Path

STRIDE = 1_000_003
SHAPES = (
    "Angle BendedLine CShape GShape heee JShape Khamesh LShape NShape PShape RShape Saeghe "
    "Sharpc Sine Snake Spoon Sshape Trapezoid Worm WShape Zshape JShape_2 Leaf_1 Leaf_2 "
    "DoubleBendedLine Line Multi_Models_1 Multi_Models_2 Multi_Models_3 Multi_Models_4"
).split()
METRICS = ("mse", "sea", "dtw")


def trial(directory, method, shape, seed):
    """Mean over the scored demonstrations of each metric, or None when not saved."""
    path = Path(directory) / "trials" / f"reproduction-{method}-{shape}-seed{seed}.json"
    if not path.exists():
        return None
    per_demo = json.loads(path.read_text())["per_demo"]
    return {m: sum(d[m] for d in per_demo) / len(per_demo) for m in METRICS}


def mean(rows, metric):
    return sum(r[metric] for r in rows) / len(rows)


def main(first, second, baseline, seeds=3):
    table = []
    for shape in SHAPES:
        base = trial(baseline, "sdsef-release", shape, 0)
        a = [trial(first, "ode", shape, s) for s in range(seeds)]
        b = [trial(second, "ode", shape, s + STRIDE) for s in range(seeds)]
        if base is None or None in a or None in b:
            continue
        kept = [min(x, y, key=lambda t: t["sea"]) for x, y in zip(a, b)]
        table.append((shape, base, a + b, kept))
    print("| shape | SEA, one seed | SEA, better of two | SEA, baseline | MSE, better of two | MSE, baseline |")
    print("|---|---|---|---|---|---|")
    for shape, base, single, kept in table:
        print(
            f"| {shape} | {mean(single, 'sea'):.2e} | {mean(kept, 'sea'):.2e} | {base['sea']:.2e} "
            f"| {mean(kept, 'mse'):.2e} | {base['mse']:.2e} |"
        )
    n = len(table)
    for label, column in (("one seed", 2), ("better of two", 3)):
        for metric in METRICS:
            ours = [mean(row[column], metric) for row in table]
            theirs = [row[1][metric] for row in table]
            ratio = sum(ours) / sum(theirs)
            lower = sum(o < t for o, t in zip(ours, theirs))
            median = statistics.median(o / t for o, t in zip(ours, theirs))
            print(
                f"{label}, {metric}: {sum(ours) / n:.3e} against {sum(theirs) / n:.3e} "
                f"({ratio:.3f} x), lower on {lower}/{n}, median ratio {median:.2f}"
            )


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])
