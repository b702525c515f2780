"""Franka Emika Panda kinematics (franka-kin): forward kinematics and inverse kinematics."""

from ._odemorph import panda as _native

fk = _native.fk
ik = _native.ik

__all__ = ["fk", "ik"]
