//! `symrl.table_from_names`: a gather table from the entries' names and rules on them.

use super::checked::GatherTable;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use symrl::tables::signed_to_gather;

/// The gather table ``(indices, signs)`` of a mirror given by names: entry ``i`` reads the
/// entry named ``names[i]`` with each ``swap`` pair's words exchanged (``("left",
/// "right")`` makes ``left_hip`` read ``right_hip``; words are delimited by anything but
/// letters, so ``leftover`` stays), negated when ``names[i]`` matches one of the
/// ``negate`` globs (``*`` any run of characters, ``?`` one). Entries with no swapped word
/// stay in place.
///
/// Raises ``ValueError`` when a name is given twice, an entry has no partner among the
/// names, or a rule matches no name.
#[pyfunction]
#[pyo3(signature = (names, *, swap = Vec::new(), negate = Vec::new()))]
pub fn table_from_names(
    names: Vec<String>,
    swap: Vec<(String, String)>,
    negate: Vec<String>,
) -> PyResult<GatherTable> {
    symrl::tables::table_from_names(&names, &swap, &negate)
        .map(|t| signed_to_gather(&t))
        .map_err(|e| PyValueError::new_err(e.to_string()))
}
