//! Checkpoints of a training run, written atomically.
//!
//! A run directory holds `checkpoints/iter-<n>/` directories and a `checkpoints/LATEST`
//! file naming the newest. Each checkpoint holds `actor.safetensors` and
//! `critic.safetensors` (dfdx's weights), `optimizer.safetensors` (both Adam states),
//! `state.json` (counters, seed, the running episodes, the reward normaliser) and
//! `run.json` (the caller's sidecar: whatever it needs to rebuild the networks and
//! environments), and `checksums.json`, the SHA-256 of each of those five files. A
//! checkpoint directory appears complete or not at all; every file is checked against its
//! checksum when it is read, so that a damaged or edited checkpoint is refused with the
//! file named instead of loading nonsense.

use super::normalize::{ObservationNormalizer, RewardNormalizer};
use super::policy::ActorCritic;
use super::report::Progress;
use super::trainer::{EpisodeRecord, TrainerState};
use crate::io::{create_dir_atomic, write_atomic};
use crate::model::Network;
use crate::optim::AdamState;
use dfdx::nn::{LoadFromSafetensors, SaveToSafetensors};
use dfdx::prelude::Cpu;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

/// Why a checkpoint could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// File-system trouble (the message names the path).
    #[error("{0}")]
    Io(#[from] io::Error),
    /// A file is not what a checkpoint holds.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A file's contents differ from the checksum recorded when the checkpoint was written.
    #[error(
        "{}: the file was changed or damaged after the checkpoint was written (its SHA-256 is \
         {found}, {CHECKSUMS} records {expected})",
        path.display()
    )]
    Checksum {
        /// The file.
        path: PathBuf,
        /// The recorded SHA-256, in hex.
        expected: String,
        /// The file's SHA-256, in hex.
        found: String,
    },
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
    #[serde(default, skip_serializing_if = "Option::is_none")]
    observation_normalizer: Option<ObservationNormalizer>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    group: Option<String>,
}

const LATEST: &str = "LATEST";
const ACTOR: &str = "actor.safetensors";
const CRITIC: &str = "critic.safetensors";
const OPTIMIZER: &str = "optimizer.safetensors";
const STATE: &str = "state.json";
const RUN: &str = "run.json";
const CHECKSUMS: &str = "checksums.json";
/// The files of a checkpoint that `checksums.json` covers.
const CHECKED_FILES: [&str; 5] = [ACTOR, CRITIC, OPTIMIZER, STATE, RUN];
/// The prefix of a checkpoint directory's name, followed by the iteration.
const PREFIX: &str = "iter-";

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
    let name = format!("{PREFIX}{:06}", state.progress.iteration);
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
            observation_normalizer: state.observation_normalizer.clone(),
            group: state.group.clone(),
        };
        fs::write(tmp.join(STATE), json(&file)?)?;
        fs::write(tmp.join(RUN), json(sidecar)?)?;
        let sums = CHECKED_FILES
            .iter()
            .map(|f| Ok((f.to_string(), sha256_hex(&fs::read(tmp.join(f))?))))
            .collect::<io::Result<BTreeMap<_, _>>>()?;
        fs::write(tmp.join(CHECKSUMS), json(&sums)?)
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
    let mut names: Vec<(u64, String)> = fs::read_dir(root)?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter_map(|n| iteration_of(&n).map(|i| (i, n)))
        .collect();
    names.sort();
    for (_, old) in names.iter().take(names.len().saturating_sub(keep)) {
        fs::remove_dir_all(root.join(old))?;
    }
    Ok(())
}

/// The SHA-256 of `bytes`, in lower-case hex.
fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The iteration in a checkpoint directory's name (`iter-000120` -> 120).
fn iteration_of(name: &str) -> Option<u64> {
    let digits = name.strip_prefix(PREFIX)?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// The first file a complete checkpoint holds that `dir` lacks.
fn missing_file(dir: &Path) -> Option<&'static str> {
    CHECKED_FILES
        .iter()
        .chain([&CHECKSUMS])
        .find(|f| !dir.join(f).is_file())
        .copied()
}

/// Reads a file of a checkpoint and checks it against `checksums.json`.
fn read_verified(checkpoint: &Path, file: &str) -> Result<Vec<u8>, CheckpointError> {
    let sums_path = checkpoint.join(CHECKSUMS);
    let sums: BTreeMap<String, String> =
        serde_json::from_slice(&read(&sums_path)?).map_err(|e| format_error(&sums_path, e))?;
    let path = checkpoint.join(file);
    let expected = sums
        .get(file)
        .ok_or_else(|| format_error(&sums_path, format!("records no checksum of {file}")))?;
    let bytes = read(&path)?;
    let found = sha256_hex(&bytes);
    if &found != expected {
        return Err(CheckpointError::Checksum {
            path,
            expected: expected.clone(),
            found,
        });
    }
    Ok(bytes)
}

/// The newest checkpoint of a run, or `None` when it has none.
///
/// `checkpoints/LATEST` names it; when that file is missing, the complete checkpoint with
/// the highest iteration is taken. When the checkpoint `LATEST` names is missing but a
/// complete temporary of it is there (an interrupted replacement), the temporary is moved
/// into place: call this only while holding the run's lock.
///
/// # Errors
/// When `LATEST` is unreadable or names a checkpoint that is not there or not complete, or
/// when `LATEST` is missing and checkpoint directories exist but none is complete (the
/// error says what each lacks).
pub fn latest(run_dir: &Path) -> Result<Option<PathBuf>, CheckpointError> {
    let root = checkpoints_dir(run_dir);
    let pointer = root.join(LATEST);
    if !pointer.exists() {
        return newest_complete(&root, &pointer);
    }
    let name = String::from_utf8(read(&pointer)?).map_err(|e| format_error(&pointer, e))?;
    let name = name.trim();
    if iteration_of(name).is_none() {
        return Err(format_error(
            &pointer,
            format!("{name:?} is not the name of a checkpoint ({PREFIX}<iteration>)"),
        ));
    }
    let dir = root.join(name);
    // A replacement killed between removing the old copy and renaming the new one in (as
    // older versions did) leaves the only copy in a temporary: adopt it.
    crate::io::run_dir::adopt_temporary(&dir, |tmp| missing_file(tmp).is_none())
        .map_err(|e| io::Error::other(e.to_string()))?;
    if let Some(file) = missing_file(&dir) {
        return Err(format_error(
            &pointer,
            format!(
                "names {}, which is not a complete checkpoint (it lacks {file})",
                dir.display()
            ),
        ));
    }
    Ok(Some(dir))
}

/// The complete checkpoint of `root` with the highest iteration, for a run whose `LATEST`
/// (`pointer`) is missing.
fn newest_complete(root: &Path, pointer: &Path) -> Result<Option<PathBuf>, CheckpointError> {
    if !root.is_dir() {
        return Ok(None);
    }
    let entries = fs::read_dir(root)
        .map_err(|e| io::Error::new(e.kind(), format!("reading {}: {e}", root.display())))?;
    let mut found: Vec<(u64, String)> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            iteration_of(&name).map(|i| (i, name))
        })
        .collect();
    found.sort();
    let mut incomplete = Vec::new();
    for (_, name) in found.iter().rev() {
        let dir = root.join(name);
        match missing_file(&dir) {
            None => return Ok(Some(dir)),
            Some(file) => incomplete.push(format!("{name} lacks {file}")),
        }
    }
    if incomplete.is_empty() {
        return Ok(None);
    }
    Err(format_error(
        pointer,
        format!(
            "is missing, and no checkpoint in {} is complete ({}); remove the run's checkpoints \
             or start the run afresh",
            root.display(),
            incomplete.join(", ")
        ),
    ))
}

/// Reads the sidecar written with a checkpoint.
///
/// # Errors
/// When the file is missing or does not parse as `S`.
pub fn read_sidecar<S: DeserializeOwned>(checkpoint: &Path) -> Result<S, CheckpointError> {
    let path = checkpoint.join(RUN);
    serde_json::from_slice(&read_verified(checkpoint, RUN)?).map_err(|e| format_error(&path, e))
}

/// Reads the trainer state of a checkpoint.
///
/// # Errors
/// When a file is missing, malformed or fails its checksum, or the state's iteration is
/// not the one in the checkpoint's name.
pub fn read_state<R: DeserializeOwned>(
    checkpoint: &Path,
) -> Result<TrainerState<R>, CheckpointError> {
    let file = read_state_file(checkpoint, |f: &StateFile<R>| &f.progress)?;
    let path = checkpoint.join(OPTIMIZER);
    let (mut actor, mut critic) = optimizer_from_bytes(&read_verified(checkpoint, OPTIMIZER)?)
        .map_err(|e| format_error(&path, e))?;
    actor.t = file.actor_steps;
    critic.t = file.critic_steps;
    Ok(TrainerState {
        progress: file.progress,
        seed: file.seed,
        actor_optimizer: actor,
        critic_optimizer: critic,
        episodes: file.episodes,
        reward_normalizer: file.reward_normalizer,
        observation_normalizer: file.observation_normalizer,
        group: file.group,
    })
}

/// The progress (iterations, environment steps, episodes) a checkpoint was saved at, read
/// without the rest of the trainer's state: what the logs of a run that ended at this
/// checkpoint must agree with.
///
/// # Errors
/// When `state.json` is missing, malformed or fails its checksum, or its iteration is not
/// the one in the checkpoint's name.
pub fn read_progress(checkpoint: &Path) -> Result<Progress, CheckpointError> {
    /// The one field of `state.json` read here.
    #[derive(Deserialize)]
    struct ProgressOnly {
        progress: Progress,
    }
    let file = read_state_file(checkpoint, |f: &ProgressOnly| &f.progress)?;
    Ok(file.progress)
}

/// `state.json` of a checkpoint as `T` (all of [`StateFile`], or a part with its
/// `progress`), checked against its checksum; `progress` picks the iteration, which must be
/// the one in the checkpoint's name.
fn read_state_file<T: DeserializeOwned>(
    checkpoint: &Path,
    progress: fn(&T) -> &Progress,
) -> Result<T, CheckpointError> {
    let path = checkpoint.join(STATE);
    let file: T = serde_json::from_slice(&read_verified(checkpoint, STATE)?)
        .map_err(|e| format_error(&path, e))?;
    let iteration = progress(&file).iteration;
    let named = checkpoint
        .file_name()
        .and_then(|n| iteration_of(&n.to_string_lossy()));
    if named != Some(iteration) {
        return Err(format_error(
            &path,
            format!(
                "records iteration {iteration}, which is inconsistent with the checkpoint {}",
                checkpoint.display()
            ),
        ));
    }
    Ok(file)
}

/// Loads the weights of a checkpoint into networks of the same architecture.
///
/// # Errors
/// When a file is missing, fails its checksum, or its tensors do not match the networks
/// (names or shapes), with the file in the message.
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

/// Loads the weights in `checkpoint/file` into `net`, checking its checksum.
fn load_net<N: LoadFromSafetensors<f32, Cpu>>(
    checkpoint: &Path,
    file: &str,
    net: &mut N,
) -> Result<(), CheckpointError> {
    let path = checkpoint.join(file);
    if !path.exists() {
        return Err(format_error(&path, "missing"));
    }
    read_verified(checkpoint, file)?;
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
