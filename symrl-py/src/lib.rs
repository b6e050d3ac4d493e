//! The Python face of symrl (the `symrl` package's native module, `symrl._symrl`).
//!
//! - [`symmetry`]: `symrl.Symmetry`, a group of the library with tables on a Python
//!   environment's observations and actions, checked when given (the core is
//!   [`symrl::tables`]);
//! - [`agent`]: `symrl.Agent`, symrl's five PPO agents on a Gymnasium environment stepped in
//!   Python ([`gym`] adapts it to [`symrl::env::Env`], [`actions`] holds its action types);
//! - [`vector`]: symrl's own environments stepped in batches from Python;
//! - [`discover`]: the search of [`symrl::discover`] on a Python environment, behind
//!   `symrl.discover_symmetries`.
//!
//! Every error a Python caller can cause is raised as a Python exception (`ValueError`,
//! `TypeError`, `RuntimeError`), never a panic.

pub mod actions;
pub mod agent;
pub mod args;
pub mod discover;
pub mod gym;
pub mod symmetry;
pub mod vector;

use pyo3::prelude::*;

/// symrl's native module.
#[pymodule]
fn _symrl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<symmetry::PySymmetry>()?;
    m.add_function(wrap_pyfunction!(symmetry::names::table_from_names, m)?)?;
    m.add_class::<agent::PyAgent>()?;
    m.add_class::<vector::CartPoleVec>()?;
    m.add_class::<vector::PendulumVec>()?;
    m.add_class::<vector::UavCppVec>()?;
    m.add_class::<discover::PyDiscovery>()?;
    m.add_function(wrap_pyfunction!(discover::discover_raw, m)?)?;
    Ok(())
}
