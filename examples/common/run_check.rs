//! What a study reads from one of its runs, checked before the run counts.
//!
//! - Whose run it is: every file that records the run's configuration, `config.json` and
//!   the `run.json` of its latest checkpoint, must be the configuration the study gives that
//!   place (its agent, seed and budget, and every other field). A run whose `config.json`
//!   was removed is still checked by its checkpoint, and a result that no configuration
//!   vouches for is refused.
//! - Its curve: `metrics.jsonl` must hold one line per iteration, numbered from 1 with
//!   rising steps, up to the iteration and step of the checkpoint the run ended with, so an
//!   emptied, shortened or appended file is refused, naming the file and the line.

use serde::de::DeserializeOwned;
use serde::Deserialize;
use serde_json::Value;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use symrl::logging::METRICS_FILE;
use symrl::ppo::checkpoint::{self, CheckpointError};

/// Why a study does not count a run.
#[derive(Debug, thiserror::Error)]
pub enum RunCheckError {
    /// A file records another agent, group or seed than the place it is in.
    #[error("{}: a run of {found}, in the place of {place}; move it back or remove it", file.display())]
    OtherRun {
        /// The file.
        file: PathBuf,
        /// The run it records (`baseline seed 0`).
        found: String,
        /// The run of the study's place (`ensemble seed 0`).
        place: String,
    },
    /// A file records another budget than the study's.
    #[error(
        "{}: a run of {found} steps, and this study asks for --steps {asked}; pass --steps \
         {found}, choose another --out, or remove {}",
        file.display(),
        dir.display()
    )]
    OtherBudget {
        /// The file.
        file: PathBuf,
        /// The run's `ppo.total_steps`.
        found: u64,
        /// The study's.
        asked: u64,
        /// The run directory.
        dir: PathBuf,
    },
    /// A file records another configuration than the study's runs have.
    #[error(
        "{}: `{field}` is {found}, and the runs of this study have {expected}: a run of \
         another configuration; remove {} to train it again",
        file.display(),
        dir.display()
    )]
    OtherConfiguration {
        /// The file.
        file: PathBuf,
        /// The first field that differs (`ppo.normalize_observations`).
        field: String,
        /// Its value there.
        found: String,
        /// The study's.
        expected: String,
        /// The run directory.
        dir: PathBuf,
    },
    /// A result without a configuration that says whose run it is.
    #[error(
        "{}: no config.json and no checkpoint say whose run this is; remove {} to train it \
         again",
        result.display(),
        dir.display()
    )]
    Unvouched {
        /// The result file.
        result: PathBuf,
        /// The run directory.
        dir: PathBuf,
    },
    /// A finished run without a checkpoint to check its curve against.
    #[error("{} holds no checkpoint: its curve cannot be checked", dir.display())]
    NoCheckpoint {
        /// The run directory.
        dir: PathBuf,
    },
    /// A line of a run's curve that is not what the run wrote.
    #[error("{}:{line}: {message}", file.display())]
    Line {
        /// The file.
        file: PathBuf,
        /// The line, from 1.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A curve that does not end where the run's checkpoint does.
    #[error(
        "{} holds {lines} lines ({last}), and the run ended with its checkpoint {} after \
         iteration {iteration} at step {env_steps}: the file was emptied, shortened or \
         appended to; remove {} to train the run again",
        file.display(),
        checkpoint.display(),
        dir.display()
    )]
    Curve {
        /// The file.
        file: PathBuf,
        /// Its lines.
        lines: usize,
        /// Where its last line ends (`to step 2048`, `none`).
        last: String,
        /// The checkpoint.
        checkpoint: PathBuf,
        /// The checkpoint's iteration.
        iteration: u64,
        /// The checkpoint's step.
        env_steps: u64,
        /// The run directory.
        dir: PathBuf,
    },
    /// A checkpoint that cannot be read.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// A file that cannot be read or does not parse.
    #[error("{}: {message}", file.display())]
    Unreadable {
        /// The file.
        file: PathBuf,
        /// Why.
        message: String,
    },
}

/// The run a study expects in one place.
pub struct Expected<'a> {
    /// The run's directory.
    pub dir: &'a Path,
    /// The run in words, for messages (`ensemble seed 0`, `augment:d4 seed 1`).
    pub place: String,
    /// Its configuration, as `config.json` holds it.
    pub config: &'a Value,
    /// Whether the budget (`ppo.total_steps`) must be the study's too (a study that
    /// continues its runs for longer checks it only when it reports).
    pub budget: bool,
    /// The file that says the run finished (`eval.json`), which a configuration must
    /// vouch for.
    pub result: PathBuf,
}

/// `config` as a file written by `serde_json` reads back (its `f32`s as the shortest
/// decimals that print them, not widened to `f64`), to compare with the files of runs.
///
/// # Panics
/// When `config` does not serialise (a map with keys that are not strings).
pub fn as_written<T: serde::Serialize>(config: &T) -> Value {
    let text = serde_json::to_vec(config).expect("a run configuration serialises");
    serde_json::from_slice(&text).expect("serde_json reads what it writes")
}

/// The fields that say whose run a configuration is.
const IDENTITY: [&str; 3] = ["agent", "group", "seed"];

/// Checks that every file of `expected.dir` that records a configuration records the one
/// the study expects there, and that a finished run has one.
///
/// # Errors
/// The first file of another run, budget or configuration; a result no configuration
/// vouches for; unreadable files.
pub fn check_run(expected: &Expected) -> Result<(), RunCheckError> {
    let finished = expected.result.exists();
    // The checkpoint of a run that may be training in another process is that process's
    // to read (under its lock): it is read here when the run finished or nothing else
    // says whose it is.
    let checkpoint = finished || !expected.dir.join("config.json").exists();
    let recorded = recorded_configs(expected.dir, checkpoint)?;
    if recorded.is_empty() && finished {
        return Err(RunCheckError::Unvouched {
            result: expected.result.clone(),
            dir: expected.dir.to_path_buf(),
        });
    }
    for (file, found) in recorded {
        check_config(expected, file, &found)?;
    }
    Ok(())
}

/// Checks one recorded configuration, `found` in `file`, against `expected`.
fn check_config(expected: &Expected, file: PathBuf, found: &Value) -> Result<(), RunCheckError> {
    let want = expected.config;
    if IDENTITY.iter().any(|&f| found.get(f) != want.get(f)) {
        return Err(RunCheckError::OtherRun {
            file,
            found: describe(found),
            place: expected.place.clone(),
        });
    }
    let steps = |v: &Value| v.pointer("/ppo/total_steps").and_then(Value::as_u64);
    let (found_steps, asked) = (steps(found), steps(want));
    if expected.budget && found_steps != asked {
        return Err(RunCheckError::OtherBudget {
            file,
            found: found_steps.unwrap_or(0),
            asked: asked.unwrap_or(0),
            dir: expected.dir.to_path_buf(),
        });
    }
    let mut found = found.clone();
    if let (false, Some(slot)) = (expected.budget, found.pointer_mut("/ppo/total_steps")) {
        *slot = want
            .pointer("/ppo/total_steps")
            .cloned()
            .unwrap_or(Value::Null);
    }
    match first_difference(&found, want, "") {
        None => Ok(()),
        Some((field, found, expected_value)) => Err(RunCheckError::OtherConfiguration {
            file,
            field,
            found,
            expected: expected_value,
            dir: expected.dir.to_path_buf(),
        }),
    }
}

/// A recorded run in words: `baseline seed 0`, `augment:d4 seed 1`.
fn describe(config: &Value) -> String {
    let text = |field: &str| match config.get(field) {
        Some(Value::String(s)) => s.clone(),
        Some(other) => other.to_string(),
        None => "?".into(),
    };
    let group = config
        .get("group")
        .map(|_| format!(":{}", text("group")))
        .unwrap_or_default();
    format!("{}{group} seed {}", text("agent"), text("seed"))
}

/// The configurations `dir`'s files record, `(file, value)`: `config.json` and, with
/// `checkpoint`, the latest checkpoint's `run.json`, those that exist.
///
/// # Errors
/// A file that cannot be read or does not parse; a damaged checkpoint.
fn recorded_configs(dir: &Path, checkpoint: bool) -> Result<Vec<(PathBuf, Value)>, RunCheckError> {
    let mut found = Vec::new();
    let config = dir.join("config.json");
    match fs::read(&config) {
        Ok(bytes) => {
            let value = serde_json::from_slice(&bytes).map_err(|e| RunCheckError::Unreadable {
                file: config.clone(),
                message: e.to_string(),
            })?;
            found.push((config, value));
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => {
            return Err(RunCheckError::Unreadable {
                file: config,
                message: e.to_string(),
            })
        }
    }
    if let Some(ckpt) = checkpoint
        .then(|| checkpoint::latest(dir))
        .transpose()?
        .flatten()
    {
        let value: Value = checkpoint::read_sidecar(&ckpt)?;
        found.push((ckpt.join("run.json"), value));
    }
    Ok(found)
}

/// The first field where `found` differs from `expected` below `path`: `(field, found,
/// expected)`, with `-` for a field one of them lacks.
fn first_difference(
    found: &Value,
    expected: &Value,
    path: &str,
) -> Option<(String, String, String)> {
    let shown = |v: Option<&Value>| v.map_or("-".to_string(), Value::to_string);
    match (found, expected) {
        (Value::Object(f), Value::Object(e)) => e
            .keys()
            .chain(f.keys().filter(|k| !e.contains_key(*k)))
            .find_map(|key| {
                let field = if path.is_empty() {
                    key.clone()
                } else {
                    format!("{path}.{key}")
                };
                match (f.get(key), e.get(key)) {
                    (Some(a), Some(b)) => first_difference(a, b, &field),
                    (a, b) => Some((field, shown(a), shown(b))),
                }
            }),
        _ if found == expected => None,
        _ => Some((path.to_string(), found.to_string(), expected.to_string())),
    }
}

/// What every line of a curve holds: its iteration and step.
#[derive(Deserialize)]
struct Step {
    iteration: u64,
    env_steps: u64,
}

/// The lines of `dir`'s `metrics.jsonl` as `T`, checked against the run's latest
/// checkpoint: one line per iteration, numbered from 1, with rising steps, the last at
/// the checkpoint's iteration and step.
///
/// # Errors
/// A line that does not parse as `T` or is out of place, a curve that does not end at the
/// checkpoint, a run without a checkpoint, unreadable files.
pub fn read_curve<T: DeserializeOwned>(dir: &Path) -> Result<Vec<T>, RunCheckError> {
    let ckpt = checkpoint::latest(dir)?.ok_or_else(|| RunCheckError::NoCheckpoint {
        dir: dir.to_path_buf(),
    })?;
    let progress = checkpoint::read_progress(&ckpt)?;
    let file = dir.join(METRICS_FILE);
    let text = fs::read_to_string(&file).map_err(|e| RunCheckError::Unreadable {
        file: file.clone(),
        message: e.to_string(),
    })?;
    let bad_line = |line: usize, message: String| RunCheckError::Line {
        file: file.clone(),
        line,
        message,
    };
    let mut points = Vec::new();
    let mut last = None;
    for (i, line) in text.split_inclusive('\n').enumerate() {
        let number = i + 1;
        if !line.ends_with('\n') {
            return Err(bad_line(number, "cut short (no newline at its end)".into()));
        }
        let value: Value =
            serde_json::from_str(line).map_err(|e| bad_line(number, e.to_string()))?;
        let step: Step =
            serde_json::from_value(value.clone()).map_err(|e| bad_line(number, e.to_string()))?;
        if step.iteration != number as u64 || last.is_some_and(|s| step.env_steps <= s) {
            return Err(bad_line(
                number,
                format!(
                    "iteration {} at step {} where iteration {number} was due after step {}: \
                     lines are missing, repeated or out of order",
                    step.iteration,
                    step.env_steps,
                    last.unwrap_or(0)
                ),
            ));
        }
        last = Some(step.env_steps);
        points.push(serde_json::from_value(value).map_err(|e| bad_line(number, e.to_string()))?);
    }
    if points.len() as u64 != progress.iteration || last != Some(progress.env_steps) {
        return Err(RunCheckError::Curve {
            file,
            lines: points.len(),
            last: last.map_or("no step".into(), |s| format!("to step {s}")),
            checkpoint: ckpt,
            iteration: progress.iteration,
            env_steps: progress.env_steps,
            dir: dir.to_path_buf(),
        });
    }
    Ok(points)
}
