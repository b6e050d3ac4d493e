//! Tables as Python code gives them: lists, tuples or NumPy arrays of permutations and of
//! gather tables `(indices, signs)`.

use super::checked::GatherTable;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyList, PySequence};

/// A table as Python gives it.
pub enum GivenTable {
    /// A permutation: a list of indices.
    Permutation(Vec<usize>),
    /// A signed permutation in gather form.
    Signed(GatherTable),
}

impl GivenTable {
    /// The table as a gather table (a permutation with every sign `+1`).
    pub fn into_gather(self) -> GatherTable {
        match self {
            GivenTable::Signed(t) => t,
            GivenTable::Permutation(indices) => {
                let signs = vec![1.0; indices.len()];
                (indices, signs)
            }
        }
    }
}

/// `obj` as a plain Python list (NumPy arrays through `tolist()`), or `None` when it is not
/// a sequence.
fn as_list<'py>(obj: &Bound<'py, PyAny>) -> Option<Bound<'py, PyAny>> {
    if obj.hasattr("tolist").unwrap_or(false) && !obj.is_instance_of::<PyList>() {
        if let Ok(list) = obj.call_method0("tolist") {
            return Some(list);
        }
    }
    obj.downcast::<PySequence>()
        .ok()
        .map(|s| s.as_any().clone())
}

fn repr(obj: &Bound<'_, PyAny>) -> String {
    obj.repr().map(|r| r.to_string()).unwrap_or_default()
}

/// The indices of `obj`, each checked to be a non-negative int.
fn indices(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Option<Vec<usize>>> {
    let Some(list) = as_list(obj) else {
        return Ok(None);
    };
    let Ok(values) = list.extract::<Vec<i64>>() else {
        return Ok(None);
    };
    values
        .iter()
        .enumerate()
        .map(|(k, &i)| {
            usize::try_from(i).map_err(|_| {
                PyValueError::new_err(format!(
                    "{what}: entry {k} is {i}, and indices are never negative"
                ))
            })
        })
        .collect::<PyResult<Vec<usize>>>()
        .map(Some)
}

/// Whether `obj` is a pair `(indices, signs)` whose signs are all `+-1`: never a list of
/// two permutations, since a permutation holds a `0`.
pub fn is_signed_pair(obj: &Bound<'_, PyAny>) -> bool {
    let Some(list) = as_list(obj) else {
        return false;
    };
    let Ok(seq) = list.downcast::<PySequence>() else {
        return false;
    };
    if seq.len().ok() != Some(2) {
        return false;
    }
    let second = seq.get_item(1).ok().and_then(|s| as_list(&s));
    second
        .and_then(|s| s.extract::<Vec<f64>>().ok())
        .is_some_and(|signs| !signs.is_empty() && signs.iter().all(|s| s.abs() == 1.0))
        && seq
            .get_item(0)
            .ok()
            .and_then(|f| as_list(&f))
            .is_some_and(|f| f.extract::<Vec<i64>>().is_ok())
}

/// One table: a permutation (a list of indices) or a pair `(indices, signs)`.
///
/// # Errors
/// `TypeError` for anything else, `ValueError` for a negative index.
pub fn given_table(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<GivenTable> {
    let bad = || {
        PyTypeError::new_err(format!(
            "{what}: expected a list of indices (a permutation of discrete actions) or a pair \
             (indices, signs) of a signed permutation, got {}",
            repr(obj)
        ))
    };
    let list = as_list(obj).ok_or_else(bad)?;
    if let Some(indices) = indices(&list, what)? {
        return Ok(GivenTable::Permutation(indices));
    }
    let seq = list.downcast::<PySequence>().map_err(|_| bad())?;
    if seq.len()? != 2 {
        return Err(bad());
    }
    let first = indices(&seq.get_item(0)?, what)?.ok_or_else(bad)?;
    let signs = as_list(&seq.get_item(1)?)
        .and_then(|s| s.extract::<Vec<f32>>().ok())
        .ok_or_else(bad)?;
    Ok(GivenTable::Signed((first, signs)))
}

/// One table per generator: a list of tables; for a group of one generator (`single`), a
/// table alone is taken as its table.
///
/// # Errors
/// `TypeError` when `obj` is not a list of tables.
pub fn per_generator(
    obj: &Bound<'_, PyAny>,
    single: bool,
    what: &str,
) -> PyResult<Vec<GivenTable>> {
    if single {
        if let Ok(table) = given_table(obj, what) {
            return Ok(vec![table]);
        }
    } else if is_signed_pair(obj) {
        return Ok(vec![given_table(obj, what)?]);
    }
    let list = as_list(obj).ok_or_else(|| {
        PyTypeError::new_err(format!(
            "{what}: expected one table per generator, a list of tables"
        ))
    })?;
    let seq = list.downcast::<PySequence>()?;
    (0..seq.len()?)
        .map(|k| given_table(&seq.get_item(k)?, &format!("{what}, generator {k}")))
        .collect()
}

/// Gather tables, one per generator (a permutation is a table with every sign `+1`).
pub fn gather_tables(
    obj: &Bound<'_, PyAny>,
    single: bool,
    what: &str,
) -> PyResult<Vec<GatherTable>> {
    Ok(per_generator(obj, single, what)?
        .into_iter()
        .map(GivenTable::into_gather)
        .collect())
}
