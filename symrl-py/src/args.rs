//! Arguments that are non-negative ints, named when they are not.
//!
//! pyo3 turns a `usize` argument of `-1` into a bare `OverflowError` that does not say which
//! argument was wrong. These types fail with a `TypeError` instead, which pyo3 prefixes with
//! the argument's name: `argument 'seed': expected an int from 0 to 2**64 - 1, got -1`.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyInt};

/// The int in `obj` if it is one in `0..=max`.
fn uint(obj: &Bound<'_, PyAny>, max: u64, max_text: &str) -> PyResult<u64> {
    let repr = || obj.repr().map(|r| r.to_string()).unwrap_or_default();
    if !obj.is_instance_of::<PyInt>() || obj.is_instance_of::<PyBool>() {
        return Err(PyTypeError::new_err(format!(
            "expected an int, got {}",
            repr()
        )));
    }
    obj.extract::<u64>()
        .ok()
        .filter(|&v| v <= max)
        .ok_or_else(|| {
            PyTypeError::new_err(format!(
                "expected an int from 0 to {max_text}, got {}",
                repr()
            ))
        })
}

/// A `u64` argument.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct U64(pub u64);

impl<'py> FromPyObject<'py> for U64 {
    fn extract_bound(obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        uint(obj, u64::MAX, "2**64 - 1").map(U64)
    }
}

/// A `usize` argument (a count or an index).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Usize(pub usize);

impl<'py> FromPyObject<'py> for Usize {
    fn extract_bound(obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        let max = usize::MAX as u64;
        uint(obj, max, &max.to_string()).map(|v| Usize(v as usize))
    }
}
