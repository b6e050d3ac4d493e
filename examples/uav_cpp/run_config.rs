//! What a training run is made of, as one serde value: written to `config.json` in the
//! run's directory and into every checkpoint, readable with `train --config FILE`.

use serde::{Deserialize, Serialize};
use std::error::Error;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use symrl::envs::uav_cpp::{CppConfig, CppEnv, MapLayers, MapRules, MapSet, Occlusion};
use symrl::nn::{MapNet, MapNetConfig, MapNetIo};
use symrl::ppo::{ActorCritic, AgentKind, DiscountSchedule, PpoConfig};
use symrl::prelude::*;

/// The symmetry group the ensemble and the regularizers use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum GroupChoice {
    /// The four rotations (the paper).
    C4,
    /// Rotations and reflections.
    D4,
}

/// Evaluates `$body` with the type `$g` standing for the group that `$choice` (a
/// [`GroupChoice`]) names.
macro_rules! with_group {
    ($choice:expr, $g:ident => $body:expr) => {
        match $choice {
            $crate::run_config::GroupChoice::C4 => {
                type $g = symrl::group::C4;
                $body
            }
            $crate::run_config::GroupChoice::D4 => {
                type $g = symrl::group::D4;
                $body
            }
        }
    };
}
pub(crate) use with_group;

/// A training run: agent, maps, environment, network and PPO settings. Fields left out of
/// a configuration file take the small preset's values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// Agent configuration.
    pub agent: AgentKind,
    /// Symmetry group of the ensemble and regularizers.
    pub group: GroupChoice,
    /// Seed of the networks' initialisation and of the run.
    pub seed: u64,
    /// Training maps (PNG or text files).
    pub maps: Vec<PathBuf>,
    /// The environment.
    pub env: CppConfig,
    /// Width and depth of actor and critic.
    pub net: MapNetConfig,
    /// PPO's hyperparameters.
    pub ppo: PpoConfig,
    /// Iterations between checkpoints.
    pub checkpoint_every: u64,
}

/// The two formats of a configuration file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileFormat {
    /// JSON, as `config.json`.
    Json,
    /// TOML.
    Toml,
}

/// A configuration file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    /// The file cannot be read.
    #[error("reading {}: {error}", file.display())]
    Read {
        /// The file.
        file: PathBuf,
        /// Why.
        #[source]
        error: std::io::Error,
    },
    /// The file does not parse, or its values do not fit together.
    #[error("{}: {message}", file.display())]
    Invalid {
        /// The file.
        file: PathBuf,
        /// What is wrong, naming the field.
        message: String,
    },
}

/// Writes the fields of `given` into `base`, recursively: objects are merged key by key,
/// except that a one-key object replaces a one-key object of another key (an enum's
/// variant); everything else replaces.
fn merge(base: &mut serde_json::Value, given: serde_json::Value) {
    use serde_json::Value;
    match (base, given) {
        (Value::Object(base), Value::Object(given))
            if !(base.len() == 1
                && given.len() == 1
                && base.keys().next() != given.keys().next()) =>
        {
            for (key, value) in given {
                match base.get_mut(&key) {
                    Some(slot) => merge(slot, value),
                    None => {
                        base.insert(key, value);
                    }
                }
            }
        }
        (base, given) => *base = given,
    }
}

/// A TOML value as JSON, refusing what JSON cannot hold (NaN and the infinities) and
/// naming the field by `path`; a date-time becomes its text.
fn toml_to_json(value: toml::Value, path: &str) -> Result<serde_json::Value, String> {
    use serde_json::Value;
    let at = |key: &str| match path {
        "" => key.to_owned(),
        _ => format!("{path}.{key}"),
    };
    Ok(match value {
        toml::Value::String(s) => Value::String(s),
        toml::Value::Integer(i) => Value::from(i),
        toml::Value::Float(x) => match serde_json::Number::from_f64(x) {
            Some(n) => Value::Number(n),
            None => {
                return Err(format!(
                    "`{path}` is {x}: every number of a run configuration must be finite"
                ))
            }
        },
        toml::Value::Boolean(b) => Value::Bool(b),
        toml::Value::Datetime(d) => Value::String(d.to_string()),
        toml::Value::Array(items) => Value::Array(
            items
                .into_iter()
                .enumerate()
                .map(|(i, v)| toml_to_json(v, &format!("{path}[{i}]")))
                .collect::<Result<_, _>>()?,
        ),
        toml::Value::Table(table) => Value::Object(
            table
                .into_iter()
                .map(|(k, v)| toml_to_json(v, &at(&k)).map(|v| (k, v)))
                .collect::<Result<_, _>>()?,
        ),
    })
}

/// The presets of `train --preset`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// The shipped small maps (10x10 to 16x16), a small network, 330k steps: about ten
    /// minutes on a 2-core laptop for the ensemble agents.
    Small,
    /// The paper: uavSim's ten training maps, the 5.6M-parameter network and the
    /// reference's hyperparameters (100M steps; needs a GPU-sized budget on CPU).
    Paper,
}

/// Environment steps of the small preset.
pub const SMALL_STEPS: u64 = 330_000;

/// The maps the project ships, relative to the workspace root.
pub fn shipped_maps_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("maps")
}

/// uavSim's ten training maps, in the paper's order.
pub const PAPER_TRAINING_MAPS: [&str; 10] = [
    "manhattan32",
    "manhattan_hard32",
    "oberasbach32",
    "suburban38",
    "city40",
    "open44",
    "urban50",
    "urban_hard50",
    "castle50",
    "tum50",
];

/// uavSim's maps, as they ship with the project (`maps/uavsim`, with their licence), unless
/// `SYMRL_UAVSIM_REFERENCE` names another copy of uavSim's data (its `maps/`).
pub fn reference_maps_dir() -> PathBuf {
    match std::env::var_os("SYMRL_UAVSIM_REFERENCE") {
        Some(dir) => PathBuf::from(dir).join("maps"),
        None => shipped_maps_dir().join("uavsim"),
    }
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig::small(AgentKind::EnsReg, 0)
    }
}

impl RunConfig {
    /// A preset for `agent`.
    pub fn preset(preset: Preset, agent: AgentKind, seed: u64) -> Self {
        match preset {
            Preset::Small => Self::small(agent, seed),
            Preset::Paper => Self::paper(agent, seed),
        }
    }

    /// The laptop-scale run: the shipped small maps padded to 16x16, symmetric occlusion
    /// (so that the MDP is exactly C4-symmetric), a time limit of 400 steps (the greedy
    /// heuristic needs 40 to 100 on these maps; uavSim's 1500 fit 50x50 maps), a network
    /// of 4 base kernels, 2 epochs per rollout, and a discount that rises after 1000 solved
    /// episodes instead of 5000 (see `docs/training.md` for the runs behind these choices).
    pub fn small(agent: AgentKind, seed: u64) -> Self {
        let maps = shipped_maps_dir();
        RunConfig {
            agent,
            group: GroupChoice::C4,
            seed,
            maps: ["small10.txt", "small12.txt", "small16.txt"]
                .iter()
                .map(|m| maps.join(m))
                .collect(),
            env: CppConfig {
                min_size: 16,
                occlusion: Occlusion::Symmetric,
                timeout_steps: 400,
                ..CppConfig::default()
            },
            net: MapNetConfig {
                kernels: 4,
                ..MapNetConfig::default()
            },
            ppo: PpoConfig {
                total_steps: SMALL_STEPS,
                epochs: 2,
                // Fewer episodes than the paper's 100M steps: let gamma rise 10x sooner.
                discount: DiscountSchedule {
                    decay_solved: 1000.0,
                    ..DiscountSchedule::default()
                },
                ..PpoConfig::default()
            },
            checkpoint_every: 10,
        }
    }

    /// The paper's run (uavSim `config/*.json`).
    pub fn paper(agent: AgentKind, seed: u64) -> Self {
        let maps = reference_maps_dir();
        RunConfig {
            agent,
            group: GroupChoice::C4,
            seed,
            maps: PAPER_TRAINING_MAPS
                .iter()
                .map(|m| maps.join(format!("{m}.png")))
                .collect(),
            env: CppConfig::default(),
            net: MapNetConfig::paper(),
            ppo: PpoConfig::paper(),
            checkpoint_every: 5,
        }
    }

    /// Reads a run configuration from a JSON or TOML file (by extension): any subset of
    /// the fields, at any depth, over the small preset (see [`from_text`](Self::from_text)).
    pub fn read(path: &Path) -> Result<Self, ConfigFileError> {
        let file = path.to_owned();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigFileError::Read {
            file: file.clone(),
            error: e,
        })?;
        let format = if path.extension().is_some_and(|e| e == "toml") {
            FileFormat::Toml
        } else {
            FileFormat::Json
        };
        let config =
            Self::from_text(&text, format).map_err(|message| ConfigFileError::Invalid {
                file: file.clone(),
                message,
            })?;
        config
            .validate()
            .map_err(|message| ConfigFileError::Invalid { file, message })?;
        Ok(config)
    }

    /// A configuration from the text of a file. The fields it gives replace the small
    /// preset's at any depth (`{"ppo": {"actor_lr": {"base": 1e-4}}}` changes one number);
    /// an enum value (`critic_loss`) is replaced whole when it names another variant.
    /// Unknown fields, keys given twice and TOML's `nan` and `inf` are refused, and so is
    /// another program's configuration (`cartpole`'s `config.json`); errors name the
    /// field's path.
    pub fn from_text(text: &str, format: FileFormat) -> Result<Self, String> {
        let given: serde_json::Value = match format {
            FileFormat::Json => symrl::io::json::parse(text).map_err(|e| e.to_string())?,
            FileFormat::Toml => {
                let table: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
                toml_to_json(toml::Value::Table(table), "")?
            }
        };
        if !given.is_object() {
            return Err("a run configuration is an object of fields (`{...}`)".into());
        }
        if let Some(other) = symrl_examples::programs::foreign("uav_cpp", &given) {
            return Err(format!(
                "this is the configuration of a {other} run, not of a uav_cpp run"
            ));
        }
        let mut merged =
            serde_json::to_value(RunConfig::default()).expect("a configuration serialises");
        merge(&mut merged, given);
        serde_path_to_error::deserialize(merged).map_err(|e| match e.path().to_string() {
            path if path == "." => e.inner().to_string(),
            path => format!("`{path}`: {}", e.inner()),
        })
    }

    /// Checks the parts against each other.
    pub fn validate(&self) -> Result<(), String> {
        self.ppo.validate().map_err(|e| format!("ppo: {e}"))?;
        if self.ppo.total_steps == 0 {
            return Err("`ppo.total_steps` must be at least 1".into());
        }
        self.ppo
            .validate_for_group(match self.group {
                GroupChoice::C4 => 4,
                GroupChoice::D4 => 8,
            })
            .map_err(|e| e.to_string())?;
        self.env.validate().map_err(|e| e.to_string())?;
        if self.maps.is_empty() {
            return Err("`maps` lists no training maps".into());
        }
        if self.checkpoint_every == 0 {
            return Err("`checkpoint_every` must be at least 1".into());
        }
        Ok(())
    }

    /// Checks that the network fits `set`, the frame its maps are padded to (evaluation
    /// sets included: their frames are never smaller than `env.min_size`).
    pub fn check_network(&self, set: &MapSet) -> Result<(), String> {
        self.net
            .validate(set.side())
            .map_err(|e| format!("invalid network configuration: net.{}: {e}", e.field()))
    }

    /// The rules the maps are validated with.
    pub fn rules(&self) -> MapRules {
        MapRules {
            max_budget: self.env.max_budget(),
            camera_half_length: self.env.camera_half_length,
        }
    }

    /// Loads the training maps.
    pub fn load_maps(&self) -> Result<Vec<MapLayers>, Box<dyn Error>> {
        let rules = self.rules();
        self.maps
            .iter()
            .map(|p| MapLayers::load(p, &rules).map_err(|e| e.into()))
            .collect()
    }

    /// The training map set: the maps padded to one frame, plus their rotations for the
    /// `augment` agent; refused when the network does not fit the frame.
    pub fn train_set(&self, maps: &[MapLayers]) -> Result<Arc<MapSet>, Box<dyn Error>> {
        let set = MapSet::new(maps, &self.env)?;
        self.check_network(&set)?;
        Ok(Arc::new(if self.agent.augments_maps() {
            set.with_rotations()
        } else {
            set
        }))
    }

    /// `num_envs` environments over the training set.
    pub fn envs(&self, set: &Arc<MapSet>) -> Result<Vec<CppEnv>, Box<dyn Error>> {
        (0..self.ppo.num_envs)
            .map(|_| CppEnv::new(self.env.clone(), set.clone()).map_err(|e| e.into()))
            .collect()
    }

    /// Freshly initialised actor and critic for observations of `env`.
    pub fn nets(&self, env: &CppEnv) -> ActorCritic<MapNet> {
        use symrl::env::Env;
        let dev = dfdx::prelude::Cpu::seed_from_u64(self.seed);
        let input = env
            .observe()
            .input(&dev)
            .expect("a UAV observation is a network input");
        ActorCritic {
            actor: MapNet::new(
                &dev,
                &self.net,
                MapNetIo::of(&input, symrl::envs::uav_cpp::CppAction::count()),
            ),
            critic: MapNet::new(&dev, &self.net, MapNetIo::of(&input, 1)),
            kind: self.agent,
        }
    }
}
