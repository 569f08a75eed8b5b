//! TD3 (Fujimoto et al. 2018) as the DOIE authors released it (`rbfdqn/TD3.py`, hyper
//! file `40_TD3.hyper`), the paper's second base agent (its figure 8).
//!
//! Networks: twin critics `(S + A) -> H (x critic_layers) -> 1` and an actor
//! `S -> H -> H -> A` with ReLU hidden layers, tanh times the action bound; PyTorch's
//! default initialisation; targets for all three, Polyak-averaged after every update.
//! One update, as released:
//!
//! 1. rewards clipped, then the explorer's reward shaping and bootstrap bonus;
//! 2. the target action `a' = clip(mu'(s') + clip(N(0, policy_noise^2), +-noise_clip),
//!    +-bound)`; the bootstrap value `min(Q1'(s', a'), Q2'(s', a'))` (plus the explorer's
//!    value bias), made optimistic by the explorer at `(s', a')`: one candidate per
//!    state. DOIE's blend is monotone in `Q`, so blending the minimum is blending both
//!    critics and taking the minimum, as the paper describes;
//! 3. both critics regress on `y = r + gamma (1 - terminal) (value + bonus)`, loss the
//!    sum of the two mean squared errors, one RMSprop step for both;
//! 4. the actor ascends `Q1(s, mu(s))` of the updated critic (no delay: every update),
//!    RMSprop with its own learning rate;
//! 5. the explorer trains on the batch.
//!
//! Actions come from the actor in training and evaluation alike; acting-time optimism
//! has no effect on a policy network (the paper, section 4), so the explorer is not
//! asked for it.

mod checkpoint;
#[cfg(test)]
mod tests;

use std::io::{self, Read, Write};
use std::time::Instant;

use super::{Agent, UpdateStats};
use crate::explore::{Candidates, Explorer, Phase};
use crate::nn::{init, Activation, Mlp, MlpWork, RmsProp};
use crate::replay::Batch;
use crate::rng::Rng;

/// TD3 hyperparameters (defaults: the release's `40_TD3.hyper`).
#[derive(Debug, Clone, PartialEq)]
pub struct Td3Config {
    /// State dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Action bound per dimension (actions in `[-bound, bound]`).
    pub action_bound: Vec<f32>,
    /// Hidden width H (512).
    pub hidden: usize,
    /// Hidden layers of each critic (3).
    pub critic_layers: usize,
    /// Critics' learning rate (RMSprop, 2.5e-4).
    pub lr_critic: f32,
    /// Actor's learning rate (RMSprop, 1e-4).
    pub lr_actor: f32,
    /// Polyak rate (0.005).
    pub tau: f32,
    /// Discount (0.99).
    pub gamma: f32,
    /// Reward clip (20).
    pub reward_clip: f32,
    /// Standard deviation of the target policy noise (0.2).
    pub policy_noise: f32,
    /// Clip of the target policy noise (0.5).
    pub noise_clip: f32,
    /// Batch size (256).
    pub batch_size: usize,
    /// Seed of the initialisation and the target-noise stream.
    pub seed: u64,
}

impl Td3Config {
    /// The release's settings for the given dimensions and bounds.
    pub fn release(obs_dim: usize, act_dim: usize, action_bound: Vec<f32>, seed: u64) -> Self {
        Td3Config {
            obs_dim,
            act_dim,
            action_bound,
            hidden: 512,
            critic_layers: 3,
            lr_critic: 2.5e-4,
            lr_actor: 1e-4,
            tau: 0.005,
            gamma: 0.99,
            reward_clip: 20.0,
            policy_noise: 0.2,
            noise_clip: 0.5,
            batch_size: 256,
            seed,
        }
    }

    /// Checks every field; the error names the field, its value and what is allowed.
    pub fn validate(&self) -> Result<(), Td3ConfigError> {
        let bad = |field: &'static str, value: String, allowed: &'static str| {
            Err(Td3ConfigError {
                field,
                value,
                allowed,
            })
        };
        let pos = |field: &'static str, v: f32| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                bad(field, v.to_string(), "finite and > 0")
            }
        };
        for (field, n) in [
            ("obs_dim", self.obs_dim),
            ("act_dim", self.act_dim),
            ("hidden", self.hidden),
            ("critic_layers", self.critic_layers),
            ("batch_size", self.batch_size),
        ] {
            if n == 0 {
                return bad(field, "0".into(), "at least 1");
            }
        }
        if self.action_bound.len() != self.act_dim
            || !self.action_bound.iter().all(|b| b.is_finite() && *b > 0.0)
        {
            return bad(
                "action_bound",
                format!("{:?}", self.action_bound),
                "act_dim finite positive values",
            );
        }
        pos("lr_critic", self.lr_critic)?;
        pos("lr_actor", self.lr_actor)?;
        for (field, v) in [("tau", self.tau), ("gamma", self.gamma)] {
            if !(0.0..=1.0).contains(&v) {
                return bad(field, v.to_string(), "in [0, 1]");
            }
        }
        if self.reward_clip.is_nan() || self.reward_clip <= 0.0 {
            return bad("reward_clip", self.reward_clip.to_string(), "> 0");
        }
        for (field, v) in [
            ("policy_noise", self.policy_noise),
            ("noise_clip", self.noise_clip),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, v.to_string(), "finite and >= 0");
            }
        }
        Ok(())
    }
}

/// An invalid [`Td3Config`] field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid TD3 setting {field} = {value}: allowed {allowed}")]
pub struct Td3ConfigError {
    /// Field name.
    pub field: &'static str,
    /// Offending value.
    pub value: String,
    /// What is allowed.
    pub allowed: &'static str,
}

/// Buffers of one batch capacity.
#[derive(Debug, Clone)]
struct Work {
    cap: usize,
    c1: MlpWork,
    c2: MlpWork,
    actor: MlpWork,
    /// `cap * (S + A)` critic inputs.
    sa: Vec<f32>,
    /// `cap * A` actions.
    act: Vec<f32>,
    q1: Vec<f32>,
    q2: Vec<f32>,
    y: Vec<f32>,
    rewards: Vec<f32>,
    bonus: Vec<f32>,
    d1: Vec<f32>,
    d2: Vec<f32>,
    /// `cap * (S + A)` gradient of Q1 with respect to its input.
    d_sa: Vec<f32>,
    /// `cap * A` gradient with respect to the actor's tanh output.
    d_act: Vec<f32>,
}

impl Work {
    fn new(critic: &Mlp, actor: &Mlp, cap: usize, s: usize, a: usize) -> Self {
        Work {
            cap,
            c1: critic.work(cap),
            c2: critic.work(cap),
            actor: actor.work(cap),
            sa: vec![0.0; cap * (s + a)],
            act: vec![0.0; cap * a],
            q1: vec![0.0; cap],
            q2: vec![0.0; cap],
            y: vec![0.0; cap],
            rewards: vec![0.0; cap],
            bonus: vec![0.0; cap],
            d1: vec![0.0; cap],
            d2: vec![0.0; cap],
            d_sa: vec![0.0; cap * (s + a)],
            d_act: vec![0.0; cap * a],
        }
    }
}

/// One network's parameters, target, gradient and optimiser.
#[derive(Debug, Clone)]
struct Net {
    p: Vec<f32>,
    t: Vec<f32>,
    g: Vec<f32>,
    opt: RmsProp,
}

impl Net {
    fn new(mlp: &Mlp, rng: &mut Rng, lr: f32) -> Self {
        let mut p = vec![0.0; mlp.n_params()];
        for l in mlp.layers() {
            init::torch_default(rng, l, &mut p);
        }
        Net {
            t: p.clone(),
            g: vec![0.0; p.len()],
            opt: RmsProp::new(p.len(), lr),
            p,
        }
    }
}

/// The TD3 agent.
pub struct Td3 {
    cfg: Td3Config,
    critic: Mlp,
    actor: Mlp,
    c1: Net,
    c2: Net,
    pi: Net,
    noise_rng: Rng,
    /// The update's buffers (taken out while an update runs, so the helpers can
    /// borrow the agent; never reallocated below the batch capacity).
    work: Option<Work>,
    /// The action's buffers (one state).
    one: Option<Work>,
    /// Gradient of the critic's parameters in the actor's pass (not used).
    scratch: Vec<f32>,
    updates: u64,
}

impl std::fmt::Debug for Td3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Td3")
            .field("cfg", &self.cfg)
            .field("updates", &self.updates)
            .finish()
    }
}

/// Which parameters a forward pass uses.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Which {
    Online,
    Target,
}

impl Td3 {
    /// Builds the networks with PyTorch's default initialisation, rejecting an invalid
    /// configuration.
    pub fn try_new(cfg: Td3Config) -> Result<Self, Td3ConfigError> {
        cfg.validate()?;
        let (s, a, h) = (cfg.obs_dim, cfg.act_dim, cfg.hidden);
        let mut sizes = vec![s + a];
        sizes.extend(std::iter::repeat_n(h, cfg.critic_layers));
        sizes.push(1);
        let critic = Mlp::new(&sizes, Activation::Relu, Activation::Identity);
        let actor = Mlp::new(&[s, h, h, a], Activation::Relu, Activation::Tanh);
        let mut rng = crate::rng::stream(cfg.seed, "td3-init");
        let c1 = Net::new(&critic, &mut rng, cfg.lr_critic);
        let c2 = Net::new(&critic, &mut rng, cfg.lr_critic);
        let pi = Net::new(&actor, &mut rng, cfg.lr_actor);
        Ok(Td3 {
            work: Some(Work::new(&critic, &actor, cfg.batch_size, s, a)),
            one: Some(Work::new(&critic, &actor, 1, s, a)),
            noise_rng: crate::rng::stream(cfg.seed, "td3-target-noise"),
            scratch: vec![0.0; c1.p.len()],
            critic,
            actor,
            c1,
            c2,
            pi,
            updates: 0,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &Td3Config {
        &self.cfg
    }

    /// Updates done.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The actor's actions `bound * tanh(.)` of `n` states into `w.act`.
    fn actions(&self, which: Which, x: &[f32], n: usize, w: &mut Work) {
        let p = if which == Which::Online {
            &self.pi.p
        } else {
            &self.pi.t
        };
        let out = self.actor.forward(p, x, n, &mut w.actor, None);
        let d = self.cfg.act_dim;
        for (o, t) in w.act[..n * d].chunks_exact_mut(d).zip(out.chunks_exact(d)) {
            for ((oo, &tt), &b) in o.iter_mut().zip(t).zip(&self.cfg.action_bound) {
                *oo = tt * b;
            }
        }
    }

    /// `w.sa` = rows `concat(s_j, a_j)` of `n` states and the actions in `acts`.
    fn concat(&self, x: &[f32], acts: &[f32], n: usize, sa: &mut [f32]) {
        let (s, a) = (self.cfg.obs_dim, self.cfg.act_dim);
        for j in 0..n {
            sa[j * (s + a)..j * (s + a) + s].copy_from_slice(&x[j * s..(j + 1) * s]);
            sa[j * (s + a) + s..(j + 1) * (s + a)].copy_from_slice(&acts[j * a..(j + 1) * a]);
        }
    }

    /// The update's buffers, grown once for a larger batch than configured.
    fn take_work(&mut self, n: usize) -> Work {
        match self.work.take() {
            Some(w) if w.cap >= n => w,
            _ => {
                let (s, a) = (self.cfg.obs_dim, self.cfg.act_dim);
                Work::new(&self.critic, &self.actor, n, s, a)
            }
        }
    }

    /// Both critics of `n` rows of `w.sa` with the given parameters, plus `bias`, into
    /// `w.q1`, `w.q2`.
    fn critics(&self, which: Which, n: usize, bias: f32, w: &mut Work) {
        let (p1, p2) = match which {
            Which::Online => (&self.c1.p, &self.c2.p),
            Which::Target => (&self.c1.t, &self.c2.t),
        };
        let sa = &w.sa[..n * (self.cfg.obs_dim + self.cfg.act_dim)];
        let critic = &self.critic;
        // The two critics are independent: side by side on two threads (each its own
        // workspace, so the same bits either way).
        let one = |p: &[f32], cw: &mut MlpWork, q: &mut [f32]| {
            let o = critic.forward(p, sa, n, cw, None);
            for (q, &o) in q[..n].iter_mut().zip(o) {
                *q = o + bias;
            }
        };
        let (c1, c2, q1, q2) = (&mut w.c1, &mut w.c2, &mut w.q1, &mut w.q2);
        crate::nn::parallel::both(|| one(p1, c1, q1), || one(p2, c2, q2));
    }

    fn update_step(&mut self, batch: &Batch, explorer: &mut dyn Explorer) -> UpdateStats {
        let n = batch.size;
        if n == 0 {
            return UpdateStats::default();
        }
        let (s, a) = (self.cfg.obs_dim, self.cfg.act_dim);
        assert_eq!((batch.obs_dim, batch.act_dim), (s, a), "batch dimensions");
        let mut w = self.take_work(n);
        let c = &self.cfg;
        let (clip, gamma, tau) = (c.reward_clip, c.gamma, c.tau);
        let (policy_noise, noise_clip) = (c.policy_noise, c.noise_clip);
        // 1. Rewards and bonus.
        for (r, &b) in w.rewards[..n].iter_mut().zip(&batch.rewards[..n]) {
            *r = b.clamp(-clip, clip);
        }
        explorer.shape_rewards(batch, &mut w.rewards[..n]);
        w.bonus[..n].fill(0.0);
        let has_bonus = explorer.bootstrap_bonus(batch, &mut w.bonus[..n]);
        // 2. Target action with clipped noise, target value, optimism.
        let next = &batch.next_states[..n * s];
        self.actions(Which::Target, next, n, &mut w);
        for (i, v) in w.act[..n * a].iter_mut().enumerate() {
            let noise = (crate::rng::normal(&mut self.noise_rng) as f32 * policy_noise)
                .clamp(-noise_clip, noise_clip);
            let b = self.cfg.action_bound[i % a];
            *v = (*v + noise).clamp(-b, b);
        }
        let mut sa = std::mem::take(&mut w.sa);
        self.concat(next, &w.act, n, &mut sa);
        w.sa = sa;
        let bias = explorer.value_bias();
        self.critics(Which::Target, n, bias, &mut w);
        for j in 0..n {
            w.y[j] = w.q1[j].min(w.q2[j]);
        }
        let mut explore_seconds = 0.0;
        if explorer.is_optimistic(Phase::Bootstrap) {
            let t0 = Instant::now();
            let cands = Candidates {
                n,
                k: 1,
                obs_dim: s,
                act_dim: a,
                states: next,
                actions: &w.act[..n * a],
                keys: batch.slots.get(..n),
            };
            explorer.optimistic_values(Phase::Bootstrap, &cands, &mut w.y[..n]);
            explore_seconds = t0.elapsed().as_secs_f64();
        }
        for j in 0..n {
            let v = w.y[j] + if has_bonus { w.bonus[j] } else { 0.0 };
            w.y[j] = w.rewards[j] + gamma * (1.0 - batch.terminals[j]) * v;
        }
        // 3. Critics at (s, a).
        let states = &batch.states[..n * s];
        let mut sa = std::mem::take(&mut w.sa);
        self.concat(states, &batch.actions[..n * a], n, &mut sa);
        w.sa = sa;
        self.critics(Which::Online, n, bias, &mut w);
        let l1 = crate::nn::mse(&w.q1[..n], &w.y[..n], &mut w.d1[..n]);
        let l2 = crate::nn::mse(&w.q2[..n], &w.y[..n], &mut w.d2[..n]);
        let mean_q = w.q1[..n].iter().map(|&q| f64::from(q)).sum::<f64>() / n as f64;
        let sa_len = n * (s + a);
        let (critic, sa) = (&self.critic, &w.sa[..sa_len]);
        let learn = |net: &mut Net, cw: &mut MlpWork, d: &[f32]| {
            critic.backward(&net.p, sa, n, cw, d, &mut net.g, None);
            net.opt.step(&mut net.p, &net.g);
        };
        let (c1, c2) = (&mut self.c1, &mut self.c2);
        let (w1, w2, d1, d2) = (&mut w.c1, &mut w.c2, &w.d1[..n], &w.d2[..n]);
        crate::nn::parallel::both(|| learn(c1, w1, d1), || learn(c2, w2, d2));
        // 4. Actor: ascend Q1(s, mu(s)) of the updated critic.
        self.actor_gradient(states, n, &mut w);
        self.pi.opt.step(&mut self.pi.p, &self.pi.g);
        // Polyak averaging of every target.
        for net in [&mut self.c1, &mut self.c2, &mut self.pi] {
            crate::nn::polyak(&mut net.t, &net.p, tau);
        }
        self.updates += 1;
        self.work = Some(w);
        // 5. Explorer training.
        explorer.train(batch);
        UpdateStats {
            loss: l1 + l2,
            mean_q,
            explore_seconds,
        }
    }

    /// The actor's loss `-mean_j Q1(s_j, mu(s_j))` and its gradient into `self.pi.g`.
    fn actor_gradient(&mut self, states: &[f32], n: usize, w: &mut Work) -> f64 {
        let (s, a) = (self.cfg.obs_dim, self.cfg.act_dim);
        self.actions(Which::Online, states, n, w);
        let mut sa = std::mem::take(&mut w.sa);
        self.concat(states, &w.act, n, &mut sa);
        w.sa = sa;
        let sa_len = n * (s + a);
        let q = self
            .critic
            .forward(&self.c1.p, &w.sa[..sa_len], n, &mut w.c1, None);
        let loss = -q.iter().map(|&v| f64::from(v)).sum::<f64>() / n as f64;
        w.d1[..n].fill(-1.0 / n as f32);
        self.critic.backward(
            &self.c1.p,
            &w.sa[..sa_len],
            n,
            &mut w.c1,
            &w.d1[..n],
            &mut self.scratch,
            Some(&mut w.d_sa[..sa_len]),
        );
        for j in 0..n {
            for i in 0..a {
                // d action / d tanh output = bound.
                w.d_act[j * a + i] = w.d_sa[j * (s + a) + s + i] * self.cfg.action_bound[i];
            }
        }
        self.actor.backward(
            &self.pi.p,
            states,
            n,
            &mut w.actor,
            &w.d_act[..n * a],
            &mut self.pi.g,
            None,
        );
        loss
    }
}

impl Agent for Td3 {
    fn name(&self) -> &str {
        "td3"
    }

    fn act(
        &mut self,
        obs: &[f32],
        _explorer: &mut dyn Explorer,
        _phase: Phase,
        action: &mut [f32],
    ) {
        assert_eq!(obs.len(), self.cfg.obs_dim, "observation length");
        let d = self.cfg.act_dim;
        let mut one = self
            .one
            .take()
            .expect("the action buffers are back after each act");
        self.actions(Which::Online, obs, 1, &mut one);
        action.copy_from_slice(&one.act[..d]);
        self.one = Some(one);
    }

    /// The actor's action and the first critic's value of it (with the value bias in
    /// acting), made optimistic by the explorer in that phase.
    fn greedy(
        &mut self,
        obs: &[f32],
        explorer: &mut dyn Explorer,
        phase: Phase,
        action: &mut [f32],
    ) -> Option<f32> {
        self.act(obs, explorer, phase, action);
        let (s, d) = (self.cfg.obs_dim, self.cfg.act_dim);
        let mut one = self
            .one
            .take()
            .expect("the action buffers are back after each act");
        let mut sa = std::mem::take(&mut one.sa);
        self.concat(obs, action, 1, &mut sa);
        one.sa = sa;
        let bias = if phase == Phase::Act {
            explorer.value_bias()
        } else {
            0.0
        };
        self.critics(Which::Online, 1, bias, &mut one);
        let mut q = [one.q1[0]];
        self.one = Some(one);
        if explorer.is_optimistic(phase) {
            let cands = Candidates {
                n: 1,
                k: 1,
                obs_dim: s,
                act_dim: d,
                states: obs,
                actions: action,
                keys: None,
            };
            explorer.optimistic_values(phase, &cands, &mut q);
        }
        Some(q[0])
    }

    fn update(&mut self, batch: &Batch, explorer: &mut dyn Explorer) -> UpdateStats {
        self.update_step(batch, explorer)
    }

    fn save(&self, w: &mut dyn Write) -> io::Result<()> {
        self.write_checkpoint(w)
    }

    fn load(&mut self, r: &mut dyn Read) -> io::Result<()> {
        self.read_checkpoint(r)
    }
}
