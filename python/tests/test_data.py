"""LASA data, metrics and Panda kinematics against hand-computed cases and the CLI."""

import json
import subprocess

import numpy as np

import odemorph


def test_lasa_names_and_a_normalised_shape():
    names = odemorph.lasa.names()
    assert len(names) == 30 and names[0] == "Angle" and "Sshape" in names
    d = odemorph.lasa.load("sshape")  # case-insensitive
    assert d.name == "Sshape" and len(d) == 7
    for p, v, dt in zip(d.positions, d.velocities, d.dt):
        assert p.shape == (1000, 2) and v.shape == (1000, 2) and dt > 0
        assert np.max(np.abs(p)) <= 0.5 + 1e-12
    # Normalised to [-0.5, 0.5] with one scale: the largest coordinate is exactly 0.5.
    assert abs(max(np.max(np.abs(p)) for p in d.positions) - 0.5) < 1e-12
    assert np.allclose([p[-1] for p in d.positions], 0.0, atol=1e-12)
    assert d.normalization["unit"] == "mm" and d.normalization["scale"] == d.scale
    assert d.offset.shape == (2,)


def test_metrics_hand_computed_cases():
    r = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    e = r + [0.0, 1.0]  # one unit above
    m = odemorph.metrics
    assert m.mse(r, e) == 1.0
    assert abs(m.sea(r, e) - 2.0 / 3.0) < 1e-15  # two unit squares over 3 points
    assert m.dtw(r, e) == 1.0 and m.dtw(r, e, mean=False) == 3.0
    assert m.frechet([[0.0], [10.0]], [[0.0], [5.0], [10.0]]) == 5.0
    assert m.endpoint_error(r, e) == 1.0
    for f in (m.mse, m.sea, m.dtw, m.frechet, m.endpoint_error):
        assert f(r, r) == 0.0
    # Lists work like arrays; lengths may differ for DTW.
    assert m.dtw([[0.0], [1.0], [2.0]], [[0.0], [0.0], [1.0], [2.0]], mean=False) == 0.0


def test_fk_equals_the_cli_and_ik_inverts_it(cli):
    q = np.array([0.1, -0.5, 0.2, -2.0, 0.1, 1.6, 0.7])
    for tcp in (False, True):
        T, J = odemorph.panda.fk(q, tcp=tcp)
        assert T.shape == (4, 4) and J.shape == (6, 7)
        args = [str(cli), "fk", "--q", ",".join(repr(float(v)) for v in q)] + (["--tcp"] if tcp else [])
        ref = json.loads(subprocess.run(args, check=True, capture_output=True, text=True).stdout)
        assert np.max(np.abs(T.ravel() - ref["T"])) <= 1e-15
        assert np.max(np.abs(J - np.array(ref["J"]))) <= 1e-15
        q_ik = odemorph.panda.ik(T, q0=q + 0.05, tcp=tcp)
        T_ik, _ = odemorph.panda.fk(q_ik, tcp=tcp)
        assert np.max(np.abs(T_ik - T)) < 1e-6
    assert odemorph.panda.ik(odemorph.panda.fk(q)[0]).shape == (7,)
