"""Run a learned skill on a Franka arm through libfranka's own protocol.

- ``Controller``: the Rust per-tick controller (FK → f(x) → clipped twist → limiter).
- ``run_motion`` / ``dry_run`` (``client``): the 1 kHz loop over ``pylibfranka``.
- ``record`` : demonstrations from the state stream as the pose CSV of ``train --demos``.
- ``fig7`` : the paper's three scenarios on the simulator (``franky-sim``).
- ``sim`` : franky-sim in a child process, with pushes on the hand and a ground-truth log.

Command line: ``python -m odemorph.franka run|record|fig7 --help``. The simulator and the
libfranka client are the ``sim`` extra (``pip install ./python[sim]``).
"""

from .._odemorph import Controller

__all__ = ["Controller"]
