//! The five agent configurations of the paper.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Which of the paper's agent configurations to train.
///
/// | name | ensemble | regularizer | training maps |
/// |---|---|---|---|
/// | `baseline` | no | no | as given |
/// | `augment` | no | no | every map plus its rotations |
/// | `ensemble` | yes | no | as given |
/// | `regularized` | no | yes | as given |
/// | `ens-reg` | yes | yes | as given |
///
/// With the ensemble on, the ensemble is the behaviour policy: rollouts, importance
/// ratios, entropy, the critic's targets and bootstraps all use the ensemble's outputs.
/// With regularization only, PPO uses the identity member and the regularizers see all
/// members.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AgentKind {
    /// A plain network.
    Baseline,
    /// A plain network trained on every map and its rotations.
    Augment,
    /// The equivariant ensemble as actor and critic.
    Ensemble,
    /// A plain network with the equivariance regularizers.
    Regularized,
    /// The ensemble plus the regularizers.
    EnsReg,
}

impl AgentKind {
    /// All five, in the paper's order.
    pub const ALL: [AgentKind; 5] = [
        AgentKind::Baseline,
        AgentKind::Augment,
        AgentKind::Ensemble,
        AgentKind::Regularized,
        AgentKind::EnsReg,
    ];

    /// The name used on the command line and in files.
    pub const fn name(self) -> &'static str {
        match self {
            AgentKind::Baseline => "baseline",
            AgentKind::Augment => "augment",
            AgentKind::Ensemble => "ensemble",
            AgentKind::Regularized => "regularized",
            AgentKind::EnsReg => "ens-reg",
        }
    }

    /// Whether the ensemble is the actor and critic.
    pub const fn uses_ensemble(self) -> bool {
        matches!(self, AgentKind::Ensemble | AgentKind::EnsReg)
    }

    /// Whether the regularizers are added to the losses.
    pub const fn uses_regularizer(self) -> bool {
        matches!(self, AgentKind::Regularized | AgentKind::EnsReg)
    }

    /// Whether training maps are augmented with their rotations.
    pub const fn augments_maps(self) -> bool {
        matches!(self, AgentKind::Augment)
    }

    /// Whether a forward pass needs every group member (ensemble or regularizer).
    pub const fn needs_all_members(self) -> bool {
        self.uses_ensemble() || self.uses_regularizer()
    }
}

impl fmt::Display for AgentKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown agent name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown agent `{0}`; expected one of {names}", names = AgentKind::ALL.map(AgentKind::name).join(", "))]
pub struct UnknownAgent(pub String);

impl FromStr for AgentKind {
    type Err = UnknownAgent;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        AgentKind::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| UnknownAgent(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_flags_match_the_table() {
        for a in AgentKind::ALL {
            assert_eq!(a.name().parse::<AgentKind>(), Ok(a));
        }
        let table: Vec<_> = AgentKind::ALL
            .iter()
            .map(|a| (a.uses_ensemble(), a.uses_regularizer(), a.augments_maps()))
            .collect();
        assert_eq!(
            table,
            [
                (false, false, false),
                (false, false, true),
                (true, false, false),
                (false, true, false),
                (true, true, false),
            ]
        );
        let err = "ensreg".parse::<AgentKind>().unwrap_err().to_string();
        assert!(err.contains("ens-reg"), "{err}");
    }
}
