//! DeepMind Control Suite tasks on MuJoCo 3.17.0 (cargo feature `mujoco`):
//! `pendulum` (swingup), `acrobot` (swingup_sparse), `ball_in_cup` (catch) and
//! `hopper` (stand), stepped, reset, observed and rewarded as dm_control 1.0.50 does.
//!
//! The model files are the suite's own XML, fetched with MuJoCo by
//! `scripts/setup-mujoco` into `.mujoco/` at the crate root; the environment variable
//! `DOIE_MUJOCO_DIR` points elsewhere (a folder holding `suite/<task>.xml` and
//! `suite/common/*.xml`). [`make`] returns a task wrapped in the paper's no-op settling
//! ([`Settle`]); [`make_env`](crate::env::make_env) adds frame skip and the time limit.
//! [`task`] gives the bare task (dm_control's reset distribution, no settling).
//!
//! Differences from dm_control, none of which changes a trajectory: the initial state is
//! drawn from our seeded ChaCha stream instead of NumPy's; actions are clipped to the
//! control range before they are written to `ctrl` (MuJoCo clamps them anyway, and
//! hopper's control cost is 0 at and beyond the range, so rewards agree); a NaN action
//! component becomes 0; MuJoCo warnings are not turned into errors.

mod physics;
pub mod rewards;
mod settle;
mod tasks;

use std::path::{Path, PathBuf};

pub use settle::{Settle, SettleStats, MAX_RE_RESETS};

use super::{Env, EnvError, TaskOptions};
use tasks::{Acrobot, BallInCup, DmcEnv, Hopper, Pendulum};

/// The suite tasks this module provides.
pub const TASK_NAMES: &[&str] = &["pendulum", "acrobot", "ball_in_cup", "hopper"];

/// Environment variable overriding the folder that holds `suite/*.xml`.
pub const DIR_VAR: &str = "DOIE_MUJOCO_DIR";

/// The folder holding `suite/` (and `lib/`): `$DOIE_MUJOCO_DIR` if set, else
/// `<crate root>/.mujoco`, where `scripts/setup-mujoco` installs it.
pub fn mujoco_dir() -> PathBuf {
    match std::env::var_os(DIR_VAR) {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".mujoco"),
    }
}

/// The bare task `name` (no settling, no frame skip, no time limit), with dm_control's
/// initial-state distribution at reset.
pub fn task(name: &str) -> Result<Box<dyn Env>, EnvError> {
    task_in(&mujoco_dir(), name)
}

/// [`task`] with the model files taken from `dir/suite/` instead of [`mujoco_dir`].
pub fn task_in(dir: &Path, name: &str) -> Result<Box<dyn Env>, EnvError> {
    let suite = dir.join("suite");
    Ok(match name {
        "pendulum" => Box::new(DmcEnv::<Pendulum>::load(&suite)?),
        "acrobot" => Box::new(DmcEnv::<Acrobot>::load(&suite)?),
        "ball_in_cup" => Box::new(DmcEnv::<BallInCup>::load(&suite)?),
        "hopper" => Box::new(DmcEnv::<Hopper>::load(&suite)?),
        _ => {
            return Err(EnvError::UnknownTask {
                name: name.to_string(),
                available: TASK_NAMES.join(", "),
            })
        }
    })
}

/// The task `name` with `settle_steps` no-op settling steps at every reset (0 = off),
/// keeping the concrete wrapper so its [`Settle::stats`] can be read.
pub fn make_settled(name: &str, settle_steps: usize) -> Result<Settle<Box<dyn Env>>, EnvError> {
    Ok(Settle::new(task(name)?, settle_steps))
}

/// The task `name` as [`make_env`](crate::env::make_env) wants it: settled with
/// `opts.settle_steps` (frame skip and time limit are added by the caller).
pub fn make(name: &str, opts: &TaskOptions) -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(make_settled(name, opts.settle_steps)?))
}

#[cfg(test)]
mod tests;
