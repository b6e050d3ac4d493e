//! What the search measures before it looks for candidates: the responses at the anchor,
//! and the probe states with their steps, on which every candidate is confirmed.

use super::driver::Driver;
use super::dynamics::{Action, ActionSpec, Dynamics, Step};
use super::{DiscoverError, Settings};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// The anchor, a state that every symmetry the search looks for maps to itself, and the
/// steps from it and from its perturbations.
pub(crate) struct Anchor {
    /// The anchor state.
    pub state: Vec<f64>,
    /// The step from the anchor with each anchor action (every discrete action, or the
    /// box's centre).
    pub base: Vec<Step>,
    /// `state_responses[j][0][α]` (`[1]`): the step from the anchor with entry `j` raised
    /// (lowered) by the perturbation, with anchor action `α`.
    pub state_responses: Vec<[Vec<Step>; 2]>,
    /// For a box: `action_responses[k][0]` (`[1]`): the step from the anchor with entry
    /// `k` of the anchor action raised (lowered).
    pub action_responses: Vec<[Step; 2]>,
}

impl Anchor {
    /// Steps from the anchor and from each of its perturbations.
    ///
    /// # Errors
    /// When the environment fails or returns a value that is not finite.
    pub fn measure<D: Dynamics>(
        driver: &mut Driver<'_, D>,
        state: Vec<f64>,
        settings: &Settings,
    ) -> Result<Self, DiscoverError<D::Error>> {
        let delta = settings.perturbation;
        let (actions, centre) = match driver.spec().clone() {
            ActionSpec::Discrete(n) => ((0..n).map(Action::Discrete).collect(), None),
            ActionSpec::Continuous { low, high } => {
                let centre: Vec<f64> = finite_box(&low, &high)
                    .map(|(l, h)| (l + h) / 2.0)
                    .collect();
                (vec![Action::Continuous(centre.clone())], Some(centre))
            }
        };
        let steps_from = |driver: &mut Driver<'_, D>, s: &[f64]| {
            actions
                .iter()
                .map(|a| driver.step_from(s, a))
                .collect::<Result<Vec<_>, _>>()
        };
        let base = steps_from(driver, &state)?;
        let mut state_responses = Vec::with_capacity(state.len());
        for j in 0..state.len() {
            let mut up = state.clone();
            up[j] += delta;
            let mut down = state.clone();
            down[j] -= delta;
            state_responses.push([steps_from(driver, &up)?, steps_from(driver, &down)?]);
        }
        let mut action_responses = Vec::new();
        if let (Some(centre), ActionSpec::Continuous { low, high }) =
            (centre, driver.spec().clone())
        {
            let action_delta = action_perturbation(&low, &high);
            for k in 0..centre.len() {
                let mut up = centre.clone();
                up[k] += action_delta;
                let mut down = centre.clone();
                down[k] -= action_delta;
                action_responses.push([
                    driver.step_from(&state, &Action::Continuous(up))?,
                    driver.step_from(&state, &Action::Continuous(down))?,
                ]);
            }
        }
        Ok(Anchor {
            state,
            base,
            state_responses,
            action_responses,
        })
    }

    /// The largest magnitude of a state entry at the anchor or after a step from it: the
    /// scale of the state's rounding.
    pub fn state_scale(&self) -> f64 {
        let after = self.base.iter().flat_map(|s| s.state.iter());
        self.state
            .iter()
            .chain(after)
            .fold(0.0, |m, x| m.max(x.abs()))
    }

    /// The largest magnitude of a reward from the anchor.
    pub fn reward_scale(&self) -> f64 {
        self.base.iter().fold(0.0, |m, s| m.max(s.reward.abs()))
    }
}

/// Half the smallest finite half-width of the box (the whole unit where no bound is
/// finite): the perturbation of the anchor action, the same for every entry so that a
/// permutation of the entries maps perturbations onto perturbations.
fn action_perturbation(low: &[f64], high: &[f64]) -> f64 {
    let half = low
        .iter()
        .zip(high)
        .filter(|(l, h)| l.is_finite() && h.is_finite() && h > l)
        .map(|(l, h)| (h - l) / 2.0)
        .fold(f64::INFINITY, f64::min);
    if half.is_finite() {
        half / 2.0
    } else {
        1.0
    }
}

/// The bounds with every infinite one replaced by `-1` or `1`.
fn finite_box<'a>(low: &'a [f64], high: &'a [f64]) -> impl Iterator<Item = (f64, f64)> + 'a {
    low.iter().zip(high).map(|(&l, &h)| {
        (
            if l.is_finite() { l } else { -1.0 },
            if h.is_finite() { h } else { 1.0 },
        )
    })
}

/// The states every candidate is confirmed on, the probe actions, and the steps of the
/// identity from them.
pub(crate) struct Probes {
    /// The probe states.
    pub states: Vec<Vec<f64>>,
    /// The probe actions, tried from every state.
    pub actions: Vec<Action>,
    /// The observation of each state.
    pub observations: Vec<Vec<f64>>,
    /// `steps[k][a]`: the step from state `k` with action `a`.
    pub steps: Vec<Vec<Step>>,
}

impl Probes {
    /// The anchor, the states along seeded rollouts from the environment's own starts
    /// (or from near the anchor), states drawn around the anchor at several scales, and
    /// more at larger scales while some observation entry is the same in every state.
    ///
    /// # Errors
    /// When the environment fails or returns a value that is not finite.
    pub fn collect<D: Dynamics>(
        driver: &mut Driver<'_, D>,
        anchor: &[f64],
        settings: &Settings,
    ) -> Result<Self, DiscoverError<D::Error>> {
        let mut rng = StdRng::seed_from_u64(settings.seed);
        let spec = driver.spec().clone();
        let mut states = vec![anchor.to_vec()];
        for r in 0..settings.rollouts {
            let seed = settings.seed.wrapping_mul(1_000_003).wrapping_add(r as u64);
            let mut state = match driver.reset(seed)? {
                Some(start) => start,
                None => around(anchor, 0.05, &mut rng),
            };
            states.push(state.clone());
            for _ in 0..settings.rollout_steps {
                let step = driver.step_from(&state, &random_action(&spec, &mut rng))?;
                state = step.state;
                states.push(state.clone());
                if step.terminated || step.truncated {
                    break;
                }
            }
        }
        for &scale in &settings.noise_scales {
            for _ in 0..settings.states_per_scale {
                states.push(around(anchor, scale, &mut rng));
            }
        }
        let actions = probe_actions(&spec, &mut rng);
        let mut probes = Probes {
            states: Vec::new(),
            actions,
            observations: Vec::new(),
            steps: Vec::new(),
        };
        probes.extend(driver, states)?;
        for &scale in &settings.excite_scales {
            if probes.unexcited().is_empty() {
                break;
            }
            let more = (0..settings.states_per_scale)
                .map(|_| around(anchor, scale, &mut rng))
                .collect();
            probes.extend(driver, more)?;
        }
        Ok(probes)
    }

    /// Adds `states`, observing and stepping each.
    fn extend<D: Dynamics>(
        &mut self,
        driver: &mut Driver<'_, D>,
        states: Vec<Vec<f64>>,
    ) -> Result<(), DiscoverError<D::Error>> {
        for s in states {
            self.observations.push(driver.observe_at(&s)?);
            let steps = self
                .actions
                .iter()
                .map(|a| driver.step_from(&s, a))
                .collect::<Result<Vec<_>, _>>()?;
            self.steps.push(steps);
            self.states.push(s);
        }
        Ok(())
    }

    /// The observation entries that take one value in every observation the probes saw.
    pub fn unexcited(&self) -> Vec<usize> {
        let Some(first) = self.observations.first() else {
            return Vec::new();
        };
        let rows = || {
            self.observations
                .iter()
                .chain(self.steps.iter().flatten().map(|s| &s.observation))
        };
        (0..first.len())
            .filter(|&i| rows().all(|row| row[i] == first[i]))
            .collect()
    }
}

/// `anchor` plus independent normal noise of standard deviation `scale` on every entry.
fn around(anchor: &[f64], scale: f64, rng: &mut StdRng) -> Vec<f64> {
    anchor.iter().map(|x| x + scale * normal(rng)).collect()
}

/// A standard normal draw (Box-Muller).
fn normal(rng: &mut StdRng) -> f64 {
    let u: f64 = 1.0 - rng.gen::<f64>();
    let v: f64 = rng.gen();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// A uniform discrete action, or a uniform point of the box (normal where unbounded).
fn random_action(spec: &ActionSpec, rng: &mut StdRng) -> Action {
    match spec {
        ActionSpec::Discrete(n) => Action::Discrete(rng.gen_range(0..*n)),
        ActionSpec::Continuous { low, high } => Action::Continuous(
            low.iter()
                .zip(high)
                .map(|(&l, &h)| {
                    if l.is_finite() && h.is_finite() && h > l {
                        rng.gen_range(l..=h)
                    } else {
                        normal(rng)
                    }
                })
                .collect(),
        ),
    }
}

/// Every discrete action; of a box, [`box_probe_points`](crate::space::box_probe_points)
/// (infinite bounds read as `-1` and `1`) and two uniform draws.
fn probe_actions(spec: &ActionSpec, rng: &mut StdRng) -> Vec<Action> {
    match spec {
        ActionSpec::Discrete(n) => (0..*n).map(Action::Discrete).collect(),
        ActionSpec::Continuous { low, high } => {
            let (l, h): (Vec<f32>, Vec<f32>) = finite_box(low, high)
                .map(|(l, h)| (l as f32, h as f32))
                .unzip();
            let points = crate::space::box_probe_points(&l, &h)
                .into_iter()
                .map(|p| Action::Continuous(p.into_iter().map(f64::from).collect()));
            let draws: Vec<Action> = (0..2).map(|_| random_action(spec, rng)).collect();
            points.chain(draws).collect()
        }
    }
}
