//! The search on synthetic systems whose symmetries are known: a ring of masses (dihedral
//! times a sign flip), a particle in a square well (D4), and systems built to mislead it
//! (a near miss, a decoy that only the confirmation can refuse, a hidden entry).
//! `symrl-envs/tests/discover.rs` runs it on CartPole and Pendulum.

use super::*;
use std::collections::HashSet;
use std::time::Duration;

/// The order of the group the generators generate.
fn order(found: &Discovery) -> usize {
    found.group().expect("the generators close").group().order()
}

/// Masses on a ring, joined by springs, each pushed by its own force; an optional wall
/// pushes mass 0 back beyond `|x| > 0.8`.
#[derive(Clone)]
struct Masses {
    state: Vec<f64>,
    masses: Vec<f64>,
    springs: Vec<f64>,
    wall: bool,
}

impl Masses {
    fn ring(n: usize) -> Self {
        Masses {
            state: vec![0.0; 2 * n],
            masses: vec![1.0; n],
            springs: vec![2.0; n],
            wall: false,
        }
    }

    fn n(&self) -> usize {
        self.masses.len()
    }
}

impl Dynamics for Masses {
    type Error = std::convert::Infallible;

    fn state_len(&self) -> usize {
        2 * self.n()
    }

    fn action_spec(&self) -> ActionSpec {
        ActionSpec::Continuous {
            low: vec![-1.0; self.n()],
            high: vec![1.0; self.n()],
        }
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), Self::Error> {
        self.state = state.to_vec();
        Ok(())
    }

    /// Positions, velocities and the total energy of the springs.
    fn observe(&mut self) -> Result<Vec<f64>, Self::Error> {
        let n = self.n();
        let x = &self.state[..n];
        let energy: f64 = (0..n)
            .map(|i| self.springs[i] * (x[(i + 1) % n] - x[i]).powi(2))
            .sum();
        let mut obs = self.state.clone();
        obs.push(energy);
        Ok(obs)
    }

    fn step(&mut self, action: &Action) -> Result<Step, Self::Error> {
        let n = self.n();
        let u: Vec<f64> = match action {
            Action::Continuous(u) => u.iter().map(|f| f.clamp(-1.0, 1.0)).collect(),
            Action::Discrete(_) => vec![0.0; n],
        };
        let (x, v) = self.state.split_at(n);
        let mut force: Vec<f64> = (0..n).map(|i| u[i] - 0.5 * x[i].powi(3)).collect();
        for i in 0..n {
            let j = (i + 1) % n;
            let f = self.springs[i] * (x[j] - x[i]);
            force[i] += f;
            force[j] -= f;
        }
        if self.wall && x[0].abs() > 0.8 {
            force[0] -= 100.0 * (x[0].abs() - 0.8) * x[0].signum();
        }
        let dt = 0.05;
        let v2: Vec<f64> = (0..n)
            .map(|i| v[i] + dt * force[i] / self.masses[i])
            .collect();
        let x2: Vec<f64> = (0..n).map(|i| x[i] + dt * v2[i]).collect();
        let reward =
            -x2.iter().map(|a| a * a).sum::<f64>() - 0.01 * u.iter().map(|a| a * a).sum::<f64>();
        self.state = x2.into_iter().chain(v2).collect();
        let observation = self.observe()?;
        Ok(Step {
            state: self.state.clone(),
            observation,
            reward,
            terminated: self.state[..n].iter().any(|a| a.abs() > 3.0),
            truncated: false,
        })
    }
}

/// Checks that every generator maps positions and velocities of one mass to those of one
/// mass, with one sign, and the forces with them.
fn moves_masses_whole(found: &Discovery, n: usize) {
    for g in &found.generators {
        let (s, t) = (&g.tables.state, &g.tables.action);
        let ActionTable::Continuous(a) = t else {
            panic!("box actions")
        };
        for i in 0..n {
            let j = s.perm().apply(i);
            assert!(j < n, "a position maps to a position");
            assert_eq!(s.perm().apply(n + i), n + j, "its velocity follows");
            assert_eq!(s.signs()[i], s.signs()[n + i]);
            assert_eq!(a.perm().apply(i), j, "its force follows");
            assert_eq!(a.signs()[i], s.signs()[i]);
        }
    }
}

#[test]
fn a_ring_of_four_masses_has_the_symmetries_of_the_square_and_the_sign_flip() {
    let mut env = Masses::ring(4);
    let found = discover(&mut env, &Settings::default()).unwrap();
    assert!(found.complete);
    // D4 (the 8 maps of the ring) times the flip of every sign.
    assert_eq!(order(&found), 16);
    moves_masses_whole(&found, 4);
    assert!(found.near.is_empty(), "{:?}", found.near);
    for g in &found.generators {
        assert!(g.max_error <= 1e-6);
        // The spring energy (the last observation entry) is invariant.
        let o = &g.tables.observation;
        assert_eq!((o.perm().apply(8), o.signs()[8]), (8, 1.0));
    }
    // Few candidates: one per orbit and level, not one per element.
    assert!(found.confirmed <= 8, "{} confirmed", found.confirmed);
}

#[test]
fn a_stiffer_spring_leaves_its_own_symmetries_exact_and_the_rest_near() {
    let mut env = Masses::ring(3);
    env.springs[0] *= 1.01;
    let found = discover(&mut env, &Settings::default()).unwrap();
    // What keeps the spring between masses 0 and 1: their exchange and the sign flip.
    assert_eq!(order(&found), 4);
    moves_masses_whole(&found, 3);
    assert!(!found.near.is_empty());
    let exact: HashSet<Vec<usize>> = found
        .generators
        .iter()
        .map(|g| g.tables.state.perm().images()[..3].to_vec())
        .collect();
    for m in &found.near {
        assert!(m.max_error > 1e-6 && m.max_error < 0.05, "{}", m.max_error);
        let images = &m.tables.state.perm().images()[..3];
        // A near miss moves the stiff spring: it does not map {0, 1} onto itself.
        let keeps = |i: usize| images[i] < 2;
        assert!(!(keeps(0) && keeps(1)), "{images:?} keeps the stiff spring");
        assert!(!exact.contains(images));
        let worst = m.worst.as_ref().unwrap();
        assert!(worst.error == m.max_error && worst.error > 1e-6);
    }
}

#[test]
fn a_decoy_that_the_anchor_cannot_see_is_refused_by_the_dynamics() {
    // A wall for mass 0 beyond |x| > 0.8: near the anchor the two masses are alike, so the
    // exchange reaches confirmation; the wall breaks it far from the anchor.
    let mut env = Masses::ring(2);
    env.wall = true;
    let found = discover(&mut env, &Settings::default()).unwrap();
    assert_eq!(order(&found), 2, "only the sign flip");
    let flip = &found.generators[0].tables.state;
    assert_eq!(flip.perm().images(), [0, 1, 2, 3]);
    assert_eq!(flip.signs(), [-1.0; 4]);
    // The flip and the exchanges (with and without it) were confirmed; the exchanges failed
    // by far more than `near`.
    assert!(found.confirmed >= 3, "{} confirmed", found.confirmed);
    assert!(found.near.is_empty(), "{:?}", found.near);
    // Without the probes far from the anchor, the decoy passes: the confirmation is what
    // refuses it.
    let near_only = Settings {
        noise_scales: vec![0.1],
        excite_scales: Vec::new(),
        rollouts: 0,
        ..Settings::default()
    };
    let fooled = discover(&mut env, &near_only).unwrap();
    assert_eq!(order(&fooled), 4);
}

/// A particle in the well `x^4 + y^4 + x^2 y^2`, pushed by a force; it sees its position,
/// velocity, distance from the centre and `x y`.
struct Well {
    state: [f64; 4],
}

impl Dynamics for Well {
    type Error = std::convert::Infallible;

    fn state_len(&self) -> usize {
        4
    }

    fn action_spec(&self) -> ActionSpec {
        ActionSpec::Continuous {
            low: vec![-2.0; 2],
            high: vec![2.0; 2],
        }
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), Self::Error> {
        self.state.copy_from_slice(state);
        Ok(())
    }

    fn observe(&mut self) -> Result<Vec<f64>, Self::Error> {
        let [x, y, vx, vy] = self.state;
        Ok(vec![x, y, vx, vy, (x * x + y * y).sqrt(), x * y])
    }

    fn step(&mut self, action: &Action) -> Result<Step, Self::Error> {
        let Action::Continuous(u) = action else {
            unreachable!("box actions")
        };
        let [x, y, vx, vy] = self.state;
        let fx = u[0] - 4.0 * x.powi(3) - 2.0 * x * y * y;
        let fy = u[1] - 4.0 * y.powi(3) - 2.0 * y * x * x;
        let (vx, vy) = (vx + 0.05 * fx, vy + 0.05 * fy);
        self.state = [x + 0.05 * vx, y + 0.05 * vy, vx, vy];
        Ok(Step {
            state: self.state.to_vec(),
            observation: self.observe()?,
            reward: -(x * x + y * y),
            terminated: false,
            truncated: false,
        })
    }
}

#[test]
fn a_particle_in_a_square_well_has_the_symmetries_of_the_square() {
    let found = discover(&mut Well { state: [0.0; 4] }, &Settings::default()).unwrap();
    assert!(found.complete);
    // The 8 signed permutations of (x, y).
    assert_eq!(order(&found), 8);
    for g in &found.generators {
        let (s, o) = (&g.tables.state, &g.tables.observation);
        // The distance is invariant; x y changes sign exactly when one coordinate does.
        assert_eq!((o.perm().apply(4), o.signs()[4]), (4, 1.0));
        let xy_sign = s.signs()[0] * s.signs()[1];
        assert_eq!((o.perm().apply(5), o.signs()[5]), (5, xy_sign));
    }
}

#[test]
fn a_time_limit_stops_the_search_and_says_so() {
    let limit = Settings {
        time_limit: Some(Duration::ZERO),
        ..Settings::default()
    };
    let found = discover(&mut Masses::ring(4), &limit).unwrap();
    assert!(!found.complete);
    assert!(found.generators.is_empty());
    assert!(found.report(&Names::default()).contains("stopped early"));
}

#[test]
fn an_anchor_that_no_symmetry_fixes_hides_them_and_a_second_anchor_finds_them() {
    let mut env = Masses::ring(2);
    let off_axis = vec![0.3, 0.0, 0.0, 0.0];
    let off = Settings {
        anchors: vec![off_axis.clone()],
        ..Settings::default()
    };
    let found = discover(&mut env, &off).unwrap();
    assert_eq!(order(&found), 1);
    assert!(found
        .report(&Names::default())
        .contains("only the identity"));
    let both = Settings {
        anchors: vec![off_axis, vec![0.0; 4]],
        ..Settings::default()
    };
    // The exchange of the masses and the sign flip.
    assert_eq!(order(&discover(&mut env, &both).unwrap()), 4);
}

/// The ring of masses with a hidden entry: a state entry that decays on its own, that
/// nothing observes and nothing depends on.
struct Hidden(Masses);

impl Dynamics for Hidden {
    type Error = std::convert::Infallible;

    fn state_len(&self) -> usize {
        self.0.state_len() + 1
    }

    fn action_spec(&self) -> ActionSpec {
        self.0.action_spec()
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), Self::Error> {
        self.0.set_state(&state[1..])?;
        self.0.state.insert(0, state[0]);
        Ok(())
    }

    fn observe(&mut self) -> Result<Vec<f64>, Self::Error> {
        let hidden = self.0.state.remove(0);
        let obs = self.0.observe();
        self.0.state.insert(0, hidden);
        obs
    }

    fn step(&mut self, action: &Action) -> Result<Step, Self::Error> {
        let hidden = self.0.state.remove(0);
        let mut step = self.0.step(action)?;
        self.0.state.insert(0, 0.9 * hidden);
        step.state.insert(0, 0.9 * hidden);
        Ok(step)
    }
}

#[test]
fn a_symmetry_that_only_flips_a_hidden_entry_is_not_a_generator() {
    let found = discover(&mut Hidden(Masses::ring(2)), &Settings::default()).unwrap();
    // The exchange and the flip of the masses; the hidden entry's flip, which commutes
    // too, moves nothing an agent sees.
    assert_eq!(order(&found), 4);
    assert!(found
        .generators
        .iter()
        .all(|g| !is_identity(&g.tables.observation) || !g.tables.action.is_identity()));
}
