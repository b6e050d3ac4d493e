//! CartPole-v1: exact to Gymnasium's recorded traces, its dynamics commute with the
//! mirror, and PPO learns it with and without the ensemble.

mod common;

use dfdx::prelude::*;
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::SeedableRng;
use symrl::env::{check_symmetry, Env};
use symrl::envs::cartpole::{CartPole, CartPoleState, Push};
use symrl::envs::gymnasium::{self, TraceError};
use symrl::nn::{Mlp, MlpConfig, MlpIo};
use symrl::ppo::{self, ActionChoice, ActorCritic, AgentKind, PpoConfig, Trainer};
use symrl::prelude::*;

#[test]
fn the_recorded_gymnasium_episodes_replay_bit_for_bit() {
    let trace = common::gymnasium_trace("cartpole_v1.jsonl");
    let report = gymnasium::replay(&mut CartPole::new(), &trace).unwrap();
    assert!(
        report.mismatches.is_empty(),
        "{:?}",
        &report.mismatches[..report.mismatches.len().min(5)]
    );
    assert_eq!(report.episodes, 20);
    assert!(report.steps > 5000, "{report}");
}

#[test]
fn a_changed_trace_shows_mismatches_and_broken_traces_are_errors() {
    let trace = common::gymnasium_trace("cartpole_v1.jsonl");
    let text = std::fs::read_to_string(&trace).unwrap();
    let first = text.lines().next().unwrap();
    // Flip the first recorded action: the replay must disagree from that step on.
    let flipped = first.replacen("\"action\": 0", "\"action\": 1", 1);
    assert_ne!(flipped, first);
    let dir = std::env::temp_dir().join(format!("symrl-cartpole-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("flipped.jsonl");
    std::fs::write(&path, &flipped).unwrap();
    let report = gymnasium::replay(&mut CartPole::new(), &path).unwrap();
    assert_eq!(
        report.mismatches[0].step,
        Some(1),
        "{}",
        report.mismatches[0]
    );
    std::fs::write(&path, "").unwrap();
    assert!(matches!(
        gymnasium::replay(&mut CartPole::new(), &path),
        Err(TraceError::Empty { .. })
    ));
    std::fs::write(&path, first.replacen("\"reward\"", "\"rewrd\"", 1)).unwrap();
    let err = gymnasium::replay(&mut CartPole::new(), &path)
        .unwrap_err()
        .to_string();
    assert!(err.contains(":1:") && err.contains("reward"), "{err}");
    std::fs::write(&path, first.replacen("\"action\": 0", "\"action\": 7", 1)).unwrap();
    let err = gymnasium::replay(&mut CartPole::new(), &path)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("steps[0].action") && err.contains("not 7"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

proptest! {
    #![proptest_config(common::config("cartpole", 256))]

    #[test]
    fn a_step_commutes_with_the_mirror_exactly(values in proptest::array::uniform4(-3.0f64..3.0)) {
        check_symmetry::<Mirror, _>(&mut CartPole::new(), &CartPoleState::new(values))
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
    }
}

#[test]
fn the_mirror_negates_the_state_and_swaps_the_pushes() {
    let s = CartPoleState::new([0.5, -1.0, 0.1, 2.0]);
    assert_eq!(s.act(Mirror::Reflect).values(), [-0.5, 1.0, -0.1, -2.0]);
    assert_eq!(Push::Left.act(Mirror::Reflect), Push::Right);
    symrl::laws::check_discrete_action::<Mirror, Push>().unwrap();
}

/// The greedy mean return of `nets` over 10 episodes.
fn greedy_return(nets: &ActorCritic<Mlp>) -> f64 {
    let mut envs: Vec<CartPole> = (0..10).map(|_| CartPole::new()).collect();
    let stats = ppo::evaluate::<_, Mirror, _>(
        nets,
        &mut envs,
        |i, env| env.reset(&mut StdRng::seed_from_u64(500 + i as u64)),
        ActionChoice::Greedy,
        0,
        |_, _, _| {},
    )
    .unwrap();
    stats.iter().map(|s| s.total_reward).sum::<f64>() / stats.len() as f64
}

fn train(kind: AgentKind, steps: u64) -> (f64, f64) {
    let dev = Cpu::seed_from_u64(3);
    let io = |outputs| MlpIo { inputs: 4, outputs };
    let nets = ActorCritic {
        actor: Mlp::new(&dev, &MlpConfig::default(), io(2)),
        critic: Mlp::new(&dev, &MlpConfig::default(), io(1)),
        kind,
    };
    let before = greedy_return(&nets);
    let config = PpoConfig::classic_control(steps);
    let envs = (0..8).map(|_| CartPole::new()).collect();
    let mut trainer = Trainer::<_, Mirror, _>::new(config, nets, envs, 3).unwrap();
    while !trainer.is_done() {
        trainer.iterate().unwrap();
    }
    (before, greedy_return(trainer.nets()))
}

#[test]
fn ppo_learns_cartpole_with_and_without_the_ensemble() {
    for kind in [AgentKind::Baseline, AgentKind::Ensemble] {
        let (before, after) = train(kind, 40_960);
        eprintln!("{kind}: greedy return {before:.1} untrained, {after:.1} after 40960 steps");
        assert!(
            after >= 150.0 && after > 4.0 * before,
            "{kind}: {before} -> {after}"
        );
    }
}
