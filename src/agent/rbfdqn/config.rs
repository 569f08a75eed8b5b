//! The agent's hyperparameters ([`RbfdqnConfig`]), their release defaults and their
//! validation ([`RbfdqnConfig::validate`], [`RbfdqnConfigError`]). The allowed ranges
//! agree with the crate's settings schema (`src/experiment/settings/`).

/// RBFDQN hyperparameters; [`RbfdqnConfig::release`] gives the authors' release
/// settings (`rbfdqn/RBFDQN.py`).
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
        let finite_positive = |x: f32| x.is_finite() && x > 0.0;
        if self.obs_dim == 0 {
            return bad("obs_dim", self.obs_dim.to_string(), "at least 1");
        }
        if self.act_dim == 0 {
            return bad("act_dim", self.act_dim.to_string(), "at least 1");
        }
        if self.action_bound.len() != self.act_dim
            || !self.action_bound.iter().all(|&b| finite_positive(b))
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
        if !finite_positive(self.temperature) {
            return bad(
                "temperature",
                self.temperature.to_string(),
                "finite and > 0",
            );
        }
        if !finite_positive(self.lr_value) {
            return bad("lr_value", self.lr_value.to_string(), "finite and > 0");
        }
        if !finite_positive(self.lr_location) {
            return bad(
                "lr_location",
                self.lr_location.to_string(),
                "finite and > 0",
            );
        }
        if !(0.0..=0.99).contains(&self.dropout) {
            return bad("dropout", self.dropout.to_string(), "in [0, 0.99]");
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
