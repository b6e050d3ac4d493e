//! symrl's environments stepped in batches from Python: `symrl.CartPoleVec`,
//! `symrl.PendulumVec`, `symrl.UavCppVec`.
//!
//! One call steps every environment (the GIL released meanwhile) and returns NumPy
//! arrays. With `autoreset`, an environment whose episode ended starts the next one in the
//! same call (the observation returned is the new episode's first). Each class exposes its
//! environment's derived symmetry: `transform_observation(obs, g)`, `transform_action(a, g)`
//! over `elements`.

use crate::args::{Usize, U64};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::rngs::StdRng;
use rand::SeedableRng;
use std::sync::Arc;
use symrl::env::Env;
use symrl::envs::cartpole::{CartPole, CartPoleObs, Push};
use symrl::envs::pendulum::{Pendulum, PendulumObs, Torque};
use symrl::envs::uav_cpp::generator::{generate, GeneratorConfig};
use symrl::envs::uav_cpp::{
    channel, CppAction, CppConfig, CppEnv, CppObservation, MapLayers, MapRules, MapSet,
};
use symrl::grid::{Grid, GridShape};
use symrl::group::{Group, Mirror, D4};
use symrl::{ActionMask, DiscreteAction, GroupAction};

/// Elements' names, in the group's order.
fn element_names<G: Group>() -> Vec<String> {
    G::elements().iter().map(|g| format!("{g:?}")).collect()
}

/// One of symrl's environments as a vectorised Python environment sees it.
pub trait Exported: Env + Send + Sync + 'static
where
    Self::Obs: GroupAction<Self::G>,
    Self::Action: GroupAction<Self::G>,
{
    /// The group of its derived symmetry.
    type G: Group;

    /// The names of the observation's parts (one: a flat array; several: a dict).
    const PARTS: &'static [&'static str];

    /// The shape of each part of one observation.
    fn shapes(&self) -> Vec<Vec<usize>>;

    /// Appends each part of `obs` to `parts`.
    fn write(obs: &Self::Obs, parts: &mut [Vec<f32>]);

    /// The observation of the given parts (each of its shape).
    fn read(parts: &[Vec<f32>], shapes: &[Vec<usize>]) -> Self::Obs;

    /// The action of a value of the action space (an index, a torque).
    fn action(value: f32) -> Option<Self::Action>;

    /// The value of an action.
    fn value(action: &Self::Action) -> f32;
}

impl Exported for CartPole {
    type G = Mirror;
    const PARTS: &'static [&'static str] = &["obs"];

    fn shapes(&self) -> Vec<Vec<usize>> {
        vec![vec![4]]
    }

    fn write(obs: &CartPoleObs, parts: &mut [Vec<f32>]) {
        parts[0].extend_from_slice(&obs.values);
    }

    fn read(parts: &[Vec<f32>], _shapes: &[Vec<usize>]) -> CartPoleObs {
        CartPoleObs {
            values: parts[0].clone().try_into().expect("4 values"),
        }
    }

    fn action(value: f32) -> Option<Push> {
        discrete(value)
    }

    fn value(action: &Push) -> f32 {
        action.index() as f32
    }
}

impl Exported for Pendulum {
    type G = Mirror;
    const PARTS: &'static [&'static str] = &["obs"];

    fn shapes(&self) -> Vec<Vec<usize>> {
        vec![vec![3]]
    }

    fn write(obs: &PendulumObs, parts: &mut [Vec<f32>]) {
        parts[0].extend_from_slice(&[obs.cos, obs.sin, obs.theta_dot]);
    }

    fn read(parts: &[Vec<f32>], _shapes: &[Vec<usize>]) -> PendulumObs {
        PendulumObs {
            cos: parts[0][0],
            sin: parts[0][1],
            theta_dot: parts[0][2],
        }
    }

    fn action(value: f32) -> Option<Torque> {
        value.is_finite().then_some(Torque::new(value))
    }

    fn value(action: &Torque) -> f32 {
        action.torque[0]
    }
}

impl Exported for CppEnv {
    type G = D4;
    const PARTS: &'static [&'static str] = &["map", "features"];

    fn shapes(&self) -> Vec<Vec<usize>> {
        let side = self.maps().side();
        vec![vec![side, side, channel::COUNT], vec![2]]
    }

    fn write(obs: &CppObservation, parts: &mut [Vec<f32>]) {
        parts[0].extend_from_slice(obs.map.as_slice());
        parts[1].extend_from_slice(&obs.scalars);
    }

    fn read(parts: &[Vec<f32>], shapes: &[Vec<usize>]) -> CppObservation {
        let shape = GridShape::new(shapes[0][0], shapes[0][1]);
        CppObservation {
            map: Grid::from_vec(shape, channel::COUNT, parts[0].clone()).expect("checked shape"),
            scalars: parts[1].clone(),
            mask: ActionMask::all_allowed(),
        }
    }

    fn action(value: f32) -> Option<CppAction> {
        discrete(value)
    }

    fn value(action: &CppAction) -> f32 {
        action.index() as f32
    }
}

/// The discrete action of an integral value.
fn discrete<A: DiscreteAction>(value: f32) -> Option<A> {
    (value.fract() == 0.0 && value >= 0.0)
        .then(|| A::from_index(value as usize))
        .flatten()
}

/// A batch of environments of one kind with their random generators.
pub struct Batch<E: Exported>
where
    E::Obs: GroupAction<E::G>,
    E::Action: GroupAction<E::G>,
{
    envs: Vec<E>,
    rngs: Vec<StdRng>,
    autoreset: bool,
    shapes: Vec<Vec<usize>>,
}

impl<E: Exported> Batch<E>
where
    E::Obs: GroupAction<E::G>,
    E::Action: GroupAction<E::G>,
{
    /// `envs`, their generators seeded from `seed`.
    fn new(envs: Vec<E>, seed: u64, autoreset: bool) -> PyResult<Self> {
        let shapes = envs
            .first()
            .ok_or_else(|| PyValueError::new_err("num_envs must be at least 1"))?
            .shapes();
        let rngs = (0..envs.len())
            .map(|i| StdRng::seed_from_u64(seed.wrapping_add(i as u64)))
            .collect();
        Ok(Batch {
            envs,
            rngs,
            autoreset,
            shapes,
        })
    }

    /// The observations of every environment, as NumPy arrays (a dict of them for
    /// several parts).
    fn observations(&self, py: Python<'_>) -> PyResult<PyObject> {
        let mut parts: Vec<Vec<f32>> = vec![Vec::new(); E::PARTS.len()];
        py.allow_threads(|| {
            for env in &self.envs {
                E::write(&env.observe(), &mut parts);
            }
        });
        self.to_python(py, parts, Some(self.envs.len()))
    }

    /// Parts as arrays of their shapes, with a leading batch axis when `batch` is given.
    fn to_python(
        &self,
        py: Python<'_>,
        parts: Vec<Vec<f32>>,
        batch: Option<usize>,
    ) -> PyResult<PyObject> {
        let arrays = parts
            .into_iter()
            .zip(&self.shapes)
            .map(|(values, shape)| {
                let shape: Vec<usize> = batch.into_iter().chain(shape.iter().copied()).collect();
                Ok(values.into_pyarray(py).reshape(shape)?.into_any())
            })
            .collect::<PyResult<Vec<_>>>()?;
        if arrays.len() == 1 {
            return Ok(arrays.into_iter().next().expect("one part").unbind());
        }
        let dict = PyDict::new(py);
        for (name, array) in E::PARTS.iter().zip(arrays) {
            dict.set_item(name, array)?;
        }
        Ok(dict.into_any().unbind())
    }

    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<PyObject> {
        if let Some(seed) = seed {
            for (i, rng) in self.rngs.iter_mut().enumerate() {
                *rng = StdRng::seed_from_u64(seed.wrapping_add(i as u64));
            }
        }
        py.allow_threads(|| {
            for (env, rng) in self.envs.iter_mut().zip(&mut self.rngs) {
                env.reset(rng);
            }
        });
        self.observations(py)
    }

    /// The actions of a value per environment.
    fn actions(&self, actions: &Bound<'_, PyAny>) -> PyResult<Vec<E::Action>> {
        let values: PyArrayLikeDyn<'_, f32, AllowTypeChange> = actions.extract().map_err(|_| {
            PyTypeError::new_err("actions must be an array of numbers, one per environment")
        })?;
        let values: Vec<f32> = values.as_array().iter().copied().collect();
        if values.len() != self.envs.len() {
            return Err(PyValueError::new_err(format!(
                "{} actions for {} environments",
                values.len(),
                self.envs.len()
            )));
        }
        values
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                E::action(v).ok_or_else(|| {
                    PyValueError::new_err(format!("action {v} of environment {i} is not an action"))
                })
            })
            .collect()
    }

    fn step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
    ) -> PyResult<(PyObject, PyObject, PyObject, PyObject)> {
        let actions = self.actions(actions)?;
        let n = self.envs.len();
        let autoreset = self.autoreset;
        let (rewards, terminated, truncated) = py.allow_threads(|| {
            let (mut rewards, mut terminated, mut truncated) = (
                Vec::with_capacity(n),
                Vec::with_capacity(n),
                Vec::with_capacity(n),
            );
            for ((env, rng), action) in self.envs.iter_mut().zip(&mut self.rngs).zip(actions) {
                let t = env.step(action);
                rewards.push(t.reward);
                terminated.push(t.terminated);
                truncated.push(t.truncated);
                if autoreset && t.done() {
                    env.reset(rng);
                }
            }
            (rewards, terminated, truncated)
        });
        Ok((
            self.observations(py)?,
            rewards.into_pyarray(py).into_any().unbind(),
            terminated.into_pyarray(py).into_any().unbind(),
            truncated.into_pyarray(py).into_any().unbind(),
        ))
    }

    fn element(&self, g: usize) -> PyResult<E::G> {
        E::G::elements().get(g).copied().ok_or_else(|| {
            PyValueError::new_err(format!(
                "element {g} of a group of {} elements",
                E::G::order()
            ))
        })
    }

    fn transform_observation(
        &self,
        py: Python<'_>,
        obs: &Bound<'_, PyAny>,
        g: usize,
    ) -> PyResult<PyObject> {
        let g = self.element(g)?;
        let parts: Vec<Vec<f32>> = if E::PARTS.len() == 1 {
            vec![part(obs, &self.shapes[0], E::PARTS[0])?]
        } else {
            E::PARTS
                .iter()
                .zip(&self.shapes)
                .map(|(name, shape)| {
                    let value = obs.get_item(name).map_err(|_| {
                        PyTypeError::new_err(format!(
                            "an observation is a dict of {}; this one has no {name:?}",
                            E::PARTS.join(", ")
                        ))
                    })?;
                    part(&value, shape, name)
                })
                .collect::<PyResult<_>>()?
        };
        let mut moved: Vec<Vec<f32>> = vec![Vec::new(); E::PARTS.len()];
        E::write(&E::read(&parts, &self.shapes).act(g), &mut moved);
        self.to_python(py, moved, None)
    }

    fn transform_action(&self, action: f32, g: usize) -> PyResult<f32> {
        let g = self.element(g)?;
        let a = E::action(action)
            .ok_or_else(|| PyValueError::new_err(format!("{action} is not an action")))?;
        Ok(E::value(&a.act(g)))
    }
}

/// The entries of one part of an observation, checked against its shape.
fn part(obs: &Bound<'_, PyAny>, shape: &[usize], name: &str) -> PyResult<Vec<f32>> {
    let array: PyArrayLikeDyn<'_, f32, AllowTypeChange> = obs
        .extract()
        .map_err(|_| PyTypeError::new_err(format!("{name} must be an array of numbers")))?;
    if array.shape() != shape {
        return Err(PyValueError::new_err(format!(
            "{name} has shape {:?}, the environment's is {shape:?}",
            array.shape()
        )));
    }
    Ok(array.as_array().iter().copied().collect())
}

/// Defines a vectorised environment class: its constructor (`$new`), the methods every
/// one has, and `$extra` ones.
macro_rules! vector_class {
    ($(#[$doc:meta])* $name:ident, $py:literal, $env:ty, { $($methods:tt)* }) => {
        $(#[$doc])*
        #[pyclass(module = "symrl", name = $py)]
        pub struct $name {
            batch: Batch<$env>,
        }

        #[pymethods]
        impl $name {
            $($methods)*

            /// Resets every environment (environment ``i`` from ``seed + i`` when a seed is
            /// given, else from its own generator) and returns the observations.
            #[pyo3(signature = (seed = None))]
            fn reset(&mut self, py: Python<'_>, seed: Option<U64>) -> PyResult<PyObject> {
                self.batch.reset(py, seed.map(|s| s.0))
            }

            /// Steps every environment with its action (one per environment); returns
            /// ``(observations, rewards, terminated, truncated)``.
            fn step(&mut self, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<(PyObject, PyObject, PyObject, PyObject)> {
                self.batch.step(py, actions)
            }

            /// The current observations.
            fn observations(&self, py: Python<'_>) -> PyResult<PyObject> {
                self.batch.observations(py)
            }

            /// ``L_g obs`` for one observation and the index ``g`` of an element of
            /// ``elements``.
            fn transform_observation(&self, py: Python<'_>, obs: &Bound<'_, PyAny>, g: Usize) -> PyResult<PyObject> {
                self.batch.transform_observation(py, obs, g.0)
            }

            /// ``K_g a`` for one action (an index, or a torque) and element ``g``.
            fn transform_action(&self, action: f32, g: Usize) -> PyResult<f32> {
                self.batch.transform_action(action, g.0)
            }

            /// The names of the symmetry group's elements, identity first.
            #[getter]
            fn elements(&self) -> Vec<String> {
                element_names::<<$env as Exported>::G>()
            }

            /// The number of environments.
            #[getter]
            fn num_envs(&self) -> usize {
                self.batch.envs.len()
            }

            /// The shape of each part of one observation.
            #[getter]
            fn observation_shapes(&self) -> Vec<Vec<usize>> {
                self.batch.shapes.clone()
            }
        }
    };
}

vector_class!(
    /// ``num_envs`` copies of symrl's CartPole-v1 (exact to Gymnasium's), stepped in one
    /// call; symmetric under ``Mirror``.
    CartPoleVec, "CartPoleVec", CartPole, {
        #[new]
        #[pyo3(signature = (num_envs = Usize(1), *, seed = U64(0), autoreset = true))]
        fn new(num_envs: Usize, seed: U64, autoreset: bool) -> PyResult<Self> {
            let (Usize(num_envs), U64(seed)) = (num_envs, seed);
            Ok(Self { batch: Batch::new((0..num_envs).map(|_| CartPole::new()).collect(), seed, autoreset)? })
        }
    }
);

vector_class!(
    /// ``num_envs`` copies of symrl's Pendulum-v1 (exact to Gymnasium's), stepped in one
    /// call; symmetric under ``Mirror``.
    PendulumVec, "PendulumVec", Pendulum, {
        #[new]
        #[pyo3(signature = (num_envs = Usize(1), *, seed = U64(0), autoreset = true))]
        fn new(num_envs: Usize, seed: U64, autoreset: bool) -> PyResult<Self> {
            let (Usize(num_envs), U64(seed)) = (num_envs, seed);
            Ok(Self { batch: Batch::new((0..num_envs).map(|_| Pendulum::new()).collect(), seed, autoreset)? })
        }
    }
);

/// The largest side of a generated map.
const MAX_SIDE: usize = 64;

vector_class!(
    /// ``num_envs`` copies of symrl's UAV coverage path planning environment, stepped in
    /// one call; symmetric under ``D4``. Maps are ``map_files`` (PNG or text maps), or
    /// ``maps`` random maps of ``side x side`` cells (at most 64) drawn from ``map_seed``. Observations
    /// are dicts of ``map`` (``side x side x 6``) and ``features`` (``[budget / capacity,
    /// landed]``); ``action_masks()`` gives the allowed actions.
    UavCppVec, "UavCppVec", CppEnv, {
        #[new]
        #[pyo3(signature = (num_envs = Usize(1), *, seed = U64(0), autoreset = true, side = Usize(16), maps = Usize(4), map_seed = U64(0), map_files = None))]
        #[allow(clippy::too_many_arguments)]
        fn new(
            num_envs: Usize,
            seed: U64,
            autoreset: bool,
            side: Usize,
            maps: Usize,
            map_seed: U64,
            map_files: Option<Vec<std::path::PathBuf>>,
        ) -> PyResult<Self> {
            let (Usize(num_envs), U64(seed), Usize(side), Usize(maps), U64(map_seed)) =
                (num_envs, seed, side, maps, map_seed);
            if map_files.is_none() && !(1..=MAX_SIDE).contains(&side) {
                return Err(PyValueError::new_err(format!(
                    "side is {side}; UavCppVec generates maps of side 1 to {MAX_SIDE} \
                     (each map's camera views are precomputed for every cell, which takes \
                     minutes beyond that)"
                )));
            }
            let rules = MapRules::default();
            let layers: Vec<MapLayers> = match map_files {
                Some(files) => files
                    .iter()
                    .map(|f| MapLayers::load(f, &rules).map_err(|e| PyValueError::new_err(e.to_string())))
                    .collect::<PyResult<_>>()?,
                None => (0..maps as u64)
                    .map(|k| {
                        let config = GeneratorConfig { side, ..GeneratorConfig::default() };
                        generate(&format!("random{k}"), &config, map_seed.wrapping_add(k), &rules)
                            .map_err(|e| PyValueError::new_err(e.to_string()))
                    })
                    .collect::<PyResult<_>>()?,
            };
            if layers.is_empty() {
                return Err(PyValueError::new_err("UavCpp needs at least one map"));
            }
            let config = CppConfig::default();
            let set = Arc::new(MapSet::new(&layers, &config).map_err(|e| PyValueError::new_err(e.to_string()))?);
            let envs = (0..num_envs)
                .map(|_| CppEnv::new(config.clone(), set.clone()).map_err(|e| PyValueError::new_err(e.to_string())))
                .collect::<PyResult<_>>()?;
            Ok(Self { batch: Batch::new(envs, seed, autoreset)? })
        }

        /// The allowed actions of every environment, ``[num_envs, 7]`` booleans (what
        /// SB3-contrib's ``MaskablePPO`` reads through ``action_masks()``).
        fn action_masks(&self, py: Python<'_>) -> PyResult<PyObject> {
            let flags: Vec<bool> = self.batch.envs.iter().flat_map(|e| e.action_mask().flags().to_vec()).collect();
            let shape = [self.batch.envs.len(), CppAction::count()];
            Ok(flags.into_pyarray(py).reshape(shape)?.into_any().unbind())
        }

        /// The side of the (padded) maps.
        #[getter]
        fn side(&self) -> usize {
            self.batch.shapes[0][0]
        }
    }
);
