//! Data-parallel PPO: `K` workers with `E` environments each train the algorithm of one
//! process with `K x E` environments. The workers here are threads
//! ([`symrl::workers::Threads`]), exchanging exactly as MPI processes do
//! (`tests/mpi_cli.rs` runs the examples under `mpirun` where the feature is built).
//!
//! Tolerance: the workers sum their parts of each minibatch's gradient where one process
//! sums the whole minibatch in one matrix product, so the gradients agree to `f32`
//! rounding (about 1e-7 relative), not bit for bit. Every sampled action, and so every
//! episode, is the same; the workers' weights are identical bit for bit.
//!
//! - Agents whose loss sees every parameter (baseline, regularized): Adam's step carries
//!   the rounding into the weights at the same relative size, and the statistics, policies
//!   and values agree to 1e-4 relative (measured: 1e-5 at most), plus 1e-6 absolute for
//!   the means that nearly cancel (the policy loss, the KL estimate).
//! - Ensemble agents: the ensemble averages its members, so the weights that only make
//!   the members disagree (the mirror-odd part of the actor's output bias, say) have a
//!   gradient of exactly zero in exact arithmetic and of `f32` rounding noise in each run;
//!   Adam's step `m / (sqrt(v) + eps)` turns noise of the size of `eps` into steps of up to
//!   the learning rate, in either run alike. The ensemble's own losses agree to about 1e-3
//!   relative, the readings of the members' disagreement (the regularizers, about 1e-5 to
//!   1e-3) only in absolute terms: 1e-2 relative plus 1e-4 absolute over the three
//!   iterations compared here. Those readings of an agent that does not train them
//!   (`ensemble`) random-walk on that noise and part further over more iterations.

use dfdx::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use symrl::env::Env;
use symrl::nn::{Mlp, MlpConfig, MlpIo};
use symrl::ppo::{
    ActorCritic, AgentKind, IterationReport, PpoConfig, TrainError, Trainer, TrainerState,
    UpdateStats,
};
use symrl::prelude::*;
use symrl::workers::{Single, Threads, WorkerError, Workers};
use symrl_envs::cartpole::{CartPole, Push};

type CartTrainer = Trainer<CartPole, Mirror, Mlp>;

const ENVS: usize = 8;
const SEED: u64 = 11;
/// How close two runs' figures must be: `|a - b| <= relative * max(|a|, |b|) + absolute`.
#[derive(Clone, Copy, Debug)]
struct Tolerance {
    relative: f64,
    absolute: f64,
}

/// The tolerance of `kind`'s figures (see the module's docs).
fn tolerance(kind: AgentKind) -> Tolerance {
    if kind.uses_ensemble() {
        Tolerance {
            relative: 1e-2,
            absolute: 1e-4,
        }
    } else {
        // The policy loss and the KL estimate are means of terms of size 1 that nearly
        // cancel: their rounding is the terms', about 1e-7, whatever their value.
        Tolerance {
            relative: 1e-4,
            absolute: 1e-6,
        }
    }
}

impl Tolerance {
    fn assert_close(self, a: f32, b: f32, what: &str) {
        let (a, b) = (f64::from(a), f64::from(b));
        let allowed = self.relative * a.abs().max(b.abs()) + self.absolute;
        assert!(
            (a - b).abs() <= allowed,
            "{what}: {a} vs {b} (tolerance {self:?})"
        );
    }
}

fn config() -> PpoConfig {
    base_config(false)
}

/// The configuration, with the rewards and the observations normalised or not.
fn base_config(normalize: bool) -> PpoConfig {
    PpoConfig {
        normalize_rewards: normalize,
        normalize_observations: normalize,
        num_envs: ENVS,
        rollout_steps: 512,
        batch_size: 64,
        epochs: 2,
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
    config: PpoConfig,
    start: Option<TrainerState>,
    iterations: usize,
) -> Vec<Run> {
    let handles: Vec<_> = Threads::team(workers)
        .into_iter()
        .map(|w| {
            let (start, config) = (start.clone(), config.clone());
            std::thread::spawn(move || {
                let share = envs(ENVS / w.count());
                let trainer = match start {
                    None => CartTrainer::new_worker(Box::new(w), config, nets(kind), share, SEED),
                    Some(state) => {
                        CartTrainer::restore_worker(Box::new(w), config, nets(kind), share, state)
                    }
                };
                iterate(trainer.unwrap(), iterations).unwrap()
            })
        })
        .collect();
    handles.into_iter().map(|h| h.join().unwrap()).collect()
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
fn assert_same_iterations(one: &[IterationReport], workers: &[IterationReport], tol: Tolerance) {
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
            tol.assert_close(x, y, &format!("iteration {i}, statistic {k}"));
        }
        let (x, y) = (a.explained_variance.unwrap(), b.explained_variance.unwrap());
        tol.assert_close(x, y, &format!("iteration {i}, explained variance"));
    }
}

/// Policies and values on CartPole states along a random walk, within the tolerance.
fn assert_same_networks(a: &ActorCritic<Mlp>, b: &ActorCritic<Mlp>, tol: Tolerance) {
    let dev = Cpu::default();
    let mut env = CartPole::new();
    let mut rng = StdRng::seed_from_u64(2);
    env.reset(&mut rng);
    for _ in 0..20 {
        let (obs, mask) = (env.observe(), env.action_mask());
        let p = a.policy::<Mirror, _, Push>(&dev, &obs, &mask).unwrap();
        let q = b.policy::<Mirror, _, Push>(&dev, &obs, &mask).unwrap();
        tol.assert_close(p.value(), q.value(), "value");
        for action in [Push::Left, Push::Right] {
            let (x, y) = (p.log_prob(&action), q.log_prob(&action));
            tol.assert_close(x, y, "log-probability");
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
    for kind in [
        AgentKind::Baseline,
        AgentKind::Regularized,
        AgentKind::Ensemble,
        AgentKind::EnsReg,
    ] {
        let one = iterate(
            CartTrainer::new(config(), nets(kind), envs(ENVS), SEED).unwrap(),
            3,
        )
        .unwrap();
        let workers = on_threads(2, kind, config(), None, 3);
        // The workers agree bit for bit with each other, and with one process to rounding.
        assert_eq!(bits(&workers[0].nets), bits(&workers[1].nets));
        for w in &workers {
            assert_same_iterations(&one.reports, &w.reports, tolerance(kind));
            assert_eq!(
                w.state, workers[0].state,
                "every worker holds the whole run's state"
            );
            assert_eq!(w.state.episodes, one.state.episodes);
            assert_eq!(w.state.progress, one.state.progress);
            assert_same_networks(&one.nets, &w.nets, tolerance(kind));
        }
        assert!(workers[0].reports.iter().all(|r| r.reduced_bytes > 0));
        assert!(one.reports.iter().all(|r| r.reduced_bytes == 0));
    }
}

#[test]
fn rewards_and_observations_are_normalised_over_every_worker_as_in_one_process() {
    let kind = AgentKind::Baseline;
    let config = base_config(true);
    let one = CartTrainer::new(config.clone(), nets(kind), envs(ENVS), SEED).unwrap();
    let one = iterate(one, 3).unwrap();
    let workers = on_threads(2, kind, config, None, 3);
    assert!(one.state.reward_normalizer.is_some() && one.state.observation_normalizer.is_some());
    for w in &workers {
        assert_same_iterations(&one.reports, &w.reports, tolerance(kind));
        // The same rewards and observations folded in the same order: the statistics
        // agree bit for bit.
        assert_eq!(w.state.reward_normalizer, one.state.reward_normalizer);
        assert_eq!(
            w.state.observation_normalizer,
            one.state.observation_normalizer
        );
    }
}

#[test]
fn four_workers_of_two_environments_train_as_two_workers_of_four() {
    let two = on_threads(2, AgentKind::Regularized, config(), None, 2);
    let four = on_threads(4, AgentKind::Regularized, config(), None, 2);
    let tol = tolerance(AgentKind::Regularized);
    assert_same_iterations(&two[0].reports, &four[3].reports, tol);
    assert_same_networks(&two[0].nets, &four[3].nets, tol);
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
    assert_same_iterations(&rest_one.reports, &rest_workers[0].reports, tolerance(kind));
    // And the workers' state resumes in one process.
    let back = iterate(restore_one(&rest_workers[1]), 1).unwrap();
    let straight = iterate(restore_one(&rest_one), 1).unwrap();
    assert_same_iterations(&straight.reports, &back.reports, tolerance(kind));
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
