//! The tasks, stepped from Python (the Gymnasium wrapper is `doie/envs.py`).

use std::sync::Mutex;

use doie::env::{check_action, make_task, Env, Task};
use doie::experiment::rollout::task_settings;
use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::hold;
use crate::values::{config_error, pairs};

/// One of doie's tasks under the task preset and `env.*` settings, as `doie rollout`
/// builds it, but without its time limit: the Gymnasium registration's
/// `max_episode_steps` is the only one.
#[pyclass(module = "doie._doie", name = "Task")]
pub struct PyTask {
    env: Mutex<Box<dyn Env>>,
    max_episode_steps: usize,
}

fn env_error(e: doie::env::EnvError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn task(name: &str) -> PyResult<Task> {
    name.parse().map_err(env_error)
}

impl PyTask {
    fn env(&self) -> PyResult<std::sync::MutexGuard<'_, Box<dyn Env>>> {
        self.env
            .lock()
            .map_err(|_| PyRuntimeError::new_err("the task panicked in another thread"))
    }
}

#[pymethods]
impl PyTask {
    #[new]
    #[pyo3(signature = (task, settings = None))]
    fn new(task: &str, settings: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let t = self::task(task)?;
        let s = task_settings(t, &pairs(settings)?).map_err(config_error)?;
        let mut opts = s.task_options();
        let max_episode_steps = opts.max_episode_steps;
        opts.max_episode_steps = usize::MAX;
        let env = make_task(t, &opts).map_err(env_error)?;
        Ok(PyTask {
            env: Mutex::new(env),
            max_episode_steps,
        })
    }

    /// The task's description: dimensions, bounds, the settings' episode limit.
    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let env = self.env()?;
        let s = env.spec();
        let d = PyDict::new(py);
        d.set_item("name", &s.name)?;
        d.set_item("obs_dim", s.obs_dim)?;
        d.set_item("act_dim", s.act_dim)?;
        d.set_item("action_low", s.action_low.clone())?;
        d.set_item("action_high", s.action_high.clone())?;
        d.set_item("obs_low", s.obs_low.clone())?;
        d.set_item("obs_high", s.obs_high.clone())?;
        d.set_item("max_episode_steps", self.max_episode_steps)?;
        d.set_item("goal_directed", s.goal_directed)?;
        d.set_item("state_names", s.state_names.clone())?;
        Ok(d)
    }

    /// Starts an episode; a seed reseeds the task's generator, None continues it.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let obs = py.detach(|| Ok::<_, PyErr>(self.env()?.reset(seed)))?;
        Ok(PyArray1::from_vec(py, obs))
    }

    /// Places the task at `state` (see `doie rollout --start`) as a new episode's start.
    fn set_state<'py>(
        &self,
        py: Python<'py>,
        state: Vec<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let obs = self.env()?.set_state(&state).map_err(env_error)?;
        Ok(PyArray1::from_vec(py, obs))
    }

    /// One step: `(observation, reward, terminated, truncated, success)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, bool, bool, bool)> {
        let h = hold(action, "action")?;
        let a: Vec<f64> = match &h {
            crate::arrays::Held::F64(x) => x.as_array().iter().copied().collect(),
            crate::arrays::Held::F32(x) => x.as_array().iter().map(|&v| f64::from(v)).collect(),
        };
        if let Some(x) = a.iter().find(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "action holds {x}: every value must be finite"
            )));
        }
        let r = py.detach(|| {
            let mut env = self.env()?;
            check_action(env.spec(), &a).map_err(env_error)?;
            Ok::<_, PyErr>(env.step(&a))
        })?;
        Ok((
            PyArray1::from_vec(py, r.obs),
            r.reward,
            r.terminated,
            r.truncated,
            r.success,
        ))
    }
}

/// Whether this build has the MuJoCo tasks (the `mujoco` feature).
#[pyfunction]
pub fn has_mujoco() -> bool {
    cfg!(feature = "mujoco")
}

/// Every task name, and whether this build can run it.
#[pyfunction]
pub fn tasks() -> Vec<(&'static str, bool)> {
    doie::env::task_names()
        .into_iter()
        .map(|n| (n, n.parse::<Task>().is_ok_and(Task::is_available)))
        .collect()
}
