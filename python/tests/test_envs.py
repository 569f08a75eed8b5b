"""The Gymnasium environments: Gymnasium's checker, and the dynamics of `doie rollout`."""

import os
import subprocess
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="gymnasium is not installed: the environment tests were skipped")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import doie  # noqa: E402,F401  (registers the environments)
from conftest import read_csv, run_cli, write_csv  # noqa: E402

IDS = ["doie/PointMaze-v0", "doie/MountainCar-v0"]
MUJOCO_IDS = ["doie/Pendulum-v0", "doie/Acrobot-v0", "doie/BallInCup-v0", "doie/Hopper-v0"]


def registered():
    return IDS + (MUJOCO_IDS if doie.has_mujoco() else [])


@pytest.mark.parametrize("env_id", registered())
def test_check_env_passes_with_warnings_as_errors(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_episode_limits_come_from_the_presets_once():
    assert gym.spec("doie/MountainCar-v0").max_episode_steps == 80
    assert doie.presets("mountaincar", "doie")["env.max_episode_steps"] == 80
    env = gym.make("doie/MountainCar-v0")
    env.reset(seed=0)
    for t in range(1, 200):
        _, _, term, trunc, _ = env.step(np.zeros(1))
        if term or trunc:
            break
    assert (t, term, trunc) == (80, False, True), "cut by Gymnasium's TimeLimit at 80 steps, once"


def test_spaces_and_seeding():
    env = gym.make("doie/PointMaze-v0")
    assert env.observation_space.shape == (2,) and env.action_space.shape == (2,)
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    np.testing.assert_array_equal(a, b)
    c, _ = env.reset()
    d, _ = env.reset()
    assert not np.array_equal(c, d), "later resets draw their seeds from np_random"
    with pytest.raises(ValueError, match="action has 3 components"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))


ROLLOUTS = [("doie/PointMaze-v0", "pointmaze", 60), ("doie/MountainCar-v0", "mountaincar", 90)]
MUJOCO_ROLLOUTS = [("doie/Pendulum-v0", "pendulum", 40), ("doie/Hopper-v0", "hopper", 40)]


@pytest.mark.parametrize("env_id,task,steps", ROLLOUTS + (MUJOCO_ROLLOUTS if doie.has_mujoco() else []))
def test_rollout_matches_doie_rollout_bit_for_bit(doie_bin, tmp_path, env_id, task, steps):
    if task in {t for _, t, _ in MUJOCO_ROLLOUTS} and os.environ.get("DOIE_REQUIRE_PYTHON") != "1":
        probe = subprocess.run([str(doie_bin), "rollout", "--task", task, "--actions", os.devnull], capture_output=True, text=True)
        if "is not available" in probe.stderr:
            pytest.skip(f"{doie_bin} has no MuJoCo tasks: the {task} rollout comparison was skipped")
    env = gym.make(env_id)
    rng = np.random.default_rng(3)
    actions = rng.uniform(env.action_space.low, env.action_space.high, (steps, env.action_space.shape[0]))
    write_csv(tmp_path / "a.csv", actions)
    rows = read_csv(run_cli(doie_bin, "rollout", "--task", task, "--actions", tmp_path / "a.csv", "--seed", 11))
    obs, _ = env.reset(seed=11)
    got = []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        got.append([*obs, r, term, trunc])
        if term or trunc:
            break
    assert len(got) == len(rows) - 1, "the episodes end at the same step"
    for mine, theirs in zip(got, rows[1:]):
        n = len(mine) - 2
        assert [float(x) for x in theirs[1 : n + 1]] == mine[:n]
        assert [theirs[-2], theirs[-1]] == [str(mine[-2]).lower(), str(mine[-1]).lower()]


def test_start_state_option(doie_bin, tmp_path):
    env = gym.make("doie/PointMaze-v0")
    obs, _ = env.reset(seed=0, options={"state": [1.25, 2.5]})
    write_csv(tmp_path / "a.csv", [[0.5, -0.25]])
    rows = read_csv(run_cli(doie_bin, "rollout", "--task", "pointmaze", "--actions", tmp_path / "a.csv", "--start", "1.25,2.5"))
    o, *_ = env.step(np.array([0.5, -0.25]))
    assert [float(x) for x in rows[1][1:3]] == list(o)
    with pytest.raises(ValueError, match="env.*settings only"):
        doie.Task("pointmaze", {"explore.doie.d0": 1.0})
