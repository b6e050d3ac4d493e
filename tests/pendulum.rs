//! Pendulum-v1: exact to Gymnasium's recorded traces, its dynamics commute with the
//! mirror, and PPO with a Gaussian ensemble learns to swing it up.

mod common;

use dfdx::prelude::*;
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::SeedableRng;
use symrl::env::{check_symmetry_by, Env, StatefulEnv};
use symrl::envs::gymnasium::{self, TraceError};
use symrl::envs::pendulum::{angle_normalize, Pendulum, PendulumObs, PendulumState, Torque};
use symrl::nn::{GaussianHead, Mlp, MlpConfig, MlpIo};
use symrl::ppo::{
    self, checkpoint, ActionChoice, ActorCritic, AgentKind, NormalizedEnv, ObservationNormalizer,
    PpoConfig, Trainer,
};
use symrl::prelude::*;

#[test]
fn the_recorded_gymnasium_episodes_replay_bit_for_bit() {
    let trace = common::gymnasium_trace("pendulum_v1.jsonl");
    let report = gymnasium::replay(&mut Pendulum::new(), &trace).unwrap();
    assert!(
        report.mismatches.is_empty(),
        "{report}: {:?}",
        &report.mismatches[..report.mismatches.len().min(5)]
    );
    assert!(report.episodes >= 10, "{report}");
    assert_eq!(report.steps, report.episodes * 200, "{report}");
}

#[test]
fn a_changed_torque_shows_mismatches_and_broken_traces_are_errors() {
    let trace = common::gymnasium_trace("pendulum_v1.jsonl");
    let text = std::fs::read_to_string(&trace).unwrap();
    let first = text.lines().next().unwrap();
    // Change the first recorded torque: the replay must disagree from that step on.
    let start = first.find("\"action\": [").unwrap() + "\"action\": [".len();
    let end = start + first[start..].find(']').unwrap();
    let changed = format!("{}0.125{}", &first[..start], &first[end..]);
    let dir = std::env::temp_dir().join(format!("symrl-pendulum-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("changed.jsonl");
    std::fs::write(&path, &changed).unwrap();
    let report = gymnasium::replay(&mut Pendulum::new(), &path).unwrap();
    assert_eq!(
        report.mismatches[0].step,
        Some(1),
        "{}",
        report.mismatches[0]
    );
    let two = format!("{}1.0, 2.0{}", &first[..start], &first[end..]);
    std::fs::write(&path, two).unwrap();
    let err = gymnasium::replay(&mut Pendulum::new(), &path)
        .unwrap_err()
        .to_string();
    assert!(err.contains(":1:") && err.contains("action"), "{err}");
    std::fs::write(&path, "").unwrap();
    assert!(matches!(
        gymnasium::replay(&mut Pendulum::new(), &path),
        Err(TraceError::Empty { .. })
    ));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn angle_normalize_is_numpys_floored_modulo() {
    use std::f64::consts::PI;
    assert_eq!(angle_normalize(0.0), 0.0);
    assert!((angle_normalize(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
    assert!((angle_normalize(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-15);
    assert!((angle_normalize(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-15);
}

/// How far the mirror image of a reward may be from the reward: `angle_normalize(-x)` is
/// `-angle_normalize(x)` up to the rounding of `x + pi`, a few ulps of `pi`, squared into the
/// cost. Measured over 20 000 states and torques (the test below): at most `1.8e-15`
/// (2 ulps of the cost).
const REWARD_TOLERANCE: f64 = 1e-13;

proptest! {
    #![proptest_config(common::config("pendulum", 256))]

    /// The state and observation map exactly (sine and clipping are odd); only the
    /// reward's angle term differs, by rounding.
    #[test]
    fn a_step_commutes_with_the_mirror(
        theta in -10.0f64..10.0,
        theta_dot in -8.0f64..8.0,
    ) {
        let mut env = Pendulum::new();
        let state = PendulumState::new([theta, theta_dot]);
        let result = check_symmetry_by::<symrl::group::Mirror, _>(
            &mut env,
            &state,
            |a: &PendulumState, b: &PendulumState| a == b,
            |a: &PendulumObs, b: &PendulumObs| a == b,
            REWARD_TOLERANCE,
        );
        prop_assert!(result.is_ok(), "{:?}", result);
        prop_assert_eq!(env.state(), state);
    }
}

#[test]
fn the_mirrored_reward_differs_by_rounding_only() {
    let mut worst = 0.0f64;
    let (mut env, mut mirrored) = (Pendulum::new(), Pendulum::new());
    for i in 0..20_000 {
        let theta = -10.0 + 20.0 * (i as f64 * 0.618_033_988_75).fract();
        let theta_dot = -8.0 + 16.0 * (i as f64 * 0.414_213_562_37).fract();
        let u = -3.0 + 6.0 * (i as f32 * 0.732_050_8).fract();
        let state = PendulumState::new([theta, theta_dot]);
        env.set_state(&state);
        mirrored.set_state(&state.act(Mirror::Reflect));
        let r = env.step(Torque::new(u)).reward;
        let m = mirrored.step(Torque::new(u).act(Mirror::Reflect)).reward;
        assert_eq!(mirrored.state(), env.state().act(Mirror::Reflect));
        worst = worst.max((r - m).abs());
    }
    eprintln!("largest |r(s, a) - r(m s, m a)|: {worst:e}");
    assert!(worst <= REWARD_TOLERANCE, "{worst:e}");
}

type Nets = ActorCritic<GaussianHead<Mlp>, Mlp>;

fn nets(seed: u64, kind: AgentKind) -> Nets {
    let dev = Cpu::seed_from_u64(seed);
    let config = MlpConfig::default();
    let io = |outputs| MlpIo { inputs: 3, outputs };
    ActorCritic {
        actor: GaussianHead::new(&dev, Mlp::new(&dev, &config, io(1)), 1),
        critic: Mlp::new(&dev, &config, io(1)),
        kind,
    }
}

/// The example's configuration, for `steps` steps.
fn config(steps: u64) -> PpoConfig {
    PpoConfig::classic_control_gaussian(steps)
}

/// The mean return of the mean action on 10 fixed start states, and on their mirror
/// images.
fn evaluate(nets: &Nets, normalizer: Option<&ObservationNormalizer>) -> (f64, f64) {
    let starts: Vec<PendulumState> = (0..10)
        .map(|i| {
            let mut env = Pendulum::new();
            env.reset(&mut StdRng::seed_from_u64(500 + i));
            env.state()
        })
        .collect();
    let run = |g: Mirror| {
        let set = |i: usize, env: &mut Pendulum| env.set_state(&starts[i].act(g));
        let envs = (0..10).map(|_| Pendulum::new());
        match normalizer {
            None => mean_return(nets, &mut envs.collect::<Vec<_>>(), set),
            Some(n) => mean_return(
                nets,
                &mut envs
                    .map(|env| NormalizedEnv::new(env, n.clone()).unwrap())
                    .collect::<Vec<_>>(),
                |i, env| set(i, env.inner_mut()),
            ),
        }
    };
    (run(Mirror::Identity), run(Mirror::Reflect))
}

/// The mean return of the greedy policy on one episode of each environment.
fn mean_return<E: Env<Obs = PendulumObs, Action = Torque>>(
    nets: &Nets,
    envs: &mut [E],
    reset: impl FnMut(usize, &mut E),
) -> f64 {
    let stats =
        ppo::evaluate::<_, Mirror, _>(nets, envs, reset, ActionChoice::Greedy, 0, |_, _, _| {})
            .unwrap();
    stats.iter().map(|s| s.total_reward).sum::<f64>() / envs.len() as f64
}

#[test]
fn ppo_learns_to_swing_the_pendulum_up_with_the_gaussian_ensemble() {
    learns_to_swing_up(config(49_152));
}

#[test]
fn ppo_learns_with_normalized_observations_too() {
    learns_to_swing_up(PpoConfig {
        normalize_observations: true,
        ..config(49_152)
    });
}

/// Trains the ensemble agent with `config` and checks that it swings the pendulum up, its
/// mirrored returns equal to rounding.
fn learns_to_swing_up(config: PpoConfig) {
    let untrained = evaluate(&nets(3, AgentKind::Ensemble), None).0;
    let envs = (0..8).map(|_| Pendulum::new()).collect();
    let mut trainer =
        Trainer::<_, Mirror, _, _>::new(config, nets(3, AgentKind::Ensemble), envs, 3).unwrap();
    while !trainer.is_done() {
        trainer.iterate().unwrap();
    }
    let (trained, mirrored) = evaluate(trainer.nets(), trainer.observation_normalizer());
    // A random policy loses about 1200 per episode; a swung-up pendulum about 150.
    assert!(
        trained > -600.0 && trained > untrained + 400.0,
        "untrained {untrained}, trained {trained}"
    );
    // Exactly equivariant: the mirrored start states give the same return, to rounding.
    assert!(
        (trained - mirrored).abs() < 1e-6 * trained.abs(),
        "{trained} vs {mirrored}"
    );
}

#[test]
fn a_run_resumed_from_a_checkpoint_continues_exactly() {
    let envs = || (0..8).map(|_| Pendulum::new()).collect::<Vec<_>>();
    // Both normalisers on: their statistics are part of the state.
    let cfg = PpoConfig {
        epochs: 2,
        normalize_observations: true,
        ..config(20_000)
    };
    let kind = AgentKind::EnsReg;
    let mut straight =
        Trainer::<_, Mirror, _, _>::new(cfg.clone(), nets(5, kind), envs(), 5).unwrap();
    let mut first = Trainer::<_, Mirror, _, _>::new(cfg.clone(), nets(5, kind), envs(), 5).unwrap();
    for _ in 0..2 {
        straight.iterate().unwrap();
        first.iterate().unwrap();
    }
    let dir = std::env::temp_dir().join(format!("symrl-pendulum-resume-{}", std::process::id()));
    let ckpt = checkpoint::save(&dir, first.nets(), &first.state(), &"run", 1).unwrap();
    let mut loaded = nets(99, kind);
    checkpoint::load_nets(&ckpt, &mut loaded).unwrap();
    let state = checkpoint::read_state(&ckpt).unwrap();
    assert!(state.reward_normalizer.is_some());
    // Every observation the agent saw counts twice (with its mirror image): the first 8,
    // the 2 x 2048 of the rollouts and the final ones of truncated episodes.
    let count = state.observation_normalizer.as_ref().unwrap().stats()[0].count;
    let seen = 2.0 * f64::from(8 + 2 * 2048);
    assert!(count > seen && count < seen + 2.0 * 3.0 * 8.0, "{count}");
    assert_eq!(state, first.state());
    let mut resumed = Trainer::<_, Mirror, _, _>::restore(cfg, loaded, envs(), state).unwrap();
    let a = straight.iterate().unwrap();
    let b = resumed.iterate().unwrap();
    assert_eq!(a.update, b.update);
    assert_eq!(straight.state(), resumed.state());
    let probe = Cpu::default().tensor_from_vec(vec![0.3, -0.2, 1.5], (1, 3));
    let out = |n: &Nets| n.actor.run(probe.clone(), NoneTape).unwrap().as_vec();
    assert_eq!(out(straight.nets()), out(resumed.nets()));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn two_workers_fold_every_observation_and_reward_as_one_process() {
    use symrl::workers::{Threads, Workers};
    // Both normalisers on; 256 steps per environment, so every environment's episode is
    // truncated at step 200 within the iteration (its final observation is folded in too).
    let cfg = PpoConfig {
        epochs: 1,
        normalize_observations: true,
        ..config(20_000)
    };
    let kind = AgentKind::Baseline;
    let envs = |n: usize| (0..n).map(|_| Pendulum::new()).collect::<Vec<_>>();
    let mut one = Trainer::<_, Mirror, _, _>::new(cfg.clone(), nets(5, kind), envs(8), 5).unwrap();
    let report = one.iterate().unwrap();
    assert!(report.episodes.len() == 8, "every episode truncated once");
    let handles: Vec<_> = Threads::team(2)
        .into_iter()
        .map(|w| {
            let cfg = cfg.clone();
            std::thread::spawn(move || {
                let share = envs(8 / w.count());
                let mut t = Trainer::<_, Mirror, _, _>::new_worker(
                    Box::new(w),
                    cfg,
                    nets(5, kind),
                    share,
                    5,
                )
                .unwrap();
                (t.iterate().unwrap(), t.state())
            })
        })
        .collect();
    for h in handles {
        let (r, state) = h.join().unwrap();
        // The first rollout's actions are the same (the same weights), so are the
        // observations and rewards, folded in the same order: the statistics agree bit
        // for bit. The update agrees to rounding.
        assert_eq!(
            state.observation_normalizer,
            one.state().observation_normalizer
        );
        assert_eq!(state.reward_normalizer, one.state().reward_normalizer);
        assert_eq!(r.episodes, report.episodes);
        let (a, b) = (r.update.value_loss, report.update.value_loss);
        assert!((a - b).abs() <= 1e-4 * a.abs().max(b.abs()), "{a} vs {b}");
    }
}
