"""Recorded demonstrations (CSV or ``.npy`` files), read exactly as ``odemorph train --demos``
reads them: checked (one error naming the file and the line), trimmed, normalised, with the
data record a model trained on them stores.

    d = odemorph.demos.load("my_demos/")
    model = odemorph.demos.fit(d, iterations=2000)   # DiffeoDS.fit(..., data=d)
    model.save("model.json")                         # `odemorph eval --model model.json` works
"""

from ._odemorph import demos as _native

Demonstrations = _native.Demonstrations
load = _native.load


def fit(demos, **settings):
    """``DiffeoDS.fit`` on demonstrations from :func:`load`, recording them in the model as the
    CLI does (their normalisation, target and data record); ``settings`` as for ``fit``."""
    from . import DiffeoDS

    return DiffeoDS.fit(demos.positions, demos.velocities, dt=demos.dt, data=demos, **settings)


__all__ = ["Demonstrations", "load", "fit"]
