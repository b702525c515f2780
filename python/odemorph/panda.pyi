from typing import Literal

import numpy as np
import numpy.typing as npt

Robot = Literal["panda", "fr3"]

def fk(
    q: npt.ArrayLike, tcp: bool = False, robot: Robot = "panda"
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def ik(
    T: npt.ArrayLike,
    q0: npt.ArrayLike | None = None,
    tcp: bool = False,
    robot: Robot = "panda",
) -> npt.NDArray[np.float64]: ...
def link_frames(q: npt.ArrayLike, robot: Robot = "panda") -> npt.NDArray[np.float64]: ...
def limits(robot: Robot = "panda") -> dict[str, npt.NDArray[np.float64]]: ...
