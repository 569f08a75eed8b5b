//! RBFDQN (Asadi et al. 2021) as released by the DOIE authors: a value network with
//! N outputs, a location network placing N centroid actions, and an RBF head that
//! interpolates the values by `softmax(-beta * ||a - c_i||)`.
//!
//! Networks (REFERENCE.md section 2): value `S -> H (x value_layers) -> N` with ReLU;
//! location `S -> H`, dropout, ReLU, `H -> N * A`, tanh, times the action bound. The
//! update follows the release (target pass with the target networks, MSE of
//! `Q(s, a)` against `r + gamma (1 - terminal) max_i Q_target(s', c_i)`, RMSprop with a
//! value group and a location group, Polyak averaging) and calls the explorer's hooks
//! at fixed points, so the agent never knows which exploration method runs.
//!
//! All buffers are allocated at construction for the configured batch size; an
//! update or an action allocates nothing itself (a larger batch than configured
//! grows the workspace once).

use std::io::{self, Read, Write};
use std::time::Instant;

use rand::SeedableRng as _;

use super::{Agent, UpdateStats};
use crate::explore::{Candidates, Explorer, Phase};
use crate::nn::init;
use crate::nn::rbf::{self, RbfShape};
use crate::nn::{Activation, Mlp, MlpWork, RmsProp};
use crate::replay::Batch;
use crate::rng::Rng;

/// RBFDQN hyperparameters (REFERENCE.md section 2; defaults are the release's).
#[derive(Debug, Clone, PartialEq)]
pub struct RbfdqnConfig {
    /// State dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Action bound per dimension (actions in `[-bound, bound]`; the location
    /// network's tanh is scaled by it).
    pub action_bound: Vec<f32>,
    /// Hidden width H (512).
    pub hidden: usize,
    /// Number of hidden layers of the value network (3).
    pub value_layers: usize,
    /// Number of centroids N.
    pub centroids: usize,
    /// RBF temperature beta.
    pub temperature: f32,
    /// Value-side learning rate (RMSprop).
    pub lr_value: f32,
    /// Location-side learning rate (RMSprop).
    pub lr_location: f32,
    /// Dropout probability in the location network (0.4).
    pub dropout: f32,
    /// Polyak rate tau (0.005).
    pub tau: f32,
    /// Discount gamma (0.99).
    pub gamma: f32,
    /// Rewards are clipped to `[-reward_clip, reward_clip]` in updates.
    pub reward_clip: f32,
    /// Batch size (256).
    pub batch_size: usize,
    /// Seed of the agent's initialisation and dropout streams.
    pub seed: u64,
}

impl RbfdqnConfig {
    /// The release's settings (H 512, 3 value layers, dropout 0.4, tau 0.005,
    /// gamma 0.99, batch 256) with PointMaze's task values (N 30, beta 0.2,
    /// lr 2.5e-4 / 1e-4, reward clip 1) for the given dimensions and bounds.
    pub fn release(obs_dim: usize, act_dim: usize, action_bound: Vec<f32>, seed: u64) -> Self {
        RbfdqnConfig {
            obs_dim,
            act_dim,
            action_bound,
            hidden: 512,
            value_layers: 3,
            centroids: 30,
            temperature: 0.2,
            lr_value: 2.5e-4,
            lr_location: 1e-4,
            dropout: 0.4,
            tau: 0.005,
            gamma: 0.99,
            reward_clip: 1.0,
            batch_size: 256,
            seed,
        }
    }

    /// Checks every field; the message names the field, its value and what is allowed.
    pub fn validate(&self) -> Result<(), RbfdqnConfigError> {
        let bad = |field: &'static str, value: String, allowed: &'static str| {
            Err(RbfdqnConfigError {
                field,
                value,
                allowed,
            })
        };
        if self.obs_dim == 0 {
            return bad("obs_dim", self.obs_dim.to_string(), "at least 1");
        }
        if self.act_dim == 0 {
            return bad("act_dim", self.act_dim.to_string(), "at least 1");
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
        if self.hidden == 0 {
            return bad("hidden", self.hidden.to_string(), "at least 1");
        }
        if self.value_layers == 0 {
            return bad("value_layers", self.value_layers.to_string(), "at least 1");
        }
        if self.centroids == 0 {
            return bad("centroids", self.centroids.to_string(), "at least 1");
        }
        if !(self.temperature.is_finite() && self.temperature >= 0.0) {
            return bad(
                "temperature",
                self.temperature.to_string(),
                "finite and >= 0",
            );
        }
        if !(self.lr_value.is_finite() && self.lr_value >= 0.0) {
            return bad("lr_value", self.lr_value.to_string(), "finite and >= 0");
        }
        if !(self.lr_location.is_finite() && self.lr_location >= 0.0) {
            return bad(
                "lr_location",
                self.lr_location.to_string(),
                "finite and >= 0",
            );
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return bad("dropout", self.dropout.to_string(), "in [0, 1)");
        }
        if !(0.0..=1.0).contains(&self.tau) {
            return bad("tau", self.tau.to_string(), "in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", self.gamma.to_string(), "in [0, 1]");
        }
        if self.reward_clip.is_nan() || self.reward_clip <= 0.0 {
            return bad(
                "reward_clip",
                self.reward_clip.to_string(),
                "> 0 (may be infinite)",
            );
        }
        if self.batch_size == 0 {
            return bad("batch_size", self.batch_size.to_string(), "at least 1");
        }
        Ok(())
    }
}

/// An invalid [`RbfdqnConfig`] field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid RBFDQN setting {field} = {value}: allowed {allowed}")]
pub struct RbfdqnConfigError {
    /// Field name.
    pub field: &'static str,
    /// Offending value.
    pub value: String,
    /// What is allowed.
    pub allowed: &'static str,
}

/// Buffers for one batch capacity.
#[derive(Debug, Clone)]
struct Work {
    cap: usize,
    value: MlpWork,
    loc: MlpWork,
    /// `cap * N * A` centroids (bound-scaled).
    centroids: Vec<f32>,
    /// `cap * N` values.
    values: Vec<f32>,
    /// `cap * N` Q at the centroids.
    q: Vec<f32>,
    dist: Vec<f32>,
    weights: Vec<f32>,
    qsa: Vec<f32>,
    y: Vec<f32>,
    rewards: Vec<f32>,
    bonus: Vec<f32>,
    dq: Vec<f32>,
    d_values: Vec<f32>,
    d_centroids: Vec<f32>,
    scratch: Vec<f32>,
}

impl Work {
    fn new(value: &Mlp, loc: &Mlp, cap: usize, k: usize, d: usize) -> Self {
        Work {
            cap,
            value: value.work(cap),
            loc: loc.work(cap),
            centroids: vec![0.0; cap * k * d],
            values: vec![0.0; cap * k],
            q: vec![0.0; cap * k],
            dist: vec![0.0; cap * k],
            weights: vec![0.0; cap * k],
            qsa: vec![0.0; cap],
            y: vec![0.0; cap],
            rewards: vec![0.0; cap],
            bonus: vec![0.0; cap],
            dq: vec![0.0; cap],
            d_values: vec![0.0; cap * k],
            d_centroids: vec![0.0; cap * k * d],
            scratch: vec![0.0; rbf::centroid_scratch_len(k)],
        }
    }
}

/// The RBFDQN agent.
pub struct Rbfdqn {
    cfg: RbfdqnConfig,
    value: Mlp,
    loc: Mlp,
    value_p: Vec<f32>,
    loc_p: Vec<f32>,
    value_t: Vec<f32>,
    loc_t: Vec<f32>,
    value_g: Vec<f32>,
    loc_g: Vec<f32>,
    value_opt: RmsProp,
    loc_opt: RmsProp,
    dropout_rng: Rng,
    work: Work,
    one: Work,
    updates: u64,
}

impl std::fmt::Debug for Rbfdqn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Rbfdqn")
            .field("cfg", &self.cfg)
            .field("value_params", &self.value_p.len())
            .field("location_params", &self.loc_p.len())
            .field("updates", &self.updates)
            .finish()
    }
}

/// Magic bytes of a checkpoint.
const MAGIC: &[u8; 8] = b"DOIERBFQ";
/// Checkpoint format version.
const VERSION: u32 = 1;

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
        let (s, a, h, k) = (cfg.obs_dim, cfg.act_dim, cfg.hidden, cfg.centroids);
        let mut sizes = vec![s];
        sizes.extend(std::iter::repeat_n(h, cfg.value_layers));
        sizes.push(k);
        let value = Mlp::new(&sizes, Activation::Relu, Activation::Identity);
        let loc = Mlp::new(&[s, h, k * a], Activation::Relu, Activation::Tanh)
            .with_dropout(0, cfg.dropout);
        let mut rng = crate::rng::stream(cfg.seed, "rbfdqn-init");
        let mut value_p = vec![0.0; value.n_params()];
        for l in value.layers() {
            init::torch_default(&mut rng, l, &mut value_p);
        }
        let mut loc_p = vec![0.0; loc.n_params()];
        init::xavier_uniform_zero_bias(&mut rng, &loc.layers()[0], &mut loc_p);
        init::uniform_layer(&mut rng, &loc.layers()[1], &mut loc_p, 0.1, 1.0);
        let work = Work::new(&value, &loc, cfg.batch_size, k, a);
        let one = Work::new(&value, &loc, 1, k, a);
        Ok(Rbfdqn {
            value_t: value_p.clone(),
            loc_t: loc_p.clone(),
            value_g: vec![0.0; value_p.len()],
            loc_g: vec![0.0; loc_p.len()],
            value_opt: RmsProp::new(value_p.len(), cfg.lr_value),
            loc_opt: RmsProp::new(loc_p.len(), cfg.lr_location),
            dropout_rng: crate::rng::stream(cfg.seed, "rbfdqn-dropout"),
            value,
            loc,
            value_p,
            loc_p,
            work,
            one,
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
        (&self.value_p, &self.loc_p)
    }

    /// The target parameters (value network, location network), flat.
    pub fn target_params(&self) -> (&[f32], &[f32]) {
        (&self.value_t, &self.loc_t)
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
            Self::centroid_q(
                &self.cfg,
                &self.value,
                &self.loc,
                &self.value_p,
                &self.loc_p,
                x,
                m,
                0.0,
                &mut self.work,
            );
            for j in 0..m {
                out_q[start + j] = rbf::argmax(&self.work.q[j * k..(j + 1) * k]).1;
            }
            start += m;
        }
    }

    /// Centroids, values (+ bias) and Q at every centroid of `n` states with the given
    /// parameters, without dropout, into `w.centroids`, `w.values`, `w.q`.
    #[allow(clippy::too_many_arguments)]
    fn centroid_q(
        cfg: &RbfdqnConfig,
        value: &Mlp,
        loc: &Mlp,
        value_p: &[f32],
        loc_p: &[f32],
        x: &[f32],
        n: usize,
        bias: f32,
        w: &mut Work,
    ) {
        let (k, d) = (cfg.centroids, cfg.act_dim);
        Self::centroids_into(cfg, loc, loc_p, x, n, &mut w.loc, &mut w.centroids, None);
        let v = value.forward(value_p, x, n, &mut w.value, None);
        w.values[..n * k].copy_from_slice(v);
        let sh = RbfShape {
            n,
            k,
            d,
            beta: cfg.temperature,
        };
        rbf::centroid_values(sh, &w.centroids, &w.values, bias, &mut w.q, &mut w.scratch);
    }

    /// Location forward and bound scaling into `out` (`n * N * A`).
    #[allow(clippy::too_many_arguments)]
    fn centroids_into(
        cfg: &RbfdqnConfig,
        loc: &Mlp,
        loc_p: &[f32],
        x: &[f32],
        n: usize,
        lw: &mut MlpWork,
        out: &mut [f32],
        rng: Option<&mut Rng>,
    ) {
        let d = cfg.act_dim;
        let t = loc.forward(loc_p, x, n, lw, rng);
        for (o, ti) in out[..t.len()].chunks_exact_mut(d).zip(t.chunks_exact(d)) {
            for ((oo, &tt), &b) in o.iter_mut().zip(ti).zip(&cfg.action_bound) {
                *oo = tt * b;
            }
        }
    }

    fn ensure_capacity(&mut self, n: usize) {
        if n > self.work.cap {
            self.work = Work::new(
                &self.value,
                &self.loc,
                n,
                self.cfg.centroids,
                self.cfg.act_dim,
            );
        }
    }
}

impl Agent for Rbfdqn {
    fn name(&self) -> &str {
        "rbfdqn"
    }

    fn act(&mut self, obs: &[f32], explorer: Option<&mut dyn Explorer>, action: &mut [f32]) {
        let (s, k, d) = (self.cfg.obs_dim, self.cfg.centroids, self.cfg.act_dim);
        assert_eq!(obs.len(), s, "observation length");
        assert_eq!(action.len(), d, "action length");
        let bias = explorer.as_ref().map_or(0.0, |e| e.value_bias());
        Self::centroid_q(
            &self.cfg,
            &self.value,
            &self.loc,
            &self.value_p,
            &self.loc_p,
            obs,
            1,
            bias,
            &mut self.one,
        );
        if let Some(e) = explorer {
            if e.is_optimistic(Phase::Act) {
                let cands = Candidates {
                    n: 1,
                    k,
                    obs_dim: s,
                    act_dim: d,
                    states: obs,
                    actions: &self.one.centroids[..k * d],
                };
                e.optimistic_values(Phase::Act, &cands, &mut self.one.q[..k]);
            }
        }
        let (i, _) = rbf::argmax(&self.one.q[..k]);
        action.copy_from_slice(&self.one.centroids[i * d..(i + 1) * d]);
    }

    fn update(&mut self, batch: &Batch, explorer: &mut dyn Explorer) -> UpdateStats {
        let n = batch.size;
        if n == 0 {
            return UpdateStats::default();
        }
        self.ensure_capacity(n);
        let cfg = &self.cfg;
        let (s, k, d) = (cfg.obs_dim, cfg.centroids, cfg.act_dim);
        assert_eq!(batch.obs_dim, s, "batch state dimension");
        assert_eq!(batch.act_dim, d, "batch action dimension");
        let w = &mut self.work;
        // 1. Rewards: clip, then shape.
        let clip = cfg.reward_clip;
        for (r, &b) in w.rewards[..n].iter_mut().zip(&batch.rewards[..n]) {
            *r = b.clamp(-clip, clip);
        }
        explorer.shape_rewards(batch, &mut w.rewards[..n]);
        // 2. Bootstrap bonus.
        w.bonus[..n].fill(0.0);
        let has_bonus = explorer.bootstrap_bonus(batch, &mut w.bonus[..n]);
        // 3. Target pass.
        let bias = explorer.value_bias();
        Self::centroid_q(
            cfg,
            &self.value,
            &self.loc,
            &self.value_t,
            &self.loc_t,
            &batch.next_states[..n * s],
            n,
            bias,
            w,
        );
        let mut explore_seconds = 0.0;
        if explorer.is_optimistic(Phase::Bootstrap) {
            let t0 = Instant::now();
            let cands = Candidates {
                n,
                k,
                obs_dim: s,
                act_dim: d,
                states: &batch.next_states[..n * s],
                actions: &w.centroids[..n * k * d],
            };
            explorer.optimistic_values(Phase::Bootstrap, &cands, &mut w.q[..n * k]);
            explore_seconds = t0.elapsed().as_secs_f64();
        }
        for j in 0..n {
            let mut m = rbf::argmax(&w.q[j * k..(j + 1) * k]).1;
            if has_bonus {
                m += w.bonus[j];
            }
            w.y[j] = w.rewards[j] + cfg.gamma * (1.0 - batch.terminals[j]) * m;
        }
        // 4. Online forward (dropout in the location net), loss, backward.
        let states = &batch.states[..n * s];
        let actions = &batch.actions[..n * d];
        Self::centroids_into(
            cfg,
            &self.loc,
            &self.loc_p,
            states,
            n,
            &mut w.loc,
            &mut w.centroids,
            Some(&mut self.dropout_rng),
        );
        let v = self
            .value
            .forward(&self.value_p, states, n, &mut w.value, None);
        w.values[..n * k].copy_from_slice(v);
        let sh = RbfShape {
            n,
            k,
            d,
            beta: cfg.temperature,
        };
        rbf::forward(
            sh,
            &w.centroids,
            &w.values,
            bias,
            actions,
            &mut w.dist,
            &mut w.weights,
            &mut w.qsa,
        );
        let loss = crate::nn::mse(&w.qsa[..n], &w.y[..n], &mut w.dq[..n]);
        let mean_q = w.qsa[..n].iter().map(|&q| f64::from(q)).sum::<f64>() / n as f64;
        rbf::backward(
            sh,
            &w.centroids,
            &w.values,
            bias,
            actions,
            &w.dist,
            &w.weights,
            &w.qsa,
            &w.dq,
            &mut w.d_centroids,
            &mut w.d_values,
        );
        // d centroid / d tanh output = bound.
        for dc in w.d_centroids[..n * k * d].chunks_exact_mut(d) {
            for (g, &b) in dc.iter_mut().zip(&cfg.action_bound) {
                *g *= b;
            }
        }
        self.value.backward(
            &self.value_p,
            states,
            n,
            &mut w.value,
            &w.d_values[..n * k],
            &mut self.value_g,
            None,
        );
        self.loc.backward(
            &self.loc_p,
            states,
            n,
            &mut w.loc,
            &w.d_centroids[..n * k * d],
            &mut self.loc_g,
            None,
        );
        // RMSprop per parameter group, then Polyak averaging of the targets (fused).
        self.value_opt.step_and_polyak(
            &mut self.value_p,
            &self.value_g,
            &mut self.value_t,
            cfg.tau,
        );
        self.loc_opt
            .step_and_polyak(&mut self.loc_p, &self.loc_g, &mut self.loc_t, cfg.tau);
        self.updates += 1;
        // 5. Explorer training.
        explorer.train(batch);
        UpdateStats {
            loss,
            mean_q,
            explore_seconds,
        }
    }

    fn save(&self, w: &mut dyn Write) -> io::Result<()> {
        let c = &self.cfg;
        w.write_all(MAGIC)?;
        w.write_all(&VERSION.to_le_bytes())?;
        for v in [c.obs_dim, c.act_dim, c.hidden, c.value_layers, c.centroids] {
            w.write_all(&(v as u64).to_le_bytes())?;
        }
        w.write_all(&(self.value_p.len() as u64).to_le_bytes())?;
        w.write_all(&(self.loc_p.len() as u64).to_le_bytes())?;
        w.write_all(&self.updates.to_le_bytes())?;
        // Dropout stream position, so a restored agent continues bit-identically.
        w.write_all(&self.dropout_rng.get_seed())?;
        w.write_all(&self.dropout_rng.get_stream().to_le_bytes())?;
        w.write_all(&self.dropout_rng.get_word_pos().to_le_bytes())?;
        for buf in [
            &self.value_p,
            &self.loc_p,
            &self.value_t,
            &self.loc_t,
            &self.value_opt.square_avg,
            &self.loc_opt.square_avg,
        ] {
            write_f32s(w, buf)?;
        }
        Ok(())
    }

    fn load(&mut self, r: &mut dyn Read) -> io::Result<()> {
        let mut magic = [0u8; 8];
        r.read_exact(&mut magic)?;
        if &magic != MAGIC {
            return Err(invalid("not an RBFDQN checkpoint (bad magic bytes)".into()));
        }
        let version = read_u32(r)?;
        if version != VERSION {
            return Err(invalid(format!(
                "RBFDQN checkpoint version {version} is not supported (expected {VERSION})"
            )));
        }
        let c = &self.cfg;
        let names = ["obs_dim", "act_dim", "hidden", "value_layers", "centroids"];
        let want = [c.obs_dim, c.act_dim, c.hidden, c.value_layers, c.centroids];
        for (name, want) in names.iter().zip(want) {
            let got = read_u64(r)?;
            if got != want as u64 {
                return Err(invalid(format!(
                    "RBFDQN checkpoint has {name} = {got}, this agent has {want}"
                )));
            }
        }
        let (nv, nl) = (read_u64(r)?, read_u64(r)?);
        if nv != self.value_p.len() as u64 || nl != self.loc_p.len() as u64 {
            return Err(invalid(format!(
                "RBFDQN checkpoint holds {nv} + {nl} parameters, this agent has {} + {}",
                self.value_p.len(),
                self.loc_p.len()
            )));
        }
        let updates = read_u64(r)?;
        let mut seed = [0u8; 32];
        r.read_exact(&mut seed)?;
        let stream = read_u64(r)?;
        let mut pos = [0u8; 16];
        r.read_exact(&mut pos)?;
        let word_pos = u128::from_le_bytes(pos);
        let (nv, nl) = (self.value_p.len(), self.loc_p.len());
        let mut bufs = [
            vec![0.0f32; nv],
            vec![0.0f32; nl],
            vec![0.0f32; nv],
            vec![0.0f32; nl],
            vec![0.0f32; nv],
            vec![0.0f32; nl],
        ];
        for b in bufs.iter_mut() {
            read_f32s(r, b)?;
        }
        let [vp, lp, vt, lt, vs, ls] = bufs;
        self.value_p = vp;
        self.loc_p = lp;
        self.value_t = vt;
        self.loc_t = lt;
        self.value_opt.square_avg = vs;
        self.loc_opt.square_avg = ls;
        self.updates = updates;
        let mut rng = Rng::from_seed(seed);
        rng.set_stream(stream);
        rng.set_word_pos(word_pos);
        self.dropout_rng = rng;
        Ok(())
    }
}

fn invalid(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg)
}

fn map_eof(e: io::Error) -> io::Error {
    if e.kind() == io::ErrorKind::UnexpectedEof {
        invalid("RBFDQN checkpoint is truncated".into())
    } else {
        e
    }
}

fn read_u32(r: &mut dyn Read) -> io::Result<u32> {
    let mut b = [0u8; 4];
    r.read_exact(&mut b).map_err(map_eof)?;
    Ok(u32::from_le_bytes(b))
}

fn read_u64(r: &mut dyn Read) -> io::Result<u64> {
    let mut b = [0u8; 8];
    r.read_exact(&mut b).map_err(map_eof)?;
    Ok(u64::from_le_bytes(b))
}

fn write_f32s(w: &mut dyn Write, x: &[f32]) -> io::Result<()> {
    let mut buf = Vec::with_capacity(x.len() * 4);
    for v in x {
        buf.extend_from_slice(&v.to_le_bytes());
    }
    w.write_all(&buf)
}

fn read_f32s(r: &mut dyn Read, x: &mut [f32]) -> io::Result<()> {
    let mut buf = vec![0u8; x.len() * 4];
    r.read_exact(&mut buf).map_err(map_eof)?;
    for (v, b) in x.iter_mut().zip(buf.chunks_exact(4)) {
        *v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explore::none::NoExplorer;
    use crate::nn::gradcheck::{assert_close, numeric_grad};
    use rand::Rng as _;

    fn tiny(seed: u64) -> RbfdqnConfig {
        RbfdqnConfig {
            obs_dim: 2,
            act_dim: 2,
            action_bound: vec![1.0, 2.0],
            hidden: 6,
            value_layers: 2,
            centroids: 3,
            temperature: 1.3,
            lr_value: 1e-3,
            lr_location: 1e-4,
            dropout: 0.4,
            tau: 0.1,
            gamma: 0.9,
            reward_clip: 1.0,
            batch_size: 5,
            seed,
        }
    }

    fn random_batch(seed: u64, n: usize, s: usize, d: usize) -> Batch {
        let mut rng = crate::rng::stream(seed, "batch");
        let mut b = Batch::new(n, s, d);
        for x in b.states.iter_mut().chain(b.next_states.iter_mut()) {
            *x = rng.gen_range(-1.0..1.0);
        }
        for x in &mut b.actions {
            *x = rng.gen_range(-1.0..1.0);
        }
        for (j, r) in b.rewards.iter_mut().enumerate() {
            *r = rng.gen_range(-2.0..2.0);
            b.terminals[j] = if j.is_multiple_of(3) { 1.0 } else { 0.0 };
        }
        b
    }

    /// f64 reference MLP forward; `relu` hidden, `tanh` output when `tanh_out`;
    /// optional multiplier mask after hidden layer 0.
    fn mlp_ref(
        sizes: &[usize],
        p: &[f64],
        x: &[f64],
        n: usize,
        tanh_out: bool,
        mask: Option<&[f32]>,
    ) -> Vec<f64> {
        let mut h = x.to_vec();
        let mut off = 0;
        let nl = sizes.len() - 1;
        for l in 0..nl {
            let (i_n, o_n) = (sizes[l], sizes[l + 1]);
            let mut y = vec![0.0; n * o_n];
            for r in 0..n {
                for o in 0..o_n {
                    let mut s = p[off + i_n * o_n + o];
                    for i in 0..i_n {
                        s += h[r * i_n + i] * p[off + i * o_n + o];
                    }
                    if l + 1 < nl {
                        s = s.max(0.0);
                        if l == 0 {
                            if let Some(m) = mask {
                                s *= f64::from(m[r * o_n + o]);
                            }
                        }
                    } else if tanh_out {
                        s = s.tanh();
                    }
                    y[r * o_n + o] = s;
                }
            }
            off += i_n * o_n + o_n;
            h = y;
        }
        h
    }

    use crate::nn::rbf::reference::q_ref as softmax_q;

    struct Nets<'a> {
        cfg: &'a RbfdqnConfig,
        vp: Vec<f64>,
        lp: Vec<f64>,
    }

    impl Nets<'_> {
        fn sizes(&self) -> (Vec<usize>, Vec<usize>) {
            let c = self.cfg;
            let mut v = vec![c.obs_dim];
            v.extend(std::iter::repeat_n(c.hidden, c.value_layers));
            v.push(c.centroids);
            (v, vec![c.obs_dim, c.hidden, c.centroids * c.act_dim])
        }
        /// (centroids n*k*d, values n*k)
        fn heads(&self, x: &[f64], n: usize, mask: Option<&[f32]>) -> (Vec<f64>, Vec<f64>) {
            let (vs, ls) = self.sizes();
            let v = mlp_ref(&vs, &self.vp, x, n, false, None);
            let mut c = mlp_ref(&ls, &self.lp, x, n, true, mask);
            let d = self.cfg.act_dim;
            for (i, ci) in c.iter_mut().enumerate() {
                *ci *= f64::from(self.cfg.action_bound[i % d]);
            }
            (c, v)
        }
        /// Q at every centroid, n*k.
        fn centroid_q(&self, x: &[f64], n: usize, bias: f64) -> Vec<f64> {
            let (k, d) = (self.cfg.centroids, self.cfg.act_dim);
            let beta = f64::from(self.cfg.temperature);
            let (c, v) = self.heads(x, n, None);
            let mut q = vec![0.0; n * k];
            for j in 0..n {
                let cj = &c[j * k * d..(j + 1) * k * d];
                for i in 0..k {
                    q[j * k + i] = softmax_q(
                        beta,
                        cj,
                        &v[j * k..(j + 1) * k],
                        bias,
                        &cj[i * d..(i + 1) * d],
                        k,
                        d,
                    );
                }
            }
            q
        }
        fn loss(&self, b: &Batch, y: &[f64], bias: f64, mask: &[f32]) -> f64 {
            let (n, k, d) = (b.size, self.cfg.centroids, self.cfg.act_dim);
            let beta = f64::from(self.cfg.temperature);
            let x = f64s(&b.states);
            let (c, v) = self.heads(&x, n, Some(mask));
            let a = f64s(&b.actions);
            (0..n)
                .map(|j| {
                    let q = softmax_q(
                        beta,
                        &c[j * k * d..(j + 1) * k * d],
                        &v[j * k..(j + 1) * k],
                        bias,
                        &a[j * d..(j + 1) * d],
                        k,
                        d,
                    );
                    (q - y[j]).powi(2)
                })
                .sum::<f64>()
                / n as f64
        }
    }

    fn f64s(x: &[f32]) -> Vec<f64> {
        x.iter().map(|&v| f64::from(v)).collect()
    }

    /// Exercises every hook with known effects.
    #[derive(Default)]
    struct HookExplorer {
        trained: usize,
        boot_calls: usize,
    }

    impl Explorer for HookExplorer {
        fn name(&self) -> &str {
            "hooks"
        }
        fn value_bias(&self) -> f32 {
            0.5
        }
        fn shape_rewards(&mut self, _b: &Batch, r: &mut [f32]) {
            for x in r {
                *x += 0.1;
            }
        }
        fn bootstrap_bonus(&mut self, _b: &Batch, bonus: &mut [f32]) -> bool {
            for (j, x) in bonus.iter_mut().enumerate() {
                *x = 0.2 * j as f32;
            }
            true
        }
        fn is_optimistic(&self, p: Phase) -> bool {
            p == Phase::Bootstrap
        }
        fn optimistic_values(&mut self, p: Phase, c: &Candidates<'_>, q: &mut [f32]) {
            assert_eq!(p, Phase::Bootstrap);
            assert_eq!(q.len(), c.n * c.k);
            assert_eq!(c.actions.len(), c.n * c.k * c.act_dim);
            self.boot_calls += 1;
            // Optimism that depends on the candidate action (first coordinate).
            for (i, x) in q.iter_mut().enumerate() {
                *x += c.actions[i * c.act_dim];
            }
        }
        fn train(&mut self, _b: &Batch) {
            self.trained += 1;
        }
    }

    #[test]
    fn targets_and_loss_gradient_match_f64_reference() {
        let mut cfg = tiny(11);
        cfg.lr_value = 0.0;
        cfg.lr_location = 0.0;
        cfg.tau = 0.0;
        let mut agent = Rbfdqn::new(cfg.clone());
        // Make the target nets differ from the online ones.
        let mut rng = crate::rng::stream(5, "perturb");
        for x in agent.value_t.iter_mut().chain(agent.loc_t.iter_mut()) {
            *x += rng.gen_range(-0.05..0.05);
        }
        let batch = random_batch(1, 5, 2, 2);
        let mut ex = HookExplorer::default();
        let stats = agent.update(&batch, &mut ex);
        assert_eq!((ex.trained, ex.boot_calls), (1, 1));
        // Reference targets.
        let tnets = Nets {
            cfg: &cfg,
            vp: f64s(&agent.value_t),
            lp: f64s(&agent.loc_t),
        };
        let qn = tnets.centroid_q(&f64s(&batch.next_states), 5, 0.5);
        let (k, d) = (cfg.centroids, cfg.act_dim);
        let (tc, _) = tnets.heads(&f64s(&batch.next_states), 5, None);
        let mut y = vec![0.0; 5];
        for j in 0..5 {
            let m = (0..k)
                .map(|i| qn[j * k + i] + tc[(j * k + i) * d])
                .fold(f64::MIN, f64::max);
            let r = f64::from(batch.rewards[j]).clamp(-1.0, 1.0) + 0.1;
            y[j] = r + 0.9 * (1.0 - f64::from(batch.terminals[j])) * (m + 0.2 * j as f64);
            assert!(
                (f64::from(agent.work.y[j]) - y[j]).abs() < 1e-5,
                "target {j}"
            );
        }
        // Loss and gradients w.r.t. both networks (online params unchanged: lr 0).
        let mask = agent.work.loc.mask(0)[..5 * cfg.hidden].to_vec();
        assert!(mask.contains(&0.0));
        let nets = Nets {
            cfg: &cfg,
            vp: f64s(&agent.value_p),
            lp: f64s(&agent.loc_p),
        };
        let l = nets.loss(&batch, &y, 0.5, &mask);
        assert!(
            (stats.loss - l).abs() < 1e-5 * l.max(1.0),
            "{} vs {l}",
            stats.loss
        );
        let gv = numeric_grad(&nets.vp, 1e-6, |p| {
            Nets {
                cfg: &cfg,
                vp: p.to_vec(),
                lp: nets.lp.clone(),
            }
            .loss(&batch, &y, 0.5, &mask)
        });
        assert_close(&agent.value_g, &gv, 1e-3, 1e-6).unwrap();
        let gl = numeric_grad(&nets.lp, 1e-6, |p| {
            Nets {
                cfg: &cfg,
                vp: nets.vp.clone(),
                lp: p.to_vec(),
            }
            .loss(&batch, &y, 0.5, &mask)
        });
        assert_close(&agent.loc_g, &gl, 1e-3, 1e-6).unwrap();
        assert!(agent.loc_g.iter().any(|&g| g != 0.0));
    }

    #[test]
    fn act_and_greedy_values_pick_the_brute_force_best_centroid() {
        let cfg = tiny(3);
        let mut agent = Rbfdqn::new(cfg.clone());
        let nets = Nets {
            cfg: &cfg,
            vp: f64s(&agent.value_p),
            lp: f64s(&agent.loc_p),
        };
        let mut rng = crate::rng::stream(8, "states");
        let n = 12; // more than the batch size: greedy_values chunks
        let states: Vec<f32> = (0..n * 2).map(|_| rng.gen_range(-2.0..2.0)).collect();
        let q = nets.centroid_q(&f64s(&states), n, 0.0);
        let (c, _) = nets.heads(&f64s(&states), n, None);
        let (k, d) = (cfg.centroids, cfg.act_dim);
        let mut gv = vec![0.0f32; n];
        agent.greedy_values(&states, n, &mut gv);
        for j in 0..n {
            let (mut bi, mut bv) = (0, f64::MIN);
            for i in 0..k {
                if q[j * k + i] > bv {
                    (bi, bv) = (i, q[j * k + i]);
                }
            }
            let mut a = [0.0f32; 2];
            agent.act(&states[j * 2..j * 2 + 2], None, &mut a);
            for t in 0..d {
                assert!((f64::from(a[t]) - c[(j * k + bi) * d + t]).abs() < 1e-5);
                assert!(a[t].abs() <= cfg.action_bound[t]);
            }
            assert!((f64::from(gv[j]) - bv).abs() < 1e-5);
        }
    }

    /// Forces a chosen centroid in the act phase.
    struct PickLast;
    impl Explorer for PickLast {
        fn name(&self) -> &str {
            "pick-last"
        }
        fn is_optimistic(&self, p: Phase) -> bool {
            p == Phase::Act
        }
        fn optimistic_values(&mut self, p: Phase, c: &Candidates<'_>, q: &mut [f32]) {
            assert_eq!((p, c.n, c.states.len()), (Phase::Act, 1, 2));
            for (i, x) in q.iter_mut().enumerate() {
                *x = if i + 1 == c.k { 1.0 } else { 0.0 };
            }
        }
    }

    #[test]
    fn act_uses_optimistic_values() {
        let cfg = tiny(4);
        let mut agent = Rbfdqn::new(cfg.clone());
        let nets = Nets {
            cfg: &cfg,
            vp: f64s(&agent.value_p),
            lp: f64s(&agent.loc_p),
        };
        let s = [0.3f32, -0.7];
        let (c, _) = nets.heads(&f64s(&s), 1, None);
        let mut a = [0.0f32; 2];
        agent.act(&s, Some(&mut PickLast), &mut a);
        let last = cfg.centroids - 1;
        for t in 0..2 {
            assert!((f64::from(a[t]) - c[last * 2 + t]).abs() < 1e-5);
        }
    }

    #[test]
    fn same_seed_gives_bit_identical_parameters() {
        let run = |seed: u64| {
            let mut a = Rbfdqn::new(tiny(seed));
            for i in 0..4 {
                a.update(&random_batch(i, 5, 2, 2), &mut NoExplorer);
            }
            (
                a.value_p.clone(),
                a.loc_p.clone(),
                a.value_t.clone(),
                a.loc_t.clone(),
            )
        };
        let (x, y) = (run(7), run(7));
        assert!(x == y);
        let z = run(8);
        assert!(x.0 != z.0);
    }

    #[test]
    fn polyak_targets_track_online_parameters() {
        let mut a = Rbfdqn::new(tiny(2));
        assert_eq!(a.value_t, a.value_p);
        let before_t = a.value_t.clone();
        a.update(&random_batch(3, 5, 2, 2), &mut NoExplorer);
        for ((t, p), b) in a.value_t.iter().zip(&a.value_p).zip(&before_t) {
            let want = 0.1 * p + 0.9 * b;
            assert!((t - want).abs() < 1e-6);
        }
    }

    #[test]
    fn learns_a_constant_terminal_reward() {
        let mut cfg = tiny(5);
        cfg.hidden = 32;
        cfg.batch_size = 32;
        cfg.lr_value = 1e-3;
        let mut a = Rbfdqn::new(cfg);
        let mut b = random_batch(9, 32, 2, 2);
        b.rewards.fill(0.7);
        b.terminals.fill(1.0);
        let first = a.update(&b, &mut NoExplorer);
        let mut last = first;
        for _ in 0..400 {
            last = a.update(&b, &mut NoExplorer);
        }
        assert!(first.loss > 0.01, "initial loss {}", first.loss);
        assert!(last.loss < 1e-3, "final loss {}", last.loss);
        assert!((last.mean_q - 0.7).abs() < 0.03, "mean Q {}", last.mean_q);
    }

    #[test]
    fn save_load_round_trip_continues_identically() {
        let mut a = Rbfdqn::new(tiny(6));
        let b = random_batch(2, 5, 2, 2);
        a.update(&b, &mut NoExplorer);
        a.update(&b, &mut NoExplorer);
        let mut buf = Vec::new();
        a.save(&mut buf).unwrap();
        let mut c = Rbfdqn::new(tiny(99));
        c.load(&mut buf.as_slice()).unwrap();
        assert_eq!(c.updates(), 2);
        for _ in 0..2 {
            let sa = a.update(&b, &mut NoExplorer);
            let sc = c.update(&b, &mut NoExplorer);
            assert_eq!(sa, sc);
        }
        assert!(a.value_p == c.value_p && a.loc_p == c.loc_p);
        assert!(a.value_t == c.value_t && a.loc_t == c.loc_t);
        assert!(a.value_opt == c.value_opt && a.loc_opt == c.loc_opt);
    }

    #[test]
    fn load_rejects_mismatched_or_broken_files() {
        let a = Rbfdqn::new(tiny(6));
        let mut buf = Vec::new();
        a.save(&mut buf).unwrap();
        let mut other = tiny(6);
        other.centroids = 4;
        let mut c = Rbfdqn::new(other);
        let e = c.load(&mut buf.as_slice()).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("centroids"), "{e}");
        let mut d = Rbfdqn::new(tiny(6));
        let e = d.load(&mut &buf[..buf.len() - 3]).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("truncated"), "{e}");
        let mut bad = buf.clone();
        bad[0] = b'X';
        let e = d.load(&mut bad.as_slice()).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        // A failed load leaves the agent untouched.
        assert_eq!(d.value_p, Rbfdqn::new(tiny(6)).value_p);
    }

    #[test]
    fn invalid_config_is_rejected_with_the_field_name() {
        let mut c = tiny(1);
        c.action_bound = vec![1.0];
        let e = Rbfdqn::try_new(c).unwrap_err();
        assert_eq!(e.field, "action_bound");
        let mut c = tiny(1);
        c.dropout = 1.0;
        assert_eq!(Rbfdqn::try_new(c).unwrap_err().field, "dropout");
    }
}
