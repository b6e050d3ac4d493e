//! A run's budget as asked and as trained. The trainer stops after the first rollout that
//! reaches the steps asked for ([`PpoConfig::trained_steps`]), so `--steps 5000` with
//! rollouts of 4096 steps trains 8192: every program says the trained number, with the
//! asked one and the rollout beside it when they differ.

use std::fmt;
use symrl::ppo::PpoConfig;

/// The steps a run is asked for and the steps it trains.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Budget {
    /// Where the asked number comes from, for messages: `--steps` or
    /// `` `ppo.total_steps` ``.
    pub source: &'static str,
    /// The steps asked for (`total_steps`).
    pub asked: u64,
    /// Environment steps per rollout.
    pub rollout: u64,
    /// The steps the run trains: `asked` rounded up to whole rollouts.
    pub trained: u64,
}

/// A budget whose rounding up to whole rollouts does not fit in 64 bits.
#[derive(Debug, thiserror::Error)]
#[error(
    "{option} {asked}: rounded up to whole rollouts of {rollout} steps it does not fit in 64 \
     bits; ask for at most {largest}"
)]
pub struct BudgetError {
    option: &'static str,
    asked: u64,
    rollout: u64,
    largest: u64,
}

impl Budget {
    /// The budget of `ppo`, whose `total_steps` comes from `source`.
    ///
    /// # Errors
    /// When the steps rounded up to whole rollouts do not fit in a `u64` (or there is no
    /// rollout: `ppo` does not validate).
    pub fn of(ppo: &PpoConfig, source: &'static str) -> Result<Self, BudgetError> {
        let rollout = ppo.rollout_steps as u64;
        match ppo.trained_steps() {
            Some(trained) => Ok(Budget {
                source,
                asked: ppo.total_steps,
                rollout,
                trained,
            }),
            None => Err(BudgetError {
                option: source,
                asked: ppo.total_steps,
                rollout,
                largest: u64::MAX.checked_div(rollout).unwrap_or(0) * rollout,
            }),
        }
    }

    /// Whether the run trains more steps than asked for.
    pub fn rounded(&self) -> bool {
        self.trained != self.asked
    }

    /// The line a program prints before `what` (`the run`, `each run`) trains more than
    /// asked for (`None` when the budget is whole rollouts).
    pub fn note(&self, what: &str) -> Option<String> {
        self.rounded()
            .then(|| format!("note: {what} trains {self}"))
    }
}

/// `8192 environment steps (--steps 5000 rounded up to whole rollouts of 4096 steps)`, or
/// `8192 environment steps` when nothing was rounded.
impl fmt::Display for Budget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} environment steps", self.trained)?;
        if self.rounded() {
            write!(
                f,
                " ({} {} rounded up to whole rollouts of {} steps)",
                self.source, self.asked, self.rollout
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn budget(total_steps: u64, rollout_steps: usize) -> Result<Budget, BudgetError> {
        let ppo = PpoConfig {
            total_steps,
            rollout_steps,
            ..PpoConfig::default()
        };
        Budget::of(&ppo, "--steps")
    }

    #[test]
    fn a_budget_says_what_it_trains_and_what_was_asked() {
        let rounded = budget(5000, 4096).unwrap();
        assert_eq!(
            rounded.to_string(),
            "8192 environment steps (--steps 5000 rounded up to whole rollouts of 4096 steps)"
        );
        assert_eq!(
            rounded.note("the run").unwrap(),
            "note: the run trains 8192 environment steps (--steps 5000 rounded up to whole \
             rollouts of 4096 steps)"
        );
        let whole = budget(8192, 4096).unwrap();
        assert_eq!(whole.to_string(), "8192 environment steps");
        assert_eq!(whole.note("each run"), None);
        let err = budget(u64::MAX - 5, 4096).unwrap_err().to_string();
        assert_eq!(
            err,
            "--steps 18446744073709551610: rounded up to whole rollouts of 4096 steps it does \
             not fit in 64 bits; ask for at most 18446744073709547520"
        );
    }
}
