//! RBFDQN (Asadi et al. 2021) as released by the DOIE authors: a value network with
//! N outputs, a location network placing N centroid actions, and an RBF head that
//! interpolates the values by `softmax(-beta * ||a - c_i||)`.
//!
//! The networks follow the authors' release (`rbfdqn/RBFDQN.py`): value
//! `S -> H (x value_layers) -> N` with ReLU; location `S -> H`, dropout, ReLU,
//! `H -> N * A`, tanh, times the action bound.
//! The update follows the release too (target pass with the target networks, MSE of
//! `Q(s, a)` against `r + gamma (1 - terminal) max_i Q_target(s', c_i)`, RMSprop with a
//! value group and a location group, Polyak averaging) and calls the explorer's hooks
//! at fixed points, so the agent never knows which exploration method runs.
//!
//! All buffers are allocated at construction for the configured batch size; an
//! update or an action allocates nothing itself (a larger batch than configured
//! grows the workspace once).
//!
//! Files: `config` (settings and their validation), `networks` (architecture,
//! parameters, forward and backward helpers), `update` (the update step),
//! `checkpoint` (the checkpoint byte format), `tests`.

use std::io::{self, Read, Write};

use super::{Agent, UpdateStats};
use crate::explore::{Candidates, Explorer, Phase};
use crate::nn::rbf;
use crate::nn::RmsProp;
use crate::replay::Batch;
use crate::rng::Rng;

mod checkpoint;
mod config;
mod networks;
#[cfg(test)]
mod tests;
mod update;

pub use config::{RbfdqnConfig, RbfdqnConfigError};
use networks::{Networks, Params, Work};

/// The RBFDQN agent.
pub struct Rbfdqn {
    cfg: RbfdqnConfig,
    nets: Networks,
    /// Online parameters.
    online: Params,
    /// Target parameters (Polyak averages of the online ones).
    target: Params,
    /// Gradient of the last update.
    grad: Params,
    value_opt: RmsProp,
    loc_opt: RmsProp,
    dropout_rng: Rng,
    /// Workspace for batches (updates' online pass, greedy values).
    work: Work,
    /// Workspace of an update's target pass (its own, so the target pass and the
    /// online forward can run side by side).
    twork: Work,
    /// Workspace for one state (acting).
    one: Work,
    updates: u64,
}

impl std::fmt::Debug for Rbfdqn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Rbfdqn")
            .field("cfg", &self.cfg)
            .field("value_params", &self.online.value.len())
            .field("location_params", &self.online.loc.len())
            .field("updates", &self.updates)
            .finish()
    }
}

impl Rbfdqn {
    /// Builds the networks with the release's initialisation. Panics on an invalid
    /// configuration (see [`Rbfdqn::try_new`]).
    pub fn new(cfg: RbfdqnConfig) -> Self {
        match Self::try_new(cfg) {
            Ok(a) => a,
            Err(e) => panic!("{e}"),
        }
    }

    /// Builds the networks, rejecting an invalid configuration.
    pub fn try_new(cfg: RbfdqnConfig) -> Result<Self, RbfdqnConfigError> {
        cfg.validate()?;
        let nets = Networks::new(&cfg);
        let mut rng = crate::rng::stream(cfg.seed, "rbfdqn-init");
        let online = nets.init_params(&mut rng);
        Ok(Rbfdqn {
            target: online.clone(),
            grad: nets.zero_params(),
            value_opt: RmsProp::new(online.value.len(), cfg.lr_value),
            loc_opt: RmsProp::new(online.loc.len(), cfg.lr_location),
            dropout_rng: crate::rng::stream(cfg.seed, "rbfdqn-dropout"),
            work: nets.work(cfg.batch_size),
            twork: nets.work(cfg.batch_size),
            one: nets.work(1),
            online,
            nets,
            updates: 0,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &RbfdqnConfig {
        &self.cfg
    }

    /// Number of updates done.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The online parameters (value network, location network), flat.
    pub fn params(&self) -> (&[f32], &[f32]) {
        (&self.online.value, &self.online.loc)
    }

    /// The target parameters (value network, location network), flat.
    pub fn target_params(&self) -> (&[f32], &[f32]) {
        (&self.target.value, &self.target.loc)
    }

    /// `max_i Q(s, c_i)` of the online networks (no dropout, no optimism, no value
    /// bias) for `n` states (`n * obs_dim` values) into `out_q` (`n`). For logging
    /// and plots; processes the states in chunks of the batch size.
    pub fn greedy_values(&mut self, states: &[f32], n: usize, out_q: &mut [f32]) {
        let s = self.cfg.obs_dim;
        assert!(states.len() >= n * s && out_q.len() >= n);
        let k = self.cfg.centroids;
        let cap = self.work.cap;
        let mut start = 0;
        while start < n {
            let m = (n - start).min(cap);
            let x = &states[start * s..(start + m) * s];
            self.nets
                .centroid_q(&self.online, x, m, 0.0, &mut self.work);
            for j in 0..m {
                out_q[start + j] = rbf::argmax(&self.work.q[j * k..(j + 1) * k]).1;
            }
            start += m;
        }
    }
}

impl Agent for Rbfdqn {
    fn name(&self) -> &str {
        "rbfdqn"
    }

    fn act(&mut self, obs: &[f32], explorer: &mut dyn Explorer, phase: Phase, action: &mut [f32]) {
        self.greedy(obs, explorer, phase, action);
    }

    fn greedy(
        &mut self,
        obs: &[f32],
        explorer: &mut dyn Explorer,
        phase: Phase,
        action: &mut [f32],
    ) -> Option<f32> {
        let (s, k, d) = (self.cfg.obs_dim, self.cfg.centroids, self.cfg.act_dim);
        assert_eq!(obs.len(), s, "observation length");
        assert_eq!(action.len(), d, "action length");
        let bias = if phase == Phase::Act {
            explorer.value_bias()
        } else {
            0.0
        };
        self.nets
            .centroid_q(&self.online, obs, 1, bias, &mut self.one);
        if explorer.is_optimistic(phase) {
            let cands = Candidates {
                n: 1,
                k,
                obs_dim: s,
                act_dim: d,
                states: obs,
                actions: &self.one.centroids[..k * d],
                keys: None,
            };
            explorer.optimistic_argmax(
                phase,
                &cands,
                &mut self.one.q[..k],
                &mut self.one.best[..1],
            );
        } else {
            crate::explore::argmax_rows(&self.one.q[..k], k, &mut self.one.best[..1]);
        }
        let (i, value) = self.one.best[0];
        action.copy_from_slice(&self.one.centroids[i * d..(i + 1) * d]);
        Some(value)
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
