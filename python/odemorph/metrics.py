"""Trajectory metrics of eval-metrics on numpy arrays (T x d, float64)."""

from ._odemorph import metrics as _native

mse = _native.mse
sea = _native.sea
dtw = _native.dtw
frechet = _native.frechet
endpoint_error = _native.endpoint_error

__all__ = ["mse", "sea", "dtw", "frechet", "endpoint_error"]
