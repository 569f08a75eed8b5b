//! Stepping a task by hand: a start state (or a seeded reset), actions from a CSV
//! file, and the trajectory written as CSV (`doie rollout`). The task's wrappers come
//! from the task preset and `env.*` overrides.

use std::io::Write;
use std::path::PathBuf;

use crate::csv::{self, CsvError, ReadOptions};
use crate::env::{check_action, make_task, EnvError, Task};

use super::presets::{self, Profile};
use super::settings::{ConfigError, Method, Settings};

/// Errors of a rollout.
#[derive(Debug, thiserror::Error)]
pub enum RolloutError {
    /// Bad settings.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The task could not be built or stepped.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A bad action file.
    #[error(transparent)]
    Csv(#[from] CsvError),
    /// A bad start state.
    #[error("{0}")]
    Start(String),
    /// Writing the trajectory failed.
    #[error("writing the trajectory: {0}")]
    Io(#[from] std::io::Error),
}

/// What to roll out.
#[derive(Debug, Clone)]
pub struct RolloutRequest {
    /// The task.
    pub task: String,
    /// The action file: one row per step, one column per action dimension.
    pub actions: PathBuf,
    /// The start state as comma-separated numbers (None: a reset with `seed`).
    pub start: Option<String>,
    /// Seed of the reset.
    pub seed: u64,
    /// `env.*` overrides (`key=value`).
    pub overrides: Vec<String>,
}

impl RolloutRequest {
    /// A request from its parts, in field order.
    pub fn new(
        task: String,
        actions: PathBuf,
        start: Option<String>,
        seed: u64,
        overrides: Vec<String>,
    ) -> Self {
        RolloutRequest {
            task,
            actions,
            start,
            seed,
            overrides,
        }
    }
}

/// The settings a task is stepped under by hand (`doie rollout`, the Python
/// environments): the task preset with `env.*` overrides; other keys are refused.
pub fn task_settings(
    task: Task,
    overrides: &[(String, toml::Value)],
) -> Result<Settings, ConfigError> {
    let mut s = presets::resolve(task, Method::EGreedy, Profile::Paper);
    for (k, v) in overrides {
        if !k.starts_with("env.") {
            return Err(ConfigError::Inconsistent(format!(
                "rollout takes env.* settings only (got '{k}'); e.g. --set env.max_episode_steps=100"
            )));
        }
        s.set(k, v)?;
    }
    s.check()
}

/// Rolls the task out, writing `step,obs_0..,reward,terminated,truncated` rows to
/// `out` until the actions run out or the episode ends, and the start state's
/// observation to `log`; returns that observation.
pub fn rollout(
    req: &RolloutRequest,
    out: &mut dyn Write,
    log: &mut dyn Write,
) -> Result<Vec<f64>, RolloutError> {
    let task: Task = req.task.parse()?;
    let mut pairs = Vec::with_capacity(req.overrides.len());
    for o in &req.overrides {
        pairs.push(super::settings::parse_override(o)?);
    }
    let s = task_settings(task, &pairs)?;
    let mut env = make_task(task, &s.task_options())?;
    let spec = env.spec().clone();
    let actions = csv::read::<f64>(
        &req.actions,
        &ReadOptions {
            width: Some(spec.act_dim),
            finite: true,
            what: "one row per step, one column per action dimension",
            ..ReadOptions::default()
        },
    )?;
    let mut obs = match &req.start {
        Some(text) => {
            let v: Result<Vec<f64>, _> = text.split(',').map(|x| x.trim().parse::<f64>()).collect();
            let v = v.map_err(|_| {
                RolloutError::Start(format!(
                    "--start '{text}' is not a comma-separated list of numbers ({})",
                    spec.state_names.join(",")
                ))
            })?;
            env.reset(Some(req.seed));
            env.set_state(&v)?
        }
        None => env.reset(Some(req.seed)),
    };
    let start = obs.clone();
    let text: Vec<String> = start.iter().map(f64::to_string).collect();
    writeln!(log, "doie: start state observation: {}", text.join(","))?;
    write!(out, "step")?;
    for i in 0..spec.obs_dim {
        write!(out, ",obs_{i}")?;
    }
    writeln!(out, ",reward,terminated,truncated")?;
    for (t, act) in actions.iter_rows().enumerate() {
        check_action(&spec, act)?;
        let r = env.step(act);
        obs = r.obs;
        write!(out, "{}", t + 1)?;
        for x in &obs {
            write!(out, ",{x}")?;
        }
        writeln!(out, ",{},{},{}", r.reward, r.terminated, r.truncated)?;
        if r.terminated || r.truncated {
            let left = actions.rows() - (t + 1);
            if left > 0 {
                let why = if r.terminated {
                    "terminated"
                } else {
                    "hit its time limit"
                };
                writeln!(
                    log,
                    "doie: the episode {why} at step {}; the {left} action rows after it were not used",
                    t + 1
                )?;
            }
            break;
        }
    }
    out.flush()?;
    Ok(start)
}
