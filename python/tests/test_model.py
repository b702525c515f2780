"""DiffeoDS: training, queries against the CLI, the model file, stability."""

import json
import os
import signal
import subprocess
import threading

import numpy as np
import pytest

import odemorph
from conftest import SHORT


def field_cli(cli, model_path, x, mode="tangent"):
    out = subprocess.run(
        [str(cli), "field", "--model", str(model_path), "--x", ",".join(repr(float(v)) for v in x), "--mode", mode],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout)


def test_velocity_and_lyapunov_equal_the_cli_on_the_same_model_file(cli, sshape_model, tmp_path):
    path = tmp_path / "model.json"
    sshape_model.save(path)
    rng = np.random.default_rng(0)
    xs = rng.uniform(-0.6, 0.6, size=(4, 2))
    for mode in ["tangent", "variational", "backward-jacobian"]:
        f = sshape_model.velocity(xs, mode=mode)
        assert f.shape == (4, 2) and f.dtype == np.float64
        for x, fx in zip(xs, f):
            ref = field_cli(cli, path, x, mode)
            assert np.max(np.abs(fx - np.array(ref["f"]))) <= 1e-12
    v = sshape_model.lyapunov(xs)
    for x, vx in zip(xs, v):
        assert abs(vx - field_cli(cli, path, x)["lyapunov"]) <= 1e-12
    # One point in, one vector out.
    assert sshape_model.velocity(xs[0]).shape == (2,)
    # One point runs through the few-row kernel, a batch through the GEMM: equal to rounding,
    # the tolerance the Rust tests hold batched and single queries to.
    assert np.max(np.abs(sshape_model.velocity(xs[0]) - sshape_model.velocity(xs)[0])) <= 1e-12


def test_an_f32_grid_of_f_matches_f64_to_f32_accuracy(sshape_model):
    g = np.linspace(-0.8, 0.8, 30)
    xs = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    f64 = sshape_model.velocity(xs)
    f32 = sshape_model.velocity(xs, precision="f32")
    assert f32.shape == f64.shape and f32.dtype == np.float64
    gap = np.max(np.abs(f32 - f64)) / np.max(np.abs(f64))
    assert 1e-12 < gap < 1e-5, gap
    assert np.array_equal(sshape_model.velocity(xs, precision="f64"), f64)
    with pytest.raises(ValueError, match="tangent mode only"):
        sshape_model.velocity(xs, mode="variational", precision="f32")
    with pytest.raises(ValueError, match="valid: f64, f32"):
        sshape_model.velocity(xs, precision="f16")


def test_fit_save_load_round_trips_bit_for_bit(sshape_model, tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    sshape_model.save(a)
    loaded = odemorph.DiffeoDS.load(a)
    loaded.save(b)
    assert a.read_bytes() == b.read_bytes()
    xs = np.linspace(-0.5, 0.5, 40).reshape(20, 2)
    assert np.array_equal(loaded.velocity(xs), sshape_model.velocity(xs))
    assert np.array_equal(loaded.jacobian(xs), sshape_model.jacobian(xs))
    assert loaded.normalization == sshape_model.normalization
    assert loaded.report is None and sshape_model.report is not None


def test_training_is_reproducible_for_a_seed(sshape):
    args = (sshape.positions, sshape.velocities)
    kw = dict(dt=sshape.dt, iterations=20, eval_every=10, layers=1, width=8, attempts=1, progress=False)
    m1 = odemorph.DiffeoDS.fit(*args, seed=3, **kw)
    m2 = odemorph.DiffeoDS.fit(*args, seed=3, **kw)
    m3 = odemorph.DiffeoDS.fit(*args, seed=4, **kw)
    x = np.array([[0.3, -0.2]])
    assert np.array_equal(m1.velocity(x), m2.velocity(x))
    assert not np.array_equal(m1.velocity(x), m3.velocity(x))


def test_a_short_fit_lowers_the_loss_and_converges_from_random_starts(sshape_model):
    r = sshape_model.report
    assert r["iterations_run"] == SHORT["iterations"] and r["termination"] == "iterations"
    # Measured with these settings: velocity loss 0.179 -> 0.111, rollout error 0.065 -> 0.040.
    assert r["final_loss"] < 0.8 * r["initial_loss"], r
    assert r["best_loss"] < 0.8 * r["history"][0][1], r
    assert np.array_equal(sshape_model.velocity(sshape_model.target), [0.0, 0.0])
    # Starts in a box twice the data's extent all reach the target.
    starts = np.random.default_rng(1).uniform(-1.0, 1.0, size=(16, 2))
    paths = sshape_model.rollout(starts, 0.01, 1500)
    assert paths.shape == (16, 1501, 2)
    assert np.max(np.linalg.norm(paths[:, -1] - sshape_model.target, axis=1)) < 1e-2
    # V decreases along every rollout (Euler steps small enough for the discrete decrease).
    for path in paths[:4]:
        v = sshape_model.lyapunov(path[::50])
        assert np.all(np.diff(v) < 0), v


def test_jacobian_pushes_the_latent_velocity_forward(sshape_model):
    xs = np.array([[0.2, 0.1], [-0.3, 0.4]])
    j = sshape_model.jacobian(xs)
    assert j.shape == (2, 2, 2)
    assert sshape_model.jacobian(xs[0]).shape == (2, 2)
    # det J > 0: the flow is orientation-preserving.
    assert np.all(np.linalg.det(j) > 0)


def test_rollouts_of_one_start_and_many_agree(sshape_model):
    one = sshape_model.rollout([0.4, 0.4], 0.02, 50)
    many = sshape_model.rollout([[0.4, 0.4], [-0.4, 0.1]], 0.02, 50)
    assert one.shape == (51, 2)
    assert np.max(np.abs(one - many[0])) <= 1e-12
    rk4 = sshape_model.rollout([0.4, 0.4], 0.02, 50, method="rk4")
    assert np.max(np.abs(rk4 - one)) < 1e-2


def test_metrics_of_python_rollouts_equal_the_cli_evaluation(cli, sshape, sshape_model, tmp_path):
    path = tmp_path / "model.json"
    sshape_model.save(path)
    # A model fitted from arrays records no data source, so the CLI is told what to score.
    out = subprocess.run(
        [str(cli), "eval", "--model", str(path), "--shape", "Sshape", "--json"],
        check=True, capture_output=True, text=True,
    )
    table = json.loads(out.stdout)["normalized"]["per_demo"]
    for demo, dt, ref in zip(sshape.positions, sshape.dt, table):
        repro = sshape_model.rollout(demo[0], dt, len(demo) - 1)
        assert abs(odemorph.metrics.mse(demo, repro) - ref["mse"]) <= 1e-12 * max(1.0, ref["mse"])
        assert abs(odemorph.metrics.sea(demo, repro) - ref["sea"]) <= 1e-12 * max(1.0, ref["sea"])
        assert abs(odemorph.metrics.dtw(demo, repro) - ref["dtw"]) <= 1e-12 * max(1.0, ref["dtw"])
        assert abs(odemorph.metrics.endpoint_error(demo, repro) - ref["endpoint_error"]) <= 1e-12


def test_a_callback_sees_every_step_and_can_stop_training(sshape):
    seen = []

    def callback(p):
        seen.append((p["attempt"], p["iteration"]))
        return p["iteration"] < 5

    fit = dict(dt=sshape.dt, iterations=50, layers=1, width=8, progress=callback)
    m = odemorph.DiffeoDS.fit(sshape.positions, sshape.velocities, attempts=1, **fit)
    assert seen == [(0, i) for i in range(1, 6)]
    assert m.report["iterations_run"] == 5 and m.report["termination"] == "interrupted"
    # The default two attempts train side by side on the default two threads; the first
    # `False`, from whichever attempt reaches step 5 first, stops both (the other may not have
    # reached its first step).
    seen.clear()
    m = odemorph.DiffeoDS.fit(sshape.positions, sshape.velocities, **fit)
    for attempt in (0, 1):
        steps = [i for a, i in seen if a == attempt]
        assert steps == list(range(1, len(steps) + 1)) and len(steps) <= 5, seen
    assert {a for a, _ in seen} <= {0, 1} and any(i == 5 for _, i in seen), seen
    assert m.report["termination"] == "interrupted"


def test_an_exception_in_the_callback_propagates(sshape):
    def callback(p):
        raise ZeroDivisionError("from the callback")

    with pytest.raises(ZeroDivisionError, match="from the callback"):
        odemorph.DiffeoDS.fit(
            sshape.positions, sshape.velocities, dt=sshape.dt, iterations=5, layers=1, width=8, progress=callback
        )


@pytest.mark.parametrize("with_callback", [False, True])
def test_ctrl_c_stops_training_after_the_current_step_and_returns_the_best_model(sshape, with_callback):
    # Ctrl-C every half second until `fit` returns. One is enough, but a signal that lands
    # before training starts, or in a moment that drops it, is not what this test is about.
    # The handler raises KeyboardInterrupt, as Python's default does, but only for the first
    # signal while `fit` runs: fit still scores the stopped attempts after the step (half a
    # second or more on a slow machine), and a second signal in that time would otherwise be
    # raised as fit returns. With a callback the signal may land inside the callback.
    fitting, done = threading.Event(), threading.Event()
    raised = []

    def handler(signum, frame):
        if fitting.is_set() and not raised:
            raised.append(signum)
            raise KeyboardInterrupt

    def interrupt():
        while not done.wait(0.5):
            os.kill(os.getpid(), signal.SIGINT)

    previous = signal.signal(signal.SIGINT, handler)
    killer = threading.Thread(target=interrupt)
    try:
        fitting.set()
        killer.start()
        m = odemorph.DiffeoDS.fit(
            sshape.positions,
            sshape.velocities,
            dt=sshape.dt,
            iterations=1_000_000,
            layers=1,
            width=8,
            progress=(lambda p: None) if with_callback else False,
        )
    finally:
        fitting.clear()
        done.set()
        killer.join()
        signal.signal(signal.SIGINT, previous)
    r = m.report
    assert raised == [signal.SIGINT]
    assert r["termination"] == "interrupted" and 0 < r["iterations_run"] < 1_000_000
    assert r["best_loss"] <= r["history"][0][1]
    assert np.all(np.isfinite(m.velocity([[0.1, 0.2]])))


def test_fit_without_dt_uses_the_loss_monitor_and_any_dimension():
    t = np.linspace(0.0, 1.0, 60)[:, None]
    demo = np.hstack([1 - t, 0.5 * (1 - t) ** 2, -(1 - t)])  # 3-D, ends at the origin
    vel = np.gradient(demo, t[:, 0], axis=0)
    m = odemorph.DiffeoDS.fit([demo], [vel], iterations=30, eval_every=10, layers=1, width=8, progress=False)
    assert m.dim == 3
    assert np.allclose(m.target, demo[-1], atol=0)
    assert m.velocity(np.zeros((5, 3)) + 0.1).shape == (5, 3)
    with pytest.raises(ValueError, match="sampling interval"):
        odemorph.DiffeoDS.fit([demo], [vel], iterations=2, monitor="rollout", progress=False)


def test_fit_of_3d_data_with_dt_compares_the_default_attempts_by_rollout_mse():
    t = np.linspace(0.0, 1.0, 60)[:, None]
    demo = np.hstack([1 - t, 0.5 * (1 - t) ** 2, -(1 - t)])
    vel = np.gradient(demo, t[:, 0], axis=0)
    small = dict(iterations=4, eval_every=2, layers=1, width=8, progress=False)
    # Two attempts by default; the swept area is 2-D, so the MSE of the rollouts compares them.
    m = odemorph.DiffeoDS.fit([demo], [vel], dt=1 / 59, **small)
    assert m.dim == 3 and m.report["kept_attempt"] in (0, 1)
    with pytest.raises(ValueError, match="needs 2-D demonstrations"):
        odemorph.DiffeoDS.fit([demo], [vel], dt=1 / 59, select_by="rollout-area", **small)


def assert_releases_the_gil(call, what):
    """While a worker thread is inside `call`, the main thread can run Python only if the call
    released the GIL; if it held it, the main thread would wait until the call returned and
    find the worker finished."""
    entered = threading.Event()

    def work():
        entered.set()
        call()

    worker = threading.Thread(target=work)
    worker.start()
    entered.wait()
    count = 0
    while count < 100_000:
        count += 1
    still_running = worker.is_alive()
    worker.join()
    assert still_running, f"the main thread could not run while {what} computed"


def test_batch_queries_release_the_gil(sshape_model):
    # A batch long enough to take a good fraction of a second.
    xs = np.random.default_rng(1).uniform(-0.5, 0.5, size=(40_000, 2))
    assert_releases_the_gil(lambda: sshape_model.velocity(xs), "velocity()")


def test_training_releases_the_gil(sshape):
    # No callback, so nothing calls back into Python while it trains.
    fit = lambda: odemorph.DiffeoDS.fit(sshape.positions, sshape.velocities, dt=sshape.dt, **SHORT)  # noqa: E731
    assert_releases_the_gil(fit, "fit()")


def test_a_learned_speed_fits_round_trips_and_keeps_the_lyapunov_decrease(sshape, tmp_path):
    args = (sshape.positions, sshape.velocities)
    kw = dict(dt=sshape.dt, iterations=20, eval_every=10, layers=1, width=8, progress=False)
    # The defaults' f32 tape and solution monitor do not cover a learned speed: refused.
    with pytest.raises(ValueError, match="--precision f64 --monitor rollout"):
        odemorph.DiffeoDS.fit(*args, speed_layers=1, trajectory_weight=0.0, **kw)
    kw.update(precision="f64", monitor="rollout")
    m = odemorph.DiffeoDS.fit(*args, speed_layers=1, speed_width=4, trajectory_weight=0.0, **kw)
    path = tmp_path / "speed.json"
    m.save(path)
    assert '"speed"' in path.read_text()
    loaded = odemorph.DiffeoDS.load(path)
    xs = np.linspace(-0.45, 0.45, 40).reshape(20, 2)
    assert np.array_equal(loaded.velocity(xs), m.velocity(xs))
    assert np.array_equal(m.velocity(m.target), [0.0, 0.0])
    # V decreases along rollouts from random starts (the speed changes the pace, not the paths).
    starts = np.random.default_rng(2).uniform(-0.5, 0.5, size=(4, 2))
    for path in m.rollout(starts, 0.01, 800):
        v = m.lyapunov(path[::50])
        assert np.all(np.diff(v) < 0), v
    with pytest.raises(ValueError, match=r"trajectory\.weight"):
        odemorph.DiffeoDS.fit(*args, speed_layers=1, trajectory_weight=1.0, **kw)
