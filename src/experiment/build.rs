//! Factories: checked [`Settings`] -> environment, agent, explorer.

use crate::agent::ddpg::{Ddpg, DdpgConfig};
use crate::agent::rbfdqn::{Rbfdqn, RbfdqnConfig};
use crate::agent::td3::{Td3, Td3Config};
use crate::agent::{random::RandomAgent, Agent};
use crate::env::{Env, EnvError, EnvSpec};
use crate::explore::doie::DoieExplorer;
use crate::explore::knownness::{DoieConfig, DoieConfigError, IndexKind, Knownness};
use crate::explore::mpe::Mpe;
use crate::explore::opiq::{CountsConfig, Opiq};
use crate::explore::opt_bias::OptBias;
use crate::explore::prediction::PredictionConfig;
use crate::explore::q_max::QMax;
use crate::explore::reward_shaping::RewardShaping;
use crate::explore::rnd::Rnd;
use crate::explore::{none::NoExplorer, Explorer};
use crate::rng;

use super::settings::{AgentKind, ExploreKind, Settings};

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
    Ok(crate::env::make_task(s.task(), &s.task_options())?)
}

/// Builds the agent for a task.
pub fn build_agent(s: &Settings, spec: &EnvSpec) -> Result<Box<dyn Agent>, BuildError> {
    let seed = s.run().seed;
    match s.agent().kind {
        AgentKind::Random => Ok(Box::new(RandomAgent::new(
            &spec.action_low,
            &spec.action_high,
            rng::stream(seed, "random-agent"),
        ))),
        AgentKind::Rbfdqn => {
            let agent = Rbfdqn::try_new(rbfdqn_config(s, spec)?)
                .map_err(|err| BuildError::Invalid(err.to_string()))?;
            Ok(Box::new(agent))
        }
        AgentKind::Ddpg => {
            let view = crate::env::goal::GoalView::of(s.task()).ok_or_else(|| {
                BuildError::Invalid(format!(
                    "agent.kind = \"ddpg\" is goal-conditioned; task '{}' has no goal view",
                    s.task()
                ))
            })?;
            let (a, o) = (s.agent(), s.omega());
            let mut c = DdpgConfig::mrl(
                spec.obs_dim + view.dim,
                spec.act_dim,
                symmetric_bounds(spec, "DDPG")?,
                rng::splitmix(seed ^ 0xdd_96),
            );
            c.hidden = a.hidden;
            c.layers = a.value_layers;
            c.lr_actor = a.lr_actor as f32;
            c.lr_critic = a.lr_value as f32;
            c.gamma = a.gamma as f32;
            c.tau = a.tau as f32;
            c.target_every = o.target_every as u64;
            c.action_l2 = o.action_l2 as f32;
            c.grad_clip = o.grad_clip as f32;
            c.obs_clip = o.obs_clip as f32;
            c.critic_head_scale = o.critic_head_scale as f32;
            c.target_clip = if o.clip_targets && a.gamma < 1.0 {
                Some(((-1.0 / (1.0 - a.gamma)) as f32, 0.0))
            } else {
                None
            };
            c.batch_size = s.replay().batch_size;
            let agent = Ddpg::try_new(c).map_err(|e| BuildError::Invalid(e.to_string()))?;
            Ok(Box::new(agent))
        }
        AgentKind::Td3 => {
            let a = s.agent();
            let bound = symmetric_bounds(spec, "TD3")?;
            let agent = Td3::try_new(Td3Config {
                obs_dim: spec.obs_dim,
                act_dim: spec.act_dim,
                action_bound: bound,
                hidden: a.hidden,
                critic_layers: a.value_layers,
                lr_critic: a.lr_value as f32,
                lr_actor: a.lr_actor as f32,
                tau: a.tau as f32,
                gamma: a.gamma as f32,
                reward_clip: a.reward_clip as f32,
                policy_noise: a.policy_noise as f32,
                noise_clip: a.noise_clip as f32,
                batch_size: s.replay().batch_size,
                seed: rng::splitmix(seed ^ 0x7d3),
            })
            .map_err(|err| BuildError::Invalid(err.to_string()))?;
            Ok(Box::new(agent))
        }
    }
}

/// The evaluation agent of `run.evaluation_agent`: the run's base agent with its own
/// initialisation (another seed stream), trained without the explorer.
pub fn build_evaluation_agent(s: &Settings, spec: &EnvSpec) -> Result<Box<dyn Agent>, BuildError> {
    let mut u = s.to_unchecked();
    u.run.seed = rng::splitmix(s.run().seed ^ 0xe7a1_a9e7);
    let other = u.check().map_err(|e| BuildError::Invalid(e.to_string()))?;
    build_agent(&other, spec)
}

/// The RBFDQN configuration of a run on a task (the agent `build_agent` builds).
pub fn rbfdqn_config(s: &Settings, spec: &EnvSpec) -> Result<RbfdqnConfig, BuildError> {
    let bound = symmetric_bounds(spec, "RBFDQN")?;
    let a = s.agent();
    Ok(RbfdqnConfig {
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
        batch_size: s.replay().batch_size,
        seed: rng::splitmix(s.run().seed ^ 0x5eed_a9e7),
    })
}

/// The action bounds of a task whose actions are symmetric, `[-b, b]`.
fn symmetric_bounds(spec: &EnvSpec, agent: &str) -> Result<Vec<f32>, BuildError> {
    let mut bound = Vec::with_capacity(spec.act_dim);
    for (lo, hi) in spec.action_low.iter().zip(&spec.action_high) {
        if (lo + hi).abs() > 1e-9 {
            return Err(BuildError::Invalid(format!(
                "{agent} needs symmetric action bounds; task '{}' has [{lo}, {hi}]",
                spec.name
            )));
        }
        bound.push(*hi as f32);
    }
    Ok(bound)
}

/// The DOIE settings of a run (knownness and blend), validated by the knownness
/// module against the task's dimensions.
pub fn doie_config(s: &Settings) -> DoieConfig {
    let (e, d) = (s.explore(), s.doie());
    DoieConfig {
        d0: d.d0,
        epsilon: d.epsilon,
        alpha: e.alpha,
        kernel: d.kernel,
        scaling: e.scaling,
        bound_scale: s.bound_scale().to_vec(),
        action_bound_scale: Some(s.action_bound_scale().to_vec()),
        clip_targets: d.clip_targets,
        min_points: e.min_points as u64,
        delta: 1e-6,
        index: IndexKind::Auto,
    }
}

/// The knownness module a DOIE run of these settings starts with (empty): over states
/// and actions, or over states alone for the state-only ablation, as the explorer
/// builds it (the Python package's `doie.Knownness`).
pub fn knownness_module(s: &Settings) -> Result<Knownness, DoieConfigError> {
    let (obs, act) = (s.task().obs_dim(), s.task().act_dim());
    let cfg = doie_config(s);
    if s.doie().state_only_knownness {
        let cfg = DoieConfig {
            action_bound_scale: None,
            ..cfg
        };
        Knownness::new(&cfg, obs, 0)
    } else {
        Knownness::new(&cfg, obs, act)
    }
}

/// The `Q_max` provider of a run.
pub fn q_max_provider(s: &Settings) -> Box<dyn QMax> {
    s.explore()
        .q_max_shape
        .build(s.explore().q_max as f32, s.agent().gamma as f32)
}

/// Builds the explorer.
pub fn build_explorer(s: &Settings, spec: &EnvSpec) -> Result<Box<dyn Explorer>, BuildError> {
    let e = s.explore();
    match e.kind {
        // MEGA's and OMEGA's goal side lives in the goal-conditioned episode loop
        // (`train::goal`); the agent's hooks are neutral.
        ExploreKind::None | ExploreKind::Mega | ExploreKind::Omega => Ok(Box::new(NoExplorer)),
        ExploreKind::Doie => {
            let x = if s.doie().state_only_knownness {
                DoieExplorer::state_only(&doie_config(s), spec.obs_dim, q_max_provider(s))
            } else {
                DoieExplorer::new(
                    &doie_config(s),
                    spec.obs_dim,
                    spec.act_dim,
                    q_max_provider(s),
                )
            }
            .map_err(|err| BuildError::Invalid(err.to_string()))?;
            Ok(Box::new(x))
        }
        ExploreKind::OptBias => Ok(Box::new(OptBias::new(e.q_max as f32))),
        ExploreKind::Rnd | ExploreKind::Mpe => {
            let cfg = PredictionConfig {
                scaling: if e.kind == ExploreKind::Rnd {
                    s.rnd().scaling
                } else {
                    s.mpe().scaling
                } as f32,
                hidden: s.predictor().hidden,
                lr: s.predictor().lr as f32,
                normalize: s.mpe().normalize,
            };
            let seed = rng::splitmix(s.run().seed ^ 0xb0_7a5);
            Ok(if e.kind == ExploreKind::Rnd {
                Box::new(Rnd::new(cfg, spec.obs_dim, seed))
            } else {
                Box::new(Mpe::new(cfg, spec.obs_dim, spec.act_dim, seed))
            })
        }
        ExploreKind::Opiq => {
            let mut factors = s.bound_scale().to_vec();
            factors.extend(s.action_bound_scale().iter().map(|x| x * e.alpha));
            let o = s.opiq();
            let cfg = CountsConfig {
                cell: o.cell,
                beta: o.beta as f32,
                c: o.c as f32,
                exponent: o.exponent as f32,
                bonus_in_bootstrap: o.bonus_in_bootstrap,
                scaling: e.scaling,
                factors,
                min_points: e.min_points,
            };
            Ok(Box::new(Opiq::new(cfg, spec.obs_dim, spec.act_dim)))
        }
        ExploreKind::RewardShaping => {
            let mut r = RewardShaping::new(s.agent().gamma as f32);
            r.alpha = s.reward_shaping().alpha as f32;
            r.potential = s.reward_shaping().potential;
            Ok(Box::new(r))
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::agent::rbfdqn::RbfdqnConfig;
    use crate::experiment::presets::Profile;
    use crate::experiment::settings_for;

    #[test]
    fn the_agents_checks_agree_with_the_schema_at_the_edges() {
        // Each value is either accepted by both the settings and RBFDQN or by neither.
        let cases: &[(&str, f64)] = &[
            ("agent.temperature", 0.0),
            ("agent.temperature", 1e-3),
            ("agent.lr_value", 0.0),
            ("agent.lr_value", 1e-6),
            ("agent.lr_location", 0.0),
            ("agent.dropout", 0.0),
            ("agent.dropout", 0.99),
            ("agent.dropout", 0.995),
            ("agent.tau", 0.0),
            ("agent.tau", 1.0),
            ("agent.tau", 1.5),
            ("agent.gamma", 1.0),
            ("agent.reward_clip", f64::INFINITY),
            ("agent.reward_clip", 0.0),
        ];
        for &(key, v) in cases {
            let text = if v.is_infinite() {
                "inf".to_string()
            } else {
                format!("{v:?}")
            };
            let schema_ok = settings_for(
                "pointmaze",
                "doie",
                Profile::Paper,
                None,
                &[format!("{key}={text}")],
            )
            .is_ok();
            let mut c = RbfdqnConfig::release(2, 2, vec![0.95, 0.95], 0);
            let v32 = v as f32;
            match key {
                "agent.temperature" => c.temperature = v32,
                "agent.lr_value" => c.lr_value = v32,
                "agent.lr_location" => c.lr_location = v32,
                "agent.dropout" => c.dropout = v32,
                "agent.tau" => c.tau = v32,
                "agent.gamma" => c.gamma = v32,
                "agent.reward_clip" => c.reward_clip = v32,
                _ => unreachable!(),
            }
            assert_eq!(schema_ok, c.validate().is_ok(), "{key} = {v}");
        }
    }

    #[test]
    fn doies_checks_agree_with_the_schema_at_the_edges() {
        // The engine checks its own config (it stands alone); each value is accepted
        // by both the settings and `DoieConfig::validate` or by neither.
        let cases: &[(&str, f64)] = &[
            ("explore.doie.d0", 0.0),
            ("explore.doie.d0", 1e-30),
            ("explore.doie.d0", 1e-40),
            ("explore.doie.d0", 3e38),
            ("explore.doie.d0", 1e39),
            ("explore.doie.epsilon", 0.0),
            ("explore.doie.epsilon", -1e-3),
            ("explore.doie.epsilon", 1e-40),
            ("explore.doie.epsilon", 0.5),
            ("explore.alpha", 0.0),
            ("explore.alpha", 1e-3),
            ("explore.alpha", -1.0),
        ];
        for &(key, v) in cases {
            let over = [format!("{key}={v:?}")];
            let schema = settings_for("pointmaze", "doie", Profile::Paper, None, &over);
            let mut c = super::doie_config(
                &settings_for("pointmaze", "doie", Profile::Paper, None, &[]).unwrap(),
            );
            match key {
                "explore.doie.d0" => c.d0 = v,
                "explore.doie.epsilon" => c.epsilon = v,
                "explore.alpha" => c.alpha = v,
                _ => unreachable!(),
            }
            let engine = c.validate(2, 2);
            assert_eq!(schema.is_ok(), engine.is_ok(), "{key} = {v}: {engine:?}");
            if let Ok(s) = schema {
                assert_eq!(super::doie_config(&s), c, "{key} = {v}");
            }
        }
    }
}
