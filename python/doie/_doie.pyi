"""Type stubs of the extension module doie._doie (see doie/__init__.py)."""

from os import PathLike
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np
import numpy.typing as npt

__version__: str

_Floats = npt.NDArray[np.float32] | npt.NDArray[np.float64]
_Path = str | PathLike[str]

class Knownness:
    """Knownness of state-actions over an epsilon-covering set, as a DOIE run computes
    it. Arrays are float32 or float64 (float32 C-contiguous ones are read in place);
    bad shapes, dtypes and non-finite values raise ValueError. Queries release the GIL."""

    def __init__(
        self,
        task: str,
        method: str = "doie",
        settings: Optional[Mapping[str, Any]] = None,
        profile: str = "paper",
    ) -> None: ...
    @staticmethod
    def load(path: _Path) -> Knownness:
        """The covering set a run saved (covering_set.csv, knownness.json in ``path``)."""
    def save(self, path: _Path) -> None:
        """Writes covering_set.csv and knownness.json into the folder ``path``."""
    def observe(self, states: _Floats, actions: _Floats) -> int:
        """Adds ``states (T, obs_dim)`` with ``actions (T, act_dim)``; returns how many
        joined the covering set."""
    def knownness(self, states: _Floats, actions: _Floats) -> npt.NDArray[np.float32]:
        """Knownness of ``states (n, obs_dim)`` with ``actions (n, act_dim)`` -> ``(n,)``
        or ``(n, k, act_dim)`` -> ``(n, k)``; 0 during the warm-up."""
    def distances(self, states: _Floats, actions: _Floats) -> npt.NDArray[np.float32]:
        """Scaled ``max(d_nearest - epsilon, 0)``, shaped as :meth:`knownness`."""
    def covering_set(self) -> npt.NDArray[np.float32]:
        """The covering points, unscaled, ``(covering_points, obs_dim + act_dim)``."""
    def _time_rust(self, states: _Floats, actions: _Floats, repeats: int) -> list[float]: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def act_dim(self) -> int: ...
    @property
    def d0(self) -> float: ...
    @property
    def epsilon(self) -> float: ...
    @property
    def kernel(self) -> str: ...
    @property
    def min_points(self) -> int: ...
    @property
    def covering_points(self) -> int: ...
    @property
    def observed(self) -> int: ...
    @property
    def warming_up(self) -> bool: ...
    @property
    def notes(self) -> list[str]: ...
    @property
    def _busy(self) -> bool: ...

class Task:
    """A task under its preset and ``env.*`` settings, without a time limit (the
    Gymnasium registration holds it)."""

    def __init__(self, task: str, settings: Optional[Mapping[str, Any]] = None) -> None: ...
    def spec(self) -> dict[str, Any]: ...
    def reset(self, seed: Optional[int] = None) -> npt.NDArray[np.float64]: ...
    def set_state(self, state: Sequence[float]) -> npt.NDArray[np.float64]: ...
    def step(self, action: _Floats) -> tuple[npt.NDArray[np.float64], float, bool, bool, bool]:
        """``(observation, reward, terminated, truncated, success)``."""

def blend(
    q: npt.NDArray[np.float32],
    k: npt.NDArray[np.float32],
    q_max: npt.NDArray[np.float32],
    clip: bool = True,
) -> npt.NDArray[np.float32]:
    """``q_max + k (min(q, q_max) - q_max)`` (no ``min`` without ``clip``), elementwise
    over finite arrays of one shape, the result's; ``ValueError`` otherwise."""

def has_mujoco() -> bool: ...
def tasks() -> list[tuple[str, bool]]: ...
def presets(
    task: str,
    method: str,
    settings: Optional[Mapping[str, Any]] = None,
    agent: Optional[str] = None,
    profile: str = "paper",
) -> tuple[dict[str, Any], list[str]]: ...
def train(
    task: str,
    method: str,
    seed: int = 0,
    out: Optional[_Path] = None,
    settings: Optional[Mapping[str, Any]] = None,
    callback: Optional[Callable[[dict[str, Any]], Any]] = None,
    episodes: Optional[int] = None,
    agent: Optional[str] = None,
    profile: str = "paper",
    force: bool = False,
) -> tuple[str, str, list[str]]: ...
