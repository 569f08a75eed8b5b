"""dm_control's side of doie's MuJoCo checks (run with `.venv/bin/python`, which
`scripts/setup-mujoco` creates with dm-control==1.0.50 and mujoco==3.17.0).

    dmc_reference.py rollout JOBS   JOBS: JSON list of {domain, task, seed, steps,
                                    action_seed, scale, repeat[, qpos, qvel]}; prints a JSON list of results
    dmc_reference.py bench JOBS     JOBS: JSON list of {domain, task, steps, repeats};
                                    prints a JSON list of timings
    dmc_reference.py settle JOBS    JOBS: JSON list of {domain, task, resets, steps};
                                    prints, per job, how many seeded resets still
                                    reward after `steps` zero actions

A rollout resets `suite.load(domain, task, task_kwargs={'random': seed})` (then, if
given, places it at qpos/qvel), records the initial qpos and qvel, draws `steps` actions uniformly from `scale` times the action
bounds (NumPy RandomState(action_seed)), plays each `repeat` times in a row (frame
skip: rewards summed, last observation kept) and records every flat observation and
reward. Initial state and actions are also given as IEEE-754 bit patterns (u64) so
the Rust side starts from exactly the same numbers.
"""

import json
import os
import struct
import sys
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
from dm_control import suite  # noqa: E402


def bits(values):
    return [struct.unpack("<Q", struct.pack("<d", float(v)))[0] for v in np.ravel(values)]


def flat(observation):
    return np.concatenate([np.ravel(v) for v in observation.values()]).tolist()


def action_sequence(env, steps, action_seed, scale):
    spec = env.action_spec()
    rs = np.random.RandomState(action_seed)
    return rs.uniform(scale * spec.minimum, scale * spec.maximum, size=(steps,) + spec.shape)


def rollout(job):
    env = suite.load(job["domain"], job["task"], task_kwargs={"random": job["seed"]})
    ts = env.reset()
    physics = env.physics
    if "qpos" in job:
        # Start from a given state instead (e.g. in the rewarding region), set the way a
        # reset sets it: inside reset_context, which ends with dm_control's after_reset.
        with physics.reset_context():
            physics.data.qpos[:] = job["qpos"]
            physics.data.qvel[:] = job["qvel"]
        ts = ts._replace(observation=env.task.get_observation(physics))
    out = {
        "job": job,
        "qpos_bits": bits(physics.data.qpos),
        "qvel_bits": bits(physics.data.qvel),
        "obs0": flat(ts.observation),
        "actions_bits": [],
        "obs": [],
        "obs_bits": [],
        "rewards": [],
    }
    for a in action_sequence(env, job["steps"], job["action_seed"], job["scale"]):
        reward = 0.0
        for _ in range(job.get("repeat", 1)):
            ts = env.step(a)
            reward += float(ts.reward)
        out["actions_bits"].append(bits(a))
        out["obs"].append(flat(ts.observation))
        out["obs_bits"].append(bits(flat(ts.observation)))
        out["rewards"].append(reward)
    return out


def bench(job):
    env = suite.load(
        job["domain"], job["task"], task_kwargs={"random": 0, "time_limit": float("inf")}
    )
    env.reset()
    steps, repeats = job["steps"], job["repeats"]
    actions = action_sequence(env, steps, 1, 1.0)
    blocks = []
    for r in range(repeats + 1):  # the first block is a warm-up
        start = time.perf_counter()
        for a in actions:
            env.step(a)
        if r > 0:
            blocks.append((time.perf_counter() - start) / steps)
    physics = env.physics
    physics.set_control(np.zeros(env.action_spec().shape))
    phys_blocks = []
    for r in range(repeats + 1):
        start = time.perf_counter()
        for _ in range(steps):
            physics.step()
        if r > 0:
            phys_blocks.append((time.perf_counter() - start) / steps)
    # physics.step() is one physics step; a control step is n_sub_steps of them.
    n_sub = int(round(env.control_timestep() / physics.timestep()))
    return {
        "job": job,
        "env_step_median_s": float(np.median(blocks)),
        "env_step_min_s": float(np.min(blocks)),
        "physics_step_median_s": float(np.median(phys_blocks)),
        "n_sub_steps": n_sub,
    }


def settle(job):
    zero = None
    rewarding = 0
    for seed in range(job["resets"]):
        env = suite.load(job["domain"], job["task"], task_kwargs={"random": seed})
        env.reset()
        zero = np.zeros(env.action_spec().shape)
        reward = 0.0
        for _ in range(job["steps"]):
            reward = env.step(zero).reward
        rewarding += int(reward != 0.0)
    return {"job": job, "rewarding_after_settle": rewarding}


def main():
    modes = {"rollout": rollout, "bench": bench, "settle": settle}
    if len(sys.argv) != 3 or sys.argv[1] not in modes:
        sys.exit("usage: dmc_reference.py rollout|bench|settle JOBS_JSON")
    jobs = json.loads(sys.argv[2])
    run = modes[sys.argv[1]]
    json.dump([run(job) for job in jobs], sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
