//! `doie.Knownness`: the run's knownness module over NumPy arrays.

use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

use doie::experiment::build::knownness_module;
use doie::experiment::presets::Profile;
use doie::experiment::SettingsRequest;
use doie::explore::doie::files;
use doie::explore::knownness::{IndexKind, Knownness};
use doie::runs::{COVER_FILE, META_FILE};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{finite, hold, rows, Floats};
use crate::values::{config_error, overrides};

/// Knownness of state-actions over an epsilon-covering set, as a DOIE run computes it.
#[pyclass(module = "doie._doie", name = "Knownness")]
pub struct PyKnownness {
    inner: Mutex<Knownness>,
    notes: Vec<String>,
    // What never changes, read without the lock (which another thread's query holds).
    obs_dim: usize,
    act_dim: usize,
    d0: f32,
    epsilon: f32,
    kernel: &'static str,
    min_points: u64,
}

pub fn profile(name: &str) -> PyResult<Profile> {
    name.parse()
        .map_err(|e| PyValueError::new_err(format!("profile: {e}")))
}

impl PyKnownness {
    fn lock(&self) -> PyResult<MutexGuard<'_, Knownness>> {
        self.inner
            .lock()
            .map_err(|_| PyRuntimeError::new_err("the knownness module panicked in another thread"))
    }

    fn dims(&self) -> PyResult<(usize, usize)> {
        Ok((self.obs_dim, self.act_dim))
    }

    fn wrap(kn: Knownness, notes: Vec<String>) -> Self {
        PyKnownness {
            obs_dim: kn.obs_dim(),
            act_dim: kn.act_dim(),
            d0: kn.d0(),
            epsilon: kn.cover().epsilon(),
            kernel: kn.kernel().name(),
            min_points: kn.min_points(),
            inner: Mutex::new(kn),
            notes,
        }
    }

    /// `f` of the module, the GIL released while the lock is awaited and held.
    fn read<T: Send>(&self, py: Python<'_>, f: impl FnOnce(&Knownness) -> T + Send) -> PyResult<T> {
        py.detach(|| Ok(f(&*self.lock()?)))
    }
}

/// States `(n, obs_dim)` and actions `(n, act_dim)` or `(n, k, act_dim)`, checked:
/// returns `(n, k, candidates?)`.
fn query_shapes(
    s: &Floats<'_>,
    a: &Floats<'_>,
    obs_dim: usize,
    act_dim: usize,
) -> PyResult<(usize, usize, bool)> {
    let n = rows(s, "states", &[2], obs_dim)?[0];
    let lead = rows(a, "actions", &[2, 3], act_dim)?;
    let (an, k, cand) = match lead[..] {
        [n, k] => (n, k, true),
        [n] => (n, 1, false),
        _ => (0, 0, false),
    };
    if an != n {
        return Err(PyValueError::new_err(format!(
            "states has {n} rows but actions has {an}: one action (or one row of k candidate actions) per state"
        )));
    }
    finite(s, "states", obs_dim)?;
    finite(a, "actions", act_dim)?;
    Ok((n, k, cand))
}

#[pymethods]
impl PyKnownness {
    /// The knownness module of a run of `task` and `method` under `settings`
    /// (`{"explore.doie.d0": 0.1, ...}`, the keys of `doie presets`), empty.
    #[new]
    #[pyo3(signature = (task, method = "doie", settings = None, profile = "paper"))]
    fn new(
        py: Python<'_>,
        task: &str,
        method: &str,
        settings: Option<&Bound<'_, PyDict>>,
        profile: &str,
    ) -> PyResult<Self> {
        let s = SettingsRequest {
            task: Some(task.to_string()),
            method: Some(method.to_string()),
            profile: self::profile(profile)?,
            overrides: overrides(settings)?,
            ..SettingsRequest::default()
        }
        .resolve()
        .map_err(config_error)?;
        let kn = knownness_module(&s).map_err(|e| PyValueError::new_err(e.to_string()))?;
        crate::values::warn_notes(py, s.notes())?;
        Ok(Self::wrap(kn, s.notes().to_vec()))
    }

    /// Loads the covering set a run saved (`covering_set.csv` and `knownness.json` in
    /// `path`, a run folder).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let kn = py
            .detach(|| {
                files::load(
                    &path.join(COVER_FILE),
                    &path.join(META_FILE),
                    IndexKind::Auto,
                )
            })
            .map_err(|e| match e {
                files::KnownnessIoError::Io { .. } => PyOSError::new_err(e.to_string()),
                other => PyValueError::new_err(other.to_string()),
            })?;
        Ok(Self::wrap(kn, Vec::new()))
    }

    /// Writes `covering_set.csv` and `knownness.json` into the folder `path`.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| {
            let kn = self.lock()?;
            files::save(&kn, &path.join(COVER_FILE), &path.join(META_FILE))
                .map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))
        })
    }

    /// Adds state-actions (an episode or any batch): `states (T, obs_dim)`, `actions
    /// (T, act_dim)`. Returns how many joined the covering set.
    fn observe(
        &self,
        py: Python<'_>,
        states: &Bound<'_, PyAny>,
        actions: &Bound<'_, PyAny>,
    ) -> PyResult<usize> {
        let (o, a) = self.dims()?;
        let (hs, ha) = (hold(states, "states")?, hold(actions, "actions")?);
        let (s, act) = (hs.floats(), ha.floats());
        let n = rows(&s, "states", &[2], o)?[0];
        let an = if a == 0 && act.values.is_empty() {
            n
        } else {
            rows(&act, "actions", &[2], a)?[0]
        };
        if an != n {
            return Err(PyValueError::new_err(format!(
                "states has {n} rows but actions has {an}: one action per state"
            )));
        }
        finite(&s, "states", o)?;
        finite(&act, "actions", a)?;
        let (sv, av) = (&s.values[..], &act.values[..]);
        py.detach(|| Ok(self.lock()?.observe(sv, av)))
    }

    /// Knownness in [0, 1] of `states (n, obs_dim)` with `actions (n, act_dim)`, shape
    /// `(n,)`, or with `k` candidate actions each, `actions (n, k, act_dim)`, shape
    /// `(n, k)`. All 0 during the warm-up (`explore.min_points`).
    fn knownness<'py>(
        &self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (o, a) = self.dims()?;
        let (hs, ha) = (hold(states, "states")?, hold(actions, "actions")?);
        let (s, act) = (hs.floats(), ha.floats());
        let (n, k, cand) = query_shapes(&s, &act, o, a)?;
        let mut out = vec![0f32; n * k];
        let (sv, av) = (&s.values[..], &act.values[..]);
        py.detach(|| {
            self.lock()?.knownness_candidates(n, k, sv, av, &mut out);
            Ok::<_, PyErr>(())
        })?;
        shaped(py, out, n, k, cand)
    }

    /// Scaled distances `max(d_nearest - epsilon, 0)` to the covering set, shaped as
    /// [`knownness`](Self::knownness)'s result (the warm-up does not apply).
    fn distances<'py>(
        &self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (o, a) = self.dims()?;
        let (hs, ha) = (hold(states, "states")?, hold(actions, "actions")?);
        let (s, act) = (hs.floats(), ha.floats());
        let (n, k, cand) = query_shapes(&s, &act, o, a)?;
        let mut out = vec![0f32; n * k];
        let (sv, av) = (&s.values[..], &act.values[..]);
        py.detach(|| {
            let mut points = Vec::with_capacity(n * k * (o + a));
            for i in 0..n {
                for j in 0..k {
                    points.extend_from_slice(&sv[i * o..(i + 1) * o]);
                    points.extend_from_slice(&av[(i * k + j) * a..(i * k + j + 1) * a]);
                }
            }
            self.lock()?.approx_distances(&points, &mut out);
            Ok::<_, PyErr>(())
        })?;
        shaped(py, out, n, k, cand)
    }

    /// Seconds of each of `repeats` calls of the Rust knownness query on these arrays,
    /// timed in Rust around the library call alone (the benchmark's reference).
    fn _time_rust(
        &self,
        py: Python<'_>,
        states: &Bound<'_, PyAny>,
        actions: &Bound<'_, PyAny>,
        repeats: usize,
    ) -> PyResult<Vec<f64>> {
        let (o, a) = self.dims()?;
        let (hs, ha) = (hold(states, "states")?, hold(actions, "actions")?);
        let (s, act) = (hs.floats(), ha.floats());
        let (n, k, _) = query_shapes(&s, &act, o, a)?;
        let (sv, av) = (&s.values[..], &act.values[..]);
        py.detach(|| {
            let mut kn = self.lock()?;
            let mut out = vec![0f32; n * k];
            let mut secs = Vec::with_capacity(repeats);
            for _ in 0..repeats {
                let t = std::time::Instant::now();
                kn.knownness_candidates(n, k, sv, av, &mut out);
                secs.push(t.elapsed().as_secs_f64());
            }
            Ok(secs)
        })
    }

    /// Whether a call holds the module right now (another thread's query; for tests).
    #[getter]
    fn _busy(&self) -> bool {
        self.inner.try_lock().is_err()
    }

    /// State dimension.
    #[getter]
    fn obs_dim(&self) -> PyResult<usize> {
        Ok(self.dims()?.0)
    }

    /// Action dimension (0 for knownness over states alone).
    #[getter]
    fn act_dim(&self) -> PyResult<usize> {
        Ok(self.dims()?.1)
    }

    /// Kernel lengthscale `d0`.
    #[getter]
    fn d0(&self) -> PyResult<f32> {
        Ok(self.d0)
    }

    /// Covering radius `epsilon`.
    #[getter]
    fn epsilon(&self) -> PyResult<f32> {
        Ok(self.epsilon)
    }

    /// The kernel's name.
    #[getter]
    fn kernel(&self) -> PyResult<&'static str> {
        Ok(self.kernel)
    }

    /// The warm-up threshold (`explore.min_points`).
    #[getter]
    fn min_points(&self) -> PyResult<u64> {
        Ok(self.min_points)
    }

    /// Points in the covering set.
    #[getter]
    fn covering_points(&self, py: Python<'_>) -> PyResult<usize> {
        self.read(py, |kn| kn.cover().len())
    }

    /// State-actions observed so far.
    #[getter]
    fn observed(&self, py: Python<'_>) -> PyResult<u64> {
        self.read(py, |kn| kn.cover().observed())
    }

    /// True while every knownness is 0 (too few points yet).
    #[getter]
    fn warming_up(&self, py: Python<'_>) -> PyResult<bool> {
        self.read(py, |kn| kn.warming_up())
    }

    /// The covering points, unscaled, `(covering_points, obs_dim + act_dim)`.
    fn covering_set<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let dim = (self.obs_dim + self.act_dim).max(1);
        let v = self.read(py, |kn| kn.cover().points().to_vec())?;
        let rows = v.len() / dim;
        Ok(PyArray1::from_vec(py, v).reshape([rows, dim])?.into_any())
    }

    /// Notes from the settings (old key names).
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.notes.clone()
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let points = self.read(py, |kn| kn.cover().len())?;
        Ok(format!(
            "Knownness(obs_dim={}, act_dim={}, kernel={}, d0={}, epsilon={}, covering_points={points})",
            self.obs_dim, self.act_dim, self.kernel, self.d0, self.epsilon
        ))
    }
}

fn shaped(
    py: Python<'_>,
    out: Vec<f32>,
    n: usize,
    k: usize,
    cand: bool,
) -> PyResult<Bound<'_, PyAny>> {
    let a = PyArray1::from_vec(py, out);
    Ok(if cand {
        a.reshape([n, k])?.into_any()
    } else {
        a.into_any()
    })
}

/// DOIE's blend `Q+ = q_max + k (min(q, q_max) - q_max)` (no `min` without `clip`), the
/// agents' own function, elementwise over finite arrays of one shape (the result's).
#[pyfunction]
#[pyo3(signature = (q, k, q_max, clip = true))]
pub fn blend<'py>(
    py: Python<'py>,
    q: &Bound<'py, PyAny>,
    k: &Bound<'py, PyAny>,
    q_max: &Bound<'py, PyAny>,
    clip: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let (hq, hk, hm) = (hold(q, "q")?, hold(k, "k")?, hold(q_max, "q_max")?);
    let (q, k, m) = (hq.floats(), hk.floats(), hm.floats());
    if k.shape != q.shape || m.shape != q.shape {
        return Err(PyValueError::new_err(format!(
            "q, k and q_max must have one shape, got {:?}, {:?} and {:?}",
            q.shape, k.shape, m.shape
        )));
    }
    // NaN would vanish in `min` under the clip; refuse it as every other call does.
    let width = q.shape.last().copied().unwrap_or(1);
    for (f, what) in [(&q, "q"), (&k, "k"), (&m, "q_max")] {
        finite(f, what, width)?;
    }
    let out: Vec<f32> = (0..q.values.len())
        .map(|i| doie::explore::knownness::blend(q.values[i], k.values[i], m.values[i], clip))
        .collect();
    Ok(PyArray1::from_vec(py, out)
        .reshape(q.shape.clone())?
        .into_any())
}
