//! Factories: checked [`Settings`] -> environment, agent, explorer.

use crate::agent::rbfdqn::{Rbfdqn, RbfdqnConfig};
use crate::agent::{random::RandomAgent, Agent};
use crate::env::{make_env, Env, EnvError, EnvSpec};
use crate::explore::{none::NoExplorer, Explorer};
use crate::rng;

use super::config::Settings;

/// Errors while building a run's pieces.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The environment could not be built.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// Settings that the pieces reject.
    #[error("{0}")]
    Invalid(String),
}

/// Builds the task with its wrappers.
pub fn build_env(s: &Settings) -> Result<Box<dyn Env>, BuildError> {
    Ok(make_env(&s.run.task, &s.task_options())?)
}

/// Builds the agent for a task.
pub fn build_agent(s: &Settings, spec: &EnvSpec) -> Result<Box<dyn Agent>, BuildError> {
    match s.agent.kind.as_str() {
        "random" => Ok(Box::new(RandomAgent::new(
            &spec.action_low,
            &spec.action_high,
            rng::stream(s.run.seed, "random-agent"),
        ))),
        "rbfdqn" => {
            let mut bound = Vec::with_capacity(spec.act_dim);
            for (lo, hi) in spec.action_low.iter().zip(&spec.action_high) {
                if (lo + hi).abs() > 1e-9 {
                    return Err(BuildError::Invalid(format!(
                        "RBFDQN needs symmetric action bounds; task '{}' has [{lo}, {hi}]",
                        spec.name
                    )));
                }
                bound.push(*hi as f32);
            }
            let a = &s.agent;
            Ok(Box::new(Rbfdqn::new(RbfdqnConfig {
                obs_dim: spec.obs_dim,
                act_dim: spec.act_dim,
                action_bound: bound,
                hidden: a.hidden,
                value_layers: a.value_layers,
                centroids: a.centroids,
                temperature: a.temperature as f32,
                lr_value: a.lr_value as f32,
                lr_location: a.lr_location as f32,
                dropout: a.dropout as f32,
                tau: a.tau as f32,
                gamma: a.gamma as f32,
                reward_clip: a.reward_clip as f32,
                batch_size: a.batch_size,
                seed: rng::splitmix(s.run.seed ^ 0x5eed_a9e7),
            })))
        }
        other => Err(BuildError::Invalid(format!("unknown agent kind '{other}'"))),
    }
}

/// Builds the explorer.
pub fn build_explorer(s: &Settings, _spec: &EnvSpec) -> Result<Box<dyn Explorer>, BuildError> {
    match s.explore.kind.as_str() {
        "none" => Ok(Box::new(NoExplorer)),
        other => Err(BuildError::Invalid(format!(
            "explorer '{other}' is not built yet"
        ))),
    }
}
