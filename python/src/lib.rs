//! `doie._doie`, the extension module of the Python package `doie`: knownness over
//! NumPy arrays, DOIE's blend, the tasks and the trainer, all through the library's own
//! types and settings model (see python/README.md).

use pyo3::prelude::*;

mod arrays;
mod env;
mod knownness;
mod train;
mod values;

#[pymodule]
fn _doie(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<knownness::PyKnownness>()?;
    m.add_class::<env::PyTask>()?;
    m.add_function(wrap_pyfunction!(knownness::blend, m)?)?;
    m.add_function(wrap_pyfunction!(env::has_mujoco, m)?)?;
    m.add_function(wrap_pyfunction!(env::tasks, m)?)?;
    m.add_function(wrap_pyfunction!(train::presets, m)?)?;
    m.add_function(wrap_pyfunction!(train::train, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
