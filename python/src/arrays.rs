//! NumPy arrays in: float32 or float64, checked for shape and finiteness with a
//! `ValueError` that names the argument; float32 C-contiguous arrays are read in place.

use std::borrow::Cow;

use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A read-only view of an array as f32, row-major, with its shape.
pub struct Floats<'a> {
    /// The values (borrowed when the array was float32 and C-contiguous).
    pub values: Cow<'a, [f32]>,
    /// The array's shape.
    pub shape: Vec<usize>,
}

/// Keeps the NumPy borrow alive while a [`Floats`] view of it is used.
pub enum Held<'py> {
    /// A float32 array.
    F32(numpy::PyReadonlyArrayDyn<'py, f32>),
    /// A float64 array.
    F64(numpy::PyReadonlyArrayDyn<'py, f64>),
}

/// Takes `obj` as a float32 or float64 NumPy array; anything else is refused with a
/// message naming `what` and the dtype found.
pub fn hold<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Held<'py>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f32>>() {
        return Ok(Held::F32(
            a.try_readonly()
                .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?,
        ));
    }
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        return Ok(Held::F64(
            a.try_readonly()
                .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?,
        ));
    }
    let found = match obj.getattr("dtype") {
        Ok(d) => format!("an array of dtype {d}"),
        Err(_) => format!("a {}", obj.get_type().name()?),
    };
    Err(PyValueError::new_err(format!(
        "{what} must be a NumPy array of float32 or float64, got {found} (numpy.asarray(x, dtype=numpy.float32) converts it)"
    )))
}

impl Held<'_> {
    /// The values as f32 (copied only for float64 or non-contiguous arrays).
    pub fn floats(&self) -> Floats<'_> {
        match self {
            Held::F32(a) => Floats {
                shape: a.shape().to_vec(),
                values: match a.as_slice() {
                    Ok(s) => Cow::Borrowed(s),
                    Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
                },
            },
            Held::F64(a) => Floats {
                shape: a.shape().to_vec(),
                values: Cow::Owned(a.as_array().iter().map(|&x| x as f32).collect()),
            },
        }
    }
}

/// Checks that `f` has `ndims` dimensions whose last is `last`; a 1-D array of `last`
/// values is one row when `ndims` is 2. Returns the leading dimensions.
pub fn rows(f: &Floats<'_>, what: &str, ndims: &[usize], last: usize) -> PyResult<Vec<usize>> {
    let shape = &f.shape;
    let ok = ndims.contains(&shape.len()) && shape.last() == Some(&last);
    if ok {
        return Ok(shape[..shape.len() - 1].to_vec());
    }
    if ndims.contains(&2) && shape.len() == 1 && shape[0] == last {
        return Ok(vec![1]);
    }
    let want: Vec<String> = ndims
        .iter()
        .map(|&n| match n {
            2 => format!("(n, {last})"),
            3 => format!("(n, k, {last})"),
            _ => format!("{n}-D ending in {last}"),
        })
        .collect();
    Err(PyValueError::new_err(format!(
        "{what} has shape {shape:?}; expected {}",
        want.join(" or ")
    )))
}

/// Refuses NaN and infinite values, naming the first one's position.
pub fn finite(f: &Floats<'_>, what: &str, width: usize) -> PyResult<()> {
    if let Some(i) = f.values.iter().position(|x| !x.is_finite()) {
        let (row, col) = (i / width.max(1), i % width.max(1));
        return Err(PyValueError::new_err(format!(
            "{what} holds {} at row {row}, column {col}: every value must be finite",
            f.values[i]
        )));
    }
    Ok(())
}
