"""DOIE (Optimistic Initialization for Exploration in Continuous Control) from Python.

- :class:`Knownness`: the knownness of state-actions over an epsilon-covering set,
  built from the same settings as a run, over NumPy arrays.
- :func:`blend`: DOIE's optimistic value ``Q+ = k Q + (1 - k) Q_max`` (NumPy);
  :mod:`doie.torch` has the differentiable PyTorch version.
- The tasks as Gymnasium environments (``doie/PointMaze-v0``, ``doie/MountainCar-v0``
  and, in a MuJoCo build, the control-suite tasks), registered on import when
  Gymnasium is installed (:mod:`doie.envs`).
- :func:`presets` and :func:`train`: a run's settings, and a run in process that
  writes the same files as ``doie train``.

Settings are the keys of ``doie presets`` (``{"explore.doie.d0": 0.1, "run.episodes": 5}``);
they are checked by the library, which names an unknown key and the allowed ones.
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Optional

from . import _doie
from ._doie import Knownness, Task, blend, has_mujoco, tasks

__version__ = _doie.__version__

__all__ = [
    "Knownness",
    "Task",
    "RunResult",
    "blend",
    "has_mujoco",
    "presets",
    "tasks",
    "train",
]


def presets(
    task: str,
    method: str,
    settings: Optional[Mapping[str, Any]] = None,
    *,
    agent: Optional[str] = None,
    profile: str = "paper",
) -> dict:
    """Every setting of a run of ``task`` and ``method`` (the presets, then
    ``settings``) as a flat ``{"section.key": value}`` dict, as ``doie presets``
    shows them. Old key names are accepted with a warning naming the new one."""
    values, notes = _doie.presets(task, method, _settings(settings), agent, profile)
    _warn(notes)
    return values


@dataclass(frozen=True)
class RunResult:
    """A finished run: its folder (the same files as ``doie train``) and its summary
    (``summary.json``)."""

    path: Path
    summary: dict


def train(
    task: str,
    method: str,
    seed: int = 0,
    out: "os.PathLike[str] | str | None" = None,
    settings: Optional[Mapping[str, Any]] = None,
    callback: Optional[Callable[[dict], Any]] = None,
    *,
    episodes: Optional[int] = None,
    agent: Optional[str] = None,
    profile: str = "paper",
    force: bool = False,
    progress: bool = True,
) -> RunResult:
    """Trains one run in this process into ``out/<task>/<method>/seed<seed>`` (``out``
    defaults to ``runs``, as for ``doie train``).

    ``callback(row)`` is called after every episode with a dict (``episode``,
    ``episodes``, ``env_steps``, ``train_return``, ``eval_return``, ...). Without a
    callback, a tqdm bar shows progress when tqdm is installed and ``progress`` is on.
    The GIL is released while the run works, so other Python threads go on.
    Ctrl-C (KeyboardInterrupt, seen by a run in the main thread), or an exception raised
    by the callback, stops the run at the end of the episode with a checkpoint (``doie
    train --resume DIR`` continues it) and is raised again. The stop request is the
    process's: runs in other threads of the process stop at their episode's end too.
    """
    bar = None
    if callback is None and progress:
        try:
            from tqdm.auto import tqdm
        except ImportError:
            tqdm = None
        if tqdm is not None:
            values, _ = _doie.presets(task, method, _settings(settings), agent, profile)
            total = values["run.episodes"]
            if episodes is not None:
                total = episodes
            bar = tqdm(total=total, desc=f"{task} / {method} / seed {seed}", unit="ep")

            def callback(row: dict) -> None:
                bar.update(1)
                bar.set_postfix(eval_return=row["eval_return"], refresh=False)

    try:
        path, summary, notes = _doie.train(
            task,
            method,
            seed,
            None if out is None else os.fspath(out),
            _settings(settings),
            callback,
            episodes,
            agent,
            profile,
            force,
        )
    finally:
        if bar is not None:
            bar.close()
    _warn(notes)
    return RunResult(Path(path), json.loads(summary))


def _settings(settings: Optional[Mapping[str, Any]]) -> Optional[dict]:
    if settings is None:
        return None
    if not isinstance(settings, Mapping):
        raise TypeError(
            f"settings must be a mapping such as {{'explore.doie.d0': 0.1}}, got {type(settings).__name__}"
        )
    return dict(settings)


def _warn(notes) -> None:
    for note in notes:
        warnings.warn(f"doie: {note}", FutureWarning, stacklevel=3)


try:  # Gymnasium is optional: the environments are registered when it is installed.
    import gymnasium as _gymnasium  # noqa: F401
except ImportError:  # pragma: no cover - depends on the environment
    pass
else:
    from . import envs as _envs

    _envs.register_all()
