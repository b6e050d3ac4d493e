//! Replaying traces recorded with Gymnasium, to check that an environment reproduces it
//! exactly.
//!
//! A trace is a JSON-lines file, one episode per line: the environment id, the internal
//! `f64` state and the `f32` observation after the reset, then every step's action, state,
//! observation, reward, termination and truncation (the format of the reference traces,
//! `reference/gymnasium/README.md` beside the project). [`replay`] starts each episode from
//! its recorded state, applies the recorded actions and compares every value bit for bit.

use super::replay::{Mismatch, Report};
use serde::de::DeserializeOwned;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// One recorded episode.
#[derive(Clone, Debug, Deserialize)]
pub struct Episode<A> {
    /// The Gymnasium id, such as `CartPole-v1`.
    pub env: String,
    /// The seed of the reset.
    pub seed: u64,
    /// The internal state after the reset.
    pub state: Vec<f64>,
    /// The observation after the reset (exact `f32` values).
    pub obs: Vec<f64>,
    /// The steps.
    pub steps: Vec<Step<A>>,
}

/// One recorded step.
#[derive(Clone, Debug, Deserialize)]
pub struct Step<A> {
    /// The action, as Gymnasium took it.
    pub action: A,
    /// The internal state after the step.
    pub state: Vec<f64>,
    /// The observation after the step (exact `f32` values).
    pub obs: Vec<f64>,
    /// The reward.
    pub reward: f64,
    /// Whether the episode terminated.
    pub terminated: bool,
    /// Whether it was truncated (the time limit).
    pub truncated: bool,
}

/// What an environment reports after a reset or a step, in Gymnasium's terms.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The internal state.
    pub state: Vec<f64>,
    /// The observation.
    pub obs: Vec<f32>,
    /// Reward, termination and truncation (`None` after a reset).
    pub transition: Option<(f64, bool, bool)>,
}

impl Outcome {
    /// The outcome of a step as [`discover`](symrl_core::discover::discover) reads it (no
    /// reward and no flags after a reset).
    pub fn into_step(self) -> symrl_core::discover::Step {
        let (reward, terminated, truncated) = self.transition.unwrap_or((0.0, false, false));
        symrl_core::discover::Step {
            state: self.state,
            observation: self.obs.into_iter().map(f64::from).collect(),
            reward,
            terminated,
            truncated,
        }
    }
}

/// An environment that can replay a Gymnasium trace.
pub trait Replay {
    /// The action as the trace writes it.
    type Action: DeserializeOwned;

    /// The Gymnasium id the traces must name.
    const ENV_ID: &'static str;

    /// Starts an episode in the recorded `state`.
    ///
    /// # Errors
    /// When `state` is not a state of this environment (another length, say).
    fn start(&mut self, state: &[f64]) -> Result<Outcome, RecordError>;

    /// Takes the recorded `action`.
    ///
    /// # Errors
    /// When the action is not one of this environment's.
    fn take(&mut self, action: &Self::Action) -> Result<Outcome, RecordError>;
}

/// Why an environment refuses a recorded state or action.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RecordError {
    /// The state has another number of values.
    #[error("a {env} state has {expected} values, not {got}")]
    StateLength {
        /// The environment, such as `CartPole`.
        env: &'static str,
        /// The values of its state.
        expected: usize,
        /// The values recorded.
        got: usize,
    },
    /// A discrete action's index is out of range.
    #[error("{env}'s actions are 0..{count}, not {got}")]
    ActionIndex {
        /// The environment.
        env: &'static str,
        /// Its number of actions.
        count: usize,
        /// The index recorded.
        got: u64,
    },
    /// A continuous action has another number of entries.
    #[error("a {env} action has {expected} {}, not {got}", if *expected == 1 { "value" } else { "values" })]
    ActionLength {
        /// The environment.
        env: &'static str,
        /// The entries of its action.
        expected: usize,
        /// The entries recorded.
        got: usize,
    },
}

/// Why a trace could not be replayed.
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    /// The file could not be read.
    #[error("reading {}: {source}", path.display())]
    Io {
        /// The trace.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A line is not an episode of the format.
    #[error("{}:{line}: {message}", path.display())]
    Line {
        /// The trace.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
        /// What is wrong, naming the field.
        message: String,
    },
    /// The file holds no episode.
    #[error("{}: no episodes (the file is empty)", path.display())]
    Empty {
        /// The trace.
        path: PathBuf,
    },
}

/// Replays every episode of the trace at `path` in `env`.
///
/// # Errors
/// When the file cannot be read, is empty, or a line is not an episode of
/// `R::ENV_ID` in the format (naming the line and the field). Differences from the trace
/// are not errors: they are the report's mismatches.
pub fn replay<R: Replay>(env: &mut R, path: &Path) -> Result<Report, TraceError> {
    let text = std::fs::read_to_string(path).map_err(|source| TraceError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut report = Report::default();
    for (index, text) in text.lines().enumerate() {
        if text.trim().is_empty() {
            continue;
        }
        let line = index + 1;
        let at = |message: String| TraceError::Line {
            path: path.to_path_buf(),
            line,
            message,
        };
        // The environment first: a trace of another one is named as such rather than
        // failing on its actions' type.
        if let Ok(EnvId { env: Some(id) }) = serde_json::from_str::<EnvId>(text) {
            if id != R::ENV_ID {
                return Err(at(format!(
                    "this is a {id} trace (field `env`); this environment replays `{}`",
                    R::ENV_ID
                )));
            }
        }
        let episode: Episode<R::Action> =
            serde_json::from_str(text).map_err(|e| at(format!("not an episode: {e}")))?;
        let start = env
            .start(&episode.state)
            .map_err(|e| at(format!("field `state`: {e}")))?;
        compare(
            &mut report.mismatches,
            line,
            0,
            &start,
            &episode.state,
            &episode.obs,
            None,
        );
        for (k, step) in episode.steps.iter().enumerate() {
            let outcome = env
                .take(&step.action)
                .map_err(|e| at(format!("field `steps[{k}].action`: {e}")))?;
            let recorded = (step.reward, step.terminated, step.truncated);
            compare(
                &mut report.mismatches,
                line,
                k + 1,
                &outcome,
                &step.state,
                &step.obs,
                Some(recorded),
            );
        }
        let ended = episode
            .steps
            .last()
            .is_some_and(|s| s.terminated || s.truncated);
        if !ended {
            report.mismatches.push(Mismatch {
                line,
                episode: None,
                step: Some(episode.steps.len()),
                field: "episode end".into(),
                expected: "terminated or truncated".into(),
                found: "neither: the episode stops early".into(),
            });
        }
        report.episodes += 1;
        report.steps += episode.steps.len();
    }
    if report.episodes == 0 {
        return Err(TraceError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(report)
}

/// The environment id of a trace's line, read before the rest.
#[derive(Deserialize)]
struct EnvId {
    env: Option<String>,
}

/// Appends every value of `outcome` that differs from the recorded ones.
fn compare(
    out: &mut Vec<Mismatch>,
    line: usize,
    step: usize,
    outcome: &Outcome,
    state: &[f64],
    obs: &[f64],
    transition: Option<(f64, bool, bool)>,
) {
    let mut differ = |field: String, expected: String, found: String| {
        if expected != found {
            out.push(Mismatch {
                line,
                episode: None,
                step: Some(step),
                field,
                expected,
                found,
            });
        }
    };
    let exact = |v: f64| format!("{v:?} (bits {:#018x})", v.to_bits());
    differ(
        "state length".into(),
        state.len().to_string(),
        outcome.state.len().to_string(),
    );
    for (i, (e, f)) in state.iter().zip(&outcome.state).enumerate() {
        differ(format!("state[{i}]"), exact(*e), exact(*f));
    }
    differ(
        "obs length".into(),
        obs.len().to_string(),
        outcome.obs.len().to_string(),
    );
    for (i, (e, f)) in obs.iter().zip(&outcome.obs).enumerate() {
        differ(format!("obs[{i}]"), exact(*e), exact(f64::from(*f)));
    }
    if let (Some((reward, terminated, truncated)), Some((r, te, tr))) =
        (transition, outcome.transition)
    {
        differ("reward".into(), exact(reward), exact(r));
        differ("terminated".into(), terminated.to_string(), te.to_string());
        differ("truncated".into(), truncated.to_string(), tr.to_string());
    }
}
