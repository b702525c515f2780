"""`python -m odemorph.bench` on a local Ray cluster against `odemorph lasa-bench`.

A sweep's files are lasa-bench's, bit for bit (every figure but the wall-clock times); a worker
killed in the middle of a job is retried and the tables do not change; a job that fails for a
real reason is reported and the others finish; `--resume` and `--report-only` work on the
result. Skipped without Ray, except under `ODEMORPH_REQUIRE_RAY=1` (CI), where they fail.
"""

import csv
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest

try:
    import ray
except ImportError as e:  # pragma: no cover - depends on the environment
    if os.environ.get("ODEMORPH_REQUIRE_RAY") == "1":
        raise ImportError(f"ODEMORPH_REQUIRE_RAY=1 but Ray is missing: {e}")
    pytest.skip(f"Ray is not installed: {e}", allow_module_level=True)

from odemorph import bench



def tiny(iters=20):
    """A short ODE training: the sweep's wiring is under test, not the fit."""
    return ["--iters", str(iters), "--width", "16", "--layers", "1", "--attempts", "1",
            "--threads", "1"]


@pytest.fixture(scope="module")
def cluster():
    """A local Ray cluster of two CPUs; its address for drivers in other processes."""
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


def lasa_bench(cli, args, out):
    done = subprocess.run([str(cli), "lasa-bench", *args, "--out", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def without_times(value):
    """A trial's JSON without its wall-clock fields (`fit_seconds`)."""
    if isinstance(value, dict):
        return {k: without_times(v) for k, v in value.items() if k != "fit_seconds"}
    if isinstance(value, list):
        return [without_times(v) for v in value]
    return value


def per_demo_rows(out):
    with open(out / "per_demo.csv", newline="") as f:
        return [{k: v for k, v in row.items() if k != "fit_seconds"} for row in csv.DictReader(f)]


def assert_same_results(expected, got):
    """The trials, rollouts, settings and per-demonstration table of two sweep directories."""
    names = sorted(p.name for p in (expected / "trials").iterdir())
    assert sorted(p.name for p in (got / "trials").iterdir()) == names
    for name in names:
        a = json.loads((expected / "trials" / name).read_text())
        b = json.loads((got / "trials" / name).read_text())
        assert without_times(a) == without_times(b), name
    rollouts = sorted(p.relative_to(expected) for p in (expected / "rollouts").rglob("*.csv"))
    assert sorted(p.relative_to(got) for p in (got / "rollouts").rglob("*.csv")) == rollouts
    for path in rollouts:
        assert (expected / path).read_bytes() == (got / path).read_bytes(), path
    assert (expected / "config.toml").read_bytes() == (got / "config.toml").read_bytes()
    assert per_demo_rows(expected) == per_demo_rows(got)


def test_a_sweep_on_ray_writes_what_lasa_bench_writes(cli, cluster, tmp_path):
    args = ["--shapes", "Angle,Sshape", "--methods", "ode,dmp", "--protocols",
            "reproduction", *tiny()]
    lasa_bench(cli, args, tmp_path / "cli")
    assert bench.run([*args, "--out", str(tmp_path / "ray")]) == 0
    assert_same_results(tmp_path / "cli", tmp_path / "ray")
    for name in ["table.md", "trials.json", "boxplot-reproduction.png"]:
        assert (tmp_path / "ray" / name).is_file()

    # --resume trains nothing again; --report-only rewrites the report from the trials.
    trials = {p.name: p.read_bytes() for p in (tmp_path / "ray" / "trials").iterdir()}
    assert bench.run([*args, "--out", str(tmp_path / "ray"), "--resume"]) == 0
    assert bench.run([*args, "--out", str(tmp_path / "ray"), "--report-only"]) == 0
    assert {p.name: p.read_bytes() for p in (tmp_path / "ray" / "trials").iterdir()} == trials
    assert_same_results(tmp_path / "cli", tmp_path / "ray")


def running_task(prefix):
    """The pid of a process whose title is `ray::<prefix>…` (a Ray worker running that task)."""
    for proc in pathlib.Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            title = (proc / "cmdline").read_bytes().split(b"\0")[0].decode()
        except OSError:
            continue
        if title.startswith("ray::" + prefix):
            return int(proc.name)
    return None


def test_a_worker_killed_mid_job_is_retried_and_the_tables_do_not_change(cli, cluster, tmp_path):
    # One ODE job long enough to be killed in the middle, beside one DMP job.
    args = ["--shapes", "Angle", "--methods", "ode,dmp", "--protocols", "reproduction",
            *tiny(400)]
    lasa_bench(cli, args, tmp_path / "cli")
    out = tmp_path / "ray"
    driver = subprocess.Popen(
        [sys.executable, "-m", "odemorph.bench", "--ray", cluster, *args, "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    trial = out / "trials" / "reproduction-ode-Angle-seed0.json"
    deadline = time.monotonic() + 120
    pid = None
    while pid is None and time.monotonic() < deadline and driver.poll() is None:
        pid = running_task("odemorph.bench:reproduction-ode-Angle-seed0")
        time.sleep(0.05)
    assert pid is not None, "the ODE job's worker never ran"
    time.sleep(1.0)  # into the training
    assert not trial.exists(), "the job ended before the kill: make it longer"
    os.kill(pid, signal.SIGKILL)
    stdout, stderr = driver.communicate(timeout=300)
    assert driver.returncode == 0, stderr
    assert trial.is_file()
    assert_same_results(tmp_path / "cli", out)
    # Nothing torn or doubled: one parseable file per job, no temporary file left behind.
    assert sorted(p.name for p in (out / "trials").iterdir()) == [
        "reproduction-dmp-Angle-seed0.json", "reproduction-ode-Angle-seed0.json"]


def test_a_job_that_fails_is_reported_and_the_others_finish(cluster, tmp_path, capsys):
    out = tmp_path / "ray"
    # The generalisation jobs cannot write their rollouts: a file stands where their
    # directory goes.
    (out / "rollouts").mkdir(parents=True)
    (out / "rollouts" / "generalisation").write_text("")
    args = ["--shapes", "Angle", "--methods", "dmp", "--out", str(out)]
    assert bench.run(args) == 1
    assert (out / "trials" / "reproduction-dmp-Angle-seed0.json").is_file()
    assert not (out / "trials" / "generalisation-dmp-Angle-seed0.json").exists()
    table = (out / "table.md").read_text()
    assert "generalisation-dmp-Angle-seed0: cannot create" in table
    assert "1 of 2 jobs failed" in capsys.readouterr().err


def test_bad_flags_are_one_clear_error():
    with pytest.raises(ValueError, match="--iters"):
        bench.Sweep(["--iters", "many"])
    with pytest.raises(ValueError, match="unknown method `gmr`"):
        bench.Sweep(["--methods", "gmr"])
