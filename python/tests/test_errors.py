"""Bad input raises the right Python exception with the Rust message; nothing crashes."""

import json

import numpy as np
import pytest

import odemorph


@pytest.fixture(scope="module")
def model(sshape_model):
    return sshape_model


def test_wrong_shapes_raise_value_error(model):
    with pytest.raises(ValueError, match="expected length 2, got 3"):
        model.velocity(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="1-D or 2-D"):
        model.velocity(np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="expected length 2"):
        model.rollout([0.1, 0.2, 0.3], 0.01, 5)
    with pytest.raises(ValueError):
        model.jacobian(np.zeros((1, 5)))


def test_nan_and_bad_values_raise_value_error(model):
    x = np.array([[0.1, 0.2], [np.nan, 0.0]])
    with pytest.raises(ValueError, match="non-finite"):
        model.velocity(x)
    with pytest.raises(ValueError, match="non-finite"):
        model.lyapunov([np.inf, 0.0])
    with pytest.raises(ValueError, match="dt must be positive"):
        model.rollout([0.1, 0.2], -0.01, 5)
    with pytest.raises(ValueError, match="time stepper"):
        model.rollout([0.1, 0.2], 0.01, 5, method="leapfrog")
    with pytest.raises(ValueError, match="unknown Jacobian mode"):
        model.velocity([0.1, 0.2], mode="magic")


def test_wrong_dtypes_raise_value_error(model):
    with pytest.raises(ValueError, match="real numbers"):
        model.velocity(np.array([["a", "b"]]))
    with pytest.raises(ValueError, match="real numbers"):
        model.velocity(np.array([[1 + 2j, 0j]]))
    with pytest.raises(ValueError, match="not an array of numbers"):
        model.velocity([[0.1, 0.2], [0.3]])  # ragged
    # Integer and float32 arrays are converted, not rejected.
    assert np.array_equal(model.velocity(np.array([[0, 0]])), model.velocity(np.zeros((1, 2))))
    x32 = np.array([[0.25, -0.5]], dtype=np.float32)
    assert np.array_equal(model.velocity(x32), model.velocity(x32.astype(np.float64)))
    # Non-contiguous views give the same numbers as their copies.
    xs = np.random.default_rng(2).uniform(-0.5, 0.5, size=(2, 6))
    assert np.array_equal(model.velocity(xs.T), model.velocity(np.ascontiguousarray(xs.T)))


def test_bad_training_input_raises_value_error(sshape):
    p, v = sshape.positions, sshape.velocities
    with pytest.raises(ValueError, match="unknown setting `iters`"):
        odemorph.DiffeoDS.fit(p, v, dt=sshape.dt, iters=10, progress=False)
    with pytest.raises(ValueError, match=r"learning_rate \(--lr\) must be a finite number > 0"):
        odemorph.DiffeoDS.fit(p, v, dt=sshape.dt, learning_rate=-1.0, progress=False)
    with pytest.raises(ValueError, match="invalid type"):
        odemorph.DiffeoDS.fit(p, v, dt=sshape.dt, iterations=1.5, progress=False)
    with pytest.raises(ValueError, match="position arrays but"):
        odemorph.DiffeoDS.fit(p, v[:3], dt=sshape.dt, progress=False)
    with pytest.raises(ValueError, match="dt: 2 values for 7"):
        odemorph.DiffeoDS.fit(p, v, dt=[0.1, 0.2], progress=False)
    bad = [x.copy() for x in p]
    bad[2][10, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite value in training data"):
        odemorph.DiffeoDS.fit(bad, v, dt=sshape.dt, iterations=1, progress=False)
    with pytest.raises(ValueError, match="velocities"):
        odemorph.DiffeoDS.fit([p[0]], [v[0][:-1]], dt=0.01, iterations=1, progress=False)
    with pytest.raises(ValueError, match="target has dimension 3"):
        odemorph.DiffeoDS.fit(p, v, dt=sshape.dt, target=[0.0, 0.0, 0.0], iterations=1, progress=False)
    with pytest.raises(ValueError, match="normalization"):
        odemorph.DiffeoDS.fit(p, v, dt=sshape.dt, normalization={"scale": -1.0, "offset": [0, 0]}, progress=False)


def test_model_files_missing_or_corrupt(model, tmp_path):
    with pytest.raises(OSError):
        odemorph.DiffeoDS.load(tmp_path / "missing.json")
    good = tmp_path / "good.json"
    model.save(good)
    text = good.read_text()
    cases = {
        "truncated.json": text[: len(text) // 2],
        "garbage.json": "\x00\x01 not json",
        "other.json": '{"format": "something-else", "version": 1}',
        "version.json": json.dumps({**json.loads(text), "version": 99}),
        # One changed digit keeps the JSON valid; the checksum must catch it.
        "checksum.json": json.dumps({**json.loads(text), "target": [0.5, 0.0]}),
    }
    for name, content in cases.items():
        p = tmp_path / name
        p.write_text(content)
        with pytest.raises(ValueError, match=name):
            odemorph.DiffeoDS.load(p)
    with pytest.raises(OSError):
        model.save(tmp_path / "no-such-dir" / "m.json")


def test_lasa_and_panda_errors():
    with pytest.raises(ValueError, match="Sshape"):
        odemorph.lasa.load("NoSuchShape")
    with pytest.raises(ValueError, match="7"):
        odemorph.panda.fk([0.0] * 6)
    with pytest.raises(ValueError):
        odemorph.panda.fk([np.nan] * 7)
    with pytest.raises(ValueError, match="4 × 4"):
        odemorph.panda.ik(np.eye(3))
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 0.5]
    with pytest.raises(ValueError):
        odemorph.panda.ik(far)
    with pytest.raises(ValueError):
        odemorph.metrics.mse(np.zeros((3, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="2-D"):
        odemorph.metrics.sea(np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        odemorph.metrics.dtw([[0.0, np.nan]], [[0.0, 0.0]])
