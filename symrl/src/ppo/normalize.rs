//! Running normalisation of rewards and observations, as Gymnasium's `NormalizeReward`
//! and `NormalizeObservation` (CleanRL's `ppo_continuous_action` uses both): each reward is
//! divided by the running standard deviation of the discounted return; each normalised
//! observation value is centred and scaled by its running statistics, then clipped.

use crate::action::GroupAction;
use crate::env::{Env, EpisodeStats, StatefulEnv, Transition};
use crate::group::Group;
use crate::model::Observation;
use crate::space::ActionSpace;
use rand::RngCore;
use serde::{Deserialize, Serialize};

/// A running mean and variance over batches of values (Chan et al.'s parallel update, as
/// Gymnasium's `RunningMeanStd`, starting from a count of `1e-4`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunningMeanStd {
    /// The mean.
    pub mean: f64,
    /// The variance.
    pub var: f64,
    /// The (fractional) number of values seen.
    pub count: f64,
}

impl Default for RunningMeanStd {
    fn default() -> Self {
        RunningMeanStd {
            mean: 0.0,
            var: 1.0,
            count: 1e-4,
        }
    }
}

impl RunningMeanStd {
    /// Folds one value in.
    pub fn update(&mut self, x: f64) {
        let count = self.count + 1.0;
        let delta = x - self.mean;
        let mean = self.mean + delta / count;
        let m2 = self.var * self.count + delta * delta * self.count / count;
        (self.mean, self.var, self.count) = (mean, m2 / count, count);
    }
}

/// Divides rewards by the running standard deviation of each environment's discounted
/// return. Part of the trainer's state, so that a resumed run scales as the original.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardNormalizer {
    /// The discount of the running returns.
    pub gamma: f64,
    /// Statistics of the discounted returns.
    pub returns_rms: RunningMeanStd,
    /// Each environment's running discounted return.
    pub returns: Vec<f64>,
}

impl RewardNormalizer {
    /// A fresh normaliser for `envs` environments.
    pub fn new(envs: usize, gamma: f64) -> Self {
        RewardNormalizer {
            gamma,
            returns_rms: RunningMeanStd::default(),
            returns: vec![0.0; envs],
        }
    }

    /// The scaled reward of environment `env`'s step; `done` ends its running return.
    pub fn scale(&mut self, env: usize, reward: f64, done: bool) -> f64 {
        let ret = self.returns[env] * self.gamma + reward;
        self.returns_rms.update(ret);
        self.returns[env] = if done { 0.0 } else { ret };
        reward / (self.returns_rms.var + 1e-8).sqrt()
    }
}

/// Why an observation could not be normalised.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NormalizeError {
    /// The observation type marks no field `#[input(normalize)]`.
    #[error(
        "observation normalisation is on, but the observation has no value to normalise: mark \
         its real-valued fields `#[input(normalize)]` (or implement \
         `Observation::map_normalized`), or turn `normalize_observations` off"
    )]
    NothingToNormalize,
    /// An observation holds another number of normalised values than the first one.
    #[error(
        "an observation has {found} values to normalise where the normaliser's statistics have \
         {expected}: every observation of a run must have as many"
    )]
    Length {
        /// The normaliser's count.
        expected: usize,
        /// The observation's.
        found: usize,
    },
}

/// Running observation normalisation, Gymnasium's `NormalizeObservation` followed by
/// CleanRL's clip: each value of the fields an observation marks `#[input(normalize)]`
/// ([`Observation::map_normalized`]) becomes `(x - mean) / sqrt(var + 1e-8)`, clipped to
/// `[-10, 10]`, with the running mean and variance of that value.
///
/// The statistics are symmetrised over the group: an observation counts with all its images
/// `g·o`, one per element. The means are then fixed by the group and the normalisation
/// commutes with it, `normalize(g·o) = g·normalize(o)`, wherever the group acts on the
/// normalised values by signed permutations (negations, swaps): an exactly equivariant agent
/// stays exactly equivariant, and no agent learns an asymmetry the data did not have.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationNormalizer {
    stats: Vec<RunningMeanStd>,
}

impl ObservationNormalizer {
    /// The bound of a normalised value.
    pub const CLIP: f64 = 10.0;
    /// Added to the variance before its square root.
    pub const EPSILON: f64 = 1e-8;

    /// A fresh normaliser for observations with as many normalised values as `obs`.
    ///
    /// # Errors
    /// [`NormalizeError::NothingToNormalize`] when `obs` has none.
    pub fn new<O: Observation>(obs: &O) -> Result<Self, NormalizeError> {
        let n = values(obs).len();
        if n == 0 {
            return Err(NormalizeError::NothingToNormalize);
        }
        Ok(ObservationNormalizer {
            stats: vec![RunningMeanStd::default(); n],
        })
    }

    /// The running statistics, one per normalised value.
    pub fn stats(&self) -> &[RunningMeanStd] {
        &self.stats
    }

    /// Folds `obs` and its images under every element of `G` into the statistics.
    ///
    /// # Errors
    /// [`NormalizeError::Length`] when `obs` has another number of normalised values.
    pub fn update<G: Group, O: Observation + GroupAction<G>>(
        &mut self,
        obs: &O,
    ) -> Result<(), NormalizeError> {
        let values = self.images::<G, O>([obs])?;
        self.fold(&values)
    }

    /// What [`update`](Self::update) folds into the statistics for each of `observations`,
    /// in order: the normalised values of its image under every element of `G`. Workers
    /// of one run exchange these and [`fold`](Self::fold) every worker's, so that their
    /// statistics stay those of one process.
    ///
    /// # Errors
    /// [`NormalizeError::Length`] when an observation has another number of normalised
    /// values.
    pub fn images<'a, G, O>(
        &self,
        observations: impl IntoIterator<Item = &'a O>,
    ) -> Result<Vec<f64>, NormalizeError>
    where
        G: Group,
        O: Observation + GroupAction<G> + 'a,
    {
        let mut out = Vec::new();
        for obs in observations {
            for &g in G::elements() {
                let image = values(&obs.act(g));
                self.check(image.len())?;
                out.extend(image);
            }
        }
        Ok(out)
    }

    /// Folds `values` (made by [`images`](Self::images)) into the statistics, one
    /// normalised value after the other.
    ///
    /// # Errors
    /// [`NormalizeError::Length`] when `values` is not a whole number of observations'
    /// values; the statistics are then left as they were.
    pub fn fold(&mut self, values: &[f64]) -> Result<(), NormalizeError> {
        let n = self.stats.len();
        if !values.len().is_multiple_of(n) {
            return Err(NormalizeError::Length {
                expected: n,
                found: values.len() % n,
            });
        }
        for chunk in values.chunks_exact(n) {
            for (stat, &x) in self.stats.iter_mut().zip(chunk) {
                stat.update(x);
            }
        }
        Ok(())
    }

    /// Normalises `obs` in place with the current statistics.
    ///
    /// # Errors
    /// [`NormalizeError::Length`] when `obs` has another number of normalised values.
    pub fn normalize<O: Observation>(&self, obs: &mut O) -> Result<(), NormalizeError> {
        self.check(values(obs).len())?;
        let mut stats = self.stats.iter();
        obs.map_normalized(&mut |x| {
            let s = stats.next().expect("as many values as checked");
            ((x - s.mean) / (s.var + Self::EPSILON).sqrt()).clamp(-Self::CLIP, Self::CLIP)
        });
        Ok(())
    }

    /// What the agent sees of fresh observations during training, one step of a vector of
    /// environments: the statistics take them all in (with their images), then each is
    /// normalised with the same statistics (Gymnasium's vector `NormalizeObservation`). So
    /// a run's current observations are always normalised with its saved statistics, and a
    /// resumed run sees exactly what the original saw.
    ///
    /// # Errors
    /// As [`ObservationNormalizer::update`]; the observations are then left as they were.
    pub fn observe<'a, G, O>(
        &mut self,
        observations: impl IntoIterator<Item = &'a mut O>,
    ) -> Result<(), NormalizeError>
    where
        G: Group,
        O: Observation + GroupAction<G> + 'a,
    {
        let mut observations: Vec<&mut O> = observations.into_iter().collect();
        let values = self.images::<G, O>(observations.iter().map(|o| &**o))?;
        self.fold(&values)?;
        for obs in &mut observations {
            self.normalize(&mut **obs)?;
        }
        Ok(())
    }

    fn check(&self, found: usize) -> Result<(), NormalizeError> {
        if found == self.stats.len() {
            Ok(())
        } else {
            Err(NormalizeError::Length {
                expected: self.stats.len(),
                found,
            })
        }
    }
}

/// The normalised values of `obs`, in order.
fn values<O: Observation>(obs: &O) -> Vec<f64> {
    let mut out = Vec::new();
    obs.clone().map_normalized(&mut |x| {
        out.push(x);
        x
    });
    out
}

/// An environment whose observations pass through a fixed normaliser: how a run trained
/// with `normalize_observations` is evaluated (the statistics are those of the checkpoint,
/// [`Trainer::observation_normalizer`](super::Trainer::observation_normalizer), and do not
/// move).
#[derive(Clone, Debug)]
pub struct NormalizedEnv<E> {
    env: E,
    normalizer: ObservationNormalizer,
}

impl<E: Env> NormalizedEnv<E> {
    /// `env` seen through `normalizer`.
    ///
    /// # Errors
    /// [`NormalizeError::Length`] when `env`'s observations have another number of
    /// normalised values than `normalizer`'s statistics.
    pub fn new(env: E, normalizer: ObservationNormalizer) -> Result<Self, NormalizeError> {
        normalizer.check(values(&env.observe()).len())?;
        Ok(NormalizedEnv { env, normalizer })
    }

    /// The environment inside.
    pub fn inner(&self) -> &E {
        &self.env
    }

    /// The environment inside, to set up a scenario.
    pub fn inner_mut(&mut self) -> &mut E {
        &mut self.env
    }
}

impl<E: Env> Env for NormalizedEnv<E> {
    type Obs = E::Obs;
    type Action = E::Action;

    fn reset(&mut self, rng: &mut dyn RngCore) {
        self.env.reset(rng);
    }

    fn step(&mut self, action: Self::Action) -> Transition {
        self.env.step(action)
    }

    fn observe(&self) -> Self::Obs {
        let mut obs = self.env.observe();
        self.normalizer
            .normalize(&mut obs)
            .expect("checked when the wrapper was made");
        obs
    }

    fn action_mask(&self) -> <Self::Action as ActionSpace>::Mask {
        self.env.action_mask()
    }

    fn stats(&self) -> EpisodeStats {
        self.env.stats()
    }
}

/// The state is the inner environment's: a scenario is set up as without the wrapper.
impl<E: StatefulEnv> StatefulEnv for NormalizedEnv<E> {
    type State = E::State;

    fn state(&self) -> Self::State {
        self.env.state()
    }

    fn set_state(&mut self, state: &Self::State) {
        self.env.set_state(state);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_running_statistics_match_a_direct_computation() {
        let xs = [1.0, -2.0, 4.5, 0.25, 3.0];
        let mut rms = RunningMeanStd {
            mean: 0.0,
            var: 0.0,
            count: 0.0,
        };
        xs.iter().for_each(|&x| rms.update(x));
        let mean = xs.iter().sum::<f64>() / 5.0;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 5.0;
        assert!((rms.mean - mean).abs() < 1e-12 && (rms.var - var).abs() < 1e-12);
    }

    #[test]
    fn rewards_are_scaled_by_the_return_spread() {
        let mut n = RewardNormalizer::new(1, 0.9);
        let scaled: Vec<f64> = (0..200).map(|_| n.scale(0, -10.0, false)).collect();
        // The discounted return approaches -100; its spread over the run sets the scale.
        let std = n.returns_rms.var.sqrt();
        assert!((scaled[199] - (-10.0 / (std * std + 1e-8).sqrt())).abs() < 1e-12);
        assert!(scaled[199].abs() < 10.0);
        n.scale(0, 1.0, true);
        assert_eq!(n.returns[0], 0.0);
    }
}
