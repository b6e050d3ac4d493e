//! PPO solves the grid world of `examples/grid_world`, with and without the equivariant
//! ensemble, and a resumed run continues exactly as an uninterrupted one.

#[allow(dead_code)] // the symmetry test uses the rest
#[path = "../examples/grid_world/env.rs"]
mod grid_world;

use dfdx::prelude::*;
use grid_world::{GridWorld, Move};
use rand::rngs::StdRng;
use rand::SeedableRng;
use symrl::env::Env;
use symrl::nn::{MapNet, MapNetConfig, MapNetIo};
use symrl::ppo::{self, ActionChoice, ActorCritic, AgentKind, PpoConfig, Trainer};
use symrl::prelude::*;

fn nets(kind: AgentKind, seed: u64) -> ActorCritic<MapNet> {
    let dev = Cpu::seed_from_u64(seed);
    let env = GridWorld::new(5, 2, 20);
    let obs = env.observe().input(&dev).unwrap();
    let config = MapNetConfig {
        kernels: 8,
        blocks: 1,
        hidden_size: 32,
        hidden_layers: 1,
        ..MapNetConfig::default()
    };
    ActorCritic {
        actor: MapNet::new(&dev, &config, MapNetIo::of(&obs, Move::count())),
        critic: MapNet::new(&dev, &config, MapNetIo::of(&obs, 1)),
        kind,
    }
}

fn config(total_steps: u64) -> PpoConfig {
    PpoConfig {
        total_steps,
        num_envs: 8,
        rollout_steps: 512,
        batch_size: 64,
        epochs: 4,
        ..PpoConfig::default()
    }
}

fn envs(n: usize) -> Vec<GridWorld> {
    (0..n).map(|_| GridWorld::new(5, 2, 20)).collect()
}

fn weights(nets: &ActorCritic<MapNet>, dir: &std::path::Path) -> Vec<u8> {
    use dfdx::nn::SaveToSafetensors;
    nets.actor.save_safetensors(dir.join("a")).unwrap();
    nets.critic.save_safetensors(dir.join("c")).unwrap();
    [
        std::fs::read(dir.join("a")).unwrap(),
        std::fs::read(dir.join("c")).unwrap(),
    ]
    .concat()
}

fn solved_ratio(nets: &ActorCritic<MapNet>) -> f64 {
    let mut eval = envs(100);
    let seeds: Vec<u64> = (0..100).map(|i| 1_000_000 + i).collect();
    let stats = ppo::evaluate::<_, D4, _>(
        nets,
        &mut eval,
        |i, env| env.reset(&mut StdRng::seed_from_u64(seeds[i])),
        ActionChoice::Greedy,
        0,
        |_, _, _| {},
    )
    .unwrap();
    stats.iter().filter(|s| s.solved).count() as f64 / stats.len() as f64
}

fn train(kind: AgentKind, steps: u64) -> ActorCritic<MapNet> {
    let mut trainer = Trainer::<_, C4, _>::new(config(steps), nets(kind, 7), envs(8), 11).unwrap();
    while !trainer.is_done() {
        trainer.iterate().unwrap();
    }
    trainer.nets().clone()
}

#[test]
fn ppo_solves_the_grid_world_with_and_without_the_ensemble() {
    let untrained = solved_ratio(&nets(AgentKind::Baseline, 7));
    for kind in [AgentKind::Baseline, AgentKind::EnsReg] {
        let solved = solved_ratio(&train(kind, 24_000));
        eprintln!("{kind}: solved {solved} (untrained {untrained})");
        assert!(
            solved >= 0.9,
            "{kind} solved only {solved} of the evaluation episodes"
        );
    }
}

#[test]
fn a_resumed_run_reproduces_an_uninterrupted_one() {
    let dir = std::env::temp_dir().join(format!("symrl-resume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let kind = AgentKind::EnsReg;
    let mut straight =
        Trainer::<_, C4, _>::new(config(1_000_000), nets(kind, 3), envs(8), 5).unwrap();
    let mut interrupted =
        Trainer::<_, C4, _>::new(config(1_000_000), nets(kind, 3), envs(8), 5).unwrap();
    for _ in 0..2 {
        straight.iterate().unwrap();
        interrupted.iterate().unwrap();
    }
    let checkpoint = ppo::checkpoint::save(
        &dir,
        interrupted.nets(),
        &interrupted.state(),
        &"sidecar",
        2,
    )
    .unwrap();
    drop(interrupted);
    assert_eq!(
        ppo::checkpoint::latest(&dir).unwrap(),
        Some(checkpoint.clone())
    );
    let mut restored_nets = nets(kind, 99); // other initial weights, overwritten by the checkpoint
    ppo::checkpoint::load_nets(&checkpoint, &mut restored_nets).unwrap();
    let state = ppo::checkpoint::read_state(&checkpoint).unwrap();
    assert_eq!(
        ppo::checkpoint::read_sidecar::<String>(&checkpoint).unwrap(),
        "sidecar"
    );
    let mut resumed =
        Trainer::<_, C4, _>::restore(config(1_000_000), restored_nets, envs(8), state).unwrap();
    let a = straight.iterate().unwrap();
    let b = resumed.iterate().unwrap();
    assert_eq!(a.progress, b.progress);
    assert_eq!(a.update, b.update);
    assert_eq!(
        weights(straight.nets(), &dir),
        weights(resumed.nets(), &dir)
    );

    // Weights of another architecture are refused with a message naming the file.
    let mut other = nets(kind, 1);
    let dev = Cpu::default();
    let wide = MapNetConfig {
        kernels: 4,
        blocks: 1,
        hidden_size: 16,
        hidden_layers: 1,
        ..MapNetConfig::default()
    };
    other.actor = MapNet::new(
        &dev,
        &wide,
        MapNetIo::of(
            &GridWorld::new(5, 2, 20).observe().input(&dev).unwrap(),
            Move::count(),
        ),
    );
    let err = ppo::checkpoint::load_nets(&checkpoint, &mut other)
        .unwrap_err()
        .to_string();
    assert!(err.contains("actor.safetensors"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
