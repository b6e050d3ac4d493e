//! What the search needs of an environment: a state that can be set and read as a vector,
//! and a step.

use std::fmt;

/// The actions of an environment, as the search sees them.
#[derive(Clone, Debug, PartialEq)]
pub enum ActionSpec {
    /// Actions `0..n`.
    Discrete(usize),
    /// Vectors in the box `[low, high]` (bounds may be infinite).
    Continuous {
        /// The lower bounds.
        low: Vec<f64>,
        /// The upper bounds.
        high: Vec<f64>,
    },
}

impl ActionSpec {
    /// The number of action vertices of the search: discrete actions, or box entries.
    pub fn len(&self) -> usize {
        match self {
            ActionSpec::Discrete(n) => *n,
            ActionSpec::Continuous { low, .. } => low.len(),
        }
    }

    /// Whether there is no action (or no entry).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One action: an index or a vector.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Discrete action `i`.
    Discrete(usize),
    /// A continuous action.
    Continuous(Vec<f64>),
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Action::Discrete(i) => write!(f, "{i}"),
            Action::Continuous(v) => write!(f, "{}", Vector(v)),
        }
    }
}

/// A vector printed with up to four significant digits, `[0.1, -2.345e-5]`.
pub(crate) struct Vector<'a>(pub &'a [f64]);

impl fmt::Display for Vector<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("[")?;
        for (i, x) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{}", Number(*x))?;
        }
        f.write_str("]")
    }
}

/// A number with up to four significant digits (`0.1234`, `2.5e-7`).
pub(crate) struct Number(pub f64);

impl fmt::Display for Number {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        if x == 0.0 || !x.is_finite() {
            write!(f, "{x}")
        } else if (1e-3..1e4).contains(&x.abs()) {
            let digits = (3 - x.abs().log10().floor() as i32).max(0) as usize;
            let s = format!("{x:.digits$}");
            let s = if s.contains('.') {
                s.trim_end_matches('0').trim_end_matches('.')
            } else {
                &s
            };
            f.write_str(s)
        } else {
            let s = format!("{x:.3e}");
            let (mantissa, exponent) = s.split_once('e').expect("scientific notation");
            let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
            write!(f, "{mantissa}e{exponent}")
        }
    }
}

/// What one step returns.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// The state after the step.
    pub state: Vec<f64>,
    /// The observation after the step.
    pub observation: Vec<f64>,
    /// The reward.
    pub reward: f64,
    /// Whether the episode terminated.
    pub terminated: bool,
    /// Whether the episode was truncated.
    pub truncated: bool,
}

/// An environment whose state can be set and read as a flat vector of `f64`: what
/// [`discover`](super::discover) drives.
///
/// The observation must be a function of the state (what [`observe`](Self::observe) returns
/// after [`set_state`](Self::set_state) must not depend on what was stepped before), and a
/// step from a state that was set must depend only on that state and the action.
pub trait Dynamics {
    /// What the environment fails with (a state of the wrong length, an action out of
    /// range, an exception of a Python environment).
    type Error;

    /// The number of entries of the state.
    fn state_len(&self) -> usize;

    /// The actions.
    fn action_spec(&self) -> ActionSpec;

    /// Continues from `state`.
    ///
    /// # Errors
    /// When the environment refuses the state.
    fn set_state(&mut self, state: &[f64]) -> Result<(), Self::Error>;

    /// The observation of the current state.
    ///
    /// # Errors
    /// When the environment fails to observe.
    fn observe(&mut self) -> Result<Vec<f64>, Self::Error>;

    /// Applies `action`.
    ///
    /// # Errors
    /// When the environment refuses the action or fails.
    fn step(&mut self, action: &Action) -> Result<Step, Self::Error>;

    /// Starts an episode as the environment does (for the states along rollouts) and
    /// returns its state, or `None` where the environment draws no start states of its own
    /// (the search then starts rollouts near the anchor).
    ///
    /// # Errors
    /// When the environment fails to reset.
    fn reset(&mut self, seed: u64) -> Result<Option<Vec<f64>>, Self::Error> {
        let _ = seed;
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_print_with_four_significant_digits_at_most() {
        let shown: Vec<String> = [0.0, 1e-6, 4.56e-16, 0.002917, 1.0, -12.5, 123456.0, 0.1]
            .iter()
            .map(|&x| Number(x).to_string())
            .collect();
        assert_eq!(
            shown,
            ["0", "1e-6", "4.56e-16", "0.002917", "1", "-12.5", "1.235e5", "0.1"]
        );
        assert_eq!(Vector(&[0.5, -2.0]).to_string(), "[0.5, -2]");
        assert_eq!(Action::Discrete(2).to_string(), "2");
    }
}
