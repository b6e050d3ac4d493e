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

/// The reference's map folder beside the checkout, unless `SYMRL_UAVSIM_REFERENCE` says
/// otherwise.
pub fn reference_maps_dir() -> PathBuf {
    std::env::var_os("SYMRL_UAVSIM_REFERENCE")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/uavsim"))
        .join("maps")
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

    /// Reads a run configuration from a JSON or TOML file (by extension).
    pub fn read(path: &Path) -> Result<Self, Box<dyn Error>> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("reading {}: {e}", path.display()))?;
        let config: RunConfig = if path.extension().is_some_and(|e| e == "toml") {
            toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?
        } else {
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?
        };
        config
            .validate()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(config)
    }

    /// Checks the parts against each other.
    pub fn validate(&self) -> Result<(), String> {
        self.ppo.validate()?;
        self.env.validate().map_err(|e| e.to_string())?;
        if self.maps.is_empty() {
            return Err("`maps` lists no training maps".into());
        }
        if self.checkpoint_every == 0 {
            return Err("`checkpoint_every` must be at least 1".into());
        }
        Ok(())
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
    /// `augment` agent.
    pub fn train_set(&self, maps: &[MapLayers]) -> Arc<MapSet> {
        let set = MapSet::new(maps, &self.env);
        Arc::new(if self.agent.augments_maps() {
            set.with_rotations()
        } else {
            set
        })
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
                MapNetIo::of(&input, symrl::envs::uav_cpp::CppAction::COUNT),
            ),
            critic: MapNet::new(&dev, &self.net, MapNetIo::of(&input, 1)),
            kind: self.agent,
        }
    }
}
