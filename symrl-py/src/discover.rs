//! The search of [`symrl::discover`] on a Python environment: every state set, observation
//! and step calls back into Python (`symrl.discover_symmetries` builds the callbacks).

use crate::args::U64;
use numpy::{AllowTypeChange, PyArrayLike1};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::time::Duration;
use symrl::discover::{
    discover, Action, ActionSpec, ActionTable, DiscoverError, Discovery, Discrepancy, Dynamics,
    Names, NearMiss, Part, Settings, Step, Tables,
};
use symrl::tables::signed_to_gather;

/// A Python object with `set_state(state)`, `observe()`, `step(action)` (returning the
/// next state, the observation, the reward, termination and truncation) and
/// `reset(seed)` (returning a start state).
struct PyDynamics<'py> {
    probe: Bound<'py, PyAny>,
    state_len: usize,
    spec: ActionSpec,
}

/// A vector of numbers from Python, named `what` in the error.
fn vector(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let array: PyArrayLike1<'_, f64, AllowTypeChange> = value.extract().map_err(|e| {
        PyTypeError::new_err(format!("{what} must be a flat array of numbers: {e}"))
    })?;
    Ok(array.as_array().to_vec())
}

impl Dynamics for PyDynamics<'_> {
    type Error = PyErr;

    fn state_len(&self) -> usize {
        self.state_len
    }

    fn action_spec(&self) -> ActionSpec {
        self.spec.clone()
    }

    fn set_state(&mut self, state: &[f64]) -> PyResult<()> {
        self.probe.call_method1("set_state", (state.to_vec(),))?;
        Ok(())
    }

    fn observe(&mut self) -> PyResult<Vec<f64>> {
        vector(&self.probe.call_method0("observe")?, "the observation")
    }

    fn step(&mut self, action: &Action) -> PyResult<Step> {
        self.probe.py().check_signals()?;
        let out = match action {
            Action::Discrete(a) => self.probe.call_method1("step", (*a,))?,
            Action::Continuous(v) => self.probe.call_method1("step", (v.clone(),))?,
        };
        Ok(Step {
            state: vector(&out.get_item(0)?, "the state")?,
            observation: vector(&out.get_item(1)?, "the observation")?,
            reward: out.get_item(2)?.extract()?,
            terminated: out.get_item(3)?.is_truthy()?,
            truncated: out.get_item(4)?.is_truthy()?,
        })
    }

    fn reset(&mut self, seed: u64) -> PyResult<Option<Vec<f64>>> {
        let state = self.probe.call_method1("reset", (seed,))?;
        Ok(Some(vector(&state, "the start state")?))
    }
}

/// A discovery error as Python sees it: the environment's own exception unchanged, the
/// rest as a `ValueError` that names the value.
fn raised(e: DiscoverError<PyErr>) -> PyErr {
    match e {
        DiscoverError::Env(e) => e,
        other => PyValueError::new_err(other.to_string()),
    }
}

/// Searches the symmetries of the environment behind `probe` (see
/// `symrl.discover_symmetries`).
#[pyfunction]
#[pyo3(signature = (probe, state_len, actions, *, anchors, tolerance, near, seed, time_limit_s = None))]
#[allow(clippy::too_many_arguments)]
pub fn discover_raw(
    probe: Bound<'_, PyAny>,
    state_len: usize,
    actions: Bound<'_, PyAny>,
    anchors: Vec<Vec<f64>>,
    tolerance: f64,
    near: f64,
    seed: U64,
    time_limit_s: Option<f64>,
) -> PyResult<PyDiscovery> {
    let spec = if let Ok(n) = actions.extract::<usize>() {
        ActionSpec::Discrete(n)
    } else {
        let (low, high): (Vec<f64>, Vec<f64>) = actions.extract().map_err(|_| {
            PyTypeError::new_err("actions: the number of discrete actions, or (low, high)")
        })?;
        ActionSpec::Continuous { low, high }
    };
    let time_limit = match time_limit_s {
        Some(t) if !(t.is_finite() && t >= 0.0) => {
            return Err(PyValueError::new_err(format!(
                "time_limit_s is {t}; it must be finite and at least 0"
            )))
        }
        t => t.map(Duration::from_secs_f64),
    };
    let settings = Settings {
        tolerance,
        near,
        seed: seed.0,
        anchors,
        time_limit,
        ..Settings::default()
    };
    let mut env = PyDynamics {
        probe,
        state_len,
        spec,
    };
    let found = discover(&mut env, &settings).map_err(raised)?;
    Ok(PyDiscovery { found })
}

/// What the search found, before the Python side builds its groups.
#[pyclass(module = "symrl", name = "_Discovery", frozen)]
pub struct PyDiscovery {
    found: Discovery,
}

fn tables_dict<'py>(py: Python<'py>, t: &Tables) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("state", signed_to_gather(&t.state))?;
    d.set_item("observation", signed_to_gather(&t.observation))?;
    match &t.action {
        ActionTable::Discrete(p) => d.set_item("action", p.images().to_vec())?,
        ActionTable::Continuous(p) => d.set_item("action", signed_to_gather(p))?,
    }
    Ok(d)
}

fn part_name(part: Part) -> &'static str {
    match part {
        Part::State => "state",
        Part::Observation => "observation",
        Part::Reward => "reward",
        Part::Terminated => "terminated",
        Part::Truncated => "truncated",
    }
}

fn action_object(py: Python<'_>, a: &Action) -> PyResult<PyObject> {
    Ok(match a {
        Action::Discrete(i) => i.into_pyobject(py)?.into_any().unbind(),
        Action::Continuous(v) => v.clone().into_pyobject(py)?.into_any().unbind(),
    })
}

fn discrepancy_dict<'py>(py: Python<'py>, d: &Discrepancy) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("part", part_name(d.part))?;
    out.set_item("entry", d.entry)?;
    out.set_item("state", d.state.clone())?;
    match &d.action {
        Some(a) => out.set_item("action", action_object(py, a)?)?,
        None => out.set_item("action", py.None())?,
    }
    out.set_item("moved", d.moved)?;
    out.set_item("expected", d.expected)?;
    out.set_item("error", d.error)?;
    Ok(out)
}

fn near_dict<'py>(py: Python<'py>, m: &NearMiss) -> PyResult<Bound<'py, PyDict>> {
    let d = tables_dict(py, &m.tables)?;
    d.set_item("max_error", m.max_error)?;
    d.set_item("change_error", m.change_error)?;
    match &m.worst {
        Some(w) => d.set_item("where", discrepancy_dict(py, w)?)?,
        None => d.set_item("where", py.None())?,
    }
    d.set_item("flag_mismatches", m.flag_mismatches)?;
    match &m.first_flag_mismatch {
        Some(f) => d.set_item("first_flag_mismatch", discrepancy_dict(py, f)?)?,
        None => d.set_item("first_flag_mismatch", py.None())?,
    }
    Ok(d)
}

#[pymethods]
impl PyDiscovery {
    /// The generators: dicts of `state`, `observation` (gather tables), `action` (a
    /// permutation or a gather table) and `max_error`.
    fn generators<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let items = self
            .found
            .generators
            .iter()
            .map(|g| {
                let d = tables_dict(py, &g.tables)?;
                d.set_item("max_error", g.max_error)?;
                Ok(d)
            })
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, items)
    }

    /// The near misses: the generators' keys and `where` (the largest distance: `part`,
    /// `entry`, `state`, `action`, `moved`, `expected`, `error`), `flag_mismatches`,
    /// `first_flag_mismatch`.
    fn near_misses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let items = self
            .found
            .near
            .iter()
            .map(|m| near_dict(py, m))
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, items)
    }

    /// How the search went: `complete`, `probe_states`, `probe_actions`, `unexcited`,
    /// `confirmed`, `steps`, `seconds`, and the sizes `state_len` and `observation_len`.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let f = &self.found;
        let d = PyDict::new(py);
        d.set_item("complete", f.complete)?;
        d.set_item("probe_states", f.probe_states)?;
        d.set_item("probe_actions", f.probe_actions)?;
        d.set_item("unexcited", f.unexcited.clone())?;
        d.set_item("confirmed", f.confirmed)?;
        d.set_item("steps", f.steps)?;
        d.set_item("seconds", f.elapsed.as_secs_f64())?;
        d.set_item("state_len", f.state_len)?;
        d.set_item("observation_len", f.observation_len)?;
        Ok(d)
    }

    /// The readable report, entries named by `state_names` (with `state_parts`, a list of
    /// `(title, start, stop)`), `observation_names` and `action_names`.
    #[pyo3(signature = (*, state_names, state_parts, observation_names, action_names))]
    fn report(
        &self,
        state_names: Vec<String>,
        state_parts: Vec<(String, usize, usize)>,
        observation_names: Vec<String>,
        action_names: Vec<String>,
    ) -> PyResult<String> {
        let n = self.found.state_len;
        if let Some(&(ref title, start, stop)) = state_parts
            .iter()
            .find(|(_, start, stop)| start > stop || *stop > n)
        {
            return Err(PyValueError::new_err(format!(
                "state part {title:?} covers entries {start}..{stop}, outside the state"
            )));
        }
        let names = Names {
            state: state_names,
            state_parts: state_parts
                .into_iter()
                .map(|(title, start, stop)| (title, start..stop))
                .collect(),
            observation: observation_names,
            action: action_names,
        };
        Ok(self.found.report(&names))
    }
}
