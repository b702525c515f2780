"""odemorph: provably stable motions learned from demonstrations.

A dynamical system x' = f(x) = J(y) f0(y), y = phi^-1(x), pushed forward from a stable latent
system through an ODE-driven diffeomorphism phi. The numerical core is the Rust workspace of
the same name; this package is a thin layer over it.

- ``DiffeoDS``: train (``DiffeoDS.fit``), query (``velocity``, ``jacobian``, ``lyapunov``,
  ``rollout``) and save/load the CLI's model file.
- ``odemorph.lasa``: the bundled LASA handwriting shapes.
- ``odemorph.metrics``: MSE, swept error area, DTW, Frechet.
- ``odemorph.panda``: Franka Panda forward and inverse kinematics.
"""

from ._odemorph import DiffeoDS, __version__
from . import lasa, metrics, panda

__all__ = ["DiffeoDS", "lasa", "metrics", "panda", "__version__"]
