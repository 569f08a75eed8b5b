//! The agent's two networks and their forward and backward helpers.
//!
//! [`Networks`] holds the architecture (the value and location [`Mlp`]s) and the few
//! settings the heads need (action bound, N, A, beta); the flat parameters live apart
//! in [`Params`], one value/location pair used three times by the agent (online,
//! target, gradient), so every helper works with either the online or the target set.
//! [`Work`] holds the preallocated buffers of one batch capacity.
//!
//! Architecture (the authors' release, `rbfdqn/RBFDQN.py`): value
//! `S -> H (x value_layers) -> N` with ReLU hidden layers and a linear output;
//! location `S -> H`, dropout, ReLU, `H -> N * A`, tanh, times the action bound.

use super::config::RbfdqnConfig;
use crate::nn::init;
use crate::nn::rbf::{self, RbfShape};
use crate::nn::{Activation, Mlp, MlpWork};
use crate::rng::Rng;

/// Flat parameters (or gradients) of the value and the location network.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Params {
    /// Value network, [`Networks::value`]'s layout.
    pub(super) value: Vec<f32>,
    /// Location network, [`Networks::loc`]'s layout.
    pub(super) loc: Vec<f32>,
}

/// The value and location networks, without their parameters.
#[derive(Debug, Clone)]
pub(super) struct Networks {
    /// Value network `S -> N`.
    pub(super) value: Mlp,
    /// Location network `S -> N * A` (tanh output, before the bound scaling).
    pub(super) loc: Mlp,
    action_bound: Vec<f32>,
    centroids: usize,
    act_dim: usize,
    temperature: f32,
}

/// Batches of at least this many states run the two networks side by side when more
/// than one thread is in use (smaller ones, such as acting, stay on one thread).
const PARALLEL_MIN_ROWS: usize = 32;

/// Buffers for one batch capacity.
#[derive(Debug, Clone)]
pub(super) struct Work {
    pub(super) cap: usize,
    pub(super) value: MlpWork,
    pub(super) loc: MlpWork,
    /// `cap * N * A` centroids (bound-scaled).
    pub(super) centroids: Vec<f32>,
    /// `cap * N` values.
    pub(super) values: Vec<f32>,
    /// `cap * N` Q at the centroids.
    pub(super) q: Vec<f32>,
    /// `cap` best centroids (index, value) under the explorer's values.
    pub(super) best: Vec<(usize, f32)>,
    pub(super) dist: Vec<f32>,
    pub(super) weights: Vec<f32>,
    pub(super) qsa: Vec<f32>,
    pub(super) y: Vec<f32>,
    pub(super) rewards: Vec<f32>,
    pub(super) bonus: Vec<f32>,
    pub(super) dq: Vec<f32>,
    pub(super) d_values: Vec<f32>,
    pub(super) d_centroids: Vec<f32>,
    pub(super) scratch: Vec<f32>,
}

impl Networks {
    /// The architecture of a (validated) configuration.
    pub(super) fn new(cfg: &RbfdqnConfig) -> Self {
        let (s, a, h, k) = (cfg.obs_dim, cfg.act_dim, cfg.hidden, cfg.centroids);
        let mut sizes = vec![s];
        sizes.extend(std::iter::repeat_n(h, cfg.value_layers));
        sizes.push(k);
        let value = Mlp::new(&sizes, Activation::Relu, Activation::Identity);
        let loc = Mlp::new(&[s, h, k * a], Activation::Relu, Activation::Tanh)
            .with_dropout(0, cfg.dropout);
        Networks {
            value,
            loc,
            action_bound: cfg.action_bound.clone(),
            centroids: k,
            act_dim: a,
            temperature: cfg.temperature,
        }
    }

    /// The release's initialisation from `rng`: PyTorch's default for every value
    /// layer, then Xavier uniform with a zero bias for the first location layer and
    /// `U(-0.1, 0.1)` weights, `U(-1, 1)` bias for the last.
    pub(super) fn init_params(&self, rng: &mut Rng) -> Params {
        let mut value = vec![0.0; self.value.n_params()];
        for l in self.value.layers() {
            init::torch_default(rng, l, &mut value);
        }
        let mut loc = vec![0.0; self.loc.n_params()];
        init::xavier_uniform_zero_bias(rng, &self.loc.layers()[0], &mut loc);
        init::uniform_layer(rng, &self.loc.layers()[1], &mut loc, 0.1, 1.0);
        Params { value, loc }
    }

    /// All-zero parameters (a gradient buffer).
    pub(super) fn zero_params(&self) -> Params {
        Params {
            value: vec![0.0; self.value.n_params()],
            loc: vec![0.0; self.loc.n_params()],
        }
    }

    /// A workspace for batches of up to `cap` states.
    pub(super) fn work(&self, cap: usize) -> Work {
        let (k, d) = (self.centroids, self.act_dim);
        Work {
            cap,
            value: self.value.work(cap),
            loc: self.loc.work(cap),
            centroids: vec![0.0; cap * k * d],
            values: vec![0.0; cap * k],
            q: vec![0.0; cap * k],
            best: vec![(0, 0.0); cap],
            dist: vec![0.0; cap * k],
            weights: vec![0.0; cap * k],
            qsa: vec![0.0; cap],
            y: vec![0.0; cap],
            rewards: vec![0.0; cap],
            bonus: vec![0.0; cap],
            dq: vec![0.0; cap],
            d_values: vec![0.0; cap * k],
            d_centroids: vec![0.0; cap * k * d],
            scratch: vec![0.0; rbf::centroid_scratch_len(k, d)],
        }
    }

    /// The RBF head's shape for `n` states.
    pub(super) fn shape(&self, n: usize) -> RbfShape {
        RbfShape {
            n,
            k: self.centroids,
            d: self.act_dim,
            beta: self.temperature,
        }
    }

    /// Centroids, values (+ bias) and Q at every centroid of `n` states with the given
    /// parameters, without dropout, into `w.centroids`, `w.values`, `w.q`.
    pub(super) fn centroid_q(&self, p: &Params, x: &[f32], n: usize, bias: f32, w: &mut Work) {
        self.forward_into(p, x, n, w, None);
        rbf::centroid_values(
            self.shape(n),
            &w.centroids,
            &w.values,
            bias,
            &mut w.q,
            &mut w.scratch,
        );
    }

    /// Both networks' forwards ([`Networks::centroids_into`], dropout only with `rng`,
    /// and [`Networks::values_into`]): independent, so side by side when more than one
    /// thread is in use and the batch has at least [`PARALLEL_MIN_ROWS`] states.
    pub(super) fn forward_into(
        &self,
        p: &Params,
        x: &[f32],
        n: usize,
        w: &mut Work,
        rng: Option<&mut Rng>,
    ) {
        let Work {
            loc,
            centroids,
            value,
            values,
            ..
        } = w;
        let loc_pass = move || self.centroids_into(&p.loc, x, n, loc, centroids, rng);
        let mut value_pass = move || self.values_into(&p.value, x, n, value, values);
        if n >= PARALLEL_MIN_ROWS {
            crate::nn::parallel::both(loc_pass, value_pass);
        } else {
            loc_pass();
            value_pass();
        }
    }

    /// Location forward (dropout only with `rng`) and bound scaling into
    /// `centroids` (`n * N * A`).
    fn centroids_into(
        &self,
        p_loc: &[f32],
        x: &[f32],
        n: usize,
        w_loc: &mut MlpWork,
        centroids: &mut [f32],
        rng: Option<&mut Rng>,
    ) {
        let d = self.act_dim;
        let t = self.loc.forward(p_loc, x, n, w_loc, rng);
        for (o, ti) in centroids[..t.len()]
            .chunks_exact_mut(d)
            .zip(t.chunks_exact(d))
        {
            for ((oo, &tt), &b) in o.iter_mut().zip(ti).zip(&self.action_bound) {
                *oo = tt * b;
            }
        }
    }

    /// Value forward into `values` (`n * N`).
    fn values_into(
        &self,
        p_value: &[f32],
        x: &[f32],
        n: usize,
        w_value: &mut MlpWork,
        values: &mut [f32],
    ) {
        let k = self.centroids;
        let v = self.value.forward(p_value, x, n, w_value, None);
        values[..n * k].copy_from_slice(v);
    }

    /// Backward of the value network after [`Networks::values_into`] on the same `x`,
    /// `n` and workspace, given the RBF head's `d_values`; overwrites `g_value`.
    pub(super) fn backward_value(
        &self,
        p_value: &[f32],
        x: &[f32],
        n: usize,
        w_value: &mut MlpWork,
        d_values: &[f32],
        g_value: &mut [f32],
    ) {
        let k = self.centroids;
        self.value
            .backward(p_value, x, n, w_value, &d_values[..n * k], g_value, None);
    }

    /// Backward of the location network after [`Networks::centroids_into`] on the same
    /// `x`, `n` and workspace, given the RBF head's `d_centroids` (scaled here in place
    /// by the action bound, the derivative of a centroid by its tanh output);
    /// overwrites `g_loc`. Independent of [`Networks::backward_value`]: the two can run
    /// side by side.
    pub(super) fn backward_loc(
        &self,
        p_loc: &[f32],
        x: &[f32],
        n: usize,
        w_loc: &mut MlpWork,
        d_centroids: &mut [f32],
        g_loc: &mut [f32],
    ) {
        let (k, d) = (self.centroids, self.act_dim);
        let dc = &mut d_centroids[..n * k * d];
        for c in dc.chunks_exact_mut(d) {
            for (gg, &b) in c.iter_mut().zip(&self.action_bound) {
                *gg *= b;
            }
        }
        self.loc.backward(p_loc, x, n, w_loc, dc, g_loc, None);
    }
}
