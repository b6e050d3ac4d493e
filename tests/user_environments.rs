//! Four environments written the way a user outside the project writes them, against the
//! public API only: a continuous point-mass reacher under `D4` (float 2-vectors), three
//! identical bins under `Sym<3>` with a state-dependent mask, a lamp ring under a
//! user-defined cyclic group `C3` with a generic `#[act(with = ..)]` function, and a
//! quadruped under its two mirrors, a group generated at run time from tables. Each goes
//! through the derives, the law checks, `check_symmetry` (which catches asymmetries planted
//! off every axis the old probes lay on), a short ensemble training, the evaluation of a
//! heuristic beside the agent, and an exact resume through a checkpoint.

mod common;

use common::quadruped::{self, Lift, QuadObs, Quadruped, K4};
use common::thrust::Thrust;
use rand::rngs::StdRng;
use rand::{Rng, RngCore, SeedableRng};
use std::fmt::Debug;
use std::path::PathBuf;
use symrl::dfdx::nn::{LoadFromSafetensors, SaveToSafetensors};
use symrl::dfdx::prelude::*;
use symrl::env::{check_symmetry, check_symmetry_with, Env, EpisodeStats, StatefulEnv, Transition};
use symrl::laws;
use symrl::model::{mlp_io, Observation};
use symrl::nn::{GaussianHead, Mlp, MlpConfig};
use symrl::ppo::{
    self, checkpoint, evaluate_policy, ActionChoice, ActorCritic, AgentKind, NetsOf, PpoConfig,
    Task, Trainer, TrainerOf,
};
use symrl::prelude::*;
use symrl::space::{ActionSpace, Unmasked};

// ---------------------------------------------------------------- the reacher, under D4

/// A force in the plane, `[east, south]`, clipped by the environment to the unit disc.
#[derive(Clone, Copy, Debug, PartialEq, GroupAction)]
struct Force {
    #[rotate(vector)]
    force: [f32; 2],
}

impl BoxAction for Force {
    fn dim() -> usize {
        2
    }
    fn low() -> Vec<f32> {
        vec![-1.0; 2]
    }
    fn high() -> Vec<f32> {
        vec![1.0; 2]
    }
    fn to_vec(&self) -> Vec<f32> {
        self.force.to_vec()
    }
    fn from_slice(v: &[f32]) -> Option<Self> {
        Some(Force {
            force: v.try_into().ok()?,
        })
    }
}
symrl::continuous_action!(Force);

/// Positions relative to the centre of the square `[-1, 1]^2`: vectors.
#[derive(Clone, Debug, PartialEq, GroupAction)]
struct ReacherState {
    #[rotate(vector)]
    pos: [f64; 2],
    #[rotate(vector)]
    vel: [f64; 2],
    #[rotate(vector)]
    goal: [f64; 2],
    /// Part of the state, so that `check_symmetry` exercises the time limit.
    steps: u32,
}

#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct ReacherObs {
    #[rotate(vector)]
    pos: [f32; 2],
    #[rotate(vector)]
    vel: [f32; 2],
    #[rotate(vector)]
    to_goal: [f32; 2],
}

/// A planted mistake in the reacher's dynamics.
#[derive(Clone, Copy, Debug, PartialEq)]
enum ReacherBug {
    None,
    /// The norm of the force clip written `x*x + x*x`: wrong only where `|x| != |y|`.
    Norm,
    /// A drift east whenever the force points "more east than north or south", with the
    /// `abs` forgotten on `x`: wrong only where `|x| != |y|`, and only under mirrors of `x`.
    EastDrift,
}

const REACHER_STEPS: u32 = 40;

#[derive(Clone, Debug)]
struct Reacher {
    state: ReacherState,
    bug: ReacherBug,
    total: f64,
}

impl Reacher {
    fn new(bug: ReacherBug) -> Self {
        Reacher {
            state: ReacherState {
                pos: [0.0; 2],
                vel: [0.0; 2],
                goal: [0.5, 0.5],
                steps: 0,
            },
            bug,
            total: 0.0,
        }
    }

    fn distance(&self) -> f64 {
        let [x, y] = self.state.pos;
        let [gx, gy] = self.state.goal;
        ((x - gx) * (x - gx) + (y - gy) * (y - gy)).sqrt()
    }
}

impl Env for Reacher {
    type Obs = ReacherObs;
    type Action = Force;

    fn reset(&mut self, rng: &mut dyn RngCore) {
        let mut point = || [rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)];
        self.state = ReacherState {
            pos: point(),
            vel: [0.0; 2],
            goal: point(),
            steps: 0,
        };
        self.total = 0.0;
    }

    fn step(&mut self, action: Force) -> Transition {
        let [fx, fy] = action.force.map(f64::from);
        let norm = match self.bug {
            ReacherBug::Norm => (fx * fx + fx * fx).sqrt(),
            _ => (fx * fx + fy * fy).sqrt(),
        };
        let scale = if norm > 1.0 { 1.0 / norm } else { 1.0 };
        let mut force = [fx * scale, fy * scale];
        if self.bug == ReacherBug::EastDrift && fx > fy.abs() {
            force[0] += 0.05;
        }
        let s = &mut self.state;
        for ((v, p), f) in s.vel.iter_mut().zip(&mut s.pos).zip(force) {
            *v = 0.8 * *v + 0.2 * f;
            *p = (*p + 0.2 * *v).clamp(-1.0, 1.0);
        }
        s.steps += 1;
        let distance = self.distance();
        let reward = -distance;
        self.total += reward;
        Transition {
            reward,
            terminated: distance < 0.05,
            truncated: self.state.steps >= REACHER_STEPS,
        }
    }

    fn observe(&self) -> ReacherObs {
        let f = |v: [f64; 2]| v.map(|x| x as f32);
        let s = &self.state;
        ReacherObs {
            pos: f(s.pos),
            vel: f(s.vel),
            to_goal: f([s.goal[0] - s.pos[0], s.goal[1] - s.pos[1]]),
        }
    }

    fn action_mask(&self) -> Unmasked {
        Unmasked
    }

    fn stats(&self) -> EpisodeStats {
        EpisodeStats {
            steps: self.state.steps,
            total_reward: self.total,
            solved: self.distance() < 0.05,
            progress: 0.0,
        }
    }
}

impl StatefulEnv for Reacher {
    type State = ReacherState;
    fn state(&self) -> ReacherState {
        self.state.clone()
    }
    fn set_state(&mut self, state: &ReacherState) {
        self.state = state.clone();
        self.total = 0.0;
    }
}

/// Push towards the goal with full force.
fn towards_goal(obs: &ReacherObs, _mask: &Unmasked) -> Force {
    let [dx, dy] = obs.to_goal;
    let n = (dx * dx + dy * dy).sqrt().max(1e-6);
    Force {
        force: [dx / n, dy / n],
    }
}

/// Random states of an environment, `n` of them, drawn by its own `reset` and moved on by a
/// few random steps.
fn states<E: StatefulEnv>(
    env: &mut E,
    n: usize,
    act: impl Fn(&mut StdRng) -> E::Action,
) -> Vec<E::State> {
    let mut rng = StdRng::seed_from_u64(7);
    (0..n)
        .map(|_| {
            env.reset(&mut rng);
            for _ in 0..rng.gen_range(0..4) {
                if env.step(act(&mut rng)).done() {
                    break;
                }
            }
            env.state()
        })
        .collect()
}

fn random_force(rng: &mut StdRng) -> Force {
    Force {
        force: [rng.gen_range(-1.5..1.5), rng.gen_range(-1.5..1.5)],
    }
}

/// The probes the symmetry check used to step with: the corners, the centre, the two points
/// beyond the bounds and `[-0.2, 0.2]`, all on a diagonal of the square.
fn diagonal_forces() -> Vec<Force> {
    [
        [-1.0, -1.0],
        [1.0, 1.0],
        [0.0, 0.0],
        [-0.2, 0.2],
        [-2.0, -2.0],
        [2.0, 2.0],
    ]
    .map(|force| Force { force })
    .to_vec()
}

#[test]
fn the_reacher_s_types_obey_the_laws_and_its_force_is_a_signed_permutation() {
    let obs = ReacherObs {
        pos: [0.25, -0.5],
        vel: [0.125, 0.75],
        to_goal: [-1.0, 0.5],
    };
    laws::check_action::<D4, _>(&obs).unwrap();
    laws::check_action::<D4, _>(&Force { force: [0.3, -0.7] }).unwrap();
    // A quarter turn counter-clockwise as displayed: east becomes north (`-y`).
    assert_eq!(
        Force { force: [1.0, 0.0] }.act(D4::rotation(1)).force,
        [0.0, -1.0]
    );
    for &g in D4::elements() {
        let rho = symrl::action::SignedPermutation::of_actions::<D4, Force>(g).unwrap();
        assert_eq!(
            rho.apply(&[0.5, 0.25]),
            Force { force: [0.5, 0.25] }.act(g).to_vec()
        );
    }
    // Sized from the observation, no batch by hand.
    assert_eq!(mlp_io(&obs, 4).unwrap().inputs, 6);
}

#[test]
fn check_symmetry_passes_the_reacher_and_catches_mistakes_off_the_diagonals() {
    let mut env = Reacher::new(ReacherBug::None);
    let all = states(&mut env, 64, random_force);
    for state in &all {
        check_symmetry::<D4, _>(&mut env, state).unwrap();
    }
    // The clip's norm typo: invisible on the diagonals, caught under D4 (and its diagonal
    // mirror), never under the mirror of x (it is symmetric there).
    let mut typo = Reacher::new(ReacherBug::Norm);
    for state in &all {
        check_symmetry_with::<D4, _>(&mut typo, state, &diagonal_forces()).unwrap();
        check_symmetry::<FlipX, _>(&mut typo, state).unwrap();
    }
    let caught = all
        .iter()
        .filter(|s| check_symmetry::<D4, _>(&mut typo, s).is_err())
        .count();
    assert_eq!(
        caught,
        all.len(),
        "the norm typo is caught from every state"
    );
    let err = check_symmetry::<FlipDiagonal, _>(&mut typo, &all[0]).unwrap_err();
    assert_eq!(err.law, "step equivariance", "{err}");
    // The forgotten `abs`: invisible on the diagonals, caught under the mirror of x.
    let mut drift = Reacher::new(ReacherBug::EastDrift);
    for state in &all {
        check_symmetry_with::<FlipX, _>(&mut drift, state, &diagonal_forces()).unwrap();
        assert!(check_symmetry::<FlipX, _>(&mut drift, state).is_err());
    }
}

// ------------------------------------------------- three identical bins, under Sym<3>

#[derive(Clone, Debug, PartialEq, GroupAction)]
struct BinsState {
    #[act(permute)]
    fill: [u8; 3],
    steps: u32,
}

/// Put the arriving item into a bin, or let it pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, GroupAction, DiscreteAction)]
#[permute(actions)]
enum Put {
    #[entry(0)]
    Bin0,
    #[entry(1)]
    Bin1,
    #[entry(2)]
    Bin2,
    Pass,
}

/// A feature struct of its own, written into the observation's features in place.
#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct Clock {
    steps_left: f32,
}

#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct BinsObs {
    #[act(permute)]
    fill: [f32; 3],
    #[act(nested)]
    clock: Clock,
}

const BIN_SIZE: u8 = 3;
const BINS_STEPS: u32 = 12;

#[derive(Clone, Debug)]
struct Bins {
    state: BinsState,
    /// A planted mistake: the third bin is never masked, however full.
    leaky_mask: bool,
    total: f64,
}

impl Bins {
    fn new(leaky_mask: bool) -> Self {
        Bins {
            state: BinsState {
                fill: [0; 3],
                steps: 0,
            },
            leaky_mask,
            total: 0.0,
        }
    }
}

impl Env for Bins {
    type Obs = BinsObs;
    type Action = Put;

    fn reset(&mut self, rng: &mut dyn RngCore) {
        self.state = BinsState {
            fill: [0; 3].map(|_| rng.gen_range(0..BIN_SIZE)),
            steps: 0,
        };
        self.total = 0.0;
    }

    fn step(&mut self, action: Put) -> Transition {
        let reward = match action {
            Put::Pass => -0.5,
            bin => {
                let fill = &mut self.state.fill[bin.index()];
                // Emptier bins are better.
                let reward = 1.0 - 0.4 * f64::from(*fill);
                *fill = (*fill + 1).min(BIN_SIZE);
                reward
            }
        };
        self.state.steps += 1;
        self.total += reward;
        Transition {
            reward,
            terminated: self.state.fill.iter().all(|&f| f == BIN_SIZE),
            truncated: self.state.steps >= BINS_STEPS,
        }
    }

    fn observe(&self) -> BinsObs {
        BinsObs {
            fill: self.state.fill.map(f32::from),
            clock: Clock {
                steps_left: (BINS_STEPS - self.state.steps) as f32,
            },
        }
    }

    fn action_mask(&self) -> ActionMask<Put> {
        ActionMask::from_fn(|a| match a {
            Put::Pass => true,
            Put::Bin2 if self.leaky_mask => true,
            bin => self.state.fill[bin.index()] < BIN_SIZE,
        })
    }

    fn stats(&self) -> EpisodeStats {
        EpisodeStats {
            steps: self.state.steps,
            total_reward: self.total,
            solved: false,
            progress: 0.0,
        }
    }
}

impl StatefulEnv for Bins {
    type State = BinsState;
    fn state(&self) -> BinsState {
        self.state.clone()
    }
    fn set_state(&mut self, state: &BinsState) {
        self.state = state.clone();
        self.total = 0.0;
    }
}

/// The emptiest allowed bin.
fn emptiest(obs: &BinsObs, mask: &ActionMask<Put>) -> Put {
    [Put::Bin0, Put::Bin1, Put::Bin2]
        .into_iter()
        .filter(|&b| mask.allows(b))
        .min_by(|a, b| obs.fill[a.index()].total_cmp(&obs.fill[b.index()]))
        .unwrap_or(Put::Pass)
}

#[test]
fn the_bins_obey_the_laws_and_check_symmetry_catches_the_leaky_mask() {
    laws::check_permuting::<Sym<3>>(3).unwrap();
    laws::check_discrete_action::<Sym<3>, Put>().unwrap();
    let obs = BinsObs {
        fill: [0.0, 1.0, 3.0],
        clock: Clock { steps_left: 5.0 },
    };
    laws::check_action::<Sym<3>, _>(&obs).unwrap();
    // The nested clock is written in place, after the fill.
    let input = obs.input(&Cpu::default()).unwrap();
    assert_eq!(input.as_vec(), vec![0.0, 1.0, 3.0, 5.0]);
    let mut env = Bins::new(false);
    let all = states(&mut env, 64, |rng| {
        Put::from_index(rng.gen_range(0..4)).unwrap()
    });
    for state in &all {
        check_symmetry::<Sym<3>, _>(&mut env, state).unwrap();
    }
    let full = BinsState {
        fill: [BIN_SIZE, 0, 1],
        steps: 0,
    };
    let err = check_symmetry::<Sym<3>, _>(&mut Bins::new(true), &full).unwrap_err();
    assert_eq!(err.law, "mask equivariance", "{err}");
}

// ------------------------------------------- three thrusters: a 3-D box under Sym<3>
// (`Thrust`, the action, is in `common::thrust`)

#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct Speeds {
    #[act(permute)]
    speeds: [f32; 3],
}

/// Three identical carts pushed by their thrusters; `third_dead_zone` plants a mistake in
/// the third component only (a dead zone for weak thrusts, on the third thruster alone).
#[derive(Clone, Debug)]
struct Carts {
    speeds: [f32; 3],
    third_dead_zone: bool,
}

impl Env for Carts {
    type Obs = Speeds;
    type Action = Thrust;
    fn reset(&mut self, rng: &mut dyn RngCore) {
        self.speeds = [0.0; 3].map(|_| rng.gen_range(-1.0..1.0));
    }
    fn step(&mut self, action: Thrust) -> Transition {
        for (i, f) in Thrust::clip(&action.to_vec()).into_iter().enumerate() {
            let f = if self.third_dead_zone && i == 2 && f.abs() < 0.28 {
                0.0
            } else {
                f
            };
            self.speeds[i] += 0.1 * f;
        }
        Transition {
            // The largest speed: exact under any order of the carts.
            reward: -f64::from(self.speeds.iter().fold(0.0f32, |m, s| m.max(s.abs()))),
            terminated: false,
            truncated: false,
        }
    }
    fn observe(&self) -> Speeds {
        Speeds {
            speeds: self.speeds,
        }
    }
    fn action_mask(&self) -> Unmasked {
        Unmasked
    }
    fn stats(&self) -> EpisodeStats {
        EpisodeStats::default()
    }
}

impl StatefulEnv for Carts {
    type State = Speeds;
    fn state(&self) -> Speeds {
        self.observe()
    }
    fn set_state(&mut self, state: &Speeds) {
        self.speeds = state.speeds;
    }
}

#[test]
fn check_symmetry_catches_an_asymmetry_in_the_third_component_of_a_box() {
    let state = Speeds {
        speeds: [0.5, -0.25, 0.125],
    };
    let carts = |third_dead_zone| Carts {
        speeds: [0.0; 3],
        third_dead_zone,
    };
    check_symmetry::<Sym<3>, _>(&mut carts(false), &state).unwrap();
    // The old probes: equal components, or `[-0.3, 0, 0.3]`: never a weak thrust.
    let old: Vec<Thrust> = [
        [-1.0; 3],
        [1.0; 3],
        [0.0; 3],
        [-0.3, 0.0, 0.3],
        [-2.0; 3],
        [2.0; 3],
    ]
    .map(|forces| Thrust { forces })
    .to_vec();
    check_symmetry_with::<Sym<3>, _>(&mut carts(true), &state, &old).unwrap();
    let err = check_symmetry::<Sym<3>, _>(&mut carts(true), &state).unwrap_err();
    assert_eq!(err.law, "step equivariance", "{err}");
    // Under the mirror (reversing the carts) too: the third cart becomes the first.
    assert!(check_symmetry::<Mirror, _>(&mut carts(true), &state).is_err());
}

// ------------------------------------------- a lamp ring, under a group of the user's

/// The rotations of a triangle: `C3(k)` turns by `k` thirds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct C3(u8);

impl Group for C3 {
    fn elements() -> &'static [C3] {
        &[C3(0), C3(1), C3(2)]
    }
    fn identity() -> C3 {
        C3(0)
    }
    fn compose(self, other: C3) -> C3 {
        C3((self.0 + other.0) % 3)
    }
    fn inverse(self) -> C3 {
        C3((3 - self.0) % 3)
    }
}

/// A turn moves the entries of a sequence cyclically.
impl Permuting for C3 {
    fn entry(self, index: usize, len: usize) -> usize {
        (index + usize::from(self.0)) % len
    }
}

/// A position on a ring of three cells, moved by any permuting group.
fn around<G: Permuting>(at: &usize, g: G) -> usize {
    g.entry(*at, 3)
}

#[derive(Clone, Debug, PartialEq, GroupAction)]
struct RingState {
    #[act(with = around, bound = Permuting)]
    at: usize,
    #[act(permute)]
    lamps: [bool; 3],
    steps: u32,
}

/// Step on around the ring, or toggle the lamp here: both commute with the turns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, GroupAction, DiscreteAction)]
enum Switch {
    Next,
    Toggle,
}

#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct RingObs {
    #[act(permute)]
    here: [f32; 3],
    #[act(permute)]
    lamps: [f32; 3],
}

const RING_STEPS: u32 = 10;

#[derive(Clone, Debug)]
struct Ring {
    state: RingState,
    total: f64,
}

impl Ring {
    fn new() -> Self {
        Ring {
            state: RingState {
                at: 0,
                lamps: [false; 3],
                steps: 0,
            },
            total: 0.0,
        }
    }
}

impl Env for Ring {
    type Obs = RingObs;
    type Action = Switch;
    fn reset(&mut self, rng: &mut dyn RngCore) {
        self.state = RingState {
            at: rng.gen_range(0..3),
            lamps: [false; 3].map(|_| rng.gen()),
            steps: 0,
        };
        self.total = 0.0;
    }
    fn step(&mut self, action: Switch) -> Transition {
        let s = &mut self.state;
        let reward = match action {
            Switch::Next => {
                s.at = (s.at + 1) % 3;
                -0.1
            }
            Switch::Toggle => {
                s.lamps[s.at] = !s.lamps[s.at];
                if s.lamps[s.at] {
                    1.0
                } else {
                    -1.0
                }
            }
        };
        s.steps += 1;
        self.total += reward;
        Transition {
            reward,
            terminated: s.lamps.iter().all(|&l| l),
            truncated: s.steps >= RING_STEPS,
        }
    }
    fn observe(&self) -> RingObs {
        let mut here = [0.0; 3];
        here[self.state.at] = 1.0;
        RingObs {
            here,
            lamps: self.state.lamps.map(|l| f32::from(u8::from(l))),
        }
    }
    fn action_mask(&self) -> ActionMask<Switch> {
        ActionMask::all_allowed()
    }
    fn stats(&self) -> EpisodeStats {
        EpisodeStats {
            steps: self.state.steps,
            total_reward: self.total,
            solved: self.state.lamps.iter().all(|&l| l),
            progress: 0.0,
        }
    }
}

impl StatefulEnv for Ring {
    type State = RingState;
    fn state(&self) -> RingState {
        self.state.clone()
    }
    fn set_state(&mut self, state: &RingState) {
        self.state = state.clone();
        self.total = 0.0;
    }
}

/// Light the lamp here if it is off, else move on.
fn light_up(obs: &RingObs, _mask: &ActionMask<Switch>) -> Switch {
    let here = obs.here.iter().position(|&h| h == 1.0).unwrap();
    if obs.lamps[here] == 0.0 {
        Switch::Toggle
    } else {
        Switch::Next
    }
}

#[test]
fn a_user_group_with_a_generic_with_function_obeys_the_laws_and_the_ring_is_symmetric() {
    laws::check_group::<C3>().unwrap();
    laws::check_permuting::<C3>(3).unwrap();
    let state = RingState {
        at: 2,
        lamps: [true, false, false],
        steps: 3,
    };
    laws::check_action::<C3, _>(&state).unwrap();
    // The same generic function serves `Sym<3>` too, through the bound.
    laws::check_action::<Sym<3>, _>(&state).unwrap();
    assert_eq!(state.act(C3(1)).at, 0);
    assert_eq!(state.act(C3(1)).lamps, [false, true, false]);
    let mut env = Ring::new();
    for state in states(&mut env, 64, |rng| {
        Switch::from_index(rng.gen_range(0..2)).unwrap()
    }) {
        check_symmetry::<C3, _>(&mut env, &state).unwrap();
    }
    // Stepping on is a turn one way round: the reflections of `Sym<3>` do not commute.
    assert!(check_symmetry::<Sym<3>, _>(&mut env, &state).is_err());
}

// ------------------------------------------------------ training, evaluation, resume

fn tiny_config(total_steps: u64) -> PpoConfig {
    PpoConfig {
        num_envs: 4,
        rollout_steps: 128,
        epochs: 2,
        batch_size: 64,
        ..PpoConfig::classic_control(total_steps)
    }
}

fn mlp(dev: &Cpu, obs: &impl Observation<Input = symrl::tensor::Tensor2>, outputs: usize) -> Mlp {
    let config = MlpConfig {
        hidden: vec![32, 32],
        ..MlpConfig::default()
    };
    Mlp::new(dev, &config, mlp_io(obs, outputs).unwrap())
}

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("symrl-user-{name}-{}", std::process::id()))
}

/// Trains `nets` for two iterations, checkpoints, trains on, and checks that a run resumed
/// from the checkpoint into networks of another seed continues exactly; returns the
/// trainer.
fn train_and_resume<T>(
    name: &str,
    nets: impl Fn(u64) -> NetsOf<T>,
    envs: impl Fn() -> Vec<T::Env>,
    iterations: usize,
) -> TrainerOf<T>
where
    T: Task<
        Actor: SaveToSafetensors<f32, Cpu> + LoadFromSafetensors<f32, Cpu>,
        Critic: SaveToSafetensors<f32, Cpu> + LoadFromSafetensors<f32, Cpu>,
    >,
{
    let config = tiny_config(128 * (iterations as u64 + 1));
    let mut trainer = TrainerOf::<T>::new(config.clone(), nets(1), envs(), 1).unwrap();
    for _ in 0..iterations {
        trainer.iterate().unwrap();
    }
    let dir = scratch(name);
    let ckpt = checkpoint::save(&dir, trainer.nets(), &trainer.state(), &name, 1).unwrap();
    let mut loaded = nets(99);
    checkpoint::load_nets(&ckpt, &mut loaded).unwrap();
    let state = checkpoint::read_state(&ckpt).unwrap();
    assert_eq!(state, trainer.state());
    let mut resumed = TrainerOf::<T>::restore(config, loaded, envs(), state).unwrap();
    let (a, b) = (trainer.iterate().unwrap(), resumed.iterate().unwrap());
    assert_eq!(a.update, b.update);
    assert_eq!(trainer.state(), resumed.state());
    std::fs::remove_dir_all(&dir).ok();
    trainer
}

fn mean_return(stats: &[EpisodeStats]) -> f64 {
    stats.iter().map(|s| s.total_reward).sum::<f64>() / stats.len() as f64
}

/// The mean return of `policy` on `n` episodes of `env`, the `i`-th from seed `i`.
fn evaluated<E: Env + Clone>(
    env: &E,
    n: usize,
    policy: impl FnMut(&E::Obs, &<E::Action as ActionSpace>::Mask) -> E::Action,
) -> f64 {
    let reset = |i: usize, env: &mut E| env.reset(&mut StdRng::seed_from_u64(i as u64));
    mean_return(&evaluate_policy(
        &mut vec![env.clone(); n],
        reset,
        policy,
        |_, _, _| {},
    ))
}

#[test]
fn the_reacher_trains_with_the_d4_ensemble_and_reads_back_as_a_continuous_policy() {
    let dev = Cpu::seed_from_u64(0);
    let obs = Reacher::new(ReacherBug::None).observe();
    let nets = |seed| {
        let dev = Cpu::seed_from_u64(seed);
        ActorCritic {
            actor: GaussianHead::new(&dev, mlp(&dev, &obs, 2), 2),
            critic: mlp(&dev, &obs, 1),
            kind: AgentKind::Ensemble,
        }
    };
    let envs = || vec![Reacher::new(ReacherBug::None); 4];
    let trainer =
        train_and_resume::<(Reacher, D4, GaussianHead<Mlp>, Mlp)>("reacher", nets, envs, 3);
    let agent = trainer.nets();
    let env = Reacher::new(ReacherBug::None);
    // The agent through the same evaluation as the heuristic: its mean action, clipped as
    // `ppo::evaluate` clips it, gives `ppo::evaluate`'s returns (to the rounding of
    // batches of another size).
    let mean = |o: &ReacherObs, m: &Unmasked| {
        let policy = agent.policy::<D4, _, Force>(&dev, o, m).unwrap();
        Force::from_slice(&Force::clip(&policy.greedy().to_vec())).unwrap()
    };
    let agent_return = evaluated(&env, 6, mean);
    let reset = |i: usize, env: &mut Reacher| env.reset(&mut StdRng::seed_from_u64(i as u64));
    let stats = ppo::evaluate::<_, D4, _>(
        agent,
        &mut vec![env.clone(); 6],
        reset,
        ActionChoice::Greedy,
        0,
        |_, _, _| {},
    )
    .unwrap();
    let batched = mean_return(&stats);
    assert!(
        (agent_return - batched).abs() < 1e-3 * batched.abs(),
        "{agent_return} vs {batched}"
    );
    let heuristic = evaluated(&env, 6, towards_goal);
    let still = evaluated(&env, 6, |_, _| Force { force: [0.0; 2] });
    assert!(
        heuristic > still,
        "heuristic {heuristic}, standing still {still}"
    );
    // The policy reads the same at every image of an observation: the ensemble is
    // equivariant (mean, log-density and value).
    let o = ReacherObs {
        pos: [0.3, -0.6],
        vel: [0.1, 0.2],
        to_goal: [-0.5, 0.9],
    };
    let p = agent.policy::<D4, _, Force>(&dev, &o, &Unmasked).unwrap();
    let a = Force { force: [0.4, -0.1] };
    for &g in D4::elements() {
        let q = agent
            .policy::<D4, _, Force>(&dev, &o.act(g), &Unmasked)
            .unwrap();
        let (pm, qm) = (p.greedy().act(g).to_vec(), q.greedy().to_vec());
        assert!(
            pm.iter().zip(&qm).all(|(x, y)| (x - y).abs() < 1e-5),
            "{g:?}: {pm:?} {qm:?}"
        );
        assert!(
            (p.log_prob(&a) - q.log_prob(&a.act(g))).abs() < 1e-4,
            "{g:?}"
        );
        assert!((p.value() - q.value()).abs() < 1e-5, "{g:?}");
    }
    assert_eq!(p.distribution().members(), 8);
    assert!(p
        .log_prob(&p.sample(&mut StdRng::seed_from_u64(3)))
        .is_finite());
}

#[test]
fn the_bins_train_with_the_s3_ensemble_beside_a_heuristic() {
    let dev = Cpu::seed_from_u64(0);
    let obs = Bins::new(false).observe();
    let nets = |seed| {
        let dev = Cpu::seed_from_u64(seed);
        ActorCritic {
            actor: mlp(&dev, &obs, Put::count()),
            critic: mlp(&dev, &obs, 1),
            kind: AgentKind::Ensemble,
        }
    };
    let trainer =
        train_and_resume::<(Bins, Sym<3>, Mlp, Mlp)>("bins", nets, || vec![Bins::new(false); 4], 2);
    let agent = trainer.nets();
    let env = Bins::new(false);
    let greedy = |o: &BinsObs, m: &ActionMask<Put>| {
        agent.policy::<Sym<3>, _, Put>(&dev, o, m).unwrap().greedy()
    };
    let agent_return = evaluated(&env, 6, greedy);
    let heuristic = evaluated(&env, 6, emptiest);
    let passing = evaluated(&env, 6, |_, _| Put::Pass);
    assert!(
        heuristic > passing && agent_return > passing,
        "{heuristic} {agent_return} {passing}"
    );
    // Masked actions are never chosen, and have no probability.
    let full = BinsObs {
        fill: [3.0, 0.0, 3.0],
        clock: Clock { steps_left: 4.0 },
    };
    let mut bins = Bins::new(false);
    bins.set_state(&BinsState {
        fill: [BIN_SIZE, 0, BIN_SIZE],
        steps: 8,
    });
    let policy = agent
        .policy::<Sym<3>, _, Put>(&dev, &full, &bins.action_mask())
        .unwrap();
    assert!(policy.log_prob(&Put::Bin0) < -1e3 && policy.log_prob(&Put::Bin2) < -1e3);
    assert!(matches!(policy.greedy(), Put::Bin1 | Put::Pass));
}

#[test]
fn the_ring_trains_with_the_ensemble_of_a_user_group() {
    let dev = Cpu::seed_from_u64(0);
    let obs = Ring::new().observe();
    let nets = |seed| {
        let dev = Cpu::seed_from_u64(seed);
        ActorCritic {
            actor: mlp(&dev, &obs, Switch::count()),
            critic: mlp(&dev, &obs, 1),
            kind: AgentKind::Ensemble,
        }
    };
    let trainer =
        train_and_resume::<(Ring, C3, Mlp, Mlp)>("ring", nets, || vec![Ring::new(); 4], 2);
    let agent = trainer.nets();
    let env = Ring::new();
    let greedy = |o: &RingObs, m: &ActionMask<Switch>| {
        agent.policy::<C3, _, Switch>(&dev, o, m).unwrap().greedy()
    };
    let agent_return = evaluated(&env, 6, greedy);
    let heuristic = evaluated(&env, 6, light_up);
    assert!(agent_return.is_finite() && heuristic > evaluated(&env, 6, |_, _| Switch::Next));
    // Exactly invariant under the turns: the policy of a turned observation is the same.
    let o = env.observe();
    let p = agent
        .policy::<C3, _, Switch>(&dev, &o, &ActionMask::all_allowed())
        .unwrap();
    for &g in C3::elements() {
        let q = agent
            .policy::<C3, _, Switch>(&dev, &o.act(g), &ActionMask::all_allowed())
            .unwrap();
        for a in Switch::all() {
            assert!((p.log_prob(&a) - q.log_prob(&a)).abs() < 1e-5);
        }
    }
}

// ------------------------------------------- the quadruped, under a group built from tables

#[test]
fn a_generated_group_obeys_the_laws_and_the_quadruped_commutes_with_it() {
    quadruped::install();
    assert_eq!(K4::order(), 4);
    assert_eq!(
        K4::elements()
            .iter()
            .map(|g| format!("{g:?}"))
            .collect::<Vec<_>>(),
        ["e", "left_right", "front_back", "left_right*front_back"]
    );
    laws::check_group::<K4>().unwrap();
    laws::check_discrete_action::<K4, Lift>().unwrap();
    let mut env = Quadruped::new();
    for state in states(&mut env, 64, |rng| {
        Lift::from_index(rng.gen_range(0..4)).unwrap()
    }) {
        laws::check_action::<K4, _>(&state).unwrap();
        check_symmetry::<K4, _>(&mut env, &state).unwrap();
    }
}

#[test]
fn the_quadruped_trains_with_the_ensemble_of_a_generated_group_and_resumes_only_under_it() {
    quadruped::install();
    let dev = Cpu::seed_from_u64(0);
    let obs = Quadruped::new().observe();
    let nets = |seed| {
        let dev = Cpu::seed_from_u64(seed);
        ActorCritic {
            actor: mlp(&dev, &obs, Lift::count()),
            critic: mlp(&dev, &obs, 1),
            kind: AgentKind::EnsReg,
        }
    };
    let trainer = train_and_resume::<(Quadruped, K4, Mlp, Mlp)>(
        "quadruped",
        nets,
        || vec![Quadruped::new(); 4],
        2,
    );
    let agent = trainer.nets();
    let o = QuadObs {
        values: [0.3, -0.1, 0.05, 0.2, -0.4, 0.6],
    };
    let p = agent
        .policy::<K4, _, Lift>(&dev, &o, &ActionMask::all_allowed())
        .unwrap();
    for &g in K4::elements() {
        let q = agent
            .policy::<K4, _, Lift>(&dev, &o.act(g), &ActionMask::all_allowed())
            .unwrap();
        for a in Lift::all() {
            assert!(
                (p.log_prob(&a) - q.log_prob(&a.act(g))).abs() < 1e-5,
                "{g:?} {a:?}"
            );
        }
        assert!((p.value() - q.value()).abs() < 1e-5, "{g:?}");
    }
    // A state saved under other tables is refused.
    let mut state = trainer.state();
    assert_eq!(state.group.as_deref(), Some(K4::signature().as_str()));
    state.group = Some("generated by left_right, front_back: observation 0000000000000000".into());
    let err = Trainer::<Quadruped, K4, Mlp>::restore(
        tiny_config(512),
        nets(2),
        vec![Quadruped::new(); 4],
        state,
    )
    .err()
    .expect("another group's state is refused");
    assert!(err.to_string().contains("another symmetry group"), "{err}");
}
