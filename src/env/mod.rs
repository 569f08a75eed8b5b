//! Environments with Gymnasium's semantics.
//!
//! An [`Env`] is reset with an optional seed and stepped with an action; a step reports
//! `terminated` (the task ended: goal reached, failure) separately from `truncated` (the
//! time limit cut the episode). The terminal flag used in bootstrapping is `terminated`
//! only. Tasks do not count steps themselves: the [`wrappers::TimeLimit`] wrapper does.
//! [`make_env`] builds a task with its wrappers from [`TaskOptions`].

use crate::persist::{Decoder, Encoder};

pub mod goal;
pub mod mountain_car;
pub mod point_maze;
pub mod wrappers;

#[cfg(feature = "mujoco")]
pub mod dmc;

/// Static description of a task: dimensions, bounds, episode limit.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnvSpec {
    /// Task name as used on the command line (`pointmaze`, `mountaincar`, ...).
    pub name: String,
    /// Observation dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Lower action bound per dimension.
    pub action_low: Vec<f64>,
    /// Upper action bound per dimension.
    pub action_high: Vec<f64>,
    /// Known lower observation bound per dimension (None when unknown).
    pub obs_low: Option<Vec<f64>>,
    /// Known upper observation bound per dimension (None when unknown).
    pub obs_high: Option<Vec<f64>>,
    /// Episode limit in (agent) steps, after frame skip.
    pub max_episode_steps: usize,
    /// Whether the task has a goal whose reaching is reported as `success`.
    pub goal_directed: bool,
    /// Names of the state coordinates accepted by [`Env::set_state`] (for messages).
    pub state_names: Vec<String>,
    /// Tasks on a plane (PointMaze): the floor plan that coverage grids, visitation
    /// maps and knownness maps are drawn on. `None` elsewhere.
    pub floor_plan: Option<FloorPlan>,
}

/// A 2-D task's floor: the first two state coordinates are a position in `extent`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FloorPlan {
    /// `[x_min, x_max, y_min, y_max]` of the reachable area.
    pub extent: [f64; 4],
    /// Wall segments `[x0, y0, x1, y1]`.
    pub walls: Vec<[f64; 4]>,
    /// Cells per side of the coverage grid over `extent` (the paper: 40). Read also
    /// under its first name, `coverage_cells`.
    #[serde(alias = "coverage_cells")]
    pub grid_side: usize,
}

/// Result of one environment step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepResult {
    /// Observation after the step.
    pub obs: Vec<f64>,
    /// Reward of the step.
    pub reward: f64,
    /// The episode ended for a reason other than the time limit.
    pub terminated: bool,
    /// The time limit ended the episode.
    pub truncated: bool,
    /// The goal was reached on this step (goal-directed tasks).
    pub success: bool,
}

/// Errors from building or driving an environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// No task of that name.
    #[error("unknown task '{name}'; available tasks: {available}")]
    UnknownTask {
        /// The name asked for.
        name: String,
        /// Comma-separated list of valid names.
        available: String,
    },
    /// The task exists but is not compiled in or not set up.
    #[error("task '{name}' is not available: {how}")]
    Unavailable {
        /// Task name.
        name: String,
        /// How to enable it.
        how: String,
    },
    /// A state given to [`Env::set_state`] is invalid.
    #[error("invalid state for task '{task}': {reason}")]
    InvalidState {
        /// Task name.
        task: String,
        /// What is wrong and what is allowed.
        reason: String,
    },
    /// An action of the wrong size.
    #[error("action has {got} components, task '{task}' expects {expected}")]
    ActionDim {
        /// Task name.
        task: String,
        /// Given length.
        got: usize,
        /// Expected length.
        expected: usize,
    },
    /// Anything else (simulator errors, missing files).
    #[error("{0}")]
    Other(String),
}

/// A reinforcement-learning environment.
pub trait Env: Send {
    /// The task's static description.
    fn spec(&self) -> &EnvSpec;
    /// Starts a new episode. A seed reseeds the environment's generator (as in
    /// Gymnasium); `None` continues the current stream.
    fn reset(&mut self, seed: Option<u64>) -> Vec<f64>;
    /// Advances one step. Actions outside the bounds are clipped by the task.
    /// The action must have `spec().act_dim` components (tasks may panic otherwise:
    /// callers validate user-provided actions with [`check_action`]).
    fn step(&mut self, action: &[f64]) -> StepResult;
    /// Places the environment exactly at `state` (PointMaze: x, y; MountainCar:
    /// position, speed; MuJoCo: qpos then qvel) as the start of a new episode, and
    /// returns the observation there.
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f64>, EnvError>;
    /// Writes what carries over from one episode to the next (the random stream of
    /// the start states), for a checkpoint taken between episodes. Wrappers forward it.
    fn save_state(&self, _out: &mut Encoder) {}
    /// Restores what [`Env::save_state`] wrote.
    fn load_state(&mut self, _inp: &mut Decoder<'_>) -> std::io::Result<()> {
        Ok(())
    }
}

impl<E: Env + ?Sized> Env for Box<E> {
    fn spec(&self) -> &EnvSpec {
        (**self).spec()
    }
    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        (**self).reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> StepResult {
        (**self).step(action)
    }
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f64>, EnvError> {
        (**self).set_state(state)
    }
    fn save_state(&self, out: &mut Encoder) {
        (**self).save_state(out)
    }
    fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        (**self).load_state(inp)
    }
}

/// Checks that a user-provided action has the task's dimension.
pub fn check_action(spec: &EnvSpec, action: &[f64]) -> Result<(), EnvError> {
    if action.len() != spec.act_dim {
        return Err(EnvError::ActionDim {
            task: spec.name.clone(),
            got: action.len(),
            expected: spec.act_dim,
        });
    }
    Ok(())
}

/// Checks a state given to [`Env::set_state`]: one value per name in
/// `spec.state_names`, each finite and inside its `[lo, hi]` in `bounds` (same order).
/// The error names the coordinate, its value and the allowed range.
pub fn check_state(spec: &EnvSpec, state: &[f64], bounds: &[(f64, f64)]) -> Result<(), EnvError> {
    let err = |reason: String| EnvError::InvalidState {
        task: spec.name.clone(),
        reason,
    };
    let names = &spec.state_names;
    if state.len() != names.len() {
        return Err(err(format!(
            "expected {} values ({}), got {}",
            names.len(),
            names.join(", "),
            state.len()
        )));
    }
    for ((name, &v), &(lo, hi)) in names.iter().zip(state).zip(bounds) {
        if !(lo..=hi).contains(&v) {
            return Err(err(format!(
                "{name} = {v}; allowed: {name} in [{lo}, {hi}] (finite)"
            )));
        }
    }
    Ok(())
}

/// Options that shape how a task is built (the `env.*` settings of a run).
#[derive(Debug, Clone, PartialEq)]
pub struct TaskOptions {
    /// Episode limit in agent steps (after frame skip).
    pub max_episode_steps: usize,
    /// Repeat each action this many times, summing rewards (1 = off).
    pub frame_skip: usize,
    /// No-op settling steps at reset (MuJoCo tasks; 0 = off).
    pub settle_steps: usize,
}

/// The paper's tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Task {
    /// The 10 x 10 maze with a point mass ([`point_maze`]).
    PointMaze,
    /// Gym's MountainCarContinuous ([`mountain_car`]).
    MountainCar,
    /// DeepMind Control Suite pendulum swingup (MuJoCo).
    Pendulum,
    /// DeepMind Control Suite acrobot swingup (MuJoCo).
    Acrobot,
    /// DeepMind Control Suite ball in cup catch (MuJoCo).
    BallInCup,
    /// DeepMind Control Suite hopper hop (MuJoCo).
    Hopper,
}

crate::choices!(Task, "task", {
    PointMaze = "pointmaze",
    MountainCar = "mountaincar",
    Pendulum = "pendulum",
    Acrobot = "acrobot",
    BallInCup = "ball_in_cup",
    Hopper = "hopper",
});

impl Task {
    /// Whether the task runs on MuJoCo (cargo feature `mujoco`).
    pub fn is_mujoco(self) -> bool {
        !matches!(self, Task::PointMaze | Task::MountainCar)
    }

    /// Whether this build can run the task.
    pub fn is_available(self) -> bool {
        !self.is_mujoco() || cfg!(feature = "mujoco")
    }

    /// Observation dimension (equal to the built environment's `spec().obs_dim`; a test
    /// checks it), known without building the environment, so settings that depend on
    /// it are checked before anything is built.
    pub fn obs_dim(self) -> usize {
        match self {
            Task::PointMaze | Task::MountainCar => 2,
            Task::Pendulum => 3,
            Task::Acrobot => 6,
            Task::BallInCup => 8,
            Task::Hopper => 15,
        }
    }

    /// Action dimension (equal to the built environment's `spec().act_dim`).
    pub fn act_dim(self) -> usize {
        match self {
            Task::PointMaze | Task::BallInCup => 2,
            Task::MountainCar | Task::Pendulum => 1,
            Task::Acrobot => 1,
            Task::Hopper => 4,
        }
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(crate::choice::Choice::name(*self))
    }
}

impl std::str::FromStr for Task {
    type Err = EnvError;
    fn from_str(s: &str) -> Result<Self, EnvError> {
        <Task as crate::choice::Choice>::from_name(s).ok_or_else(|| EnvError::UnknownTask {
            name: s.to_string(),
            available: task_names().join(", "),
        })
    }
}

/// Names of all tasks, whether or not compiled in.
pub fn task_names() -> Vec<&'static str> {
    crate::choice::canonical_names::<Task>()
}

/// Builds a task with its wrappers (frame skip, then time limit; MuJoCo tasks also
/// settle).
pub fn make_env(task: &str, opts: &TaskOptions) -> Result<Box<dyn Env>, EnvError> {
    make_task(task.parse()?, opts)
}

/// [`make_env`] for a parsed task.
pub fn make_task(task: Task, opts: &TaskOptions) -> Result<Box<dyn Env>, EnvError> {
    let base: Box<dyn Env> = match task {
        Task::PointMaze => Box::new(point_maze::PointMaze::new()),
        Task::MountainCar => Box::new(mountain_car::MountainCar::new()),
        _ => make_dmc(crate::choice::Choice::name(task), opts)?,
    };
    let skipped: Box<dyn Env> = if opts.frame_skip > 1 {
        Box::new(wrappers::FrameSkip::new(base, opts.frame_skip))
    } else {
        base
    };
    Ok(Box::new(wrappers::TimeLimit::new(
        skipped,
        opts.max_episode_steps,
    )))
}

#[cfg(feature = "mujoco")]
fn make_dmc(task: &str, opts: &TaskOptions) -> Result<Box<dyn Env>, EnvError> {
    dmc::make(task, opts)
}

#[cfg(not(feature = "mujoco"))]
fn make_dmc(task: &str, _opts: &TaskOptions) -> Result<Box<dyn Env>, EnvError> {
    Err(EnvError::Unavailable {
        name: task.to_string(),
        how: "MuJoCo tasks need the `mujoco` cargo feature: run `scripts/setup-mujoco`, then \
              build with `cargo run --release --features mujoco -- ...`"
            .to_string(),
    })
}
