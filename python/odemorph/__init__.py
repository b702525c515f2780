"""odemorph: provably stable motions learned from demonstrations.

A dynamical system x' = f(x) = J(y) f0(y), y = phi^-1(x), pushed forward from a stable latent
system through an ODE-driven diffeomorphism phi. The numerical core is the Rust workspace of
the same name; this package is a thin layer over it.

- ``DiffeoDS``: train (``DiffeoDS.fit``), query (``velocity``, ``jacobian``, ``lyapunov``,
  ``rollout``) and save/load the CLI's model file.
- ``odemorph.lasa``: the bundled LASA handwriting shapes.
- ``odemorph.demos``: recorded demonstration files (CSV / ``.npy``), read as ``train --demos`` reads them.
- ``odemorph.metrics``: MSE, swept error area, DTW, Frechet.
- ``odemorph.panda``: Franka Panda / FR3 forward and inverse kinematics and limits.
- ``odemorph.franka`` (imported on its own; the ``sim`` extra): run a model on a Franka arm or
  on the franky-sim simulator through libfranka's protocol.
"""

from ._odemorph import DiffeoDS, __version__
from . import demos, lasa, metrics, panda

__all__ = ["DiffeoDS", "demos", "lasa", "metrics", "panda", "__version__"]
