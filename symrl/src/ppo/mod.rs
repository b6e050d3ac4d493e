//! Proximal policy optimisation with equivariant ensembles and regularizers.
//!
//! [`AgentKind`] selects one of the paper's five configurations; [`PpoConfig`] holds every
//! hyperparameter with the reference's values documented next to the defaults.

mod agent;
mod config;
mod rollout;
mod schedule;

pub use agent::{AgentKind, UnknownAgent};
pub use config::{CriticLoss, PpoConfig};
pub use rollout::{gae, Rollout, StepEnd};
pub use schedule::{DiscountSchedule, LrSchedule};
