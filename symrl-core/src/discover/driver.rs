//! The environment behind checks: every state it returns has the right length, every
//! value it returns is finite, and every call is counted.

use super::dynamics::{Action, ActionSpec, Dynamics, Step, Vector};
use super::DiscoverError;

/// A [`Dynamics`] whose answers are checked.
pub(crate) struct Driver<'a, D: Dynamics> {
    env: &'a mut D,
    state_len: usize,
    observation_len: Option<usize>,
    spec: ActionSpec,
    steps: usize,
}

/// The answer of a step from a state the search chose: a step, or the first value that is
/// not finite.
pub(crate) enum Answer {
    /// A step whose values are all finite.
    Finite(Step),
    /// What was not finite, as a sentence.
    NotFinite(String),
}

impl<'a, D: Dynamics> Driver<'a, D> {
    /// Drives `env`.
    ///
    /// # Errors
    /// When the environment has no state entries, or no actions.
    pub fn new(env: &'a mut D) -> Result<Self, DiscoverError<D::Error>> {
        let state_len = env.state_len();
        let spec = env.action_spec();
        if state_len == 0 {
            return Err(DiscoverError::EmptyState);
        }
        if spec.is_empty() {
            return Err(DiscoverError::NoActions);
        }
        if let ActionSpec::Continuous { low, high } = &spec {
            if low.len() != high.len() {
                return Err(DiscoverError::Bounds {
                    low: low.len(),
                    high: high.len(),
                });
            }
        }
        Ok(Driver {
            env,
            state_len,
            observation_len: None,
            spec,
            steps: 0,
        })
    }

    /// The number of state entries.
    pub fn state_len(&self) -> usize {
        self.state_len
    }

    /// The actions.
    pub fn spec(&self) -> &ActionSpec {
        &self.spec
    }

    /// Steps taken so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The observation of `state`.
    ///
    /// # Errors
    /// When the environment fails, or returns a value that is not finite or an observation
    /// of another length than before.
    pub fn observe_at(&mut self, state: &[f64]) -> Result<Vec<f64>, DiscoverError<D::Error>> {
        self.observation(state)?.map_err(DiscoverError::NotFinite)
    }

    /// The observation of `state`, or `None` where a value is not finite (a candidate's
    /// image of a probe state).
    ///
    /// # Errors
    /// When the environment fails, or returns an observation of another length.
    pub fn try_observe_at(
        &mut self,
        state: &[f64],
    ) -> Result<Option<Vec<f64>>, DiscoverError<D::Error>> {
        Ok(self.observation(state)?.ok())
    }

    fn observation(
        &mut self,
        state: &[f64],
    ) -> Result<Result<Vec<f64>, String>, DiscoverError<D::Error>> {
        self.env.set_state(state).map_err(DiscoverError::Env)?;
        let obs = self.env.observe().map_err(DiscoverError::Env)?;
        self.check_observation_len(obs.len())?;
        Ok(match obs.iter().position(|x| !x.is_finite()) {
            Some(entry) => Err(format!(
                "the observation of state {} has {} in entry {entry}",
                Vector(state),
                obs[entry]
            )),
            None => Ok(obs),
        })
    }

    /// The step from `state` with `action`; a value that is not finite is an error.
    ///
    /// # Errors
    /// When the environment fails or returns a value that is not finite or a vector of the
    /// wrong length.
    pub fn step_from(
        &mut self,
        state: &[f64],
        action: &Action,
    ) -> Result<Step, DiscoverError<D::Error>> {
        match self.answer(state, action)? {
            Answer::Finite(step) => Ok(step),
            Answer::NotFinite(what) => Err(DiscoverError::NotFinite(what)),
        }
    }

    /// The step from `state` with `action`, where a value that is not finite is an answer
    /// (the images of a candidate may leave the states the environment can simulate).
    ///
    /// # Errors
    /// When the environment fails or returns a vector of the wrong length.
    pub fn answer(
        &mut self,
        state: &[f64],
        action: &Action,
    ) -> Result<Answer, DiscoverError<D::Error>> {
        self.env.set_state(state).map_err(DiscoverError::Env)?;
        let step = self.env.step(action).map_err(DiscoverError::Env)?;
        self.steps += 1;
        if step.state.len() != self.state_len {
            return Err(DiscoverError::StateLength {
                expected: self.state_len,
                got: step.state.len(),
            });
        }
        self.check_observation_len(step.observation.len())?;
        let after = || format!("after action {action} from state {}", Vector(state));
        let bad = |what: &str, values: &[f64]| {
            values.iter().position(|x| !x.is_finite()).map(|entry| {
                format!(
                    "the {what} {} has {} in entry {entry}",
                    after(),
                    values[entry]
                )
            })
        };
        if let Some(what) = bad("next state", &step.state)
            .or_else(|| bad("observation", &step.observation))
            .or_else(|| bad("reward", &[step.reward]))
        {
            return Ok(Answer::NotFinite(what));
        }
        Ok(Answer::Finite(step))
    }

    /// A start state of the environment's own, checked.
    ///
    /// # Errors
    /// When the environment fails, or returns a state of the wrong length or one that is not
    /// finite.
    pub fn reset(&mut self, seed: u64) -> Result<Option<Vec<f64>>, DiscoverError<D::Error>> {
        let Some(state) = self.env.reset(seed).map_err(DiscoverError::Env)? else {
            return Ok(None);
        };
        if state.len() != self.state_len {
            return Err(DiscoverError::StateLength {
                expected: self.state_len,
                got: state.len(),
            });
        }
        if let Some(entry) = state.iter().position(|x| !x.is_finite()) {
            return Err(DiscoverError::NotFinite(format!(
                "the start state of seed {seed} has {} in entry {entry}",
                state[entry]
            )));
        }
        Ok(Some(state))
    }

    fn check_observation_len(&mut self, len: usize) -> Result<(), DiscoverError<D::Error>> {
        match self.observation_len {
            None => {
                self.observation_len = Some(len);
                Ok(())
            }
            Some(expected) if expected == len => Ok(()),
            Some(expected) => Err(DiscoverError::ObservationLength { expected, got: len }),
        }
    }
}
