//! Checkpoints of a training run, written atomically.
//!
//! A run directory holds `checkpoints/iter-<n>/` directories and a `checkpoints/LATEST`
//! file naming the newest. Each checkpoint holds `actor.safetensors` and
//! `critic.safetensors` (dfdx's weights), `optimizer.safetensors` (both Adam states),
//! `state.json` (counters, seed, the running episodes, the reward normaliser) and `run.json` (the caller's sidecar:
//! whatever it needs to rebuild the networks and environments). A checkpoint directory
//! appears complete or not at all.

use super::normalize::RewardNormalizer;
use super::policy::ActorCritic;
use super::trainer::{EpisodeRecord, Progress, TrainerState};
use crate::io::{create_dir_atomic, write_atomic};
use crate::model::Network;
use crate::optim::AdamState;
use dfdx::nn::{LoadFromSafetensors, SaveToSafetensors};
use dfdx::prelude::Cpu;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

/// Why a checkpoint could not be written or read.
#[derive(Debug)]
pub enum CheckpointError {
    /// File-system trouble.
    Io(io::Error),
    /// A file is not what a checkpoint holds.
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CheckpointError::Io(e) => write!(f, "{e}"),
            CheckpointError::Format { path, message } => write!(f, "{}: {message}", path.display()),
        }
    }
}

impl std::error::Error for CheckpointError {}

impl From<io::Error> for CheckpointError {
    fn from(e: io::Error) -> Self {
        CheckpointError::Io(e)
    }
}

fn format_error(path: &Path, message: impl fmt::Display) -> CheckpointError {
    CheckpointError::Format {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

fn read(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    fs::read(path).map_err(|e| {
        CheckpointError::Io(io::Error::new(
            e.kind(),
            format!("reading {}: {e}", path.display()),
        ))
    })
}

/// The JSON part of a trainer's state (the moments go to `optimizer.safetensors`).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields, bound(deserialize = "R: DeserializeOwned"))]
struct StateFile<R> {
    progress: Progress,
    seed: u64,
    actor_steps: i32,
    critic_steps: i32,
    episodes: Vec<EpisodeRecord<R>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    reward_normalizer: Option<RewardNormalizer>,
}

const LATEST: &str = "LATEST";
const ACTOR: &str = "actor.safetensors";
const CRITIC: &str = "critic.safetensors";
const OPTIMIZER: &str = "optimizer.safetensors";
const STATE: &str = "state.json";
const RUN: &str = "run.json";

/// The directory of a run's checkpoints.
pub fn checkpoints_dir(run_dir: &Path) -> PathBuf {
    run_dir.join("checkpoints")
}

/// Writes a checkpoint of the networks, the trainer state and `sidecar` into `run_dir`,
/// marks it as the latest and removes all but the newest `keep` checkpoints.
///
/// # Errors
/// File-system errors; the previous checkpoint stays valid then.
pub fn save<N, C, S, R>(
    run_dir: &Path,
    nets: &ActorCritic<N, C>,
    state: &TrainerState<R>,
    sidecar: &S,
    keep: usize,
) -> Result<PathBuf, CheckpointError>
where
    N: Network + SaveToSafetensors<f32, Cpu>,
    C: Network + SaveToSafetensors<f32, Cpu>,
    S: Serialize,
    R: Serialize + Clone,
{
    let root = checkpoints_dir(run_dir);
    fs::create_dir_all(&root)
        .map_err(|e| io::Error::new(e.kind(), format!("creating {}: {e}", root.display())))?;
    let name = format!("iter-{:06}", state.progress.iteration);
    let dir = root.join(&name);
    create_dir_atomic(&dir, |tmp| {
        let saved = |result: Result<(), safetensors::SafeTensorError>, file: &str| {
            result.map_err(|e| io::Error::other(format!("saving {file}: {e}")))
        };
        saved(nets.actor.save_safetensors(tmp.join(ACTOR)), ACTOR)?;
        saved(nets.critic.save_safetensors(tmp.join(CRITIC)), CRITIC)?;
        fs::write(
            tmp.join(OPTIMIZER),
            optimizer_bytes(&state.actor_optimizer, &state.critic_optimizer)?,
        )?;
        let file = StateFile {
            progress: state.progress,
            seed: state.seed,
            actor_steps: state.actor_optimizer.t,
            critic_steps: state.critic_optimizer.t,
            episodes: state.episodes.clone(),
            reward_normalizer: state.reward_normalizer.clone(),
        };
        fs::write(tmp.join(STATE), json(&file)?)?;
        fs::write(tmp.join(RUN), json(sidecar)?)
    })?;
    write_atomic(&root.join(LATEST), name.as_bytes())?;
    prune(&root, keep.max(1))?;
    Ok(dir)
}

fn json<T: Serialize>(value: &T) -> io::Result<Vec<u8>> {
    serde_json::to_vec_pretty(value).map_err(io::Error::other)
}

/// Removes all but the newest `keep` checkpoints.
fn prune(root: &Path, keep: usize) -> io::Result<()> {
    let mut names: Vec<String> = fs::read_dir(root)?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("iter-"))
        .collect();
    names.sort();
    for old in names.iter().take(names.len().saturating_sub(keep)) {
        fs::remove_dir_all(root.join(old))?;
    }
    Ok(())
}

/// The newest checkpoint of a run, or `None` when it has none.
///
/// # Errors
/// When `LATEST` names a checkpoint that is not there.
pub fn latest(run_dir: &Path) -> Result<Option<PathBuf>, CheckpointError> {
    let root = checkpoints_dir(run_dir);
    let pointer = root.join(LATEST);
    if !pointer.exists() {
        return Ok(None);
    }
    let name = String::from_utf8(read(&pointer)?).map_err(|e| format_error(&pointer, e))?;
    let dir = root.join(name.trim());
    if !dir.join(STATE).exists() {
        return Err(format_error(
            &pointer,
            format!(
                "names {}, which is not a complete checkpoint",
                dir.display()
            ),
        ));
    }
    Ok(Some(dir))
}

/// Reads the sidecar written with a checkpoint.
///
/// # Errors
/// When the file is missing or does not parse as `S`.
pub fn read_sidecar<S: DeserializeOwned>(checkpoint: &Path) -> Result<S, CheckpointError> {
    let path = checkpoint.join(RUN);
    serde_json::from_slice(&read(&path)?).map_err(|e| format_error(&path, e))
}

/// Reads the trainer state of a checkpoint.
///
/// # Errors
/// When a file is missing or malformed.
pub fn read_state<R: DeserializeOwned>(
    checkpoint: &Path,
) -> Result<TrainerState<R>, CheckpointError> {
    let path = checkpoint.join(STATE);
    let file: StateFile<R> =
        serde_json::from_slice(&read(&path)?).map_err(|e| format_error(&path, e))?;
    let path = checkpoint.join(OPTIMIZER);
    let (mut actor, mut critic) =
        optimizer_from_bytes(&read(&path)?).map_err(|e| format_error(&path, e))?;
    actor.t = file.actor_steps;
    critic.t = file.critic_steps;
    Ok(TrainerState {
        progress: file.progress,
        seed: file.seed,
        actor_optimizer: actor,
        critic_optimizer: critic,
        episodes: file.episodes,
        reward_normalizer: file.reward_normalizer,
    })
}

/// Loads the weights of a checkpoint into networks of the same architecture.
///
/// # Errors
/// When a file is missing or its tensors do not match the networks (names or shapes),
/// with the file in the message.
pub fn load_nets<N, C>(
    checkpoint: &Path,
    nets: &mut ActorCritic<N, C>,
) -> Result<(), CheckpointError>
where
    N: Network + LoadFromSafetensors<f32, Cpu>,
    C: Network + LoadFromSafetensors<f32, Cpu>,
{
    load_net(checkpoint, ACTOR, &mut nets.actor)?;
    load_net(checkpoint, CRITIC, &mut nets.critic)
}

/// Loads the weights in `checkpoint/file` into `net`.
fn load_net<N: LoadFromSafetensors<f32, Cpu>>(
    checkpoint: &Path,
    file: &str,
    net: &mut N,
) -> Result<(), CheckpointError> {
    let path = checkpoint.join(file);
    if !path.exists() {
        return Err(format_error(&path, "missing"));
    }
    net.load_safetensors(&path).map_err(|e| {
        format_error(&path, format!("does not match the network ({e:?}); was it saved with another network configuration?"))
    })
}

fn optimizer_bytes(actor: &AdamState, critic: &AdamState) -> io::Result<Vec<u8>> {
    let mut bytes: Vec<(String, Vec<u8>)> = Vec::new();
    for (prefix, state) in [("actor", actor), ("critic", critic)] {
        for (kind, moments) in [("m", &state.m), ("v", &state.v)] {
            for (i, tensor) in moments.iter().enumerate() {
                let data = tensor.iter().flat_map(|x| x.to_le_bytes()).collect();
                bytes.push((format!("{prefix}.{kind}.{i:04}"), data));
            }
        }
    }
    let views = bytes
        .iter()
        .map(|(name, data)| {
            TensorView::new(Dtype::F32, vec![data.len() / 4], data)
                .map(|v| (name.clone(), v))
                .map_err(|e| io::Error::other(format!("{e:?}")))
        })
        .collect::<io::Result<Vec<_>>>()?;
    safetensors::tensor::serialize(views, &None::<HashMap<String, String>>)
        .map_err(|e| io::Error::other(format!("{e:?}")))
}

fn optimizer_from_bytes(bytes: &[u8]) -> Result<(AdamState, AdamState), String> {
    let tensors = SafeTensors::deserialize(bytes).map_err(|e| format!("{e:?}"))?;
    let mut names: Vec<String> = tensors.names().into_iter().cloned().collect();
    names.sort();
    let (mut actor, mut critic) = (AdamState::default(), AdamState::default());
    for name in names {
        let view = tensors.tensor(&name).map_err(|e| format!("{e:?}"))?;
        if view.dtype() != Dtype::F32 {
            return Err(format!("tensor {name} is not f32"));
        }
        let values = view
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        let mut parts = name.split('.');
        let state = match parts.next() {
            Some("actor") => &mut actor,
            Some("critic") => &mut critic,
            _ => return Err(format!("unexpected tensor {name}")),
        };
        match parts.next() {
            Some("m") => state.m.push(values),
            Some("v") => state.v.push(values),
            _ => return Err(format!("unexpected tensor {name}")),
        }
    }
    Ok((actor, critic))
}
