#!/usr/bin/env python3
"""How far the f32 batch of f (`DiffeoDS.velocity(x, precision="f32")`) is from f64 on trained
fields: for every model file given (or every `models/*.json` under a directory given), f on a
40 x 40 grid over [-1.1, 1.1]^2 in model coordinates in both precisions, and per model the
largest ||f32 - f64|| and its 99th percentile over the grid, both relative to the largest ||f||.

    python3 scripts/f32_batch_error.py runs/fields/0 runs/fields/1000003

(the directories of `lasa-bench --save-models`, as for `fields-grid`). Needs the `odemorph`
package (`pip install ./python`) and numpy.
"""

import pathlib
import sys

import numpy as np

import odemorph


def model_files(args):
    for a in map(pathlib.Path, args):
        yield from sorted(a.glob("models/*.json")) if a.is_dir() else [a]


def main():
    g = np.linspace(-1.1, 1.1, 40)
    xs = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    rows = []
    for path in model_files(sys.argv[1:]):
        model = odemorph.DiffeoDS.load(path)
        f64 = model.velocity(xs)
        f32 = model.velocity(xs, precision="f32")
        err = np.linalg.norm(f32 - f64, axis=1) / np.max(np.linalg.norm(f64, axis=1))
        rows.append((np.max(err), np.percentile(err, 99), path.name))
    if not rows:
        sys.exit("no model files given")
    rows.sort()
    for worst, p99, name in rows:
        print(f"{worst:9.2e} {p99:9.2e}  {name}")
    print(f"{len(rows)} models: largest error, median over the models {rows[len(rows) // 2][0]:.2e}, "
          f"worst {rows[-1][0]:.2e} ({rows[-1][2]}); 99th percentile at worst {max(r[1] for r in rows):.2e}")


if __name__ == "__main__":
    main()
