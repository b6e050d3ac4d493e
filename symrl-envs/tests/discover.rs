//! The symmetry search on symrl's CartPole and Pendulum (their `Dynamics`), on a CartPole
//! whose mirror is broken by one percent, and on bad input.

use symrl_core::discover::{
    discover, Action, ActionSpec, ActionTable, DiscoverError, Dynamics, Names, Part, Settings, Step,
};
use symrl_core::env::StatefulEnv;
use symrl_core::Permutation;
use symrl_envs::cartpole::{CartPole, Physics};
use symrl_envs::gymnasium::RecordError;
use symrl_envs::pendulum::Pendulum;

#[test]
fn cartpole_has_its_mirror() {
    let found = discover(&mut CartPole::new(), &Settings::default()).unwrap();
    assert!(found.complete);
    assert_eq!(found.generators.len(), 1);
    let mirror = &found.generators[0].tables;
    assert_eq!(mirror.state.perm().images(), [0, 1, 2, 3]);
    assert_eq!(mirror.state.signs(), [-1.0; 4]);
    assert_eq!(mirror.observation, mirror.state);
    assert_eq!(
        mirror.action,
        ActionTable::Discrete(Permutation::from_images(vec![1, 0]).unwrap())
    );
    assert_eq!(
        found.generators[0].max_error, 0.0,
        "CartPole commutes exactly"
    );
    assert!(found.near.is_empty());
    // The anchor's 2 * 4 perturbations and the probes each step both pushes.
    assert!(found.steps >= 2 * (1 + 8) + 2 * found.probe_states);
}

#[test]
fn pendulum_has_its_mirror() {
    let found = discover(&mut Pendulum::new(), &Settings::default()).unwrap();
    assert!(found.complete);
    assert_eq!(found.generators.len(), 1);
    let mirror = &found.generators[0].tables;
    assert_eq!(mirror.state.signs(), [-1.0, -1.0]);
    // cos theta stays, sin theta and the velocity change sign; so does the torque.
    assert_eq!(mirror.observation.perm().images(), [0, 1, 2]);
    assert_eq!(mirror.observation.signs(), [1.0, -1.0, -1.0]);
    let ActionTable::Continuous(torque) = &mirror.action else {
        panic!("a box")
    };
    assert_eq!(torque.signs(), [-1.0]);
    assert!(found.generators[0].max_error < 1e-12);
}

/// CartPole whose push to the right is 1% stronger than the push to the left.
struct Lopsided {
    inner: CartPole,
    left: Physics,
    right: Physics,
}

impl Dynamics for Lopsided {
    type Error = RecordError;

    fn state_len(&self) -> usize {
        4
    }

    fn action_spec(&self) -> ActionSpec {
        self.inner.action_spec()
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), Self::Error> {
        Dynamics::set_state(&mut self.inner, state)
    }

    fn observe(&mut self) -> Result<Vec<f64>, Self::Error> {
        Dynamics::observe(&mut self.inner)
    }

    fn step(&mut self, action: &Action) -> Result<Step, Self::Error> {
        let right = *action == Action::Discrete(1);
        let physics = if right { &self.right } else { &self.left };
        let state = StatefulEnv::state(&self.inner);
        let next = physics.step(&state, right);
        Dynamics::set_state(&mut self.inner, &next.values())?;
        Ok(Step {
            state: next.values().to_vec(),
            observation: Dynamics::observe(&mut self.inner)?,
            reward: 1.0,
            terminated: physics.fails(&next),
            truncated: false,
        })
    }
}

#[test]
fn a_mirror_broken_by_one_percent_is_a_near_miss_not_a_symmetry() {
    let right = Physics {
        force: 10.1,
        ..Physics::default()
    };
    let mut env = Lopsided {
        inner: CartPole::new(),
        left: Physics::default(),
        right,
    };
    let found = discover(&mut env, &Settings::default()).unwrap();
    assert!(found.generators.is_empty(), "only the identity commutes");
    assert_eq!(found.near.len(), 1, "{:?}", found.near);
    let m = &found.near[0];
    assert_eq!(m.tables.state.signs(), [-1.0; 4]);
    assert_eq!(
        m.tables.action,
        ActionTable::Discrete(Permutation::from_images(vec![1, 0]).unwrap())
    );
    assert!(m.max_error > 1e-4 && m.max_error < 0.05, "{}", m.max_error);
    let worst = m.worst.as_ref().unwrap();
    // The velocities show it, the cart's (1) or the pole's (3), after a push: in the state
    // and in the observation, which is the state in `f32`.
    assert!([Part::State, Part::Observation].contains(&worst.part));
    assert!([1, 3].contains(&worst.entry), "{worst:?}");
    assert!(worst.action.is_some());
    let report = found.report(&Names::default());
    assert!(report.contains("only the identity commutes"), "{report}");
    assert!(report.contains("near miss 1"), "{report}");
    assert!(report.contains("not a proof"), "{report}");
    // With `near` below its error, it is not reported at all.
    let strict = Settings {
        near: 1e-4,
        ..Settings::default()
    };
    assert!(discover(&mut env, &strict).unwrap().near.is_empty());
}

/// An environment whose observation turns NaN when the cart is right of 0.5.
struct Nan(CartPole);

impl Dynamics for Nan {
    type Error = RecordError;

    fn state_len(&self) -> usize {
        4
    }

    fn action_spec(&self) -> ActionSpec {
        self.0.action_spec()
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), Self::Error> {
        Dynamics::set_state(&mut self.0, state)
    }

    fn observe(&mut self) -> Result<Vec<f64>, Self::Error> {
        let mut obs = Dynamics::observe(&mut self.0)?;
        if obs[0] > 0.5 {
            obs[2] = f64::NAN;
        }
        Ok(obs)
    }

    fn step(&mut self, action: &Action) -> Result<Step, Self::Error> {
        let step = Dynamics::step(&mut self.0, action)?;
        let observation = self.observe()?;
        Ok(Step {
            observation,
            ..step
        })
    }
}

#[test]
fn bad_input_is_refused_with_what_is_wrong() {
    let err = discover(&mut Nan(CartPole::new()), &Settings::default()).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, DiscoverError::NotFinite(_)));
    assert!(text.contains("NaN in entry 2"), "{text}");
    let anchor = Settings {
        anchors: vec![vec![0.0; 4], vec![0.0; 3]],
        ..Settings::default()
    };
    let err = discover(&mut CartPole::new(), &anchor).unwrap_err();
    assert_eq!(err.to_string(), "the anchor has 3 entries, the state has 4");
    let bad = Settings {
        near: f64::NAN,
        ..Settings::default()
    };
    let err = discover(&mut CartPole::new(), &bad).unwrap_err();
    assert!(err.to_string().starts_with("near is NaN"), "{err}");
    // The environment's own error comes back unchanged.
    let err = Dynamics::set_state(&mut CartPole::new(), &[0.0; 5]).unwrap_err();
    assert!(err.to_string().contains("4 values, not 5"), "{err}");
}
