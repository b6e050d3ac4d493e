//! Data-parallel PPO: `K` workers with `E` environments each train the algorithm of one
//! process with `K x E` environments. The workers here are threads
//! ([`symrl::workers::Threads`]), exchanging exactly as MPI processes do
//! (`tests/mpi_cli.rs` runs the examples under `mpirun` where the feature is built).
//!
//! Tolerance: the workers sum their parts of each minibatch's gradient where one process
//! sums the whole minibatch in one matrix product, so the gradients agree to `f32`
//! rounding (about 1e-7 relative), not bit for bit, and Adam's step `m / (sqrt(v) + eps)`
//! carries such differences into the weights at the same relative size. Over the few
//! iterations compared here that stays far below 1e-4 relative (loss statistics, policy
//! probabilities and values); every sampled action and so every episode is the same.

use dfdx::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use symrl::env::Env;
use symrl::envs::cartpole::{CartPole, Push};
use symrl::nn::{Mlp, MlpConfig, MlpIo};
use symrl::ppo::{
    ActorCritic, AgentKind, IterationReport, PpoConfig, TrainError, Trainer, TrainerState,
    UpdateStats,
};
use symrl::prelude::*;
use symrl::workers::{Single, Threads, WorkerError, Workers};

type CartTrainer = Trainer<CartPole, Mirror, Mlp>;

const ENVS: usize = 8;
const SEED: u64 = 11;
/// The relative tolerance of statistics and outputs (see the module's docs).
const TOLERANCE: f64 = 1e-4;

fn config() -> PpoConfig {
    PpoConfig {
        num_envs: ENVS,
        rollout_steps: 512,
        batch_size: 64,
        epochs: 2,
        ensemble_subset: Some(1),
        ..PpoConfig::classic_control(100_000)
    }
}

fn nets(kind: AgentKind) -> ActorCritic<Mlp> {
    let dev = Cpu::seed_from_u64(3);
    let io = |outputs| MlpIo { inputs: 4, outputs };
    ActorCritic {
        actor: Mlp::new(&dev, &MlpConfig::default(), io(2)),
        critic: Mlp::new(&dev, &MlpConfig::default(), io(1)),
        kind,
    }
}

fn envs(n: usize) -> Vec<CartPole> {
    (0..n).map(|_| CartPole::new()).collect()
}

/// What a run ends with: its reports, its state and its networks.
struct Run {
    reports: Vec<IterationReport>,
    state: TrainerState,
    nets: ActorCritic<Mlp>,
}

fn iterate(mut trainer: CartTrainer, iterations: usize) -> Result<Run, TrainError> {
    let reports = (0..iterations)
        .map(|_| trainer.iterate())
        .collect::<Result<_, _>>()?;
    Ok(Run {
        reports,
        state: trainer.state(),
        nets: trainer.nets().clone(),
    })
}

/// Every worker's run, from `start` (a fresh run, or the whole run's saved state).
fn on_threads(
    workers: usize,
    kind: AgentKind,
    start: Option<TrainerState>,
    iterations: usize,
) -> Vec<Run> {
    let handles: Vec<_> = Threads::team(workers)
        .into_iter()
        .map(|w| {
            let start = start.clone();
            std::thread::spawn(move || {
                let share = envs(ENVS / w.count());
                let trainer = match start {
                    None => CartTrainer::new_worker(Box::new(w), config(), nets(kind), share, SEED),
                    Some(state) => {
                        CartTrainer::restore_worker(Box::new(w), config(), nets(kind), share, state)
                    }
                };
                iterate(trainer.unwrap(), iterations).unwrap()
            })
        })
        .collect();
    handles.into_iter().map(|h| h.join().unwrap()).collect()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TOLERANCE * a.abs().max(b.abs()).max(1e-3)
}

fn stats(u: &UpdateStats) -> [f32; 9] {
    [
        u.actor_loss,
        u.critic_loss,
        u.actor_reg,
        u.critic_reg,
        u.entropy,
        u.clip_fraction,
        u.approx_kl,
        u.policy_loss,
        u.value_loss,
    ]
}

/// Same counters and episodes, statistics within the tolerance.
fn assert_same_iterations(one: &[IterationReport], workers: &[IterationReport]) {
    assert_eq!(one.len(), workers.len());
    for (i, (a, b)) in one.iter().zip(workers).enumerate() {
        assert_eq!(a.progress, b.progress, "iteration {i}");
        assert_eq!(a.episodes, b.episodes, "iteration {i}");
        assert_eq!(a.gamma, b.gamma);
        for (k, (x, y)) in stats(&a.update)
            .into_iter()
            .zip(stats(&b.update))
            .enumerate()
        {
            assert!(
                close(x.into(), y.into()),
                "iteration {i}, statistic {k}: {x} vs {y}"
            );
        }
        let (x, y) = (a.explained_variance.unwrap(), b.explained_variance.unwrap());
        assert!(
            close(x.into(), y.into()),
            "iteration {i}: explained variance {x} vs {y}"
        );
    }
}

/// Policies and values on CartPole states along a random walk, within the tolerance.
fn assert_same_networks(a: &ActorCritic<Mlp>, b: &ActorCritic<Mlp>) {
    let dev = Cpu::default();
    let mut env = CartPole::new();
    let mut rng = StdRng::seed_from_u64(2);
    env.reset(&mut rng);
    for _ in 0..20 {
        let (obs, mask) = (env.observe(), env.action_mask());
        let p = a.policy::<Mirror, _, Push>(&dev, &obs, &mask).unwrap();
        let q = b.policy::<Mirror, _, Push>(&dev, &obs, &mask).unwrap();
        assert!(
            close(p.value().into(), q.value().into()),
            "{} vs {}",
            p.value(),
            q.value()
        );
        for action in [Push::Left, Push::Right] {
            let (x, y) = (p.log_prob(&action), q.log_prob(&action));
            assert!(close(x.into(), y.into()), "{x} vs {y}");
        }
        let push = if rng.gen() { Push::Left } else { Push::Right };
        if env.step(push).done() {
            env.reset(&mut rng);
        }
    }
}

fn bits(nets: &ActorCritic<Mlp>) -> Vec<u32> {
    let dev = Cpu::default();
    let obs = CartPole::new().observe();
    let mask = CartPole::new().action_mask();
    let p = nets.policy::<Mirror, _, Push>(&dev, &obs, &mask).unwrap();
    vec![
        p.value().to_bits(),
        p.log_prob(&Push::Left).to_bits(),
        p.log_prob(&Push::Right).to_bits(),
    ]
}

#[test]
fn two_workers_train_as_one_process_with_all_environments() {
    for kind in [AgentKind::EnsReg, AgentKind::Baseline] {
        let one = iterate(
            CartTrainer::new(config(), nets(kind), envs(ENVS), SEED).unwrap(),
            3,
        )
        .unwrap();
        let workers = on_threads(2, kind, None, 3);
        // The workers agree bit for bit with each other, and with one process to rounding.
        assert_eq!(bits(&workers[0].nets), bits(&workers[1].nets));
        for w in &workers {
            assert_same_iterations(&one.reports, &w.reports);
            assert_eq!(
                w.state, workers[0].state,
                "every worker holds the whole run's state"
            );
            assert_eq!(w.state.episodes, one.state.episodes);
            assert_eq!(w.state.progress, one.state.progress);
            assert_same_networks(&one.nets, &w.nets);
        }
        assert!(workers[0].reports.iter().all(|r| r.reduced_bytes > 0));
        assert!(one.reports.iter().all(|r| r.reduced_bytes == 0));
    }
}

#[test]
fn four_workers_of_two_environments_train_as_two_workers_of_four() {
    let two = on_threads(2, AgentKind::Ensemble, None, 2);
    let four = on_threads(4, AgentKind::Ensemble, None, 2);
    assert_same_iterations(&two[0].reports, &four[3].reports);
    assert_same_networks(&two[0].nets, &four[3].nets);
    assert_eq!(two[0].state.episodes, four[2].state.episodes);
}

#[test]
fn a_one_process_state_resumes_over_workers_and_back() {
    let kind = AgentKind::Regularized;
    let first = iterate(
        CartTrainer::new(config(), nets(kind), envs(ENVS), SEED).unwrap(),
        2,
    )
    .unwrap();
    let restore_one = |run: &Run| {
        CartTrainer::restore(config(), run.nets.clone(), envs(ENVS), run.state.clone()).unwrap()
    };
    let rest_one = iterate(restore_one(&first), 1).unwrap();
    // The networks travel with the state: restore them on every worker.
    let handles: Vec<_> = Threads::team(2)
        .into_iter()
        .map(|w| {
            let (nets, state) = (first.nets.clone(), first.state.clone());
            std::thread::spawn(move || {
                let t = CartTrainer::restore_worker(Box::new(w), config(), nets, envs(4), state);
                iterate(t.unwrap(), 1).unwrap()
            })
        })
        .collect();
    let rest_workers: Vec<Run> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    assert_same_iterations(&rest_one.reports, &rest_workers[0].reports);
    // And the workers' state resumes in one process.
    let back = iterate(restore_one(&rest_workers[1]), 1).unwrap();
    let straight = iterate(restore_one(&rest_one), 1).unwrap();
    assert_same_iterations(&straight.reports, &back.reports);
}

#[test]
fn a_worker_that_stops_stops_the_run_with_an_error() {
    let mut team = Threads::team(2);
    let lost = team.pop().unwrap();
    let w = team.pop().unwrap();
    let trainer = std::thread::spawn(move || {
        let trainer =
            CartTrainer::new_worker(Box::new(w), config(), nets(AgentKind::Ensemble), envs(4), 0);
        trainer.unwrap().iterate().map(|_| ())
    });
    drop(lost);
    let err = trainer.join().unwrap().unwrap_err();
    assert_eq!(
        err,
        TrainError::Workers(WorkerError::Stopped { rank: 0, count: 2 })
    );
    assert!(err.to_string().contains("a worker has stopped"), "{err}");
}

#[test]
fn shares_and_settings_that_cannot_split_are_refused_naming_them() {
    let new = |w: Threads, config: PpoConfig, n: usize| {
        CartTrainer::new_worker(Box::new(w), config, nets(AgentKind::Baseline), envs(n), 0).err()
    };
    let mut team = Threads::team(3);
    let err = new(team.pop().unwrap(), config(), 3).unwrap();
    assert!(
        matches!(
            err,
            TrainError::WorkerShare {
                num_envs: 8,
                workers: 3,
                envs: 3,
                ..
            }
        ),
        "{err}"
    );
    let mut team = Threads::team(2);
    let err = new(team.pop().unwrap(), config(), 3).unwrap();
    assert!(
        err.to_string().contains("this worker has 3 environments"),
        "{err}"
    );
    let normalized = PpoConfig {
        normalize_rewards: true,
        ..config()
    };
    let err = new(team.pop().unwrap(), normalized, 4).unwrap();
    assert_eq!(
        err,
        TrainError::NotParallel {
            field: "normalize_rewards"
        }
    );
    // One worker is the one-process run.
    assert!(CartTrainer::new_worker(
        Box::new(Single),
        config(),
        nets(AgentKind::Baseline),
        envs(8),
        0
    )
    .is_ok());
}
