//! `symrl.Symmetry`: a group of the library and its tables on a Python environment's
//! observations and actions, checked when given.

use crate::actions::{ActionTables, MAX_DISCRETE};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PySequence, PyString};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;
use symrl::group::{FlipDiagonal, FlipX, FlipY, GridSymmetry, C2, C4, D4};
use symrl::tables::{
    image_tables, signed_from_gather, signed_to_gather, Generated, GroupTables, TableError,
};
use symrl::{Permutation, SignedPermutation};

/// A group of the library, chosen at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum GroupId {
    /// [`Mirror`](symrl::group::Mirror).
    Mirror,
    /// [`C2`].
    C2,
    /// [`C4`].
    C4,
    /// [`D4`].
    D4,
    /// [`FlipX`].
    FlipX,
    /// [`FlipY`].
    FlipY,
    /// [`FlipDiagonal`].
    FlipDiagonal,
    /// `Sym<2>`.
    Sym2,
    /// `Sym<3>`.
    Sym3,
    /// `Sym<4>`.
    Sym4,
}

impl GroupId {
    /// Every group, in the order the docs list them.
    pub const ALL: [GroupId; 10] = [
        GroupId::Mirror,
        GroupId::C2,
        GroupId::C4,
        GroupId::D4,
        GroupId::FlipX,
        GroupId::FlipY,
        GroupId::FlipDiagonal,
        GroupId::Sym2,
        GroupId::Sym3,
        GroupId::Sym4,
    ];

    /// The name Python code uses.
    pub const fn name(self) -> &'static str {
        match self {
            GroupId::Mirror => "Mirror",
            GroupId::C2 => "C2",
            GroupId::C4 => "C4",
            GroupId::D4 => "D4",
            GroupId::FlipX => "FlipX",
            GroupId::FlipY => "FlipY",
            GroupId::FlipDiagonal => "FlipDiagonal",
            GroupId::Sym2 => "Sym(2)",
            GroupId::Sym3 => "Sym(3)",
            GroupId::Sym4 => "Sym(4)",
        }
    }
}

impl fmt::Display for GroupId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for GroupId {
    type Err = PyErr;

    fn from_str(s: &str) -> PyResult<Self> {
        let key = |name: &str| name.to_ascii_lowercase().replace(['(', ')', '_', ' '], "");
        GroupId::ALL
            .into_iter()
            .find(|g| key(g.name()) == key(s))
            .ok_or_else(|| {
                let names: Vec<&str> = GroupId::ALL.iter().map(|g| g.name()).collect();
                PyValueError::new_err(format!(
                    "unknown group {s:?}; expected one of {}",
                    names.join(", ")
                ))
            })
    }
}

/// Runs `$body` with `$g` the type of the group `$id`.
macro_rules! with_group {
    ($id:expr, $g:ident => $body:expr) => {{
        use symrl::group::*;
        match $id {
            $crate::symmetry::GroupId::Mirror => {
                type $g = Mirror;
                $body
            }
            $crate::symmetry::GroupId::C2 => {
                type $g = C2;
                $body
            }
            $crate::symmetry::GroupId::C4 => {
                type $g = C4;
                $body
            }
            $crate::symmetry::GroupId::D4 => {
                type $g = D4;
                $body
            }
            $crate::symmetry::GroupId::FlipX => {
                type $g = FlipX;
                $body
            }
            $crate::symmetry::GroupId::FlipY => {
                type $g = FlipY;
                $body
            }
            $crate::symmetry::GroupId::FlipDiagonal => {
                type $g = FlipDiagonal;
                $body
            }
            $crate::symmetry::GroupId::Sym2 => {
                type $g = Sym<2>;
                $body
            }
            $crate::symmetry::GroupId::Sym3 => {
                type $g = Sym<3>;
                $body
            }
            $crate::symmetry::GroupId::Sym4 => {
                type $g = Sym<4>;
                $body
            }
        }
    }};
}

/// How observations are given a symmetry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObservationSpec {
    /// A flat vector: one gather table `(indices, signs)` per generator.
    Vector(Vec<(Vec<usize>, Vec<f32>)>),
    /// An image of `rows x cols x channels` that turns as a grid.
    Image([usize; 3]),
}

/// How actions are given a symmetry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionSpec {
    /// Discrete actions: one permutation (images of `0..n`) per generator.
    Discrete(Vec<Vec<usize>>),
    /// A continuous action vector: one gather table per generator.
    Box(Vec<(Vec<usize>, Vec<f32>)>),
}

/// Everything that defines a symmetry, as given (and as checkpoints store it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SymmetrySpec {
    /// The group.
    pub group: GroupId,
    /// Its action on observations.
    pub observation: ObservationSpec,
    /// Its action on actions.
    pub action: ActionSpec,
}

/// The checked tables of every element, in the group's order.
#[derive(Clone, Debug, PartialEq)]
pub enum ElementActions {
    /// Permutations of discrete actions.
    Discrete(Vec<Permutation>),
    /// Signed permutations of action vectors.
    Box(Vec<SignedPermutation>),
}

/// A symmetry whose tables passed the checks.
#[derive(Clone, Debug)]
pub struct CheckedSymmetry {
    spec: SymmetrySpec,
    elements: Vec<String>,
    observation: Arc<[SignedPermutation]>,
    actions: ElementActions,
}

/// A table error as Python sees it, saying which part was wrong.
fn refused(part: &str, group: GroupId, e: TableError) -> PyErr {
    PyValueError::new_err(format!("the {part} table of {group}: {e}"))
}

/// Extends and checks one generator table per generator of `G`.
fn extend<G: Generated, T: symrl::tables::Transform>(
    part: &str,
    id: GroupId,
    generators: Vec<T>,
) -> PyResult<Vec<T>> {
    GroupTables::<G, T>::from_generators(generators)
        .map(|t| t.tables().to_vec())
        .map_err(|e| refused(part, id, e))
}

/// The signed permutations of gather tables, naming the generator of a bad one.
fn signed_tables(
    part: &str,
    id: GroupId,
    tables: &[(Vec<usize>, Vec<f32>)],
) -> PyResult<Vec<SignedPermutation>> {
    tables
        .iter()
        .enumerate()
        .map(|(k, (indices, signs))| {
            signed_from_gather(indices, signs).map_err(|e| {
                PyValueError::new_err(format!("the {part} table of generator {k} of {id}: {e}"))
            })
        })
        .collect()
}

impl CheckedSymmetry {
    /// Checks `spec`: every table is a permutation (signs `+-1`), one per generator, and
    /// their extension is an action of the group.
    ///
    /// # Errors
    /// `ValueError` naming the table, the generator or the failing pair and entry.
    pub fn new(spec: SymmetrySpec) -> PyResult<Self> {
        let id = spec.group;
        with_group!(id, G => Self::of::<G>(spec))
    }

    fn of<G: Generated>(spec: SymmetrySpec) -> PyResult<Self> {
        let id = spec.group;
        let observation = match &spec.observation {
            ObservationSpec::Vector(tables) => {
                extend::<G, _>("observation", id, signed_tables("observation", id, tables)?)?
            }
            ObservationSpec::Image([rows, cols, channels]) => {
                image_tables_of(id, *rows, *cols, *channels)?
            }
        };
        let actions = match &spec.action {
            ActionSpec::Discrete(tables) => {
                let perms = tables
                    .iter()
                    .enumerate()
                    .map(|(k, images)| {
                        Permutation::from_images(images.clone()).map_err(|e| {
                            PyValueError::new_err(format!(
                                "the action table of generator {k} of {id} is not a permutation: {e}"
                            ))
                        })
                    })
                    .collect::<PyResult<Vec<_>>>()?;
                if let Some(p) = perms.first().filter(|p| p.len() > MAX_DISCRETE) {
                    return Err(PyValueError::new_err(format!(
                        "the action table permutes {} actions; symrl supports up to {MAX_DISCRETE}",
                        p.len()
                    )));
                }
                ElementActions::Discrete(extend::<G, _>("action", id, perms)?)
            }
            ActionSpec::Box(tables) => ElementActions::Box(extend::<G, _>(
                "action",
                id,
                signed_tables("action", id, tables)?,
            )?),
        };
        Ok(CheckedSymmetry {
            elements: G::elements().iter().map(|g| format!("{g:?}")).collect(),
            spec,
            observation: observation.into(),
            actions,
        })
    }

    /// The symmetry as given.
    pub fn spec(&self) -> &SymmetrySpec {
        &self.spec
    }

    /// The observation tables, one per element.
    pub fn observation(&self) -> &Arc<[SignedPermutation]> {
        &self.observation
    }

    /// The action tables, one per element.
    pub fn actions(&self) -> &ElementActions {
        &self.actions
    }

    /// The action tables of a run, with the box's bounds for continuous actions.
    pub fn action_tables(&self, bounds: Option<(Vec<f32>, Vec<f32>)>) -> ActionTables {
        match (&self.actions, bounds) {
            (ElementActions::Discrete(perms), _) => ActionTables::Discrete(perms.clone()),
            (ElementActions::Box(tables), bounds) => {
                let n = tables.first().map_or(0, SignedPermutation::len);
                let (low, high) =
                    bounds.unwrap_or((vec![f32::NEG_INFINITY; n], vec![f32::INFINITY; n]));
                ActionTables::Box {
                    tables: tables.clone(),
                    low,
                    high,
                }
            }
        }
    }

    /// The index of the element `g` names (its index, or its name as `elements` lists it).
    pub fn element(&self, g: &Bound<'_, PyAny>) -> PyResult<usize> {
        if let Ok(name) = g.downcast::<PyString>() {
            let name = name.to_cow()?;
            let name = name.as_ref();
            return self.elements.iter().position(|e| e == name).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "{name:?} is not an element of {}; its elements are {:?}",
                    self.spec.group, self.elements
                ))
            });
        }
        let index: usize = g.extract().map_err(|_| {
            PyTypeError::new_err("a group element is its index (an int) or its name (a str)")
        })?;
        if index < self.elements.len() {
            Ok(index)
        } else {
            Err(PyValueError::new_err(format!(
                "element {index} of {}, which has {} elements",
                self.spec.group,
                self.elements.len()
            )))
        }
    }
}

/// The image tables of a grid group.
fn image_tables_of(
    id: GroupId,
    rows: usize,
    cols: usize,
    channels: usize,
) -> PyResult<Vec<SignedPermutation>> {
    fn of<G: GridSymmetry>(
        id: GroupId,
        r: usize,
        c: usize,
        ch: usize,
    ) -> PyResult<Vec<SignedPermutation>> {
        image_tables::<G>(r, c, ch)
            .map(|t| t.tables().to_vec())
            .map_err(|e| refused("observation", id, e))
    }
    match id {
        GroupId::C2 => of::<C2>(id, rows, cols, channels),
        GroupId::C4 => of::<C4>(id, rows, cols, channels),
        GroupId::D4 => of::<D4>(id, rows, cols, channels),
        GroupId::FlipX => of::<FlipX>(id, rows, cols, channels),
        GroupId::FlipY => of::<FlipY>(id, rows, cols, channels),
        GroupId::FlipDiagonal => of::<FlipDiagonal>(id, rows, cols, channels),
        GroupId::Mirror | GroupId::Sym2 | GroupId::Sym3 | GroupId::Sym4 => Err(PyValueError::new_err(format!(
            "{id} is not a group of the grid; images turn under C2, C4, D4, FlipX, FlipY or FlipDiagonal"
        ))),
    }
}

/// A table as Python gives it: a permutation (a list of indices) or a gather table
/// `(indices, signs)`.
enum GivenTable {
    Permutation(Vec<usize>),
    Signed(Vec<usize>, Vec<f32>),
}

fn given_table(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<GivenTable> {
    let bad = || {
        PyTypeError::new_err(format!(
            "{what}: expected a list of indices (a permutation of discrete actions) or a pair \
             (indices, signs) of a signed permutation, got {}",
            obj.repr().map(|r| r.to_string()).unwrap_or_default()
        ))
    };
    let seq = obj.downcast::<PySequence>().map_err(|_| bad())?;
    if seq.len()? == 2 {
        let (first, second) = (seq.get_item(0)?, seq.get_item(1)?);
        if first.downcast::<PySequence>().is_ok() && second.downcast::<PySequence>().is_ok() {
            let indices = first.extract::<Vec<i64>>().map_err(|_| bad())?;
            let signs = second.extract::<Vec<f32>>().map_err(|_| bad())?;
            return Ok(GivenTable::Signed(indices_of(&indices, what)?, signs));
        }
    }
    let indices = obj.extract::<Vec<i64>>().map_err(|_| bad())?;
    Ok(GivenTable::Permutation(indices_of(&indices, what)?))
}

fn indices_of(values: &[i64], what: &str) -> PyResult<Vec<usize>> {
    values
        .iter()
        .map(|&i| {
            usize::try_from(i)
                .map_err(|_| PyValueError::new_err(format!("{what}: index {i} is negative")))
        })
        .collect()
}

/// One table per generator: a list of tables, or for a group of one generator, the table.
fn per_generator(
    obj: &Bound<'_, PyAny>,
    generators: usize,
    what: &str,
) -> PyResult<Vec<GivenTable>> {
    if generators == 1 {
        if let Ok(table) = given_table(obj, what) {
            return Ok(vec![table]);
        }
    }
    let seq = obj.downcast::<PySequence>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what}: expected one table per generator, a list of {generators}"
        ))
    })?;
    (0..seq.len()?)
        .map(|k| given_table(&seq.get_item(k)?, &format!("{what}, generator {k}")))
        .collect()
}

fn generator_count(id: GroupId) -> usize {
    with_group!(id, G => <G as Generated>::generators().len())
}

/// A finite group of the library with its action on a Python environment's observations
/// and actions, given per generator and checked when given.
///
/// Tables use the form rsl_rl's mirror functions take:
///
/// - a flat observation (or a continuous action) moves by a signed permutation given as
///   ``(indices, signs)``: entry ``i`` of the image is ``signs[i] * obs[indices[i]]``;
/// - discrete actions move by a permutation given as a list: action ``a`` becomes
///   ``perm[a]``;
/// - ``image=(rows, cols, channels)`` instead of an observation table: an ``H x W x C``
///   image turns as symrl's grids do under the grid groups (``C4`` turns it a quarter turn
///   counter-clockwise as displayed, as ``numpy.rot90`` does).
///
/// One table per generator: ``Mirror``, ``C2``, the flips: the involution; ``C4``: the
/// quarter turn; ``D4``: the quarter turn, then the left-right flip; ``Sym(n)``: the
/// adjacent swaps ``(0 1), (1 2), ...``. For a group of one generator the table may be
/// given alone. The tables of every element follow by composition; they must be an action
/// (``L(g h) = L(g) L(h)``): a table that is not is refused with the first failing pair
/// and entry.
///
/// Example (CartPole: the mirror negates the four values and swaps the two pushes):
///
/// ```python
/// sym = symrl.Symmetry("Mirror", observation=([0, 1, 2, 3], [-1, -1, -1, -1]), action=[1, 0])
/// ```
#[pyclass(module = "symrl", name = "Symmetry", frozen)]
#[derive(Clone)]
pub struct PySymmetry {
    checked: CheckedSymmetry,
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
}

/// The observation spec from the constructor's arguments.
fn observation_spec(
    generators: usize,
    observation: Option<&Bound<'_, PyAny>>,
    image: Option<(usize, usize, usize)>,
) -> PyResult<ObservationSpec> {
    match (observation, image) {
        (Some(obs), None) => Ok(ObservationSpec::Vector(
            per_generator(obs, generators, "observation")?
                .into_iter()
                .map(|t| match t {
                    GivenTable::Signed(indices, signs) => (indices, signs),
                    GivenTable::Permutation(indices) => {
                        let signs = vec![1.0; indices.len()];
                        (indices, signs)
                    }
                })
                .collect(),
        )),
        (None, Some((rows, cols, channels))) => Ok(ObservationSpec::Image([rows, cols, channels])),
        _ => Err(PyTypeError::new_err(
            "give exactly one of `observation` (tables of a flat vector) and `image` ((rows, cols, channels))",
        )),
    }
}

#[pymethods]
impl PySymmetry {
    #[new]
    #[pyo3(signature = (group, *, action, observation = None, image = None))]
    fn new(
        group: &str,
        action: &Bound<'_, PyAny>,
        observation: Option<&Bound<'_, PyAny>>,
        image: Option<(usize, usize, usize)>,
    ) -> PyResult<Self> {
        let id: GroupId = group.parse()?;
        let generators = generator_count(id);
        let observation = observation_spec(generators, observation, image)?;
        let tables = per_generator(action, generators, "action")?;
        let action = if tables
            .iter()
            .all(|t| matches!(t, GivenTable::Permutation(_)))
        {
            ActionSpec::Discrete(
                tables
                    .into_iter()
                    .map(|t| match t {
                        GivenTable::Permutation(p) => p,
                        GivenTable::Signed(..) => unreachable!("all permutations"),
                    })
                    .collect(),
            )
        } else if tables.iter().all(|t| matches!(t, GivenTable::Signed(..))) {
            ActionSpec::Box(
                tables
                    .into_iter()
                    .map(|t| match t {
                        GivenTable::Signed(i, s) => (i, s),
                        GivenTable::Permutation(_) => unreachable!("all signed"),
                    })
                    .collect(),
            )
        } else {
            return Err(PyTypeError::new_err(
                "action: give every generator a permutation (discrete actions) or every one a pair (indices, signs) (continuous actions)",
            ));
        };
        Self::from_spec(SymmetrySpec {
            group: id,
            observation,
            action,
        })
    }

    /// The same group and action tables acting on other vectors: ``observation`` (tables
    /// per generator, as for the constructor) or ``image``. :func:`symrl.check_symmetry`
    /// moves a simulator's state with it (for MuJoCo: ``qpos`` then ``qvel``).
    #[pyo3(signature = (observation = None, *, image = None))]
    fn with_observation(
        &self,
        observation: Option<&Bound<'_, PyAny>>,
        image: Option<(usize, usize, usize)>,
    ) -> PyResult<Self> {
        let spec = &self.checked.spec;
        Self::from_spec(SymmetrySpec {
            group: spec.group,
            observation: observation_spec(generator_count(spec.group), observation, image)?,
            action: spec.action.clone(),
        })
    }

    /// The group's name (``"Mirror"``, ``"C4"``, ``"D4"``, ``"Sym(3)"``, ...).
    #[getter]
    fn group(&self) -> &'static str {
        self.checked.spec.group.name()
    }

    /// The group's elements, identity first: element ``k`` of ``transform_*`` is
    /// ``elements[k]``.
    #[getter]
    fn elements(&self) -> Vec<String> {
        self.checked.elements.clone()
    }

    /// The number of elements.
    #[getter]
    fn order(&self) -> usize {
        self.checked.elements.len()
    }

    /// ``"discrete"`` or ``"box"``: which actions the tables move.
    #[getter]
    fn action_kind(&self) -> &'static str {
        match self.checked.actions {
            ElementActions::Discrete(_) => "discrete",
            ElementActions::Box(_) => "box",
        }
    }

    /// The observation's length (its number of entries, for an image ``rows * cols * channels``).
    #[getter]
    fn observation_size(&self) -> usize {
        self.checked
            .observation
            .first()
            .map_or(0, SignedPermutation::len)
    }

    /// The observation table of element ``g`` (an index or a name) as ``(indices, signs)``.
    fn observation_table(&self, g: &Bound<'_, PyAny>) -> PyResult<(Vec<usize>, Vec<f32>)> {
        Ok(signed_to_gather(
            &self.checked.observation[self.checked.element(g)?],
        ))
    }

    /// The action table of element ``g``: a permutation (discrete actions) or
    /// ``(indices, signs)`` (continuous).
    fn action_table(&self, py: Python<'_>, g: &Bound<'_, PyAny>) -> PyResult<PyObject> {
        let k = self.checked.element(g)?;
        match &self.checked.actions {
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
        let k = self.checked.element(g)?;
        let array: PyArrayLikeDyn<'py, f64, AllowTypeChange> = obs.extract()?;
        let shape = array.shape().to_vec();
        let values: Vec<f64> = array.as_array().iter().copied().collect();
        let (indices, signs) = signed_to_gather(&self.checked.observation[k]);
        if values.len() != indices.len() {
            return Err(PyValueError::new_err(format!(
                "an observation of {} entries (shape {shape:?}) for tables of {}",
                values.len(),
                indices.len()
            )));
        }
        let moved: Vec<f64> = indices
            .iter()
            .zip(&signs)
            .map(|(&i, &s)| f64::from(s) * values[i])
            .collect();
        let moved = moved.into_pyarray(py).reshape(shape)?;
        let is_f64 = obs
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

    /// ``K_g a``: a discrete action (an int) or a continuous one (an array) moved by ``g``.
    fn transform_action<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        g: &Bound<'py, PyAny>,
    ) -> PyResult<PyObject> {
        let k = self.checked.element(g)?;
        match &self.checked.actions {
            ElementActions::Discrete(perms) => {
                let a: usize = action
                    .extract()
                    .map_err(|_| PyTypeError::new_err("a discrete action is an int"))?;
                if a >= perms[k].len() {
                    return Err(PyValueError::new_err(format!(
                        "action {a} of {}",
                        perms[k].len()
                    )));
                }
                Ok(perms[k].apply(a).into_pyobject(py)?.into_any().unbind())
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

    fn __repr__(&self) -> String {
        format!(
            "Symmetry({}, {} elements, observation of {}, {} actions)",
            self.checked.spec.group,
            self.checked.elements.len(),
            self.observation_size(),
            self.action_kind()
        )
    }
}
