"""Franka kinematics (franka-kin) of the Panda (FER) or the FR3: forward and inverse kinematics,
the frames along the chain and the joint limits. Every function takes ``robot="panda"`` (the
default) or ``robot="fr3"``; the two share the DH table and differ in their limits."""

from ._odemorph import panda as _native

fk = _native.fk
ik = _native.ik
link_frames = _native.link_frames
limits = _native.limits

__all__ = ["fk", "ik", "link_frames", "limits"]
