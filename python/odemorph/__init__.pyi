import os
from typing import Callable, Literal, Mapping, Sequence, Union

import numpy as np
import numpy.typing as npt

from . import demos as demos, lasa as lasa, metrics as metrics, panda as panda

__version__: str

ArrayLike = npt.ArrayLike
Mode = Literal["tangent", "variational", "backward-jacobian", "autograd"]
Progress = Union[bool, Callable[[dict], object]]
Setting = Union[bool, int, float, str]

class DiffeoDS:
    """A learned, globally asymptotically stable dynamical system x' = f(x)."""

    @staticmethod
    def fit(
        positions: Sequence[ArrayLike],
        velocities: Sequence[ArrayLike],
        *,
        dt: Union[float, Sequence[float], None] = None,
        target: ArrayLike | None = None,
        seed: int = 0,
        normalization: Mapping[str, object] | None = None,
        progress: Progress | None = None,
        data: demos.Demonstrations | None = None,
        **settings: Setting,
    ) -> DiffeoDS:
        """Trains a system; ``settings`` are the keys of the CLI's ``config.toml`` by their flat
        names (``learning_rate=1e-3``) or dotted (``**{"optimiser.learning_rate": 1e-3}``)."""
        ...
    @staticmethod
    def load(path: str | os.PathLike[str]) -> DiffeoDS: ...
    def save(self, path: str | os.PathLike[str]) -> None: ...
    def velocity(
        self, x: ArrayLike, mode: Mode = "tangent", precision: Literal["f64", "f32"] = "f64"
    ) -> npt.NDArray[np.float64]: ...
    def jacobian(self, x: ArrayLike) -> npt.NDArray[np.float64]: ...
    def lyapunov(self, x: ArrayLike) -> Union[float, npt.NDArray[np.float64]]: ...
    def rollout(
        self,
        x0: ArrayLike,
        dt: float,
        steps: int,
        method: Literal["euler", "rk4"] = "euler",
        mode: Mode = "tangent",
    ) -> npt.NDArray[np.float64]: ...
    @property
    def dim(self) -> int: ...
    @property
    def target(self) -> npt.NDArray[np.float64]: ...
    @property
    def normalization(self) -> dict | None: ...
    @property
    def report(self) -> dict | None: ...

