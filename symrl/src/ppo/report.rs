//! What a training run reports: its counters ([`Progress`]), the losses of an update
//! ([`UpdateStats`]) and everything one iteration did ([`IterationReport`]), which the
//! trainer returns and the training log records.

use crate::env::EpisodeStats;
use serde::{Deserialize, Serialize};

/// Counters of a training run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Progress {
    /// Rollout-and-update iterations done.
    pub iteration: u64,
    /// Environment steps taken.
    pub env_steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Episodes solved (drives the discount schedule).
    pub solved: u64,
}

/// Means over the minibatches of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// The actor's loss including its regularizer.
    pub actor_loss: f32,
    /// The critic's loss including its regularizer.
    pub critic_loss: f32,
    /// The actor regularizer before its weight (measured for every agent: 0 for a single
    /// member; it enters the loss only when the agent regularizes).
    pub actor_reg: f32,
    /// The critic regularizer before its weight (as `actor_reg`).
    pub critic_reg: f32,
    /// Mean entropy of the policy.
    pub entropy: f32,
    /// Share of clipped ratios.
    pub clip_fraction: f32,
    /// Estimated KL to the behaviour policy.
    pub approx_kl: f32,
    /// The clipped objective alone (negated; no entropy bonus, no regularizer).
    #[serde(default)]
    pub policy_loss: f32,
    /// The critic's loss alone (no regularizer).
    #[serde(default)]
    pub value_loss: f32,
}

/// What one iteration did.
#[derive(Clone, Debug)]
pub struct IterationReport {
    /// Counters after the iteration.
    pub progress: Progress,
    /// Episodes that finished during the rollout.
    pub episodes: Vec<EpisodeStats>,
    /// Losses of the update.
    pub update: UpdateStats,
    /// Discount used for the advantages.
    pub gamma: f64,
    /// Seconds spent collecting the rollout.
    pub collect_seconds: f64,
    /// Seconds spent updating the networks.
    pub update_seconds: f64,
    /// The share of the returns' variance that the rollout's values explain,
    /// `1 - Var(returns - values) / Var(returns)`; `None` when the returns are constant.
    pub explained_variance: Option<f32>,
    /// The learning rates of the actor and of the critic in the update.
    pub learning_rates: (f64, f64),
    /// The behaviour policy's standard deviations per action entry, means over the
    /// rollout (continuous actions; empty for discrete ones).
    pub action_stds: Vec<f32>,
    /// The gradient bytes this worker summed with the other workers' in the update (0 in
    /// a one-process run).
    pub reduced_bytes: u64,
    /// Seconds this worker spent exchanging with the others (gradients, statistics,
    /// episodes, the weight check), part of `collect_seconds` and `update_seconds`.
    pub exchange_seconds: f64,
}
