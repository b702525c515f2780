import numpy as np
import numpy.typing as npt

def fk(
    q: npt.ArrayLike, tcp: bool = False
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def ik(
    T: npt.ArrayLike, q0: npt.ArrayLike | None = None, tcp: bool = False
) -> npt.NDArray[np.float64]: ...
