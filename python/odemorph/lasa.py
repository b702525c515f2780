"""The 30 LASA handwriting shapes bundled with odemorph, normalised as the CLI trains on them."""

from ._odemorph import lasa as _native

Demonstrations = _native.Demonstrations
names = _native.names
load = _native.load

__all__ = ["Demonstrations", "names", "load"]
