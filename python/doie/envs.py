"""doie's tasks as Gymnasium environments.

``gymnasium.make("doie/PointMaze-v0")`` (after ``import doie``) builds the task as
``doie rollout`` does (the task preset, ``env.*`` settings through ``settings=``), the
same dynamics bit for bit. The episode limit is the registration's
``max_episode_steps`` (Gymnasium's ``TimeLimit``), taken from the task preset; the
Rust task itself has no limit, so episodes are not cut twice. A MuJoCo build also
registers ``doie/Pendulum-v0``, ``doie/Acrobot-v0``, ``doie/BallInCup-v0`` and
``doie/Hopper-v0`` (frame skip and the settling steps at reset from the presets).
"""

from __future__ import annotations

from typing import Any, Mapping, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _doie

#: Gymnasium id -> task name.
IDS = {
    "doie/PointMaze-v0": "pointmaze",
    "doie/MountainCar-v0": "mountaincar",
    "doie/Pendulum-v0": "pendulum",
    "doie/Acrobot-v0": "acrobot",
    "doie/BallInCup-v0": "ball_in_cup",
    "doie/Hopper-v0": "hopper",
}


class DoieEnv(gym.Env):
    """One of doie's tasks. ``reset(seed=s)`` seeds ``np_random`` and starts the task
    from seed ``s`` (as ``doie rollout --seed s``); ``reset()`` draws the task's seed
    from ``np_random``. ``options={"state": [...]}`` starts at that state (as
    ``doie rollout --start``). ``info`` holds ``is_success`` (goal reached)."""

    metadata = {"render_modes": []}

    def __init__(self, task: str, settings: Optional[Mapping[str, Any]] = None, render_mode=None):
        if render_mode is not None:
            raise ValueError(f"doie tasks do not render (render_mode={render_mode!r})")
        self.task_name = task
        self._task = _doie.Task(task, None if settings is None else dict(settings))
        spec = self._task.spec()
        self.spec_dict = spec
        obs_dim = spec["obs_dim"]
        # Without known bounds (the MuJoCo tasks): the range the agents read observations
        # in (float32), finite so that Box.sample() works.
        big = float(np.finfo(np.float32).max)
        low = np.full(obs_dim, -big) if spec["obs_low"] is None else np.asarray(spec["obs_low"], dtype=np.float64)
        high = np.full(obs_dim, big) if spec["obs_high"] is None else np.asarray(spec["obs_high"], dtype=np.float64)
        self.observation_space = spaces.Box(low=low, high=high, dtype=np.float64)
        self.action_space = spaces.Box(
            low=np.asarray(spec["action_low"], dtype=np.float64),
            high=np.asarray(spec["action_high"], dtype=np.float64),
            dtype=np.float64,
        )
        self.max_episode_steps = spec["max_episode_steps"]

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        task_seed = seed if seed is not None else int(self.np_random.integers(0, 2**63))
        obs = self._task.reset(task_seed)
        if options and "state" in options:
            obs = self._task.set_state([float(x) for x in options["state"]])
        return obs, {}

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        obs, reward, terminated, truncated, success = self._task.step(a)
        return obs, reward, terminated, truncated, {"is_success": success}


def register_all() -> None:
    """Registers the ids of the tasks this build can run (idempotent)."""
    available = dict(_doie.tasks())
    for env_id, task in IDS.items():
        if not available.get(task) or env_id in gym.registry:
            continue
        steps = _doie.Task(task).spec()["max_episode_steps"]
        gym.register(
            id=env_id,
            entry_point="doie.envs:DoieEnv",
            kwargs={"task": task},
            max_episode_steps=steps,
        )
