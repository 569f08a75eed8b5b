//! Settings between Python and the library: a `{"section.key": value}` dict becomes
//! `key=value` overrides for the library's own settings model (keys are never declared
//! here, so renames there apply here), and TOML values come back as Python objects.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// A Python value as a TOML value.
pub fn to_toml(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    use toml::Value as V;
    if v.is_instance_of::<PyBool>() {
        return Ok(V::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return v.extract::<i64>().map(V::Integer).map_err(|_| {
            PyValueError::new_err(format!("setting '{key}': {v} does not fit in 64 bits"))
        });
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(V::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(V::String(v.extract()?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for x in v.try_iter()? {
            out.push(to_toml(key, &x?)?);
        }
        return Ok(V::Array(out));
    }
    // NumPy scalars and the like: an integer through __index__, else a float.
    if let Ok(i) = v.extract::<i64>() {
        return Ok(V::Integer(i));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(V::Float(x));
    }
    Err(PyTypeError::new_err(format!(
        "setting '{key}': a {} is not a setting value (bool, int, float, str or a list of them)",
        v.get_type().name()?
    )))
}

/// The `key=value` overrides of a settings dict, in its order.
pub fn overrides(settings: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    let mut out = Vec::new();
    if let Some(d) = settings {
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "setting names are strings such as 'explore.doie.d0', got {k}"
                ))
            })?;
            out.push(format!("{key}={}", to_toml(&key, &v)?));
        }
    }
    Ok(out)
}

/// The `(key, value)` pairs of a settings dict.
pub fn pairs(settings: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<(String, toml::Value)>> {
    let mut out = Vec::new();
    for o in overrides(settings)? {
        out.push(doie::experiment::settings::parse_override(&o).map_err(config_error)?);
    }
    Ok(out)
}

/// A TOML value as a Python object.
pub fn to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    use pyo3::IntoPyObjectExt;
    Ok(match v {
        toml::Value::String(s) => s.into_bound_py_any(py)?,
        toml::Value::Integer(i) => i.into_bound_py_any(py)?,
        toml::Value::Float(x) => x.into_bound_py_any(py)?,
        toml::Value::Boolean(b) => b.into_bound_py_any(py)?,
        toml::Value::Datetime(d) => d.to_string().into_bound_py_any(py)?,
        toml::Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(to_py(py, x)?)?;
            }
            l.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// A settings error as a `ValueError` with the library's message (it names the key and
/// what is allowed).
pub fn config_error(e: doie::experiment::ConfigError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The settings' notes (old key names) as `FutureWarning`s.
pub fn warn_notes(py: Python<'_>, notes: &[String]) -> PyResult<()> {
    let category = py.get_type::<pyo3::exceptions::PyFutureWarning>();
    for n in notes {
        let msg = std::ffi::CString::new(format!("doie: {n}"))
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        PyErr::warn(py, &category, &msg, 1)?;
    }
    Ok(())
}
