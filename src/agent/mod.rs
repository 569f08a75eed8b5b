//! Agents: the [`Agent`] trait and its implementations (RBFDQN, TD3, random).
//!
//! An agent owns its networks and optimisers. It sees exploration only through the
//! [`Explorer`] hooks passed into [`Agent::act`] and [`Agent::update`]; the training
//! loop owns the environment, the replay buffer and the policy noise (e-greedy or
//! Gaussian, see [`crate::experiment`]).

pub mod ddpg;
pub mod random;
pub mod rbfdqn;
pub mod td3;

use crate::explore::{Explorer, Phase};
use crate::replay::Batch;

/// What one update reports.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UpdateStats {
    /// Training loss of the update (MSE of the TD error).
    pub loss: f64,
    /// Mean Q(s, a) over the batch.
    pub mean_q: f64,
    /// Seconds spent inside the explorer's optimistic-value hook.
    pub explore_seconds: f64,
}

/// A learning agent acting in a continuous action space.
pub trait Agent: Send {
    /// Agent name (for logs).
    fn name(&self) -> &str;

    /// Writes the greedy action for `obs` into `action` (length = action dimension,
    /// within the task's bounds): the action maximising the explorer's values of the
    /// phase, [`Phase::Act`] in training episodes (optimistic, with the value bias) or
    /// [`Phase::Evaluate`] in greedy evaluation.
    fn act(&mut self, obs: &[f32], explorer: &mut dyn Explorer, phase: Phase, action: &mut [f32]);

    /// [`Agent::act`], and the value of the action it writes under the explorer's
    /// values of the phase (for value maps). The default acts and reports no value.
    fn greedy(
        &mut self,
        obs: &[f32],
        explorer: &mut dyn Explorer,
        phase: Phase,
        action: &mut [f32],
    ) -> Option<f32> {
        self.act(obs, explorer, phase, action);
        None
    }

    /// One gradient update on `batch`. The agent calls the explorer's hooks
    /// (value bias, reward shaping, bootstrap bonus, optimistic bootstrap values,
    /// explorer training).
    fn update(&mut self, batch: &Batch, explorer: &mut dyn Explorer) -> UpdateStats;

    /// The values `Q(s, pi(s))` of `n` observations (`n * obs_dim`) into `out`, for
    /// agents with a policy and a critic (DDPG: a goal-conditioned run scores candidate
    /// goals with them). Returns false (the default) when the agent has none.
    fn values(&mut self, _obs: &[f32], _n: usize, _out: &mut [f32]) -> bool {
        false
    }

    /// Whether [`Agent::update`] does anything (the random agent does not learn).
    fn learns(&self) -> bool {
        true
    }

    /// Serialises the agent's parameters (a checkpoint).
    fn save(&self, w: &mut dyn std::io::Write) -> std::io::Result<()>;

    /// Restores parameters written by [`Agent::save`].
    fn load(&mut self, r: &mut dyn std::io::Read) -> std::io::Result<()>;
}
