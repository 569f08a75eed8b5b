//! RBFDQN (Asadi et al. 2021) as released by the DOIE authors: a value network with
//! N outputs, a location network placing N centroid actions, and an RBF head that
//! interpolates the values by `softmax(-beta * ||a - c_i||)`.
//!
//! TODO(nn helper): implementation.

use super::{Agent, UpdateStats};
use crate::explore::Explorer;
use crate::replay::Batch;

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

/// The RBFDQN agent.
pub struct Rbfdqn {
    cfg: RbfdqnConfig,
}

impl Rbfdqn {
    /// Builds the networks with the release's initialisation.
    pub fn new(cfg: RbfdqnConfig) -> Self {
        Rbfdqn { cfg }
    }

    /// The configuration.
    pub fn config(&self) -> &RbfdqnConfig {
        &self.cfg
    }
}

impl Agent for Rbfdqn {
    fn name(&self) -> &str {
        "rbfdqn"
    }
    fn act(&mut self, _obs: &[f32], _explorer: Option<&mut dyn Explorer>, _action: &mut [f32]) {
        todo!("RBFDQN act")
    }
    fn update(&mut self, _batch: &Batch, _explorer: &mut dyn Explorer) -> UpdateStats {
        todo!("RBFDQN update")
    }
    fn save(&self, _w: &mut dyn std::io::Write) -> std::io::Result<()> {
        todo!()
    }
    fn load(&mut self, _r: &mut dyn std::io::Read) -> std::io::Result<()> {
        todo!()
    }
}
