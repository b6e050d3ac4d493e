//! Proximal policy optimisation with equivariant ensembles and regularizers.
//!
//! [`AgentKind`] selects one of the paper's five configurations; [`PpoConfig`] holds every
//! hyperparameter with the reference's values documented next to the defaults;
//! [`Trainer`] runs the loop: vectorised rollouts with the behaviour policy (the ensemble
//! when on), GAE, clipped objective with entropy bonus, critic loss, regularizers, Adam
//! with decaying learning rates and element-wise gradient clipping, and the discount
//! schedule driven by solved episodes.

mod agent;
pub mod checkpoint;
mod config;
pub mod divergence;
mod evaluate;
mod loss;
mod policy;
mod rollout;
mod schedule;
mod trainer;

pub use agent::{AgentKind, UnknownAgent};
pub use config::{CriticLoss, PpoConfig};
pub use evaluate::{evaluate, ActionChoice};
pub use loss::{actor_loss, critic_loss, ActorStats, Targets};
pub use policy::{greedy_action, sample_action, ActorCritic, Inference};
pub use rollout::{gae, Rollout, StepEnd};
pub use schedule::{DiscountSchedule, LrSchedule};
pub use trainer::{
    EpisodeRecord, IterationReport, Progress, TrainError, Trainer, TrainerState, UpdateStats,
};
