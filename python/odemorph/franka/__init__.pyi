from typing import Literal

import numpy as np
import numpy.typing as npt

class Controller:
    def __init__(
        self,
        model_path: str,
        robot: Literal["panda", "fr3"] = "fr3",
        mode: Literal["joint", "cartesian"] = "joint",
        tool: Literal["flange", "hand"] = "flange",
        max_linear_speed: float = 0.5,
        max_angular_speed: float = 1.0,
        frame: Literal["cartesian"] | None = None,
        velocity_fraction: float | None = None,
        acceleration_fraction: float | None = None,
        jerk_fraction: float | None = None,
        position_margin: float | None = None,
    ) -> None: ...
    def tick(
        self,
        q: npt.NDArray[np.float64],
        dq: npt.NDArray[np.float64] | None,
        out: npt.NDArray[np.float64],
    ) -> None: ...
    def stop_tick(self, q: npt.NDArray[np.float64], out: npt.NDArray[np.float64]) -> None: ...
    def reset(self) -> None: ...
    @property
    def is_stopped(self) -> bool: ...
    @property
    def position_error(self) -> float: ...
    @property
    def orientation_error(self) -> float: ...
    @property
    def twist(self) -> npt.NDArray[np.float64]: ...
    @property
    def target_position(self) -> npt.NDArray[np.float64]: ...
    @property
    def target_orientation(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def mode(self) -> Literal["joint", "cartesian"]: ...
    @property
    def command_len(self) -> int: ...
    @property
    def dim(self) -> int: ...

__all__ = ["Controller"]
