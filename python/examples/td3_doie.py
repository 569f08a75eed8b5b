"""A cleanrl-style TD3 (one file, PyTorch) on doie/PointMaze-v0, with DOIE added.

The lines marked `# DOIE` are all it takes: a knownness module built from the run's
settings, fed every episode's state-actions, and the critics' bootstrap value made
optimistic where the next state-action is unknown (Q+ = k Q + (1 - k) Q_max), as
doie's own TD3 does. Everything else is plain TD3 (Fujimoto et al. 2018).

    pip install ./python[gym] torch
    python python/examples/td3_doie.py --episodes 20
    python python/examples/td3_doie.py --episodes 20 --no-doie   # plain TD3
"""

import argparse
import random
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

import doie  # registers doie/PointMaze-v0 and doie/MountainCar-v0
import doie.torch as dt


def parse_args():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env-id", default="doie/PointMaze-v0")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--updates-per-episode", type=int, default=50)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--learning-starts", type=int, default=500, help="random steps first")
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--tau", type=float, default=0.005)
    p.add_argument("--exploration-noise", type=float, default=0.1)
    p.add_argument("--policy-noise", type=float, default=0.2)
    p.add_argument("--noise-clip", type=float, default=0.5)
    p.add_argument("--policy-frequency", type=int, default=2)
    p.add_argument("--no-doie", action="store_true", help="plain TD3")
    return p.parse_args()


class QNetwork(nn.Module):
    def __init__(self, obs_dim, act_dim):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(obs_dim + act_dim, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 1))

    def forward(self, s, a):
        return self.net(torch.cat([s, a], 1))


class Actor(nn.Module):
    def __init__(self, obs_dim, act_dim, low, high):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(obs_dim, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, act_dim), nn.Tanh())
        self.register_buffer("scale", torch.tensor((high - low) / 2, dtype=torch.float32))
        self.register_buffer("bias", torch.tensor((high + low) / 2, dtype=torch.float32))

    def forward(self, s):
        return self.net(s) * self.scale + self.bias


def main():
    args = parse_args()
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    env = gym.make(args.env_id)
    task = env.unwrapped.task_name
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    low, high = env.action_space.low, env.action_space.high

    use_doie = not args.no_doie
    settings = doie.presets(task, "doie")  # DOIE: the paper's settings for this task
    kn = doie.Knownness(task, "doie") if use_doie else None  # DOIE
    q_max = next(v for k, v in settings.items() if k.endswith(".q_max"))  # DOIE: PointMaze's constant Q_max

    actor = Actor(obs_dim, act_dim, low, high)
    qf1, qf2 = QNetwork(obs_dim, act_dim), QNetwork(obs_dim, act_dim)
    actor_t, qf1_t, qf2_t = Actor(obs_dim, act_dim, low, high), QNetwork(obs_dim, act_dim), QNetwork(obs_dim, act_dim)
    actor_t.load_state_dict(actor.state_dict())
    qf1_t.load_state_dict(qf1.state_dict())
    qf2_t.load_state_dict(qf2.state_dict())
    q_opt = torch.optim.Adam(list(qf1.parameters()) + list(qf2.parameters()), lr=3e-4)
    a_opt = torch.optim.Adam(actor.parameters(), lr=3e-4)

    buf_s, buf_a, buf_r, buf_s2, buf_d = [], [], [], [], []
    steps, updates, start = 0, 0, time.time()
    obs, _ = env.reset(seed=args.seed)
    for episode in range(1, args.episodes + 1):
        ep_s, ep_a, ret, success = [], [], 0.0, False
        done = False
        while not done:
            if steps < args.learning_starts:
                action = env.action_space.sample()
            else:
                with torch.no_grad():
                    action = actor(torch.tensor(obs, dtype=torch.float32)[None])[0].numpy()
                action = np.clip(action + np.random.normal(0, args.exploration_noise * (high - low) / 2), low, high)
            obs2, r, term, trunc, info = env.step(action)
            buf_s.append(obs), buf_a.append(action), buf_r.append(r), buf_s2.append(obs2), buf_d.append(float(term))
            ep_s.append(obs), ep_a.append(action)
            ret += r
            success |= info["is_success"]
            obs, steps, done = obs2, steps + 1, term or trunc
        obs, _ = env.reset()
        if use_doie:
            kn.observe(np.asarray(ep_s), np.asarray(ep_a))  # DOIE: the episode's state-actions

        if steps >= args.learning_starts:
            S, A, R = (torch.tensor(np.asarray(x), dtype=torch.float32) for x in (buf_s, buf_a, buf_r))
            S2, D = (torch.tensor(np.asarray(x), dtype=torch.float32) for x in (buf_s2, buf_d))
            for _ in range(args.updates_per_episode):
                idx = torch.randint(0, len(S), (args.batch_size,))
                s, a, r, s2, d = S[idx], A[idx], R[idx], S2[idx], D[idx]
                with torch.no_grad():
                    noise = (torch.randn_like(a) * args.policy_noise).clamp(-args.noise_clip, args.noise_clip)
                    a2 = (actor_t(s2) + noise * actor.scale).clamp(torch.tensor(low), torch.tensor(high)).float()
                    next_q = torch.min(qf1_t(s2, a2), qf2_t(s2, a2)).view(-1)
                    if use_doie:
                        k = dt.knownness(kn, s2, a2)  # DOIE: how known (s', a') is
                        next_q = dt.optimistic(next_q, k, q_max)  # DOIE: Q+ = k Q + (1 - k) Q_max
                    y = r + args.gamma * (1 - d) * next_q
                q_loss = F.mse_loss(qf1(s, a).view(-1), y) + F.mse_loss(qf2(s, a).view(-1), y)
                q_opt.zero_grad()
                q_loss.backward()
                q_opt.step()
                updates += 1
                if updates % args.policy_frequency == 0:
                    a_loss = -qf1(s, actor(s)).mean()
                    a_opt.zero_grad()
                    a_loss.backward()
                    a_opt.step()
                    for net, tgt in ((actor, actor_t), (qf1, qf1_t), (qf2, qf2_t)):
                        for p, tp in zip(net.parameters(), tgt.parameters()):
                            tp.data.mul_(1 - args.tau).add_(args.tau * p.data)
        known = f", covering set {kn.covering_points}" if use_doie else ""
        print(f"episode {episode:3d}: steps {steps:5d}, return {ret:.1f}, success {int(success)}, "
              f"updates {updates}{known}, {time.time() - start:.1f} s", flush=True)


if __name__ == "__main__":
    main()
