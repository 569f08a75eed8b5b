//! Presets: the paper's settings for each task and method, as TOML tables that the
//! configuration layer ([`super::config`]) validates.
//!
//! A run's raw settings are, in order of precedence (last wins): [`defaults`], the
//! task preset ([`task_preset`]), the method preset ([`method_preset`]), a config file,
//! and `--set` overrides.
//!
//! Where the paper's tables (Appendix 4, Table 1) and the authors' released parameter
//! files differ, the [`Profile::Paper`] presets follow the paper and
//! [`Profile::Release`] the release files (REFERENCE.md section 5):
//!
//! | task | setting | paper | release |
//! |---|---|---|---|
//! | pendulum | updates per episode | 1000 | 100 |
//! | ball_in_cup | updates per episode | 1000 | 100 |
//! | mountaincar | updates per episode | 1000 | 200 |
//! | mountaincar | DOIE d0 | 0.3 | 0.25 |
//! | hopper | DOIE epsilon | 0.25 | 0.6 |
//! | hopper | DOIE alpha | 2.0 | 1.0 |
//! | pendulum, acrobot, ball_in_cup | adaptive scaling | yes | no |

use toml::{Table, Value};

use super::config::{set_key, ConfigError};

/// Method presets.
pub const METHODS: &[&str] = &[
    "rbfdqn",
    "random",
    "doie",
    "doie-shaped",
    "doie-antishaped",
    "reward-shaping",
    "opt-bias",
];

/// One-line descriptions of the methods, in the order of [`METHODS`].
pub const METHOD_DOCS: &[&str] = &[
    "RBFDQN with e-greedy (or the task's Gaussian) noise, no directed exploration",
    "uniform random actions, no learning",
    "DOIE: knownness over an epsilon-covering set, optimistic Q+ in bootstrapping and acting",
    "DOIE with MountainCar value shaping Q_max(s) = 100 gamma^m (mountaincar only)",
    "DOIE with MountainCar anti-shaping Q_max(s) = 100 gamma^-m (mountaincar only)",
    "RBFDQN with potential-based reward shaping, alpha 10 (mountaincar only)",
    "OptBias: Q_max added to the value network's outputs",
];

/// Which source of numbers the presets follow where paper and release differ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Profile {
    /// The paper's tables.
    #[default]
    Paper,
    /// The authors' released parameter files.
    Release,
}

impl std::str::FromStr for Profile {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(Profile::Paper),
            "release" => Ok(Profile::Release),
            _ => Err(format!("unknown profile '{s}': expected paper or release")),
        }
    }
}

fn put(t: &mut Table, key: &str, v: impl Into<Value>) {
    set_key(t, key, v.into()).expect("preset keys are well formed");
}

fn floats(xs: &[f64]) -> Value {
    Value::Array(xs.iter().map(|&x| Value::Float(x)).collect())
}

/// Settings shared by every run.
pub fn defaults() -> Table {
    let mut t = Table::new();
    put(&mut t, "run.seed", 0);
    put(&mut t, "run.episodes", 300);
    put(&mut t, "run.updates_per_episode", 100);
    put(&mut t, "run.eval_episodes", 5);
    put(&mut t, "run.exploration_radius", 0.05);
    put(&mut t, "run.save_visited", true);
    put(&mut t, "run.checkpoint", true);
    put(&mut t, "env.frame_skip", 1);
    put(&mut t, "env.settle_steps", 0);
    put(&mut t, "agent.kind", "rbfdqn");
    put(&mut t, "agent.hidden", 512);
    put(&mut t, "agent.value_layers", 3);
    put(&mut t, "agent.centroids", 20);
    put(&mut t, "agent.temperature", 1.0);
    put(&mut t, "agent.lr_value", 5e-4);
    put(&mut t, "agent.lr_location", 5e-5);
    put(&mut t, "agent.dropout", 0.4);
    put(&mut t, "agent.tau", 0.005);
    put(&mut t, "agent.gamma", 0.99);
    put(&mut t, "agent.reward_clip", 20.0);
    put(&mut t, "agent.batch_size", 256);
    put(&mut t, "agent.buffer_size", 500_000);
    put(&mut t, "agent.policy", "e_greedy");
    put(&mut t, "agent.epsilon_decay", 2.75);
    put(&mut t, "agent.gaussian_std", 0.05);
    put(&mut t, "agent.gaussian_clip", false);
    put(&mut t, "explore.kind", "none");
    put(&mut t, "explore.q_max", 100.0);
    put(&mut t, "explore.q_max_shape", "constant");
    put(&mut t, "explore.d0", 1.0);
    put(&mut t, "explore.epsilon", 0.0);
    put(&mut t, "explore.alpha", 1.0);
    put(&mut t, "explore.kernel", "polynomial");
    put(&mut t, "explore.scaling", "fixed");
    put(&mut t, "explore.bound_scale", 1.0);
    put(&mut t, "explore.clip_targets", true);
    put(&mut t, "explore.min_points", 10);
    put(&mut t, "explore.shaping_alpha", 10.0);
    put(&mut t, "explore.shaping_potential", "progress");
    t
}

/// The task preset (REFERENCE.md section 5).
pub fn task_preset(task: &str, profile: Profile) -> Result<Table, ConfigError> {
    let paper = profile == Profile::Paper;
    let mut t = Table::new();
    put(&mut t, "run.task", task);
    match task {
        "pointmaze" => {
            put(&mut t, "run.episodes", 2000);
            put(&mut t, "run.updates_per_episode", 100);
            put(&mut t, "env.max_episode_steps", 50);
            put(&mut t, "agent.lr_value", 2.5e-4);
            put(&mut t, "agent.lr_location", 1e-4);
            put(&mut t, "agent.centroids", 30);
            put(&mut t, "agent.temperature", 0.2);
            put(&mut t, "agent.reward_clip", 1.0);
            put(&mut t, "explore.q_max", 1.0);
            put(&mut t, "explore.bound_scale", floats(&[0.1, 0.1]));
            put(&mut t, "explore.d0", 0.1);
            put(&mut t, "explore.epsilon", 0.001);
            put(&mut t, "explore.alpha", 0.01);
            put(&mut t, "explore.scaling", "fixed");
        }
        "mountaincar" => {
            put(&mut t, "run.episodes", 200);
            put(
                &mut t,
                "run.updates_per_episode",
                if paper { 1000 } else { 200 },
            );
            put(&mut t, "env.max_episode_steps", 80);
            put(&mut t, "agent.lr_value", 5e-4);
            put(&mut t, "agent.lr_location", 1e-4);
            put(&mut t, "agent.centroids", 30);
            put(&mut t, "agent.temperature", 1.0);
            put(&mut t, "agent.reward_clip", 100.0);
            put(&mut t, "explore.q_max", 100.0);
            put(&mut t, "explore.bound_scale", floats(&[0.55, 7.14]));
            put(&mut t, "explore.d0", if paper { 0.3 } else { 0.25 });
            put(&mut t, "explore.epsilon", 0.0);
            put(&mut t, "explore.alpha", 1.0);
            put(&mut t, "explore.scaling", "fixed");
        }
        "pendulum" | "acrobot" | "ball_in_cup" | "hopper" => {
            // (updates paper, updates release, lr value, lr location, beta,
            //  d0, epsilon paper, epsilon release, alpha paper, alpha release,
            //  adaptive in release)
            let (up, ur, lv, ll, beta, d0, ep, er, ap, ar, adaptive_release) = match task {
                "pendulum" => (1000, 100, 1e-3, 1e-4, 1.0, 2.0, 0.1, 0.1, 4.0, 4.0, false),
                "acrobot" => (
                    1000, 1000, 5e-4, 5e-5, 0.5, 0.3, 0.25, 0.25, 2.0, 2.0, false,
                ),
                "ball_in_cup" => (1000, 100, 5e-4, 5e-5, 1.0, 2.0, 0.75, 0.75, 2.0, 2.0, false),
                _ => (1000, 1000, 1e-4, 1e-5, 2.0, 1.0, 0.25, 0.6, 2.0, 1.0, true),
            };
            put(&mut t, "run.episodes", 300);
            put(
                &mut t,
                "run.updates_per_episode",
                if paper { up } else { ur },
            );
            put(&mut t, "run.exploration_radius", 0.1);
            put(&mut t, "env.max_episode_steps", 1000);
            put(&mut t, "env.settle_steps", 1000);
            put(
                &mut t,
                "env.frame_skip",
                if task == "acrobot" { 2 } else { 1 },
            );
            put(&mut t, "agent.lr_value", lv);
            put(&mut t, "agent.lr_location", ll);
            put(&mut t, "agent.centroids", 20);
            put(&mut t, "agent.temperature", beta);
            put(&mut t, "agent.reward_clip", 20.0);
            if task == "acrobot" {
                put(&mut t, "agent.policy", "gaussian");
            }
            put(&mut t, "explore.q_max", 100.0);
            put(&mut t, "explore.bound_scale", 1.0);
            put(&mut t, "explore.d0", d0);
            put(&mut t, "explore.epsilon", if paper { ep } else { er });
            put(&mut t, "explore.alpha", if paper { ap } else { ar });
            let adaptive = paper || adaptive_release;
            put(
                &mut t,
                "explore.scaling",
                if adaptive { "adaptive" } else { "fixed" },
            );
        }
        _ => {
            return Err(ConfigError::BadValue {
                key: "run.task".into(),
                value: format!("\"{task}\""),
                expected: format!("one of {}", crate::env::TASKS.join(", ")),
            })
        }
    }
    Ok(t)
}

/// The method preset.
pub fn method_preset(method: &str) -> Result<Table, ConfigError> {
    let mut t = Table::new();
    put(&mut t, "run.method", method);
    match method {
        "rbfdqn" => put(&mut t, "explore.kind", "none"),
        "random" => {
            put(&mut t, "agent.kind", "random");
            put(&mut t, "explore.kind", "none");
            put(&mut t, "run.updates_per_episode", 0);
            put(&mut t, "run.checkpoint", false);
        }
        "doie" => put(&mut t, "explore.kind", "doie"),
        "doie-shaped" => {
            put(&mut t, "explore.kind", "doie");
            put(&mut t, "explore.q_max_shape", "shaped");
        }
        "doie-antishaped" => {
            put(&mut t, "explore.kind", "doie");
            put(&mut t, "explore.q_max_shape", "antishaped");
        }
        "reward-shaping" => put(&mut t, "explore.kind", "reward_shaping"),
        "opt-bias" => put(&mut t, "explore.kind", "opt_bias"),
        _ => {
            return Err(ConfigError::BadValue {
                key: "run.method".into(),
                value: format!("\"{method}\""),
                expected: format!("one of {}", METHODS.join(", ")),
            })
        }
    }
    Ok(t)
}

/// Resolves a run's raw settings from presets (without file or overrides).
pub fn resolve(task: &str, method: &str, profile: Profile) -> Result<Table, ConfigError> {
    let mut t = defaults();
    super::config::merge(&mut t, &task_preset(task, profile)?)?;
    super::config::merge(&mut t, &method_preset(method)?)?;
    Ok(t)
}
