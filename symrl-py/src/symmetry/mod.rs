//! `symrl.Symmetry`: a finite group (one of the library's, or one generated from tables)
//! and its tables on a Python environment's observations, actions and state, checked when
//! given.
//!
//! - [`group_id`]: the library's groups by name;
//! - [`checked`]: the symmetry as given ([`SymmetrySpec`], what checkpoints and JSON files
//!   store) and as checked ([`CheckedSymmetry`]: the group and every element's tables);
//! - [`given`]: tables as Python code writes them;
//! - [`names`]: tables built from the entries' names.

pub mod checked;
pub mod given;
pub mod group_id;
pub mod names;

pub use checked::{
    ActionSpec, CheckedSymmetry, ElementActions, GatherTable, GroupSpec, ObservationSpec,
    SymmetrySpec,
};
pub use group_id::GroupId;

use given::{gather_tables, per_generator, GivenTable};
use group_id::with_group;
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use symrl::tables::{signed_to_gather, Generated};
use symrl::SignedPermutation;

/// The version of the JSON format `Symmetry.to_json` writes.
const JSON_FORMAT: &str = "symrl.symmetry.v1";

/// A finite group with its action on a Python environment's observations and actions (and,
/// for checks and discovery, on its simulator's state), given per generator and checked
/// when given.
///
/// Tables use the form rsl_rl's mirror functions take:
///
/// - a flat observation (or a continuous action, or a state) moves by a signed permutation
///   given as ``(indices, signs)``: entry ``i`` of the image is ``signs[i] * obs[indices[i]]``;
/// - discrete actions move by a permutation given as a list: action ``a`` becomes
///   ``perm[a]``;
/// - ``image=(rows, cols, channels)`` instead of an observation table: an ``H x W x C``
///   image turns as symrl's grids do under the grid groups (``C4`` turns it a quarter turn
///   counter-clockwise as displayed, as ``numpy.rot90`` does).
///
/// Tables may be lists, tuples or NumPy arrays.
///
/// **A group of the library** (``Symmetry("C4", ...)``): one table per generator.
/// ``Mirror``, ``C2``, the flips: the involution; ``C4``: the quarter turn; ``D4``: the
/// quarter turn, then the left-right flip; ``Sym(n)``: the adjacent swaps ``(0 1), (1 2),
/// ...``. For a group of one generator the table may be given alone. The tables of every
/// element follow by composition; they must be an action (``L(g h) = L(g) L(h)``): a table
/// that is not is refused with the first failing pair and entry.
///
/// **Any finite group** (``Symmetry.generated(...)``): the group the tables generate, of
/// up to 4096 elements, with the identity first and every element named by its shortest
/// word in the generators (``g0*g1``, ``r^2*f``). The observation, action and state tables
/// must be one group acting three ways: a relation among the observation tables (``g0^2 =
/// e``, ``g0*g1 = g1*g0``) that the action or state tables break is refused, naming it.
///
/// Example (CartPole: the mirror negates the four values and swaps the two pushes):
///
/// ```python
/// sym = symrl.Symmetry("Mirror", observation=([0, 1, 2, 3], [-1, -1, -1, -1]), action=[1, 0])
/// ```
///
/// ``sym.to_json()`` writes the tables to a file format of its own
/// (``Symmetry.from_json`` reads it back, checked), and ``sym.rsl_rl_augmentation()`` is a
/// ``data_augmentation_func`` for rsl_rl's symmetry configuration.
#[pyclass(module = "symrl", name = "Symmetry", frozen, eq)]
#[derive(Clone)]
pub struct PySymmetry {
    checked: CheckedSymmetry,
}

impl PartialEq for PySymmetry {
    fn eq(&self, other: &Self) -> bool {
        self.checked.spec() == other.checked.spec()
    }
}

impl PySymmetry {
    /// The checked tables.
    pub fn checked(&self) -> &CheckedSymmetry {
        &self.checked
    }

    /// A symmetry from its spec (as a checkpoint stores it).
    pub fn from_spec(spec: SymmetrySpec) -> PyResult<Self> {
        Ok(PySymmetry {
            checked: CheckedSymmetry::new(spec)?,
        })
    }

    fn vector(
        tables: &[SignedPermutation],
        k: usize,
        values: Vec<f64>,
        what: &str,
    ) -> PyResult<Vec<f64>> {
        let (indices, signs) = signed_to_gather(&tables[k]);
        if values.len() != indices.len() {
            return Err(PyValueError::new_err(format!(
                "{what} of {} entries for tables of {}",
                values.len(),
                indices.len()
            )));
        }
        Ok(indices
            .iter()
            .zip(&signs)
            .map(|(&i, &s)| f64::from(s) * values[i])
            .collect())
    }

    /// `tables[g]` applied to the array `x`, of its shape and floating-point type
    /// (`float32` for anything but `float64`).
    fn transform<'py>(
        &self,
        py: Python<'py>,
        tables: &[SignedPermutation],
        x: &Bound<'py, PyAny>,
        g: &Bound<'py, PyAny>,
        what: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let k = self.checked.element(g)?;
        let array: PyArrayLikeDyn<'py, f64, AllowTypeChange> = x.extract()?;
        let shape = array.shape().to_vec();
        let values: Vec<f64> = array.as_array().iter().copied().collect();
        let moved = Self::vector(tables, k, values, what)?
            .into_pyarray(py)
            .reshape(shape)?;
        let is_f64 = x
            .getattr("dtype")
            .ok()
            .and_then(|d| d.str().ok())
            .is_some_and(|d| d.to_cow().is_ok_and(|d| d == "float64"));
        if is_f64 {
            Ok(moved.into_any())
        } else {
            moved.call_method1("astype", ("float32",))
        }
    }

    fn state_tables(&self) -> PyResult<&[SignedPermutation]> {
        self.checked.state().map(|s| &s[..]).ok_or_else(|| {
            PyValueError::new_err(
                "this symmetry has no state tables (give `state=` when making it)",
            )
        })
    }
}

/// The observation spec from the constructor's arguments.
fn observation_spec(
    single: bool,
    observation: Option<&Bound<'_, PyAny>>,
    image: Option<(usize, usize, usize)>,
) -> PyResult<ObservationSpec> {
    match (observation, image) {
        (Some(obs), None) => Ok(ObservationSpec::Vector(gather_tables(obs, single, "observation")?)),
        (None, Some((rows, cols, channels))) => Ok(ObservationSpec::Image([rows, cols, channels])),
        _ => Err(PyTypeError::new_err(
            "give exactly one of `observation` (tables of a flat vector) and `image` ((rows, cols, channels))",
        )),
    }
}

/// The action spec: every table a permutation (discrete actions) or every one a pair
/// (continuous actions).
fn action_spec(action: &Bound<'_, PyAny>, single: bool) -> PyResult<ActionSpec> {
    let tables = per_generator(action, single, "action")?;
    if tables
        .iter()
        .all(|t| matches!(t, GivenTable::Permutation(_)))
    {
        Ok(ActionSpec::Discrete(
            tables.into_iter().map(|t| t.into_gather().0).collect(),
        ))
    } else if tables.iter().all(|t| matches!(t, GivenTable::Signed(..))) {
        Ok(ActionSpec::Box(
            tables.into_iter().map(GivenTable::into_gather).collect(),
        ))
    } else {
        Err(PyTypeError::new_err(
            "action: give every generator a permutation (discrete actions) or every one a pair (indices, signs) (continuous actions)",
        ))
    }
}

fn generator_count(id: GroupId) -> usize {
    with_group!(id, G => <G as Generated>::generators().len())
}

#[pymethods]
impl PySymmetry {
    #[new]
    #[pyo3(signature = (group, *, action, observation = None, image = None, state = None))]
    fn new(
        group: &str,
        action: &Bound<'_, PyAny>,
        observation: Option<&Bound<'_, PyAny>>,
        image: Option<(usize, usize, usize)>,
        state: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let id: GroupId = group.parse()?;
        let single = generator_count(id) == 1;
        Self::from_spec(SymmetrySpec {
            group: GroupSpec::Named(id),
            observation: observation_spec(single, observation, image)?,
            action: action_spec(action, single)?,
            state: state
                .map(|s| gather_tables(s, single, "state"))
                .transpose()?,
        })
    }

    /// The group generated by one table per generator, for each of the observation, the
    /// action and (optionally) the state: ``observation=[t0, t1, ...]`` (gather tables
    /// ``(indices, signs)``), ``action=[a0, a1, ...]`` (permutations for discrete actions,
    /// gather tables for continuous ones), ``state=[s0, s1, ...]``; a single generator's
    /// table may be given alone. ``names`` names the generators (``g0``, ``g1``, ... by
    /// default). For the trivial group give the identity's tables.
    #[staticmethod]
    #[pyo3(signature = (observation, action, *, state = None, names = None))]
    fn generated(
        observation: &Bound<'_, PyAny>,
        action: &Bound<'_, PyAny>,
        state: Option<&Bound<'_, PyAny>>,
        names: Option<Vec<String>>,
    ) -> PyResult<Self> {
        let observation = gather_tables(observation, false, "observation")?;
        let names =
            names.unwrap_or_else(|| (0..observation.len()).map(|j| format!("g{j}")).collect());
        Self::from_spec(SymmetrySpec {
            group: GroupSpec::Generated { generated: names },
            observation: ObservationSpec::Vector(observation),
            action: action_spec(action, false)?,
            state: state
                .map(|s| gather_tables(s, false, "state"))
                .transpose()?,
        })
    }

    /// The same group and action tables acting on other vectors: ``observation`` (tables
    /// per generator, as for the constructor) or ``image``. :func:`symrl.check_symmetry`
    /// moves a simulator's state with it (for MuJoCo: ``qpos`` then ``qvel``). A generated
    /// group must come out the same: the new tables may not drop or add a relation.
    #[pyo3(signature = (observation = None, *, image = None))]
    fn with_observation(
        &self,
        observation: Option<&Bound<'_, PyAny>>,
        image: Option<(usize, usize, usize)>,
    ) -> PyResult<Self> {
        let spec = self.checked.spec();
        let single = match spec.group {
            GroupSpec::Named(id) => generator_count(id) == 1,
            GroupSpec::Generated { .. } => false,
        };
        let other = Self::from_spec(SymmetrySpec {
            group: spec.group.clone(),
            observation: observation_spec(single, observation, image)?,
            action: spec.action.clone(),
            state: spec.state.clone(),
        })?;
        if other.checked.group().names() != self.checked.group().names() {
            return Err(PyValueError::new_err(format!(
                "the new observation tables generate a group of {} elements ({:?}); this \
                 symmetry's has {} ({:?})",
                other.checked.group().order(),
                other.checked.group().names(),
                self.checked.group().order(),
                self.checked.group().names()
            )));
        }
        Ok(other)
    }

    /// The same group acting on the simulator's state as on observations (its state tables
    /// as observation tables), or ``None`` when it has none: what
    /// :func:`symrl.check_symmetry` moves states with.
    #[getter]
    fn state_symmetry(&self) -> Option<Self> {
        self.checked
            .state_symmetry()
            .map(|checked| PySymmetry { checked })
    }

    /// The group's name (``"Mirror"``, ``"C4"``, ``"D4"``, ``"Sym(3)"``, ...), or
    /// ``"generated"``.
    #[getter]
    fn group(&self) -> &'static str {
        match self.checked.spec().group {
            GroupSpec::Named(id) => id.name(),
            GroupSpec::Generated { .. } => "generated",
        }
    }

    /// The generators' names, in the order their tables are given.
    #[getter]
    fn generators(&self) -> Vec<String> {
        self.checked.group().generator_names().to_vec()
    }

    /// The group's elements, identity first: element ``k`` of ``transform_*`` is
    /// ``elements[k]``.
    #[getter]
    fn elements(&self) -> Vec<String> {
        self.checked.group().names().to_vec()
    }

    /// The number of elements.
    #[getter]
    fn order(&self) -> usize {
        self.checked.group().order()
    }

    /// ``g h``: the element that acts as ``h`` first, then ``g`` (an index).
    fn compose(&self, g: &Bound<'_, PyAny>, h: &Bound<'_, PyAny>) -> PyResult<usize> {
        Ok(self
            .checked
            .group()
            .compose(self.checked.element(g)?, self.checked.element(h)?))
    }

    /// ``g``'s inverse (an index).
    fn inverse(&self, g: &Bound<'_, PyAny>) -> PyResult<usize> {
        Ok(self.checked.group().inverse(self.checked.element(g)?))
    }

    /// ``"discrete"`` or ``"box"``: which actions the tables move.
    #[getter]
    fn action_kind(&self) -> &'static str {
        match self.checked.actions() {
            ElementActions::Discrete(_) => "discrete",
            ElementActions::Box(_) => "box",
        }
    }

    /// The observation's length (its number of entries, for an image ``rows * cols * channels``).
    #[getter]
    fn observation_size(&self) -> usize {
        self.checked
            .observation()
            .first()
            .map_or(0, SignedPermutation::len)
    }

    /// The number of discrete actions, or of a continuous action's entries.
    #[getter]
    fn action_size(&self) -> usize {
        match self.checked.actions() {
            ElementActions::Discrete(p) => p.first().map_or(0, |p| p.len()),
            ElementActions::Box(t) => t.first().map_or(0, SignedPermutation::len),
        }
    }

    /// The state's length, or ``None`` without state tables.
    #[getter]
    fn state_size(&self) -> Option<usize> {
        self.checked
            .state()
            .map(|s| s.first().map_or(0, SignedPermutation::len))
    }

    /// The observation table of element ``g`` (an index or a name) as ``(indices, signs)``.
    fn observation_table(&self, g: &Bound<'_, PyAny>) -> PyResult<GatherTable> {
        Ok(signed_to_gather(
            &self.checked.observation()[self.checked.element(g)?],
        ))
    }

    /// The state table of element ``g`` as ``(indices, signs)``.
    fn state_table(&self, g: &Bound<'_, PyAny>) -> PyResult<GatherTable> {
        Ok(signed_to_gather(
            &self.state_tables()?[self.checked.element(g)?],
        ))
    }

    /// The action table of element ``g``: a permutation (discrete actions) or
    /// ``(indices, signs)`` (continuous).
    fn action_table(&self, py: Python<'_>, g: &Bound<'_, PyAny>) -> PyResult<PyObject> {
        let k = self.checked.element(g)?;
        match self.checked.actions() {
            ElementActions::Discrete(perms) => Ok(perms[k]
                .images()
                .to_vec()
                .into_pyobject(py)?
                .into_any()
                .unbind()),
            ElementActions::Box(tables) => Ok(signed_to_gather(&tables[k])
                .into_pyobject(py)?
                .into_any()
                .unbind()),
        }
    }

    /// ``L_g obs``: the observation moved by element ``g``, of the same shape (a flat
    /// vector or the image) and the same floating-point type (``float32`` for anything else).
    fn transform_observation<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        g: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.transform(py, self.checked.observation(), obs, g, "an observation")
    }

    /// The state moved by element ``g`` (by the state tables).
    fn transform_state<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        g: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.transform(py, self.state_tables()?, state, g, "a state")
    }

    /// ``K_g a``: a discrete action (an int) or a continuous one (an array) moved by ``g``.
    fn transform_action<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        g: &Bound<'py, PyAny>,
    ) -> PyResult<PyObject> {
        let k = self.checked.element(g)?;
        match self.checked.actions() {
            ElementActions::Discrete(perms) => {
                let a: i64 = action
                    .extract()
                    .map_err(|_| PyTypeError::new_err("a discrete action is an int"))?;
                let index = usize::try_from(a).ok().filter(|&a| a < perms[k].len());
                let index = index.ok_or_else(|| {
                    PyValueError::new_err(format!("action {a} of {}", perms[k].len()))
                })?;
                Ok(perms[k].apply(index).into_pyobject(py)?.into_any().unbind())
            }
            ElementActions::Box(tables) => {
                let a: PyArrayLikeDyn<'py, f32, AllowTypeChange> = action.extract()?;
                let values: Vec<f32> = a.as_array().iter().copied().collect();
                if values.len() != tables[k].len() {
                    return Err(PyValueError::new_err(format!(
                        "an action of {} entries for tables of {}",
                        values.len(),
                        tables[k].len()
                    )));
                }
                Ok(tables[k]
                    .apply(&values)
                    .into_pyarray(py)
                    .into_any()
                    .unbind())
            }
        }
    }

    /// The symmetry as JSON text, in a format of its own (``"format":
    /// "symrl.symmetry.v1"``; the group, then one table per generator for each part, as
    /// given), which :meth:`from_json` reads back and checks.
    fn to_json(&self) -> PyResult<String> {
        let mut value = serde_json::to_value(self.checked.spec())
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        if let serde_json::Value::Object(map) = &mut value {
            map.insert("format".into(), JSON_FORMAT.into());
        }
        serde_json::to_string_pretty(&value).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The symmetry in ``text`` (as :meth:`to_json` writes it), checked as when made.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let mut value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| PyValueError::new_err(format!("not a symmetry's JSON: {e}")))?;
        let format = value
            .as_object_mut()
            .and_then(|m| m.remove("format"))
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "not a symmetry's JSON: it lacks \"format\": \"{JSON_FORMAT}\""
                ))
            })?;
        if format != JSON_FORMAT {
            return Err(PyValueError::new_err(format!(
                "a symmetry's JSON of format {format}; this symrl reads {JSON_FORMAT}"
            )));
        }
        let spec: SymmetrySpec = serde_json::from_value(value)
            .map_err(|e| PyValueError::new_err(format!("not a symmetry's JSON: {e}")))?;
        Self::from_spec(spec)
    }

    /// A ``data_augmentation_func`` for rsl_rl (``RslRlSymmetryCfg``): called with
    /// ``obs`` (a ``[batch, n]`` torch tensor or ``None``), ``actions`` (``[batch, m]``
    /// for continuous actions, ``[batch]`` or ``[batch, 1]`` indices for discrete ones, or
    /// ``None``), ``env`` and ``obs_type`` (ignored), it returns both stacked once per
    /// element, identity first, in ``elements`` order: ``[batch * order, ...]``, ``None``
    /// for ``None``. torch is imported when the function is called.
    fn rsl_rl_augmentation(slf: &Bound<'_, Self>) -> PyResult<PyObject> {
        let py = slf.py();
        let kwargs = PyDict::new(py);
        kwargs.set_item("symmetry", slf)?;
        Ok(py
            .import("symrl.rsl_rl")?
            .getattr("augmentation")?
            .call((), Some(&kwargs))?
            .unbind())
    }

    fn __repr__(&self) -> String {
        format!(
            "Symmetry({}, {} elements, observation of {}, {} actions)",
            self.checked.spec().group,
            self.order(),
            self.observation_size(),
            self.action_kind()
        )
    }
}
