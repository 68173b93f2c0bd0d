"""Type stubs of dsdnet's native module (PyO3); the package re-exports these names."""

from os import PathLike
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike[str]]
_Floats = npt.ArrayLike

__version__: str

class Dmp:
    """One multi-DoF discrete DMP (pydmps 0.2's ``DMPs_discrete`` after ``imitate_path``)."""

    def __init__(
        self,
        y0: _Floats,
        goal: _Floats,
        w: _Floats,
        tau: float = 1.0,
        *,
        ay: float,
        dt: float,
        by: Optional[float] = None,
        formulation: str = "pydmps",
    ) -> None: ...
    @property
    def y0(self) -> npt.NDArray[np.float64]:
        """Start position, (D,)."""
    @property
    def goal(self) -> npt.NDArray[np.float64]:
        """Goal position, (D,)."""
    @property
    def w(self) -> npt.NDArray[np.float64]:
        """Basis weights, (D, N)."""
    @property
    def tau(self) -> float: ...
    @property
    def n_dofs(self) -> int: ...
    @property
    def n_bfs(self) -> int: ...
    @property
    def ay(self) -> float: ...
    @property
    def by(self) -> float: ...
    @property
    def ax(self) -> float: ...
    @property
    def dt(self) -> float: ...
    @property
    def formulation(self) -> str: ...
    @property
    def timesteps(self) -> int:
        """Steps of a roll-out at tau = 1, int(1 / dt)."""
    def rollout(
        self,
        tau: Optional[float] = None,
        y0: Optional[_Floats] = None,
        goal: Optional[_Floats] = None,
        derivatives: bool = False,
    ) -> Union[
        npt.NDArray[np.float64],
        Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]],
    ]:
        """The roll-out (T, D), or ``(y, dy, ddy)`` with ``derivatives=True``."""

def fit(
    path: _Floats,
    n_bfs: int,
    ay: float,
    dt: float,
    formulation: str = "pydmps",
    by: Optional[float] = None,
) -> Dmp:
    """Fits one DMP to a path of shape (T, D)."""

def rollout_batch(
    y0: _Floats,
    goal: _Floats,
    w: _Floats,
    tau: _Floats,
    n_bfs: int,
    ay: float,
    dt: float,
    formulation: str = "pydmps",
    by: Optional[float] = None,
) -> List[npt.NDArray[np.float64]]:
    """Rolls out B DMPs: y0, goal (B, D), w (B, D, N), tau (B,); a list of (T_b, D)."""

class Executor:
    """A motion of DMP segments stepped in closed loop at any rate."""

    def __init__(
        self,
        segments: Sequence[Dmp],
        count: Optional[int] = None,
        joining: str = "stop",
        switch_at: Union[float, str, None] = None,
        phase_stop_gain: Optional[float] = None,
        arrive_within: Optional[float] = None,
        via: Optional[Tuple[int, float]] = None,
        blend: Optional[Tuple[float, int, float]] = None,
    ) -> None: ...
    def step(
        self, dt: float, measured: Optional[_Floats] = None
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Advances by ``dt`` seconds; the commanded ``(y, dy, ddy)``, each (D,)."""
    @property
    def segment(self) -> int: ...
    @property
    def count(self) -> int: ...
    @property
    def steps(self) -> int: ...
    @property
    def phase(self) -> float: ...
    @property
    def progress(self) -> float: ...
    @property
    def finished(self) -> bool: ...
    @property
    def boundaries(self) -> List[Dict[str, float]]: ...
    def restart(self) -> None: ...
    def goal(self, segment: int) -> Optional[npt.NDArray[np.float64]]: ...
    def set_goal(self, segment: int, goal: _Floats) -> None: ...
    def duration(self, segment: int) -> Optional[float]: ...

class Motion:
    """One image's predicted motion and its raw segment parameters."""

    @property
    def count(self) -> int:
        """Segments used (1 for CIMEDNet)."""
    @property
    def positions(self) -> npt.NDArray[np.float64]:
        """The motion, (T, D)."""
    @property
    def segments(self) -> List[Tuple[int, int]]:
        """Rows ``(start, end)`` of ``positions`` of each used segment (end exclusive)."""
    @property
    def y0(self) -> npt.NDArray[np.float64]:
        """Every slot's start, (S, D)."""
    @property
    def goal(self) -> npt.NDArray[np.float64]:
        """Every slot's goal, (S, D)."""
    @property
    def w(self) -> npt.NDArray[np.float64]:
        """Every slot's weights, (S, D, N)."""
    @property
    def tau(self) -> npt.NDArray[np.float64]:
        """Every slot's tau, (S,)."""
    @property
    def dt(self) -> float: ...
    def dmps(self) -> List[Dmp]:
        """The used segments as DMPs."""
    def executor(
        self,
        joining: str = "stop",
        switch_at: Union[float, str, None] = None,
        phase_stop_gain: Optional[float] = None,
        arrive_within: Optional[float] = None,
        via_within: Optional[float] = None,
        blend: Optional[float] = None,
    ) -> Executor:
        """An online executor of the used segments (``blend``: with stop joining, the overlap
        of the task's blend zones)."""

class Run:
    """A trained run folder loaded for prediction (``device``: ``cpu``; ``wgpu`` or ``tch`` in
    a build with that feature)."""

    def __init__(self, dir: _Path, device: str = "cpu") -> None: ...
    def predict(self, images: npt.ArrayLike) -> List[Motion]:
        """Motions of (H, W), (C, H, W) or (B, C, H, W) images, uint8 or float in [0, 1]."""
    @property
    def path(self) -> str: ...
    @property
    def image_shape(self) -> Tuple[int, int, int]: ...
    @property
    def model(self) -> str: ...
    @property
    def preset(self) -> str: ...
    @property
    def task(self) -> str: ...
    @property
    def data(self) -> str: ...
    @property
    def dof_names(self) -> List[str]: ...
    @property
    def segments(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def parameters(self) -> int: ...

def generate(
    task: str,
    out: _Path,
    count: Optional[int] = None,
    seed: int = 1,
    force: bool = False,
    previews: int = 6,
    view: Optional[str] = None,
) -> None: ...
def check_dataset(dir: _Path) -> str: ...
def train(data: _Path, out: _Path, model: Optional[str] = None, preset: Optional[str] = None, **options: object) -> Tuple[int, Optional[str]]: ...
def evaluate(
    run: Optional[_Path] = None,
    data: Optional[_Path] = None,
    split: str = "test",
    fresh: Optional[int] = None,
    seed: Optional[int] = None,
    **options: object,
) -> str: ...
