//! A Gymnasium environment as a symrl [`Env`]: every reset and step calls back into Python.

use crate::actions::{TableBox, TableDiscrete};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::RngCore;
use std::sync::{Arc, Mutex, PoisonError};
use symrl::dfdx::prelude::{Cpu, TensorFromVec};
use symrl::env::{Env, EpisodeStats, Transition};
use symrl::group::Group;
use symrl::model::{InputError, Observation};
use symrl::space::{ActionSpace, Unmasked};
use symrl::tensor::Tensor2;
use symrl::{ActionMask, GroupAction, SignedPermutation};

/// A flat observation with the tables that move it (one per group element).
#[derive(Clone, Debug, PartialEq)]
pub struct TableObs {
    values: Vec<f32>,
    tables: Arc<[SignedPermutation]>,
}

impl TableObs {
    /// `values`, moved by `tables`.
    pub fn new(values: Vec<f32>, tables: Arc<[SignedPermutation]>) -> Self {
        TableObs { values, tables }
    }

    /// The entries.
    pub fn values(&self) -> &[f32] {
        &self.values
    }
}

impl<G: Group> GroupAction<G> for TableObs {
    fn act(&self, g: G) -> Self {
        TableObs {
            values: self.tables[g.element_index()].apply(&self.values),
            tables: self.tables.clone(),
        }
    }
}

impl Observation for TableObs {
    type Input = Tensor2;

    fn batch(dev: &Cpu, observations: &[Self]) -> Result<Tensor2, InputError> {
        let first = observations.first().ok_or(InputError::Empty)?;
        let width = first.values.len();
        let mut data = Vec::with_capacity(width * observations.len());
        for (index, o) in observations.iter().enumerate() {
            if o.values.len() != width {
                return Err(InputError::Features {
                    index,
                    expected: width,
                    found: o.values.len(),
                });
            }
            data.extend_from_slice(&o.values);
        }
        Ok(dev.tensor_from_vec(data, (observations.len(), width)))
    }

    /// Every entry is normalised.
    fn map_normalized(&mut self, f: &mut dyn FnMut(f64) -> f64) {
        for v in &mut self.values {
            *v = f(f64::from(*v)) as f32;
        }
    }
}

/// What a Python environment's action space needs from symrl's action type.
pub trait PyActionSpace: ActionSpace + Sized {
    /// The action as the environment takes it.
    fn to_python(&self, py: Python<'_>) -> PyResult<PyObject>;

    /// The action from a Python value (a policy's input from user code).
    fn from_python(value: &Bound<'_, PyAny>) -> PyResult<Self>;

    /// The mask of the run's space: every action allowed (discrete), or none (continuous).
    fn mask() -> Self::Mask;
}

impl PyActionSpace for TableDiscrete {
    fn to_python(&self, py: Python<'_>) -> PyResult<PyObject> {
        Ok(symrl::DiscreteAction::index(*self)
            .into_pyobject(py)?
            .into_any()
            .unbind())
    }

    fn from_python(value: &Bound<'_, PyAny>) -> PyResult<Self> {
        let index: i64 = value
            .extract()
            .map_err(|_| PyTypeError::new_err("a discrete action is an int"))?;
        usize::try_from(index)
            .ok()
            .and_then(<TableDiscrete as symrl::DiscreteAction>::from_index)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "action {index} is out of range: the space has actions 0 to {}",
                    <TableDiscrete as symrl::DiscreteAction>::count() - 1
                ))
            })
    }

    fn mask() -> ActionMask<Self> {
        TableDiscrete::mask()
    }
}

impl PyActionSpace for TableBox {
    fn to_python(&self, py: Python<'_>) -> PyResult<PyObject> {
        use symrl::space::BoxAction;
        Ok(self.to_vec().into_pyarray(py).into_any().unbind())
    }

    fn from_python(value: &Bound<'_, PyAny>) -> PyResult<Self> {
        use symrl::space::BoxAction;
        let array: PyArrayLikeDyn<'_, f32, AllowTypeChange> = value.extract()?;
        let values: Vec<f32> = array.as_array().iter().copied().collect();
        TableBox::from_slice(&values).ok_or_else(|| {
            PyValueError::new_err(format!(
                "an action of {} entries, the space has {}",
                values.len(),
                TableBox::dim()
            ))
        })
    }

    fn mask() -> Unmasked {
        Unmasked
    }
}

/// The first error a Python environment raised during a call, raised when the call returns.
#[derive(Clone, Default)]
pub struct ErrorSlot(Arc<Mutex<Option<PyErr>>>);

impl ErrorSlot {
    /// Keeps `err` unless an earlier one is kept.
    pub fn keep(&self, err: PyErr) {
        self.0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .get_or_insert(err);
    }

    /// The kept error, if any, and forgets it.
    pub fn take(&self) -> Option<PyErr> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner).take()
    }
}

/// A Gymnasium environment stepped from Rust.
///
/// An exception from `reset` or `step` (or an observation that is not finite) is kept in
/// the [`ErrorSlot`] and ends the episode; the call into symrl raises it when it returns.
pub struct GymEnv<A: PyActionSpace> {
    env: Py<PyAny>,
    obs: TableObs,
    mask: A::Mask,
    steps: u32,
    total_reward: f64,
    terminated: bool,
    truncated: bool,
    errors: ErrorSlot,
}

impl<A: PyActionSpace> GymEnv<A> {
    /// Wraps `env`, whose observations have `tables[0].len()` entries and whose actions
    /// `mask` allows, keeping its errors in `errors`.
    pub fn new(
        env: Py<PyAny>,
        tables: Arc<[SignedPermutation]>,
        mask: A::Mask,
        errors: ErrorSlot,
    ) -> Self {
        let n = tables.first().map_or(0, SignedPermutation::len);
        GymEnv {
            env,
            obs: TableObs::new(vec![0.0; n], tables),
            mask,
            steps: 0,
            total_reward: 0.0,
            terminated: false,
            truncated: false,
            errors,
        }
    }

    /// Reads an observation into `self.obs`.
    fn read_obs(&mut self, obs: &Bound<'_, PyAny>) -> PyResult<()> {
        let values = flat_observation(obs, self.obs.values.len())?;
        self.obs.values = values;
        Ok(())
    }

    /// Ends the episode on `err`.
    fn fail(&mut self, err: PyErr) -> Transition {
        self.errors.keep(err);
        self.terminated = true;
        Transition {
            reward: 0.0,
            terminated: true,
            truncated: false,
        }
    }
}

/// Checks that `method` returned a tuple of `count` values, as Gymnasium's API has it.
///
/// # Errors
/// `TypeError` naming what it returned (an environment of the old Gym API returns 4 values
/// from `step` and the observation alone from `reset`).
fn check_returned(out: &Bound<'_, PyAny>, method: &str, count: usize, what: &str) -> PyResult<()> {
    let len = out.downcast::<pyo3::types::PyTuple>().map(|t| t.len()).ok();
    if len == Some(count) {
        return Ok(());
    }
    let got = match len {
        Some(n) => format!("{n} values"),
        None => format!(
            "a {}",
            out.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ),
    };
    Err(PyTypeError::new_err(format!(
        "the environment's {method}() returned {got}; Gymnasium's API returns {count}: {what} \
         (an environment of the old Gym API needs gymnasium's compatibility wrapper)"
    )))
}

/// The entries of an observation, checked: `len` of them, all finite.
///
/// # Errors
/// `ValueError` on another length or a value that is not finite, `TypeError` when it is
/// not an array of numbers.
pub fn flat_observation(obs: &Bound<'_, PyAny>, len: usize) -> PyResult<Vec<f32>> {
    let array: PyArrayLikeDyn<'_, f32, AllowTypeChange> = obs.extract().map_err(|e| {
        PyTypeError::new_err(format!("an observation must be an array of numbers: {e}"))
    })?;
    let values: Vec<f32> = array.as_array().iter().copied().collect();
    if values.len() != len {
        return Err(PyValueError::new_err(format!(
            "the environment returned an observation of {} entries; the symmetry's tables have {len}",
            values.len()
        )));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "the environment returned an observation whose entry {i} is {} (not finite)",
            values[i]
        )));
    }
    Ok(values)
}

impl<A: PyActionSpace> Env for GymEnv<A> {
    type Obs = TableObs;
    type Action = A;

    fn reset(&mut self, rng: &mut dyn RngCore) {
        (
            self.steps,
            self.total_reward,
            self.terminated,
            self.truncated,
        ) = (0, 0.0, false, false);
        let seed = rng.next_u32();
        let result = Python::with_gil(|py| -> PyResult<()> {
            let kwargs = PyDict::new(py);
            kwargs.set_item("seed", seed)?;
            let out = self.env.bind(py).call_method("reset", (), Some(&kwargs))?;
            check_returned(&out, "reset", 2, "(observation, info)")?;
            let obs = out.get_item(0)?;
            self.read_obs(&obs)
        });
        if let Err(err) = result {
            self.fail(err);
        }
    }

    fn step(&mut self, action: A) -> Transition {
        if self.terminated || self.truncated {
            // Only after an error: the trainer resets finished episodes.
            return Transition {
                reward: 0.0,
                terminated: true,
                truncated: false,
            };
        }
        let result = Python::with_gil(|py| -> PyResult<Transition> {
            let out = self
                .env
                .bind(py)
                .call_method1("step", (action.to_python(py)?,))?;
            check_returned(
                &out,
                "step",
                5,
                "(observation, reward, terminated, truncated, info)",
            )?;
            let obs = out.get_item(0)?;
            self.read_obs(&obs)?;
            let reward: f64 = out.get_item(1)?.extract()?;
            if !reward.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "the environment returned the reward {reward}"
                )));
            }
            Ok(Transition {
                reward,
                terminated: out.get_item(2)?.is_truthy()?,
                truncated: out.get_item(3)?.is_truthy()?,
            })
        });
        match result {
            Ok(t) => {
                self.steps += 1;
                self.total_reward += t.reward;
                (self.terminated, self.truncated) = (t.terminated, t.truncated);
                t
            }
            Err(err) => self.fail(err),
        }
    }

    fn observe(&self) -> TableObs {
        self.obs.clone()
    }

    fn observe_into(&self, obs: &mut TableObs) {
        obs.values.clone_from(&self.obs.values);
        obs.tables.clone_from(&self.obs.tables);
    }

    fn action_mask(&self) -> A::Mask {
        self.mask.clone()
    }

    /// An episode is solved when it ends by the time limit rather than by termination.
    fn stats(&self) -> EpisodeStats {
        EpisodeStats {
            steps: self.steps,
            total_reward: self.total_reward,
            solved: self.truncated && !self.terminated,
            progress: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use symrl::group::Mirror;
    use symrl::tables::signed_from_gather;

    fn tables() -> Arc<[SignedPermutation]> {
        let mirror = signed_from_gather(&[1, 0, 2], &[1.0, 1.0, -1.0]).unwrap();
        vec![SignedPermutation::identity(3), mirror].into()
    }

    #[test]
    fn table_observations_move_batch_and_normalise() {
        let obs = TableObs::new(vec![1.0, 2.0, 3.0], tables());
        assert_eq!(obs.act(Mirror::Reflect).values(), [2.0, 1.0, -3.0]);
        assert_eq!(obs.act(Mirror::Identity), obs);
        let batch =
            TableObs::batch(&Cpu::default(), &[obs.clone(), obs.act(Mirror::Reflect)]).unwrap();
        assert_eq!(batch.as_vec(), [1.0, 2.0, 3.0, 2.0, 1.0, -3.0]);
        let mut halved = obs.clone();
        halved.map_normalized(&mut |x| x / 2.0);
        assert_eq!(halved.values(), [0.5, 1.0, 1.5]);
    }

    #[test]
    fn batches_of_ragged_or_no_observations_are_refused() {
        let short = TableObs::new(vec![1.0], tables());
        let long = TableObs::new(vec![1.0, 2.0, 3.0], tables());
        assert_eq!(
            TableObs::batch(&Cpu::default(), &[long, short]).unwrap_err(),
            InputError::Features {
                index: 1,
                expected: 3,
                found: 1
            }
        );
        assert_eq!(
            TableObs::batch(&Cpu::default(), &[]).unwrap_err(),
            InputError::Empty
        );
    }
}
