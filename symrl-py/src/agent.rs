//! `symrl.Agent`: symrl's PPO agents on a Gymnasium environment stepped in Python.

use crate::actions::{
    ActiveTables, PyElement, RunTables, TableBox, TableDiscrete, MAX_BOX, MAX_DISCRETE,
};
use crate::args::U64;
use crate::gym::{flat_observation, ErrorSlot, GymEnv, PyActionSpace, TableObs};
use crate::symmetry::{ElementActions, PySymmetry, SymmetrySpec};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyRuntimeWarning, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::rngs::StdRng;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use symrl::dfdx::prelude::Cpu;
use symrl::env::{Env, EpisodeStats};
use symrl::logging::{JsonLines, Repair, TensorBoard};
use symrl::nn::{Mlp, MlpConfig, MlpIo};
use symrl::ppo::family::PolicyFamily;
use symrl::ppo::{
    checkpoint, evaluate, ActionChoice, ActorCritic, AgentKind, IterationReport, NormalizedEnv,
    PpoConfig, Progress, Trainer,
};
use symrl::space::ActionSpace;
use symrl::{GroupAction, SignedPermutation};

/// Everything that defines a run, saved beside its checkpoints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentSpec {
    /// The configuration.
    pub agent: AgentKind,
    /// The symmetry, as given.
    pub symmetry: SymmetrySpec,
    /// The hidden layers of actor and critic.
    pub hidden: Vec<usize>,
    /// PPO's hyperparameters.
    pub ppo: PpoConfig,
    /// The seed.
    pub seed: u64,
    /// The environment's spaces.
    pub space: Space,
}

/// The environment's spaces as symrl sees them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Space {
    /// Entries of the (flattened) observation.
    pub observation: usize,
    /// The actions.
    pub action: ActionBounds,
}

/// A Gymnasium action space.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionBounds {
    /// `Discrete(n)`.
    Discrete(usize),
    /// A `Box` of one dimension.
    Box {
        /// Lower bounds.
        low: Vec<f32>,
        /// Upper bounds.
        high: Vec<f32>,
    },
}

/// The spaces of a Gymnasium environment.
///
/// # Errors
/// `TypeError` for a space symrl does not train on.
pub fn space_of(env: &Bound<'_, PyAny>) -> PyResult<Space> {
    let kind =
        |space: &Bound<'_, PyAny>| -> PyResult<String> { Ok(space.get_type().name()?.to_string()) };
    let obs_space = env.getattr("observation_space")?;
    let observation = match kind(&obs_space)?.as_str() {
        "Box" => {
            let shape: Vec<usize> = obs_space.getattr("shape")?.extract()?;
            let n: usize = shape.iter().product();
            if n == 0 {
                return Err(PyValueError::new_err(format!(
                    "observation space Box of shape {shape:?} has no entries: symrl needs at least one"
                )));
            }
            n
        }
        other => {
            return Err(PyTypeError::new_err(format!(
                "observation space {other} is not supported: symrl trains on Box observations \
                 (wrap a Dict or Tuple space in gymnasium.wrappers.FlattenObservation)"
            )))
        }
    };
    let act_space = env.getattr("action_space")?;
    let action = match kind(&act_space)?.as_str() {
        "Discrete" => {
            let n: i64 = act_space.getattr("n")?.extract()?;
            let start: i64 = act_space.getattr("start")?.extract()?;
            let max = MAX_DISCRETE as i64;
            if start != 0 || !(2..=max).contains(&n) {
                return Err(PyTypeError::new_err(format!(
                    "action space Discrete({n}, start={start}) is not supported: symrl trains on \
                     Discrete(n) with start 0 and 2 <= n <= {MAX_DISCRETE}"
                )));
            }
            ActionBounds::Discrete(n as usize)
        }
        "Box" => {
            let shape: Vec<usize> = act_space.getattr("shape")?.extract()?;
            if shape.len() != 1 || !(1..=MAX_BOX).contains(&shape[0]) {
                return Err(PyTypeError::new_err(format!(
                    "action space Box of shape {shape:?} is not supported: symrl trains on \
                     one-dimensional boxes of 1 to {MAX_BOX} entries (flatten the action)"
                )));
            }
            let bound = |name: &str| -> PyResult<Vec<f32>> {
                act_space.getattr(name)?.call_method0("tolist")?.extract()
            };
            let (low, high) = (bound("low")?, bound("high")?);
            if low.iter().chain(&high).any(|v| !v.is_finite()) {
                return Err(PyTypeError::new_err(
                    "action space Box with infinite bounds is not supported: symrl clips actions to the box",
                ));
            }
            ActionBounds::Box { low, high }
        }
        other => {
            return Err(PyTypeError::new_err(format!(
                "action space {other} is not supported: symrl trains on Discrete or Box actions"
            )))
        }
    };
    Ok(Space {
        observation,
        action,
    })
}

/// Whether `symmetry` fits `space`.
fn check_fit(symmetry: &PySymmetry, space: &Space) -> PyResult<()> {
    let checked = symmetry.checked();
    let obs = checked
        .observation()
        .first()
        .map_or(0, SignedPermutation::len);
    if obs != space.observation {
        return Err(PyValueError::new_err(format!(
            "the symmetry's observation tables have {obs} entries, the environment's observations {}",
            space.observation
        )));
    }
    let (kind, tables) = match checked.actions() {
        ElementActions::Discrete(p) => ("discrete", p[0].len()),
        ElementActions::Box(t) => ("continuous", t[0].len()),
    };
    let (space_kind, space_len) = match &space.action {
        ActionBounds::Discrete(n) => ("discrete", *n),
        ActionBounds::Box { low, .. } => ("continuous", low.len()),
    };
    if (kind, tables) == (space_kind, space_len) {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "the symmetry's action tables move {tables} {kind} entries; the environment's action \
             space has {space_len} {space_kind} ones"
        )))
    }
}

/// A run of one group and action type behind a uniform face.
trait Run: Send + Sync {
    fn iterate(&mut self) -> PyResult<IterationReport>;
    fn is_done(&self) -> bool;
    fn progress(&self) -> Progress;
    fn save(&self, run_dir: &Path, spec: &AgentSpec) -> PyResult<PathBuf>;
    fn evaluate(&self, envs: Vec<Py<PyAny>>, seed: u64) -> PyResult<Vec<EpisodeStats>>;
    fn act(
        &self,
        py: Python<'_>,
        obs: &Bound<'_, PyAny>,
        greedy: bool,
        seed: u64,
    ) -> PyResult<PyObject>;
}

/// Where a run reads and writes files.
#[derive(Clone, Copy, Debug)]
struct RunFiles<'a> {
    /// The checkpoint the run continues, `None` for a new run.
    resume: Option<&'a Path>,
    /// Where it writes its curves (`metrics.jsonl` and a TensorBoard event file), `None`
    /// for no logs.
    log_dir: Option<&'a Path>,
}

/// The run with actions `A`, under the group installed for each call ([`PyElement`]).
struct Typed<A: PyActionSpace> {
    trainer: Trainer<GymEnv<A>, PyElement, Mlp>,
    tables: Arc<[SignedPermutation]>,
    mask: A::Mask,
    errors: ErrorSlot,
}

type Family<A> = <A as ActionSpace>::Kind;

fn run_error(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

/// Resets environment `i` from the seed `seed + i`.
fn seeded<E: Env>(seed: u64) -> impl FnMut(usize, &mut E) {
    move |i, env| env.reset(&mut StdRng::seed_from_u64(seed.wrapping_add(i as u64)))
}

impl<A> Typed<A>
where
    A: PyActionSpace + GroupAction<PyElement>,
    Family<A>: PolicyFamily<PyElement, Action = A>,
{
    /// A new run, or the continuation of the checkpoint `files.resume`, logging to
    /// `files.log_dir` when given.
    fn start(
        spec: &AgentSpec,
        envs: Vec<Py<PyAny>>,
        tables: Arc<[SignedPermutation]>,
        files: RunFiles<'_>,
    ) -> PyResult<Self> {
        let errors = ErrorSlot::default();
        let mask = A::mask();
        let envs = envs
            .into_iter()
            .map(|e| GymEnv::new(e, tables.clone(), mask.clone(), errors.clone()))
            .collect();
        let dev = Cpu::seed_from_u64(spec.seed);
        let net = MlpConfig {
            hidden: spec.hidden.clone(),
            ..MlpConfig::default()
        };
        let io = |outputs| MlpIo {
            inputs: spec.space.observation,
            outputs,
        };
        let mut nets = ActorCritic {
            actor: Mlp::new(&dev, &net, io(Family::<A>::actor_outputs())),
            critic: Mlp::new(&dev, &net, io(1)),
            kind: spec.agent,
        };
        let trainer = match files.resume {
            None => Trainer::new(spec.ppo.clone(), nets, envs, spec.seed),
            Some(ckpt) => {
                checkpoint::load_nets(ckpt, &mut nets).map_err(run_error)?;
                let state = checkpoint::read_state(ckpt).map_err(run_error)?;
                Trainer::restore(spec.ppo.clone(), nets, envs, state)
            }
        };
        let mut trainer = raise_kept(
            &errors,
            trainer.map_err(|e| PyValueError::new_err(e.to_string())),
        )?;
        if let Some(dir) = files.log_dir {
            trainer = trainer
                .with_logger((JsonLines::new(dir), TensorBoard::new(dir)))
                .map_err(|e| PyOSError::new_err(e.to_string()))?;
            warn_repairs(trainer.log_repairs())?;
        }
        Ok(Typed {
            trainer,
            tables,
            mask,
            errors,
        })
    }
}

/// Says, as a Python `RuntimeWarning` each, what the logger found damaged in the log files
/// of a resumed run and what it did about it (`Trainer::log_repairs`). An error when
/// warnings are errors (`-W error`).
fn warn_repairs(repairs: &[Repair]) -> PyResult<()> {
    Python::with_gil(|py| {
        let category = py.get_type::<PyRuntimeWarning>();
        repairs.iter().try_for_each(|repair| {
            // A path or message with a NUL byte cannot be a C string: the NUL is dropped.
            let text = CString::new(repair.to_string().replace('\0', "")).unwrap_or_default();
            PyErr::warn(py, &category, &text, 1)
        })
    })
}

/// `result`, unless the Python environment raised meanwhile: then its exception.
fn raise_kept<T>(errors: &ErrorSlot, result: PyResult<T>) -> PyResult<T> {
    match errors.take() {
        Some(err) => Err(err),
        None => result,
    }
}

impl<A> Run for Typed<A>
where
    A: PyActionSpace + GroupAction<PyElement>,
    Family<A>: PolicyFamily<PyElement, Action = A>,
{
    fn iterate(&mut self) -> PyResult<IterationReport> {
        let report = self.trainer.iterate().map_err(run_error);
        raise_kept(&self.errors, report)
    }

    fn is_done(&self) -> bool {
        self.trainer.is_done()
    }

    fn progress(&self) -> Progress {
        self.trainer.progress()
    }

    fn save(&self, run_dir: &Path, spec: &AgentSpec) -> PyResult<PathBuf> {
        checkpoint::save(run_dir, self.trainer.nets(), &self.trainer.state(), spec, 2)
            .map_err(run_error)
    }

    fn evaluate(&self, envs: Vec<Py<PyAny>>, seed: u64) -> PyResult<Vec<EpisodeStats>> {
        let mut envs: Vec<GymEnv<A>> = envs
            .into_iter()
            .map(|e| {
                GymEnv::new(
                    e,
                    self.tables.clone(),
                    self.mask.clone(),
                    self.errors.clone(),
                )
            })
            .collect();
        let nets = self.trainer.nets();
        let stats = match self.trainer.observation_normalizer() {
            None => evaluate::<_, PyElement, _>(
                nets,
                &mut envs,
                seeded(seed),
                ActionChoice::Greedy,
                seed,
                |_, _, _| {},
            ),
            Some(normalizer) => {
                let mut envs = envs
                    .into_iter()
                    .map(|e| NormalizedEnv::new(e, normalizer.clone()))
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(run_error)?;
                evaluate::<_, PyElement, _>(
                    nets,
                    &mut envs,
                    seeded(seed),
                    ActionChoice::Greedy,
                    seed,
                    |_, _, _| {},
                )
            }
        };
        raise_kept(&self.errors, stats.map_err(run_error))
    }

    fn act(
        &self,
        py: Python<'_>,
        obs: &Bound<'_, PyAny>,
        greedy: bool,
        seed: u64,
    ) -> PyResult<PyObject> {
        let n = self.tables.first().map_or(0, SignedPermutation::len);
        let mut o = TableObs::new(flat_observation(obs, n)?, self.tables.clone());
        if let Some(normalizer) = self.trainer.observation_normalizer() {
            normalizer.normalize(&mut o).map_err(run_error)?;
        }
        let nets = self.trainer.nets();
        let (dists, _) = nets
            .behaviour::<PyElement, TableObs, Family<A>>(
                &Cpu::default(),
                &nets.acting_ensemble::<PyElement>(),
                std::slice::from_ref(&o),
                std::slice::from_ref(&self.mask),
            )
            .map_err(run_error)?;
        let action = if greedy {
            Family::<A>::greedy(&dists[0])
        } else {
            Family::<A>::sample(&dists[0], &mut StdRng::seed_from_u64(seed)).0
        };
        Family::<A>::applied(&action).to_python(py)
    }
}

/// Starts the run of `spec`'s action type, under the group installed for the call.
fn start_run(
    spec: &AgentSpec,
    envs: Vec<Py<PyAny>>,
    symmetry: &PySymmetry,
    files: RunFiles<'_>,
) -> PyResult<Box<dyn Run>> {
    let tables = symmetry.checked().observation().clone();
    Ok(match &spec.space.action {
        ActionBounds::Discrete(_) => {
            Box::new(Typed::<TableDiscrete>::start(spec, envs, tables, files)?)
        }
        ActionBounds::Box { .. } => Box::new(Typed::<TableBox>::start(spec, envs, tables, files)?),
    })
}

/// A callable that makes one environment: `env` itself, or `gymnasium.make(env)` for an id.
fn env_factory(py: Python<'_>, env: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
    if let Ok(id) = env.extract::<String>() {
        let make = py.import("gymnasium")?.getattr("make")?;
        return Ok(py
            .import("functools")?
            .getattr("partial")?
            .call1((make, id))?
            .unbind());
    }
    if env.is_callable() {
        Ok(env.clone().unbind())
    } else {
        Err(PyTypeError::new_err(
            "env must be a Gymnasium id (a str) or a callable that makes an environment",
        ))
    }
}

/// `n` environments from `factory`.
fn make_envs(py: Python<'_>, factory: &Py<PyAny>, n: usize) -> PyResult<Vec<Py<PyAny>>> {
    (0..n)
        .map(|_| Ok(factory.bind(py).call0()?.unbind()))
        .collect()
}

/// A JSON value as a Python object.
fn to_python(py: Python<'_>, value: &impl Serialize) -> PyResult<PyObject> {
    let text = serde_json::to_string(value).map_err(run_error)?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

/// `defaults` with the entries of the Python dict `overrides`.
///
/// # Errors
/// `ValueError` for a key that is not a field of `PpoConfig`, or a value of the wrong type.
fn ppo_config(
    py: Python<'_>,
    defaults: PpoConfig,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<PpoConfig> {
    let Some(overrides) = overrides else {
        return Ok(defaults);
    };
    let json = py.import("json")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("allow_nan", false)?;
    let mut given = serde_json::Map::new();
    for (key, value) in overrides.iter() {
        let key: String = key
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("ppo: the key {key} is not a str")))?;
        let text: String = json
            .call_method("dumps", (&value,), Some(&kwargs))
            .map_err(|_| {
                PyValueError::new_err(format!(
                    "ppo: {key} = {}: a setting is a finite number, a bool, a str, a list or a dict of them",
                    value.repr().map(|r| r.to_string()).unwrap_or_default()
                ))
            })?
            .extract()?;
        let value = serde_json::from_str(&text)
            .map_err(|e| PyValueError::new_err(format!("ppo: {key}: {e}")))?;
        given.insert(key, value);
    }
    let serde_json::Value::Object(mut fields) =
        serde_json::to_value(&defaults).map_err(run_error)?
    else {
        unreachable!("a config is a JSON object")
    };
    for (key, value) in given {
        if !fields.contains_key(&key) {
            let known: Vec<&String> = fields.keys().collect();
            return Err(PyValueError::new_err(format!(
                "ppo: unknown setting {key:?}; the settings are {known:?}"
            )));
        }
        fields.insert(key, value);
    }
    serde_path_to_error::deserialize(serde_json::Value::Object(fields))
        .map_err(|e| PyValueError::new_err(format!("ppo: {}: {}", e.path(), e.inner())))
}

/// One of symrl's five PPO agents on a Gymnasium environment with ``Box`` observations and
/// ``Discrete`` or ``Box`` actions, with its symmetry given as tables.
///
/// ``env`` is a Gymnasium id or a callable that makes one environment (called once per
/// parallel environment and per evaluation episode); ``symmetry`` a :class:`Symmetry`
/// that fits its spaces; ``agent`` one of ``baseline``, ``augment``, ``ensemble``,
/// ``regularized``, ``ens-reg``. PPO's settings default to CleanRL's for classic control
/// (discrete actions) or its ``ppo_continuous_action`` (continuous), scaled to
/// ``total_steps``; ``ppo`` overrides any of them by name (``{"num_envs": 4,
/// "normalize_observations": True}``). Discrete actions use a categorical policy whose
/// ensemble averages probabilities; continuous ones a diagonal Gaussian whose ensemble is
/// the mixture of the members.
///
/// With ``log_dir`` every training iteration is logged there as the Rust examples log it:
/// one line of ``metrics.jsonl`` and the scalars of a TensorBoard event file
/// (``charts/SPS``, ``losses/approx_kl``, ...; ``tensorboard --logdir DIR`` draws them),
/// all against environment steps. A new run starts those files afresh.
///
/// Example:
///
/// ```python
/// agent = symrl.Agent("CartPole-v1", sym, "ensemble", total_steps=150_000)
/// agent.train()
/// print(agent.evaluate()["mean_return"])
/// ```
#[pyclass(module = "symrl", name = "Agent")]
pub struct PyAgent {
    spec: AgentSpec,
    symmetry: PySymmetry,
    factory: Py<PyAny>,
    tables: Arc<RunTables>,
    run: Box<dyn Run>,
}

impl PyAgent {
    /// Starts (or resumes from `files.resume`) the run of `spec`.
    fn start(
        py: Python<'_>,
        spec: AgentSpec,
        symmetry: PySymmetry,
        factory: Py<PyAny>,
        first: Option<Py<PyAny>>,
        files: RunFiles<'_>,
    ) -> PyResult<Self> {
        let bounds = match &spec.space.action {
            ActionBounds::Box { low, high } => Some((low.clone(), high.clone())),
            ActionBounds::Discrete(_) => None,
        };
        let tables = Arc::new(RunTables {
            group: symmetry.checked().group().clone(),
            actions: symmetry.checked().action_tables(bounds),
        });
        let mut envs: Vec<Py<PyAny>> = first.into_iter().collect();
        envs.extend(make_envs(
            py,
            &factory,
            spec.ppo.num_envs.saturating_sub(envs.len()),
        )?);
        let run = ActiveTables::install(&tables, || start_run(&spec, envs, &symmetry, files))??;
        Ok(PyAgent {
            spec,
            symmetry,
            factory,
            tables,
            run,
        })
    }

    fn with_tables<R>(&self, f: impl FnOnce(&dyn Run) -> PyResult<R>) -> PyResult<R> {
        ActiveTables::install(&self.tables, || f(self.run.as_ref()))?
    }
}

#[pymethods]
impl PyAgent {
    #[new]
    #[pyo3(signature = (env, symmetry, agent = "ensemble", *, total_steps = None, seed = None, hidden = vec![64, 64], ppo = None, log_dir = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        env: &Bound<'_, PyAny>,
        symmetry: PySymmetry,
        agent: &str,
        total_steps: Option<U64>,
        seed: Option<U64>,
        hidden: Vec<i64>,
        ppo: Option<&Bound<'_, PyDict>>,
        log_dir: Option<PathBuf>,
    ) -> PyResult<Self> {
        let total_steps = total_steps.map(|t| t.0);
        let seed = seed.map_or(0, |s| s.0);
        let hidden = hidden
            .iter()
            .map(|&h| usize::try_from(h).ok().filter(|&h| h > 0))
            .collect::<Option<Vec<usize>>>()
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "hidden is {hidden:?}: every hidden layer needs at least one unit"
                ))
            })?;
        let agent: AgentKind = agent
            .parse()
            .map_err(|e: symrl::ppo::UnknownAgent| PyValueError::new_err(e.to_string()))?;
        let factory = env_factory(py, env)?;
        let first = factory.bind(py).call0()?;
        let space = space_of(&first)?;
        check_fit(&symmetry, &space)?;
        let defaults = match space.action {
            ActionBounds::Discrete(_) => PpoConfig::classic_control(total_steps.unwrap_or(150_000)),
            ActionBounds::Box { .. } => {
                PpoConfig::classic_control_gaussian(total_steps.unwrap_or(300_000))
            }
        };
        let ppo = ppo_config(py, defaults, ppo)?;
        ppo.validate()
            .and_then(|()| ppo.validate_for_group(symmetry.checked().group().order()))
            .map_err(|e| PyValueError::new_err(format!("ppo: {e}")))?;
        let spec = AgentSpec {
            agent,
            symmetry: symmetry.checked().spec().clone(),
            hidden,
            ppo,
            seed,
            space,
        };
        let files = RunFiles {
            resume: None,
            log_dir: log_dir.as_deref(),
        };
        Self::start(py, spec, symmetry, factory, Some(first.unbind()), files)
    }

    /// Continues the run saved in ``run_dir`` (its latest checkpoint) exactly where it
    /// stopped: the networks, the optimiser, the normalisers and every environment's
    /// running episode (replayed from its seed and actions). ``env`` makes the
    /// environments, as for the constructor. With ``log_dir`` the run logs its curves
    /// there: give the run's own ``log_dir`` and they continue where the checkpoint
    /// stopped (records the first run wrote after its last checkpoint are dropped, so no
    /// step appears twice); without it the resumed run writes no logs.
    ///
    /// With ``symmetry``, the checkpoint's symmetry must be that one (the same group and
    /// tables); a checkpoint of another is refused. Its tables are checked again either way.
    #[staticmethod]
    #[pyo3(signature = (run_dir, env, *, log_dir = None, symmetry = None))]
    fn load(
        py: Python<'_>,
        run_dir: PathBuf,
        env: &Bound<'_, PyAny>,
        log_dir: Option<PathBuf>,
        symmetry: Option<PySymmetry>,
    ) -> PyResult<Self> {
        let ckpt = checkpoint::latest(&run_dir)
            .map_err(run_error)?
            .ok_or_else(|| {
                PyValueError::new_err(format!("{} holds no checkpoint", run_dir.display()))
            })?;
        let spec: AgentSpec = checkpoint::read_sidecar(&ckpt).map_err(run_error)?;
        let saved = PySymmetry::from_spec(spec.symmetry.clone())?;
        if let Some(given) = symmetry.filter(|given| *given != saved) {
            return Err(PyValueError::new_err(format!(
                "the checkpoint {} was trained under another symmetry: {} with other tables \
                 than the given {}",
                ckpt.display(),
                saved.checked().spec().group,
                given.checked().spec().group,
            )));
        }
        let symmetry = saved;
        let factory = env_factory(py, env)?;
        let first = factory.bind(py).call0()?;
        let space = space_of(&first)?;
        if space != spec.space {
            return Err(PyValueError::new_err(format!(
                "the environment's spaces {space:?} differ from the checkpoint's {:?}",
                spec.space
            )));
        }
        Self::start(
            py,
            spec,
            symmetry,
            factory,
            Some(first.unbind()),
            RunFiles {
                resume: Some(&ckpt),
                log_dir: log_dir.as_deref(),
            },
        )
    }

    /// Trains until ``total_steps`` environment steps (or for ``iterations`` more
    /// rollout-and-update iterations); returns one dict per iteration (``iteration``,
    /// ``env_steps``, ``episodes``, ``mean_return`` of the episodes it finished,
    /// ``actor_loss``, ``critic_loss``, ``entropy``, ``approx_kl``, ``seconds``).
    #[pyo3(signature = (iterations = None))]
    fn train(&mut self, py: Python<'_>, iterations: Option<U64>) -> PyResult<Vec<PyObject>> {
        let iterations = iterations.map(|i| i.0);
        let mut reports = Vec::new();
        let tables = self.tables.clone();
        while !self.run.is_done() && iterations.is_none_or(|n| (reports.len() as u64) < n) {
            py.check_signals()?;
            let r = ActiveTables::install(&tables, || self.run.iterate())??;
            let returns: Vec<f64> = r.episodes.iter().map(|e| e.total_reward).collect();
            let mean = if returns.is_empty() {
                f64::NAN
            } else {
                returns.iter().sum::<f64>() / returns.len() as f64
            };
            let d = PyDict::new(py);
            d.set_item("iteration", r.progress.iteration)?;
            d.set_item("env_steps", r.progress.env_steps)?;
            d.set_item("episodes", returns.len())?;
            d.set_item("mean_return", mean)?;
            d.set_item("actor_loss", r.update.actor_loss)?;
            d.set_item("critic_loss", r.update.critic_loss)?;
            d.set_item("entropy", r.update.entropy)?;
            d.set_item("approx_kl", r.update.approx_kl)?;
            d.set_item("seconds", r.collect_seconds + r.update_seconds)?;
            reports.push(d.into_any().unbind());
        }
        Ok(reports)
    }

    /// Runs ``episodes`` greedy episodes (the most probable action; a Gaussian's mean) on
    /// fresh environments reset with the seeds ``seed, seed + 1, ...``, through the saved
    /// observation normaliser when the run normalises; returns ``mean_return``,
    /// ``returns`` and ``lengths``.
    #[pyo3(signature = (episodes = None, seed = None))]
    fn evaluate(
        &self,
        py: Python<'_>,
        episodes: Option<U64>,
        seed: Option<U64>,
    ) -> PyResult<PyObject> {
        let episodes = episodes.map_or(20, |e| e.0);
        let seed = seed.map_or(1_000_000, |s| s.0);
        if episodes == 0 || episodes > 1_000_000 {
            return Err(PyValueError::new_err(format!(
                "episodes is {episodes}; evaluate runs 1 to 1000000 episodes"
            )));
        }
        let envs = make_envs(py, &self.factory, episodes as usize)?;
        let stats = self.with_tables(|run| run.evaluate(envs, seed))?;
        let returns: Vec<f64> = stats.iter().map(|s| s.total_reward).collect();
        let d = PyDict::new(py);
        d.set_item(
            "mean_return",
            returns.iter().sum::<f64>() / returns.len().max(1) as f64,
        )?;
        d.set_item("returns", returns)?;
        d.set_item("lengths", stats.iter().map(|s| s.steps).collect::<Vec<_>>())?;
        Ok(d.into_any().unbind())
    }

    /// The action for one observation (normalised as in training): the most probable one
    /// (``greedy``), or a draw seeded by ``seed``.
    #[pyo3(signature = (obs, greedy = true, seed = None))]
    fn act(
        &self,
        py: Python<'_>,
        obs: &Bound<'_, PyAny>,
        greedy: bool,
        seed: Option<U64>,
    ) -> PyResult<PyObject> {
        let seed = seed.map_or(0, |s| s.0);
        self.with_tables(|run| run.act(py, obs, greedy, seed))
    }

    /// Writes a checkpoint (networks, optimiser, normalisers, the running episodes, this
    /// configuration) into ``run_dir/checkpoints/`` and returns its path; the newest two
    /// are kept.
    fn save(&self, run_dir: PathBuf) -> PyResult<PathBuf> {
        self.with_tables(|run| run.save(&run_dir, &self.spec))
    }

    /// The counters: ``iteration``, ``env_steps``, ``episodes``, ``solved``.
    #[getter]
    fn progress(&self, py: Python<'_>) -> PyResult<PyObject> {
        to_python(py, &self.run.progress())
    }

    /// PPO's settings, as a dict.
    #[getter]
    fn config(&self, py: Python<'_>) -> PyResult<PyObject> {
        to_python(py, &self.spec.ppo)
    }

    /// The agent configuration's name.
    #[getter]
    fn agent(&self) -> &'static str {
        self.spec.agent.name()
    }

    /// The symmetry.
    #[getter]
    fn symmetry(&self) -> PySymmetry {
        self.symmetry.clone()
    }

    fn __repr__(&self) -> String {
        let p = self.run.progress();
        format!(
            "Agent({}, {}, {} of {} steps)",
            self.spec.agent, self.spec.symmetry.group, p.env_steps, self.spec.ppo.total_steps
        )
    }
}
