//! DDPG as `mrl` runs it for MEGA and OMEGA (`mrl/algorithms/continuous_off_policy.py`,
//! `DDPG`, with `protoge_config`): an actor and a critic of LayerNorm-GELU layers
//! ([`LnMlp`]), inputs through a running mean/std normaliser clipped to +-5, Adam, the
//! target clipped to a range, an L2 penalty on the actor's actions, gradient values
//! clipped, Polyak averaging of both targets every `target_every` updates.
//!
//! The agent is goal-blind: a goal-conditioned run gives it `concat(state, goal)` as
//! its observation (see [`crate::env::goal`] and [`crate::explore::omega`]); it is an
//! [`Agent`] like TD3, whose layout of the update it follows (one critic, no target
//! noise, no delay). The normaliser learns from the observations of training
//! episodes ([`Phase::Act`]), as `mrl`'s policy updates it when acting.
//!
//! One update:
//! 1. rewards, then the explorer's reward shaping and bootstrap bonus;
//! 2. `y = clip(r + gamma (1 - terminal) (Q'(s', mu'(s')) + bonus), target_clip)`;
//! 3. the critic regresses on `y` (MSE), gradient values clipped, one Adam step;
//! 4. the actor descends `-mean Q(s, mu(s)) + action_l2 mean((mu(s) / bound)^2)`,
//!    gradient values clipped, one Adam step;
//! 5. every `target_every` updates both targets move by Polyak `tau`;
//! 6. the explorer trains on the batch.

use std::io::{self, Read, Write};

use super::{Agent, UpdateStats};
use crate::explore::{Explorer, Phase};
use crate::nn::{Activation, Adam, LnMlp, LnMlpWork};
use crate::persist::{invalid, Decoder, Encoder};
use crate::replay::Batch;

/// DDPG hyperparameters (defaults: `mrl`'s `protoge_config`).
#[derive(Debug, Clone, PartialEq)]
pub struct DdpgConfig {
    /// Observation dimension (a goal-conditioned run's state plus goal).
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Action bound per dimension.
    pub action_bound: Vec<f32>,
    /// Hidden width (512).
    pub hidden: usize,
    /// Hidden layers of actor and critic (3).
    pub layers: usize,
    /// Actor's Adam learning rate (1e-3).
    pub lr_actor: f32,
    /// Critic's Adam learning rate (1e-3).
    pub lr_critic: f32,
    /// Discount (0.98).
    pub gamma: f32,
    /// Polyak rate (0.05).
    pub tau: f32,
    /// Polyak averaging every this many updates (40).
    pub target_every: u64,
    /// Weight of the actor's action L2 penalty (0.1).
    pub action_l2: f32,
    /// Targets clipped to this range (`(-1/(1-gamma), 0)`; `None`: no clipping).
    pub target_clip: Option<(f32, f32)>,
    /// Gradient values clipped to +-this (5; 0: none).
    pub grad_clip: f32,
    /// Normalised inputs clipped to +-this (5).
    pub obs_clip: f32,
    /// Scale of the critic head's orthogonal initialisation (`mrl`: 0.1; the actor's
    /// head is always 0.1).
    pub critic_head_scale: f32,
    /// Batch capacity the buffers are sized for.
    pub batch_size: usize,
    /// Seed of the initialisation.
    pub seed: u64,
}

impl DdpgConfig {
    /// `mrl`'s `protoge_config` for these dimensions.
    pub fn mrl(obs_dim: usize, act_dim: usize, action_bound: Vec<f32>, seed: u64) -> Self {
        DdpgConfig {
            obs_dim,
            act_dim,
            action_bound,
            hidden: 512,
            layers: 3,
            lr_actor: 1e-3,
            lr_critic: 1e-3,
            gamma: 0.98,
            tau: 0.05,
            target_every: 40,
            action_l2: 0.1,
            target_clip: Some((-50.0, 0.0)),
            grad_clip: 5.0,
            obs_clip: 5.0,
            critic_head_scale: 0.1,
            batch_size: 2000,
            seed,
        }
    }

    /// Checks every field; the error names it.
    pub fn validate(&self) -> Result<(), DdpgConfigError> {
        let bad = |field: &'static str, value: String, allowed: &'static str| {
            Err(DdpgConfigError {
                field,
                value,
                allowed,
            })
        };
        for (f, n) in [
            ("obs_dim", self.obs_dim),
            ("act_dim", self.act_dim),
            ("hidden", self.hidden),
            ("layers", self.layers),
            ("batch_size", self.batch_size),
        ] {
            if n == 0 {
                return bad(f, "0".into(), "at least 1");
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
        for (f, v) in [("lr_actor", self.lr_actor), ("lr_critic", self.lr_critic)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(f, v.to_string(), "finite and > 0");
            }
        }
        for (f, v) in [("gamma", self.gamma), ("tau", self.tau)] {
            if !(0.0..=1.0).contains(&v) {
                return bad(f, v.to_string(), "in [0, 1]");
            }
        }
        if self.target_every == 0 {
            return bad("target_every", "0".into(), "at least 1");
        }
        for (f, v) in [
            ("action_l2", self.action_l2),
            ("grad_clip", self.grad_clip),
            ("obs_clip", self.obs_clip),
            ("critic_head_scale", self.critic_head_scale),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(f, v.to_string(), "finite and >= 0");
            }
        }
        Ok(())
    }
}

/// An invalid [`DdpgConfig`] field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid DDPG setting {field} = {value}: allowed {allowed}")]
pub struct DdpgConfigError {
    /// Field name.
    pub field: &'static str,
    /// Offending value.
    pub value: String,
    /// What is allowed.
    pub allowed: &'static str,
}

/// Running mean and variance of the inputs (`mrl`'s `RunningMeanStd`), in `f64`.
#[derive(Debug, Clone, PartialEq)]
pub struct Normalizer {
    mean: Vec<f64>,
    var: Vec<f64>,
    count: f64,
    clip: f32,
}

impl Normalizer {
    /// Mean 0, variance 1, count 1e-4 (as `mrl`).
    pub fn new(dim: usize, clip: f32) -> Self {
        Normalizer {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
            clip,
        }
    }

    /// Adds one observation (inputs first clipped to +-200, as `mrl`).
    pub fn update(&mut self, x: &[f32]) {
        let total = self.count + 1.0;
        for ((m, v), &xi) in self.mean.iter_mut().zip(self.var.iter_mut()).zip(x) {
            let xi = f64::from(xi).clamp(-200.0, 200.0);
            let delta = xi - *m;
            let new_mean = *m + delta / total;
            let m2 = *v * self.count + delta * delta * self.count / total;
            *m = new_mean;
            *v = m2 / total;
        }
        self.count = total;
    }

    /// `clip((x - mean) / sqrt(var + 1e-8), +-clip)` of rows of `dim` values.
    pub fn apply(&self, x: &[f32], out: &mut [f32]) {
        let d = self.mean.len();
        let c = f64::from(self.clip);
        for (o, xi) in out.chunks_exact_mut(d).zip(x.chunks_exact(d)) {
            for (((oo, &v), m), var) in o.iter_mut().zip(xi).zip(&self.mean).zip(&self.var) {
                let v = f64::from(v).clamp(-200.0, 200.0);
                *oo = ((v - m) / (var + 1e-8).sqrt()).clamp(-c, c) as f32;
            }
        }
    }

    fn save(&self, e: &mut Encoder) {
        e.f64s(&self.mean);
        e.f64s(&self.var);
        e.f64(self.count);
    }

    fn load(&mut self, d: &mut Decoder<'_>) -> io::Result<()> {
        self.mean = d.f64s_of("the normaliser's means", self.mean.len())?;
        self.var = d.f64s_of("the normaliser's variances", self.var.len())?;
        self.count = d.f64()?;
        Ok(())
    }
}

#[derive(Debug, Clone)]
struct Net {
    p: Vec<f32>,
    t: Vec<f32>,
    g: Vec<f32>,
    opt: Adam,
}

impl Net {
    fn new(mlp: &LnMlp, rng: &mut crate::rng::Rng, head_scale: f32, lr: f32) -> Self {
        let mut p = vec![0.0; mlp.n_params()];
        mlp.init(rng, head_scale, &mut p);
        Net {
            t: p.clone(),
            g: vec![0.0; p.len()],
            opt: Adam::new(p.len(), lr),
            p,
        }
    }
}

#[derive(Debug, Clone)]
struct Work {
    cap: usize,
    critic: LnMlpWork,
    actor: LnMlpWork,
    x: Vec<f32>,
    x2: Vec<f32>,
    sa: Vec<f32>,
    act: Vec<f32>,
    q: Vec<f32>,
    y: Vec<f32>,
    rewards: Vec<f32>,
    bonus: Vec<f32>,
    dq: Vec<f32>,
    d_sa: Vec<f32>,
    d_act: Vec<f32>,
}

impl Work {
    fn new(critic: &LnMlp, actor: &LnMlp, cap: usize, s: usize, a: usize) -> Self {
        Work {
            cap,
            critic: critic.work(cap),
            actor: actor.work(cap),
            x: vec![0.0; cap * s],
            x2: vec![0.0; cap * s],
            sa: vec![0.0; cap * (s + a)],
            act: vec![0.0; cap * a],
            q: vec![0.0; cap],
            y: vec![0.0; cap],
            rewards: vec![0.0; cap],
            bonus: vec![0.0; cap],
            dq: vec![0.0; cap],
            d_sa: vec![0.0; cap * (s + a)],
            d_act: vec![0.0; cap * a],
        }
    }
}

/// The DDPG agent.
pub struct Ddpg {
    cfg: DdpgConfig,
    critic: LnMlp,
    actor: LnMlp,
    q: Net,
    pi: Net,
    norm: Normalizer,
    work: Option<Work>,
    scratch: Vec<f32>,
    updates: u64,
}

impl std::fmt::Debug for Ddpg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ddpg")
            .field("cfg", &self.cfg)
            .field("updates", &self.updates)
            .finish()
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Which {
    Online,
    Target,
}

fn clip_values(g: &mut [f32], c: f32) {
    if c > 0.0 {
        for v in g {
            *v = v.clamp(-c, c);
        }
    }
}

impl Ddpg {
    /// Builds the networks (`mrl`'s orthogonal initialisation, the heads scaled: the
    /// actor's by 0.1, the critic's by `critic_head_scale`).
    pub fn try_new(cfg: DdpgConfig) -> Result<Self, DdpgConfigError> {
        cfg.validate()?;
        let (s, a, h) = (cfg.obs_dim, cfg.act_dim, cfg.hidden);
        let hidden = std::iter::repeat_n(h, cfg.layers);
        let critic_sizes: Vec<usize> = std::iter::once(s + a)
            .chain(hidden.clone())
            .chain([1])
            .collect();
        let actor_sizes: Vec<usize> = std::iter::once(s).chain(hidden).chain([a]).collect();
        let critic = LnMlp::new(&critic_sizes, Activation::Identity);
        let actor = LnMlp::new(&actor_sizes, Activation::Tanh);
        let mut rng = crate::rng::stream(cfg.seed, "ddpg-init");
        let pi = Net::new(&actor, &mut rng, 0.1, cfg.lr_actor);
        let q = Net::new(&critic, &mut rng, cfg.critic_head_scale, cfg.lr_critic);
        Ok(Ddpg {
            work: Some(Work::new(&critic, &actor, cfg.batch_size, s, a)),
            scratch: vec![0.0; q.p.len()],
            norm: Normalizer::new(s, cfg.obs_clip),
            critic,
            actor,
            q,
            pi,
            updates: 0,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DdpgConfig {
        &self.cfg
    }

    fn take_work(&mut self, n: usize) -> Work {
        match self.work.take() {
            Some(w) if w.cap >= n => w,
            _ => Work::new(
                &self.critic,
                &self.actor,
                n,
                self.cfg.obs_dim,
                self.cfg.act_dim,
            ),
        }
    }

    /// Actions `bound * tanh(.)` of `n` normalised inputs in `x` into `w.act`.
    fn actions(&self, which: Which, x: &[f32], n: usize, w: &mut Work) {
        let p = if which == Which::Online {
            &self.pi.p
        } else {
            &self.pi.t
        };
        let out = self.actor.forward(p, x, n, &mut w.actor);
        let d = self.cfg.act_dim;
        for (o, t) in w.act[..n * d].chunks_exact_mut(d).zip(out.chunks_exact(d)) {
            for ((oo, &tt), &b) in o.iter_mut().zip(t).zip(&self.cfg.action_bound) {
                *oo = tt * b;
            }
        }
    }

    fn concat(&self, x: &[f32], acts: &[f32], n: usize, sa: &mut [f32]) {
        let (s, a) = (self.cfg.obs_dim, self.cfg.act_dim);
        for j in 0..n {
            sa[j * (s + a)..j * (s + a) + s].copy_from_slice(&x[j * s..(j + 1) * s]);
            sa[j * (s + a) + s..(j + 1) * (s + a)].copy_from_slice(&acts[j * a..(j + 1) * a]);
        }
    }

    /// The critic of `n` rows of `w.sa` into `w.q`.
    fn critic_values(&self, which: Which, n: usize, w: &mut Work) {
        let p = if which == Which::Online {
            &self.q.p
        } else {
            &self.q.t
        };
        let sa = &w.sa[..n * (self.cfg.obs_dim + self.cfg.act_dim)];
        let out = self.critic.forward(p, sa, n, &mut w.critic);
        w.q[..n].copy_from_slice(out);
    }

    /// The actor's loss `-mean Q(x, mu(x)) + action_l2 mean((mu(x) / bound)^2)` at `n`
    /// normalised inputs `x` and its gradient into `self.pi.g`.
    fn actor_gradient(&mut self, x: &[f32], n: usize, w: &mut Work) -> f64 {
        let (s, a) = (self.cfg.obs_dim, self.cfg.act_dim);
        let sa_len = n * (s + a);
        self.actions(Which::Online, x, n, w);
        let mut sa = std::mem::take(&mut w.sa);
        self.concat(x, &w.act, n, &mut sa);
        w.sa = sa;
        let q = self
            .critic
            .forward(&self.q.p, &w.sa[..sa_len], n, &mut w.critic);
        let mut loss = -q.iter().map(|&v| f64::from(v)).sum::<f64>() / n as f64;
        w.dq[..n].fill(-1.0 / n as f32);
        self.critic.backward(
            &self.q.p,
            &w.sa[..sa_len],
            n,
            &mut w.critic,
            &w.dq[..n],
            &mut self.scratch,
            Some(&mut w.d_sa[..sa_len]),
        );
        let l2 = 2.0 * self.cfg.action_l2 / (n * a) as f32;
        for j in 0..n {
            for i in 0..a {
                let b = self.cfg.action_bound[i];
                let act = w.act[j * a + i];
                loss += f64::from(self.cfg.action_l2) * f64::from(act / b).powi(2) / (n * a) as f64;
                // d/d(act) of the penalty l2 * mean((act / b)^2), then d act / d tanh = b.
                let d = w.d_sa[j * (s + a) + s + i] + l2 * act / (b * b);
                w.d_act[j * a + i] = d * b;
            }
        }
        self.actor.backward(
            &self.pi.p,
            x,
            n,
            &mut w.actor,
            &w.d_act[..n * a],
            &mut self.pi.g,
            None,
        );
        loss
    }

    fn update_step(&mut self, batch: &Batch, explorer: &mut dyn Explorer) -> UpdateStats {
        let n = batch.size;
        if n == 0 {
            return UpdateStats::default();
        }
        let (s, a) = (self.cfg.obs_dim, self.cfg.act_dim);
        assert_eq!((batch.obs_dim, batch.act_dim), (s, a), "batch dimensions");
        let mut w = self.take_work(n);
        w.rewards[..n].copy_from_slice(&batch.rewards[..n]);
        explorer.shape_rewards(batch, &mut w.rewards[..n]);
        w.bonus[..n].fill(0.0);
        let has_bonus = explorer.bootstrap_bonus(batch, &mut w.bonus[..n]);
        // Normalised states and next states.
        self.norm.apply(&batch.states[..n * s], &mut w.x[..n * s]);
        self.norm
            .apply(&batch.next_states[..n * s], &mut w.x2[..n * s]);
        // 2. Targets.
        let x2 = std::mem::take(&mut w.x2);
        self.actions(Which::Target, &x2[..n * s], n, &mut w);
        let mut sa = std::mem::take(&mut w.sa);
        self.concat(&x2, &w.act, n, &mut sa);
        w.sa = sa;
        w.x2 = x2;
        self.critic_values(Which::Target, n, &mut w);
        let gamma = self.cfg.gamma;
        for j in 0..n {
            let v = w.q[j] + if has_bonus { w.bonus[j] } else { 0.0 };
            let mut y = w.rewards[j] + gamma * (1.0 - batch.terminals[j]) * v;
            if let Some((lo, hi)) = self.cfg.target_clip {
                y = y.clamp(lo, hi);
            }
            w.y[j] = y;
        }
        // 3. Critic.
        let x = std::mem::take(&mut w.x);
        let mut sa = std::mem::take(&mut w.sa);
        self.concat(&x, &batch.actions[..n * a], n, &mut sa);
        w.sa = sa;
        self.critic_values(Which::Online, n, &mut w);
        let loss = crate::nn::mse(&w.q[..n], &w.y[..n], &mut w.dq[..n]);
        let mean_q = w.q[..n].iter().map(|&q| f64::from(q)).sum::<f64>() / n as f64;
        let sa_len = n * (s + a);
        self.critic.backward(
            &self.q.p,
            &w.sa[..sa_len],
            n,
            &mut w.critic,
            &w.dq[..n],
            &mut self.q.g,
            None,
        );
        clip_values(&mut self.q.g, self.cfg.grad_clip);
        self.q.opt.step(&mut self.q.p, &self.q.g);
        // 4. Actor, through the updated critic.
        self.actor_gradient(&x[..n * s], n, &mut w);
        w.x = x;
        clip_values(&mut self.pi.g, self.cfg.grad_clip);
        self.pi.opt.step(&mut self.pi.p, &self.pi.g);
        self.updates += 1;
        if self.updates.is_multiple_of(self.cfg.target_every) {
            for net in [&mut self.q, &mut self.pi] {
                crate::nn::polyak(&mut net.t, &net.p, self.cfg.tau);
            }
        }
        self.work = Some(w);
        explorer.train(batch);
        UpdateStats {
            loss,
            mean_q,
            explore_seconds: 0.0,
        }
    }
}

impl Agent for Ddpg {
    fn name(&self) -> &str {
        "ddpg"
    }

    fn act(&mut self, obs: &[f32], _explorer: &mut dyn Explorer, phase: Phase, action: &mut [f32]) {
        assert_eq!(obs.len(), self.cfg.obs_dim, "observation length");
        if phase == Phase::Act {
            self.norm.update(obs);
        }
        let mut w = self.take_work(1);
        let mut x = std::mem::take(&mut w.x);
        self.norm.apply(obs, &mut x[..obs.len()]);
        self.actions(Which::Online, &x[..obs.len()], 1, &mut w);
        w.x = x;
        action.copy_from_slice(&w.act[..self.cfg.act_dim]);
        self.work = Some(w);
    }

    fn values(&mut self, obs: &[f32], n: usize, out: &mut [f32]) -> bool {
        let s = self.cfg.obs_dim;
        assert_eq!(obs.len(), n * s, "observation rows");
        if n == 0 {
            return true;
        }
        let mut w = self.take_work(n);
        let mut x = std::mem::take(&mut w.x);
        self.norm.apply(obs, &mut x[..n * s]);
        self.actions(Which::Online, &x[..n * s], n, &mut w);
        let mut sa = std::mem::take(&mut w.sa);
        self.concat(&x, &w.act, n, &mut sa);
        w.sa = sa;
        w.x = x;
        self.critic_values(Which::Online, n, &mut w);
        out[..n].copy_from_slice(&w.q[..n]);
        self.work = Some(w);
        true
    }

    fn update(&mut self, batch: &Batch, explorer: &mut dyn Explorer) -> UpdateStats {
        self.update_step(batch, explorer)
    }

    fn save(&self, w: &mut dyn Write) -> io::Result<()> {
        let mut e = Encoder::new();
        e.raw(b"DOIEDDPG");
        for v in [
            self.cfg.obs_dim,
            self.cfg.act_dim,
            self.cfg.hidden,
            self.cfg.layers,
        ] {
            e.usize(v);
        }
        e.u64(self.updates);
        for net in [&self.q, &self.pi] {
            e.f32s(&net.p);
            e.f32s(&net.t);
            net.opt.save_state(&mut e);
        }
        self.norm.save(&mut e);
        w.write_all(&e.into_bytes())
    }

    fn load(&mut self, r: &mut dyn Read) -> io::Result<()> {
        let mut bytes = Vec::new();
        r.read_to_end(&mut bytes)?;
        let mut d = Decoder::new(&bytes, "the DDPG checkpoint");
        if d.raw(8)? != b"DOIEDDPG" {
            return Err(invalid("not a DDPG checkpoint (bad magic bytes)"));
        }
        for (name, want) in [
            ("obs_dim", self.cfg.obs_dim),
            ("act_dim", self.cfg.act_dim),
            ("hidden", self.cfg.hidden),
            ("layers", self.cfg.layers),
        ] {
            d.expect_usize(name, want)?;
        }
        let updates = d.u64()?;
        let (mut q, mut pi, mut norm) = (self.q.clone(), self.pi.clone(), self.norm.clone());
        for net in [&mut q, &mut pi] {
            net.p = d.f32s_of("parameters", net.p.len())?;
            net.t = d.f32s_of("target parameters", net.t.len())?;
            net.opt.load_state(&mut d)?;
        }
        norm.load(&mut d)?;
        d.finish()?;
        (self.q, self.pi, self.norm, self.updates) = (q, pi, norm, updates);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explore::none::NoExplorer;
    use rand::Rng as _;

    fn small(seed: u64) -> Ddpg {
        let mut c = DdpgConfig::mrl(4, 2, vec![0.95, 0.95], seed);
        (c.hidden, c.batch_size, c.target_every) = (16, 32, 2);
        Ddpg::try_new(c).unwrap()
    }

    fn batch(seed: u64) -> Batch {
        let mut rng = crate::rng::stream(seed, "ddpg-batch");
        let mut b = Batch::new(32, 4, 2);
        for v in b.states.iter_mut().chain(b.next_states.iter_mut()) {
            *v = rng.gen_range(-1.0..1.0);
        }
        for v in b.actions.iter_mut() {
            *v = rng.gen_range(-0.95..0.95);
        }
        for (r, t) in b.rewards.iter_mut().zip(b.terminals.iter_mut()) {
            let hit = rng.gen_bool(0.3);
            (*r, *t) = if hit { (0.0, 1.0) } else { (-1.0, 0.0) };
        }
        b
    }

    #[test]
    fn the_normaliser_matches_the_sample_mean_and_variance() {
        let mut n = Normalizer::new(1, 5.0);
        let xs = [1.0f32, 3.0, 2.0, 6.0];
        for x in xs {
            n.update(&[x]);
        }
        // mean 3, population variance 3.5 (the prior count of 1e-4 aside).
        assert!((n.mean[0] - 3.0).abs() < 1e-3, "{}", n.mean[0]);
        assert!((n.var[0] - 3.5).abs() < 1e-2, "{}", n.var[0]);
        let mut out = [0.0f32];
        n.apply(&[100.0], &mut out);
        assert_eq!(out[0], 5.0, "clipped to 5");
    }

    #[test]
    fn updates_fit_the_targets_and_stay_in_the_clip_range() {
        let mut agent = small(1);
        let b = batch(2);
        let mut first = None;
        let mut last = 0.0;
        for _ in 0..200 {
            let st = agent.update(&b, &mut NoExplorer);
            first.get_or_insert(st.loss);
            last = st.loss;
        }
        assert!(last < first.unwrap() * 0.5, "{first:?} -> {last}");
        let mut q = vec![0.0; 32];
        agent.values(&b.states, 32, &mut q);
        assert!(
            q.iter().all(|v| v.is_finite() && *v > -60.0 && *v < 10.0),
            "{q:?}"
        );
    }

    #[test]
    fn the_actor_gradient_matches_finite_differences_of_its_loss() {
        let mut c = DdpgConfig::mrl(3, 2, vec![0.5, 2.0], 8);
        (c.hidden, c.layers, c.batch_size, c.action_l2) = (6, 2, 4, 0.3);
        let mut agent = Ddpg::try_new(c).unwrap();
        let mut rng = crate::rng::stream(9, "actor-fd");
        // Larger weights than the initialisation so that every term matters.
        for v in agent.pi.p.iter_mut().chain(agent.q.p.iter_mut()) {
            *v += rng.gen_range(-0.5..0.5);
        }
        let x: Vec<f32> = (0..4 * 3).map(|_| rng.gen_range(-1.5..1.5)).collect();
        let mut w = agent.take_work(4);
        agent.actor_gradient(&x, 4, &mut w);
        let g = agent.pi.g.clone();
        let h = 1e-2f32;
        let mut checked = 0;
        for i in (0..g.len()).step_by(3) {
            let orig = agent.pi.p[i];
            agent.pi.p[i] = orig + h;
            let up = agent.actor_gradient(&x, 4, &mut w);
            agent.pi.p[i] = orig - h;
            let down = agent.actor_gradient(&x, 4, &mut w);
            agent.pi.p[i] = orig;
            let fd = (up - down) / (2.0 * f64::from(h));
            let a = f64::from(g[i]);
            assert!(
                (a - fd).abs() <= 2e-3 + 0.05 * a.abs().max(fd.abs()),
                "parameter {i}: analytic {a} vs differences {fd}"
            );
            checked += 1;
        }
        assert!(checked > 20);
    }

    #[test]
    fn save_and_load_round_trip_and_continue_identically() {
        let (mut a, b) = (small(3), batch(4));
        for _ in 0..5 {
            a.update(&b, &mut NoExplorer);
        }
        let mut act = [0.0f32; 2];
        a.act(&b.states[..4], &mut NoExplorer, Phase::Act, &mut act);
        let mut bytes = Vec::new();
        a.save(&mut bytes).unwrap();
        let mut c = small(99);
        c.load(&mut bytes.as_slice()).unwrap();
        let (x, y) = (a.update(&b, &mut NoExplorer), c.update(&b, &mut NoExplorer));
        assert_eq!(x.loss.to_bits(), y.loss.to_bits());
        assert!(small(1).load(&mut &bytes[..10]).is_err());
    }
}
