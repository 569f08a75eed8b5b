//! Runs in process: the presets, and `doie train` with a Python callback per episode.
//! The GIL is released while the run works and taken only at each episode's end, for
//! the callback and to look for Ctrl-C; a KeyboardInterrupt (or an error raised by the
//! callback) stops the run there with a checkpoint, as a signal stops the CLI.

use std::path::PathBuf;

use doie::experiment::interrupt;
use doie::experiment::settings::flatten;
use doie::experiment::{train_run, SettingsRequest, TrainError};
use doie::metrics::{MetricsRow, Sink};
use doie::replay::Episode;
use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::knownness::profile;
use crate::values::{config_error, overrides, to_py};

fn request(
    task: &str,
    method: &str,
    agent: Option<&str>,
    profile_name: &str,
    settings: Option<&Bound<'_, PyDict>>,
) -> PyResult<SettingsRequest> {
    Ok(SettingsRequest {
        task: Some(task.to_string()),
        method: Some(method.to_string()),
        agent: agent.map(str::to_string),
        profile: profile(profile_name)?,
        overrides: overrides(settings)?,
        ..SettingsRequest::default()
    })
}

/// Every setting of a run of `task` and `method` (presets, then `settings`), as
/// `({"section.key": value}, notes)`.
#[pyfunction]
#[pyo3(signature = (task, method, settings = None, agent = None, profile = "paper"))]
pub fn presets<'py>(
    py: Python<'py>,
    task: &str,
    method: &str,
    settings: Option<&Bound<'py, PyDict>>,
    agent: Option<&str>,
    profile: &str,
) -> PyResult<(Bound<'py, PyDict>, Vec<String>)> {
    let s = request(task, method, agent, profile, settings)?
        .resolve()
        .map_err(config_error)?;
    let d = PyDict::new(py);
    for (k, v) in flatten(&s.to_table()).map_err(config_error)? {
        d.set_item(k, to_py(py, &v)?)?;
    }
    Ok((d, s.notes().to_vec()))
}

/// Calls the Python callback with each episode's row and looks for Ctrl-C.
struct PySink {
    callback: Option<Py<PyAny>>,
    episodes: usize,
    error: Option<PyErr>,
}

impl PySink {
    fn row<'py>(&self, py: Python<'py>, r: &MetricsRow) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("episode", r.episode)?;
        d.set_item("episodes", self.episodes)?;
        d.set_item("env_steps", r.env_steps)?;
        d.set_item("train_return", r.train_return)?;
        d.set_item("train_success", r.train_success)?;
        d.set_item("eval_return", r.eval_return)?;
        d.set_item("eval_success", r.eval_success)?;
        d.set_item("exploration", r.exploration)?;
        d.set_item("coverage", r.coverage)?;
        d.set_item("mean_q", r.mean_q)?;
        d.set_item("loss", r.loss)?;
        Ok(d)
    }
}

impl Sink for PySink {
    fn episode(&mut self, row: &MetricsRow, _t: &Episode) -> std::io::Result<()> {
        if self.error.is_some() {
            return Ok(());
        }
        let result = Python::attach(|py| -> PyResult<()> {
            if let Some(cb) = &self.callback {
                cb.call1(py, (self.row(py, row)?,))?;
            }
            py.check_signals()
        });
        if let Err(e) = result {
            // Stop at this episode's end, as a signal would: the loop writes the
            // checkpoint and returns `Interrupted`.
            interrupt::request(interrupt::SIGINT);
            self.error = Some(e);
        }
        Ok(())
    }
}

fn train_error(e: TrainError) -> PyErr {
    match e {
        TrainError::Io(_) | TrainError::RunDir(_) => PyOSError::new_err(e.to_string()),
        TrainError::Build(_) | TrainError::Resume { .. } => PyValueError::new_err(e.to_string()),
        TrainError::Interrupted { .. } => PyKeyboardInterrupt::new_err(e.to_string()),
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

/// Trains one run into `out/<task>/<method>/seed<seed>`, as `doie train` does; returns
/// `(run folder, summary as JSON, notes)`.
#[pyfunction]
#[pyo3(signature = (task, method, seed = 0, out = None, settings = None, callback = None, episodes = None, agent = None, profile = "paper", force = false))]
#[allow(clippy::too_many_arguments)]
pub fn train(
    py: Python<'_>,
    task: &str,
    method: &str,
    seed: i64,
    out: Option<PathBuf>,
    settings: Option<&Bound<'_, PyDict>>,
    callback: Option<Py<PyAny>>,
    episodes: Option<i64>,
    agent: Option<&str>,
    profile: &str,
    force: bool,
) -> PyResult<(PathBuf, String, Vec<String>)> {
    let mut req = request(task, method, agent, profile, settings)?;
    req.seed = Some(seed);
    req.episodes = episodes;
    let s = req.resolve().map_err(config_error)?;
    let notes = s.notes().to_vec();
    let out = out.unwrap_or_else(|| PathBuf::from("runs"));
    let mut sink = PySink {
        callback,
        episodes: s.run().episodes,
        error: None,
    };
    interrupt::clear();
    let result = py.detach(|| train_run(s, &out, force, &mut sink));
    interrupt::clear();
    match (result, sink.error) {
        // The callback's own error (or KeyboardInterrupt) after the checkpoint.
        (Err(TrainError::Interrupted { .. }), Some(e)) | (Ok(_), Some(e)) => Err(e),
        (Err(e), _) => Err(train_error(e)),
        (Ok((path, summary)), None) => {
            let json = serde_json::to_string(&summary)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            Ok((path, json, notes))
        }
    }
}
