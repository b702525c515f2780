"""odemorph.demos: recorded files read as `odemorph train --demos` reads them, and a model fitted
on them in Python names its data as a CLI-trained one does and is scored by the CLI on them."""

import hashlib
import json
import math
import pathlib
import struct
import subprocess

import numpy as np
import pytest

import odemorph

GOAL = (3.0, -1.5)

# One quick training for both sides: the CLI flags and the same keys of `fit`.
CLI_QUICK = ["--attempts", "1", "--width", "16", "--layers", "2", "--steps", "4",
             "--points-per-demo", "10", "--trajectory-points", "5", "--eval-every", "10",
             "--threads", "1", "--seed", "1", "--iters", "20"]
PY_QUICK = dict(attempts=1, width=16, layers=2, steps=4, points_per_demo=10,
                trajectory_points_per_demo=5, eval_every=10, threads=1, seed=1, iterations=20,
                progress=False)


def min_jerk(s):
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def write_demos(folder: pathlib.Path, n=3, samples=60):
    """Three bowed minimum-jerk paths at 50 Hz into GOAL, as CSV `t,a,b` (task frame)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(n):
        start = (GOAL[0] + 0.8 + 0.3 * k, GOAL[1] - 0.5 + 0.4 * k)
        lines = ["t,a,b"]
        for j in range(samples):
            m = min_jerk(j / (samples - 1))
            bow = math.sin(math.pi * m) * 0.2
            a = GOAL[0] + (start[0] - GOAL[0]) * (1 - m) + bow
            b = GOAL[1] + (start[1] - GOAL[1]) * (1 - m)
            lines.append(f"{j * 0.02!r},{a!r},{b!r}")
        p = folder / f"demo{k}.csv"
        p.write_text("\n".join(lines) + "\n")
        paths.append(p)
    return paths


def sha256_rule(paths):
    """The record's checksum: each file as its byte length (u64 little-endian) then its bytes."""
    h = hashlib.sha256()
    for p in paths:
        data = pathlib.Path(p).read_bytes()
        h.update(struct.pack("<Q", len(data)))
        h.update(data)
    return h.hexdigest()


def test_load_reads_the_files_with_their_record(tmp_path):
    paths = write_demos(tmp_path / "demos")
    d = odemorph.demos.load(tmp_path / "demos")
    assert len(d) == 3 and d.dim == 2 and d.columns == ["a", "b"]
    assert d.files == [str(p) for p in paths]
    assert d.data == {
        "source": {"kind": "files", "names": [str(p) for p in paths]},
        "sha256": sha256_rule(paths),
        "dim": 2,
        "frame": {"kind": "task"},
    }
    assert d.frame == {"kind": "task"}
    n = d.normalization
    assert n["unit"] == "unit" and n["scale"] == d.scale > 0
    np.testing.assert_allclose(d.offset, GOAL, atol=1e-12)
    assert list(d.target) == [0.0, 0.0]
    for pos, vel, dt in zip(d.positions, d.velocities, d.dt):
        assert pos.shape[1] == 2 and pos.shape == vel.shape
        assert abs(dt - 0.02) < 1e-12
        # Normalised: the demonstrations end at the origin and lie in [-0.5, 0.5]^2.
        assert np.max(np.abs(pos[-1])) < 1e-12
        assert np.max(np.abs(pos)) <= 0.5 + 1e-12
        # Back in task units they are the file's samples (after the trimmed start).
    raw = np.loadtxt(paths[0], delimiter=",", skiprows=1)
    first = d.trimmed[0]
    np.testing.assert_allclose(d.positions[0] * d.scale + d.offset, raw[first:, 1:], atol=1e-12)
    # One path, a list of paths, and os.PathLike all read the same files.
    assert odemorph.demos.load([str(p) for p in paths]).data == d.data


def test_bad_files_raise_the_cli_error_naming_the_file_and_line(tmp_path):
    good = write_demos(tmp_path / "ok")
    bad = tmp_path / "nan.csv"
    bad.write_text("t,a,b\n0.0,1.0,2.0\n0.02,nan,2.0\n0.04,1.0,2.0\n")
    with pytest.raises(ValueError, match=r"nan\.csv, line 3: column 2 \(`a`\) is NaN"):
        odemorph.demos.load([good[0], bad])
    back = tmp_path / "time.csv"
    back.write_text("t,a,b\n0.0,1.0,2.0\n0.02,1.1,2.0\n0.02,1.2,2.0\n")
    with pytest.raises(ValueError, match=r"time\.csv, line 4: time"):
        odemorph.demos.load(back)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="holds no .csv or .npy file"):
        odemorph.demos.load(tmp_path / "empty")
    with pytest.raises(OSError, match="missing.csv"):
        odemorph.demos.load(tmp_path / "missing.csv")
    with pytest.raises(ValueError, match="unknown frame"):
        odemorph.demos.load(good, frame="polar")


def test_fit_refuses_data_that_are_not_its_arrays(tmp_path):
    d = odemorph.demos.load(write_demos(tmp_path / "demos"))
    moved = [p + 0.01 for p in d.positions]
    with pytest.raises(ValueError, match="data= names demonstrations other than the arrays"):
        odemorph.DiffeoDS.fit(moved, d.velocities, dt=d.dt, data=d, **PY_QUICK)


def test_a_python_fit_records_its_data_as_the_cli_and_the_cli_scores_it(cli, tmp_path):
    paths = write_demos(tmp_path / "demos")
    names = [str(p) for p in paths]
    d = odemorph.demos.load(names)
    model = odemorph.demos.fit(d, **PY_QUICK)
    py_file = tmp_path / "py_model.json"
    model.save(py_file)
    # The same files and settings trained by the CLI.
    out = tmp_path / "cli"
    subprocess.run([str(cli), "train", "--demos", *names, *CLI_QUICK, "--out", str(out)],
                   check=True, capture_output=True, text=True)
    py_json = json.loads(py_file.read_text())
    cli_json = json.loads((out / "model.json").read_text())
    assert py_json["data"] == cli_json["data"] == d.data
    assert py_json["normalization"] == cli_json["normalization"]
    assert py_json["target"] == cli_json["target"] == [0.0, 0.0]
    # Same data, settings and seed: the same trained model, number for number.
    assert py_json["network"] == cli_json["network"]
    # `eval --model` re-reads the recorded files and scores the Python model on them.
    scored = subprocess.run([str(cli), "eval", "--model", str(py_file), "--json"],
                            check=True, capture_output=True, text=True)
    metrics = json.loads(scored.stdout)
    assert metrics["training_data"] is True and metrics["dim"] == 2
    cli_metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["data"] == cli_metrics["data"]
    table = metrics["normalized"]["per_demo"]
    assert len(table) == 3
    for demo, dt, ref in zip(d.positions, d.dt, table):
        repro = model.rollout(demo[0], dt, len(demo) - 1)
        assert abs(odemorph.metrics.mse(demo, repro) - ref["mse"]) <= 1e-12 * max(1.0, ref["mse"])
        assert abs(odemorph.metrics.dtw(demo, repro) - ref["dtw"]) <= 1e-12 * max(1.0, ref["dtw"])
        assert abs(odemorph.metrics.endpoint_error(demo, repro) - ref["endpoint_error"]) <= 1e-12
    # A changed file: the CLI refuses to score the model on data it was not trained on.
    paths[1].write_text(paths[1].read_text().replace("0.02,", "0.020,", 1))
    refused = subprocess.run([str(cli), "eval", "--model", str(py_file), "--json"],
                             capture_output=True, text=True)
    assert refused.returncode != 0 and "demo1.csv" in refused.stderr + refused.stdout
