"""Shared fixtures: the CLI binary to compare against, and one short fit on Sshape."""

import os
import pathlib
import shutil

import pytest

import odemorph

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    """The `odemorph` CLI: $ODEMORPH_BIN, else the workspace's target directory."""
    candidates = []
    if os.environ.get("ODEMORPH_BIN"):
        candidates.append(pathlib.Path(os.environ["ODEMORPH_BIN"]))
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    if not target.is_absolute():
        target = ROOT / target
    candidates += [target / "debug" / "odemorph", target / "release" / "odemorph"]
    found = [c for c in candidates if c.is_file()]
    if not found:
        on_path = shutil.which("odemorph")
        if on_path is None:
            pytest.fail(
                "the odemorph CLI was not found; build it (cargo build) or set ODEMORPH_BIN: "
                + ", ".join(map(str, candidates))
            )
        return pathlib.Path(on_path)
    return found[0]


@pytest.fixture(scope="session")
def sshape():
    return odemorph.lasa.load("Sshape")


# Small enough for a few seconds of training, large enough that the loss clearly falls. One
# attempt: choosing among attempts has tests of its own, and each attempt costs rollouts.
SHORT = dict(iterations=150, eval_every=50, layers=2, width=32, attempts=1, progress=False)


@pytest.fixture(scope="session")
def sshape_model(sshape):
    return odemorph.DiffeoDS.fit(
        sshape.positions,
        sshape.velocities,
        dt=sshape.dt,
        normalization=sshape.normalization,
        **SHORT,
    )
