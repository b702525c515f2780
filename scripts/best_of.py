#!/usr/bin/env python3
"""The reproduction score of `--attempts N --select-by rollout-area`, from saved single runs.

In the reproduction protocol the training demonstrations are the scored ones, so the swept
area that selects between attempts is the SEA that `lasa-bench` saves for each single run.
Attempt i of seed s is the single run from seed s + i * 1000003, so the kept attempt's trial
is the single trial with the smallest mean SEA (checked bit for bit against the tool on
Sshape seed 0 with two attempts: `results/dev/attempts-2-area`, in git at 45285cd).

    python3 scripts/best_of.py results/sdsef-release results/reproduction/attempt-1 \
        results/reproduction/attempt-2

takes the baseline's directory, then one directory per attempt: directory i holds the single
runs from seeds s + i * 1000003, s = 0, 1, 2. It prints, per shape, the SEA and MSE of the best
of all N, then for k = 1 … N the all-shape means of the best of the first k directories against
the baseline (k = 1: every single run of every directory, one seed at a time). `--shapes
A,B,...` restricts both to a subset (the development shapes, say). Standard library only.
"""

import argparse
import functools
import json
import statistics
import sys
import tarfile
from pathlib import Path

STRIDE = 1_000_003
SEEDS = 3
SHAPES = (
    "Angle BendedLine CShape GShape heee JShape Khamesh LShape NShape PShape RShape Saeghe "
    "Sharpc Sine Snake Spoon Sshape Trapezoid Worm WShape Zshape JShape_2 Leaf_1 Leaf_2 "
    "DoubleBendedLine Line Multi_Models_1 Multi_Models_2 Multi_Models_3 Multi_Models_4"
).split()
METRICS = ("mse", "sea", "dtw")


@functools.cache
def archived(archive):
    """The JSON files in the archive `archive` by member path (empty when there is none)."""
    if not archive.exists():
        return {}
    with tarfile.open(archive, "r:xz") as tar:
        return {
            m.name: tar.extractfile(m).read()
            for m in tar.getmembers()
            if m.isfile() and m.name.endswith(".json")
        }


def trial(directory, method, shape, seed, protocol="reproduction"):
    """Mean over the scored demonstrations of each metric and the fit time, or None when not
    saved. Read from `directory/trials/`, or else from the archive `trials.tar.xz` of the
    directory or of its parent (a multi-run directory's archive holds `RUN/trials/`)."""
    directory = Path(directory).resolve()
    name = f"{protocol}-{method}-{shape}-seed{seed}.json"
    path = directory / "trials" / name
    if path.exists():
        saved = json.loads(path.read_text())
    else:
        places = [(directory, f"trials/{name}"), (directory.parent, f"{directory.name}/trials/{name}")]
        found = next((a[m] for d, m in places if m in (a := archived(d / "trials.tar.xz"))), None)
        if found is None:
            return None
        saved = json.loads(found)
    per_demo = saved["per_demo"]
    row = {m: sum(d[m] for d in per_demo) / len(per_demo) for m in METRICS}
    row["fit_seconds"] = saved.get("fit_seconds", 0.0)
    return row


def mean(rows, metric):
    return sum(r[metric] for r in rows) / len(rows)


def versus(ours, theirs):
    """Per-shape values against the baseline's: the means, the ratio of the means, on how many
    shapes ours is lower, and the median of the per-shape ratios."""
    n = len(ours)
    lower = sum(o < t for o, t in zip(ours, theirs))
    median = statistics.median(o / t for o, t in zip(ours, theirs))
    return (
        f"{sum(ours) / n:.3e} against {sum(theirs) / n:.3e} ({sum(ours) / sum(theirs):.3f} x), "
        f"lower on {lower}/{n}, median ratio {median:.2f}"
    )


def load(baseline, attempt_dirs, shapes):
    """Per shape: the baseline's trial and runs[i][s], the single run of attempt i, seed s."""
    table = []
    for shape in shapes:
        base = trial(baseline, "sdsef-release", shape, 0)
        runs = [
            [trial(d, "ode", shape, s + i * STRIDE) for s in range(SEEDS)]
            for i, d in enumerate(attempt_dirs)
        ]
        if base is None or any(None in r for r in runs):
            print(f"{shape}: not every trial is saved; left out", file=sys.stderr)
            continue
        table.append((shape, base, runs))
    return table


def kept(runs, k):
    """Per seed, the run that the tool keeps among the first k attempts (smallest SEA)."""
    return [min((runs[i][s] for i in range(k)), key=lambda t: t["sea"]) for s in range(SEEDS)]


def summary(table, k):
    """The all-shape means of the best of k against the baseline (k = 1: every single run)."""
    def chosen(runs):
        return [r for rr in runs for r in rr] if k == 1 else kept(runs, k)

    lines = []
    for metric in METRICS:
        ours = [mean(chosen(runs), metric) for _, _, runs in table]
        theirs = [base[metric] for _, base, _ in table]
        lines.append(f"{metric}: {versus(ours, theirs)}")
    if k > 1:
        # Every combination of seeds is a separate realisation: ratio per seed index.
        per_seed = []
        for s in range(SEEDS):
            ours = sum(kept(runs, k)[s]["sea"] for _, _, runs in table)
            per_seed.append(ours / sum(base["sea"] for _, base, _ in table))
        lines.append("sea ratio per seed: " + ", ".join(f"{r:.3f}" for r in per_seed))
        worst = max(
            (r["mse"] / base["mse"], shape, s)
            for shape, base, runs in table
            for s, r in enumerate(kept(runs, k))
        )
        lines.append(f"worst single mse ratio: {worst[0]:.2f} ({worst[1]}, seed {worst[2]})")
        times = [sum(runs[i][s]["fit_seconds"] for i in range(k)) for _, _, runs in table
                 for s in range(SEEDS)]
        lines.append(
            f"fit time, sum of the {k} runs: {statistics.mean(times):.0f} "
            f"± {statistics.pstdev(times):.0f} s"
        )
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("baseline")
    parser.add_argument("attempt_dirs", nargs="+", help="one directory per attempt, in order")
    parser.add_argument("--shapes", default=",".join(SHAPES), help="A,B,... (default: all 30)")
    args = parser.parse_args()
    baseline, attempt_dirs = args.baseline, args.attempt_dirs
    table = load(baseline, attempt_dirs, args.shapes.split(","))
    if not table:
        sys.exit("no shape has every trial saved")
    n = len(attempt_dirs)
    print(f"| shape | SEA, best of {n} | SEA, baseline | MSE, best of {n} | MSE, baseline |")
    print("|---|---|---|---|---|")
    for shape, base, runs in table:
        best = kept(runs, n)
        print(
            f"| {shape} | {mean(best, 'sea'):.2e} | {base['sea']:.2e} "
            f"| {mean(best, 'mse'):.2e} | {base['mse']:.2e} |"
        )
    for k in range(1, n + 1):
        label = "one seed" if k == 1 else f"best of {k}"
        print(f"\n{label} ({len(table)} shapes):")
        for line in summary(table, k):
            print("  " + line)


if __name__ == "__main__":
    main()
