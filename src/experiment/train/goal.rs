//! The goal-conditioned side of a run (MEGA and OMEGA, `explore.kind = "mega" |
//! "omega"`): the training episode pursues a behavioural goal chosen by
//! [`Omega`] at its start, the agent acts on `concat(state, goal)` with `mrl`'s noise
//! (Gaussian `omega.action_noise` times the bound, then a uniform action with the
//! go-explore probability; the first `omega.initial_random` transitions uniform), the
//! trajectory goes into the relabelling replay ([`GoalReplay`]), and the updates draw
//! relabelled batches from it. Evaluation pursues the task's goal greedily.
//!
//! The agent stays goal-blind and method-blind: it sees wider observations and the
//! run's (neutral) explorer; everything that makes these methods explore is here and in
//! [`crate::explore::omega`]. Updates run after the episode, like every other method's
//! (`mrl` interleaves one per step; `omega.updates_per_step` gives as many).

use rand::Rng as _;

use crate::agent::Agent;
use crate::env::goal::GoalView;
use crate::env::{Env, EnvSpec};
use crate::explore::omega::her::{GoalReplay, Shares, Trajectory};
use crate::explore::omega::{Omega, OmegaConfig, STAT_NAMES};
use crate::explore::{Explorer, Phase};
use crate::persist::{Decoder, Encoder};
use crate::replay::{Batch, Episode};
use crate::rng::Rng;

use crate::experiment::build::BuildError;
use crate::experiment::settings::{ExploreKind, Settings};

/// What a goal-conditioned run keeps between episodes.
pub(crate) struct GoalSide {
    view: GoalView,
    omega: Omega,
    replay: GoalReplay,
    shares: Shares,
    act_rng: Rng,
    sample_rng: Rng,
    traj: Trajectory,
    action_noise: f64,
    initial_random: usize,
    warm_up: usize,
    future_warm_up: usize,
    updates_per_step: bool,
    /// Transitions stored so far.
    transitions: usize,
    batch: Batch,
}

impl GoalSide {
    /// The goal side of a run, when its method is goal-conditioned.
    pub(crate) fn new(s: &Settings, spec: &EnvSpec) -> Result<Option<GoalSide>, BuildError> {
        let mixture = match s.explore().kind {
            ExploreKind::Omega => true,
            ExploreKind::Mega => false,
            _ => return Ok(None),
        };
        let view = GoalView::of(s.task())
            .ok_or_else(|| BuildError::Invalid(format!("task '{}' has no goal view", s.task())))?;
        let o = s.omega();
        let mut cfg = OmegaConfig::mrl(mixture, s.agent().gamma, spec.max_episode_steps);
        cfg.candidates = o.candidates;
        cfg.kde_samples = o.kde_samples;
        cfg.alpha_samples = o.alpha_samples;
        cfg.bandwidth = o.bandwidth;
        cfg.beta = o.beta;
        cfg.initial_cutoff = o.initial_cutoff;
        cfg.random_action = o.random_action;
        cfg.go_explore = o.go_explore;
        let seed = s.run().seed;
        let w = spec.obs_dim + view.dim;
        Ok(Some(GoalSide {
            omega: Omega::new(cfg, view.clone(), crate::rng::splitmix(seed ^ 0x0e6a)),
            replay: GoalReplay::new(s.replay().buffer_size, spec.obs_dim, spec.act_dim, view.dim),
            shares: Shares {
                real: o.relabel_real,
                future: o.relabel_future,
                desired: o.relabel_desired,
                achieved: o.relabel_achieved,
                behavioural: o.relabel_behavioural,
            },
            act_rng: crate::rng::stream(seed, "omega-act"),
            sample_rng: crate::rng::stream(seed, "omega-relabel"),
            traj: Trajectory::default(),
            action_noise: o.action_noise,
            initial_random: o.initial_random,
            warm_up: o.warm_up,
            future_warm_up: o.future_warm_up,
            updates_per_step: o.updates_per_step,
            transitions: 0,
            batch: Batch::new(s.replay().batch_size, w, spec.act_dim),
            view,
        }))
    }

    /// The metrics columns.
    pub(crate) fn stat_names() -> Vec<String> {
        STAT_NAMES.iter().map(|s| s.to_string()).collect()
    }

    /// The last episode's metrics.
    pub(crate) fn stats(&self) -> Vec<f64> {
        self.omega.stats()
    }

    /// `concat(obs, the task's goal)`, what greedy evaluation acts on.
    pub(crate) fn evaluation_input(&self, obs: &[f32], out: &mut Vec<f32>) {
        out.resize(obs.len() + self.view.dim, 0.0);
        self.view.join(obs, &self.view.desired, out);
    }

    /// One training episode: the behavioural goal, the noisy actions, the trajectory
    /// into the replay. Returns the environment's episode (its own rewards), the return
    /// and whether the task's goal was reached; `visit` sees every state.
    pub(crate) fn episode(
        &mut self,
        env: &mut dyn Env,
        reset_seed: Option<u64>,
        agent: &mut dyn Agent,
        explorer: &mut dyn Explorer,
        visit: &mut dyn FnMut(&[f32]),
    ) -> (Episode, f64, bool) {
        let spec = env.spec().clone();
        let (o, a) = (spec.obs_dim, spec.act_dim);
        let mut ep = Episode::new(o, a);
        self.traj.clear();
        let obs = env.reset(reset_seed);
        let mut s: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
        visit(&s);
        let goal = {
            let mut q = |rows: &[f32], n: usize, out: &mut [f32]| agent.values(rows, n, out);
            self.omega.begin_episode(&s, &self.replay, &mut q).to_vec()
        };
        let mut input = vec![0.0f32; o + self.view.dim];
        let mut action = vec![0.0f32; a];
        let mut action64 = vec![0.0f64; a];
        let (mut ret, mut success) = (0.0, false);
        loop {
            self.view.join(&s, &goal, &mut input);
            // The agent acts every step (its normaliser learns the inputs, as mrl's).
            agent.act(&input, explorer, Phase::Act, &mut action);
            let uniform = self.transitions + ep.len() < self.initial_random
                || self.act_rng.gen::<f64>() < self.omega.random_action_probability();
            for i in 0..a {
                let (lo, hi) = (spec.action_low[i] as f32, spec.action_high[i] as f32);
                if uniform {
                    action[i] = self.act_rng.gen_range(lo..=hi);
                } else {
                    let noise = crate::rng::normal(&mut self.act_rng) * self.action_noise;
                    action[i] = (action[i] + noise as f32 * hi).clamp(lo, hi);
                }
                action64[i] = f64::from(action[i]);
            }
            let r = env.step(&action64);
            let next: Vec<f32> = r.obs.iter().map(|&x| x as f32).collect();
            ep.push(&s, &action, r.reward as f32, &next, r.terminated);
            visit(&next);
            let t = &mut self.traj;
            t.states.extend_from_slice(&s);
            t.actions.extend_from_slice(&action);
            t.next_states.extend_from_slice(&next);
            t.behavioural.extend_from_slice(&goal);
            t.desired.extend_from_slice(&self.view.desired);
            ret += r.reward;
            success |= r.success;
            let over = r.terminated || r.truncated;
            self.omega.observe_step(&next, over, r.terminated);
            s = next;
            if over {
                break;
            }
        }
        self.omega.end_episode();
        self.replay.push(&self.traj, &self.view);
        self.transitions += ep.len();
        (ep, ret, success)
    }

    /// The updates after an episode of `steps` steps: `updates` of them (one per step
    /// with `omega.updates_per_step`), once the replay holds `omega.warm_up`
    /// transitions. Returns the summed loss and mean Q and the number of updates.
    pub(crate) fn updates(
        &mut self,
        agent: &mut dyn Agent,
        explorer: &mut dyn Explorer,
        updates: usize,
        steps: usize,
    ) -> (f64, f64, usize) {
        if self.replay.is_empty() || self.transitions < self.warm_up.max(1) {
            return (0.0, 0.0, 0);
        }
        let n = if self.updates_per_step {
            steps
        } else {
            updates
        };
        let future_only = self.transitions <= self.future_warm_up;
        let (mut loss, mut q) = (0.0, 0.0);
        for _ in 0..n {
            self.replay.sample_into(
                &mut self.sample_rng,
                &self.shares,
                future_only,
                &self.view,
                &mut self.batch,
            );
            let st = agent.update(&self.batch, explorer);
            loss += st.loss;
            q += st.mean_q;
        }
        (loss, q, n)
    }

    /// Writes what carries over between episodes.
    pub(crate) fn save_state(&self, e: &mut Encoder) {
        self.omega.save_state(e);
        self.replay.save_state(e);
        e.rng(&self.act_rng);
        e.rng(&self.sample_rng);
        e.usize(self.transitions);
    }

    /// Restores what [`GoalSide::save_state`] wrote.
    pub(crate) fn load_state(&mut self, d: &mut Decoder<'_>) -> std::io::Result<()> {
        self.omega.load_state(d)?;
        self.replay.load_state(d)?;
        self.act_rng = d.rng()?;
        self.sample_rng = d.rng()?;
        self.transitions = d.usize()?;
        Ok(())
    }
}
