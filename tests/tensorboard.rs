//! The logs of a short real CartPole run, killed and resumed, read back by TensorBoard's
//! own reader (`EventAccumulator` of the `tensorboard` Python package, through
//! `tests/tensorboard_support/check_events.py`): every tag, step and value equals the
//! JSON lines' at `f32` precision, with steps strictly increasing.
//!
//! Python is `$SYMRL_PYTHON`, or `python3`; without it or without the `tensorboard`
//! package the reader's half of the test says that it skips, and why (`.ci/run` installs
//! both).

use dfdx::prelude::*;
use rand::rngs::StdRng;
use rand::SeedableRng;
use std::io::Write;
use std::path::{Path, PathBuf};
use symrl::env::Env;
use symrl::logging::{tfrecord, JsonLines, TensorBoard, EVENT_FILE};
use symrl::nn::{GaussianHead, Mlp, MlpConfig, MlpIo};
use symrl::ppo::records::iteration_record;
use symrl::ppo::{self, ActionChoice, ActorCritic, AgentKind, PpoConfig, Trainer};
use symrl::prelude::*;
use symrl_envs::cartpole::CartPole;
use symrl_envs::pendulum::Pendulum;
use tensorboard_support::{assert_curves, CLEANRL_AND_SYMRL_TAGS};

mod tensorboard_support;

type CartTrainer = Trainer<CartPole, Mirror, Mlp>;

fn config() -> PpoConfig {
    PpoConfig::classic_control(6 * 1024)
}

fn envs() -> Vec<CartPole> {
    (0..8).map(|_| CartPole::new()).collect()
}

fn logged(trainer: CartTrainer, dir: &Path) -> CartTrainer {
    trainer
        .with_logger((JsonLines::new(dir), TensorBoard::new(dir)))
        .unwrap()
}

/// Trains 3 iterations, "checkpoints", trains 2 more that the kill loses, tears the last
/// event record, resumes from the checkpoint and trains to the end; then evaluates.
fn killed_and_resumed_run(dir: &Path) {
    let dev = Cpu::seed_from_u64(5);
    let io = |outputs| MlpIo { inputs: 4, outputs };
    let nets = ActorCritic {
        actor: Mlp::new(&dev, &MlpConfig::default(), io(2)),
        critic: Mlp::new(&dev, &MlpConfig::default(), io(1)),
        kind: AgentKind::Regularized,
    };
    let mut trainer = logged(CartTrainer::new(config(), nets, envs(), 7).unwrap(), dir);
    for _ in 0..3 {
        trainer.iterate().unwrap();
    }
    let (state, nets) = (trainer.state(), trainer.nets().clone());
    for _ in 0..2 {
        trainer.iterate().unwrap();
    }
    drop(trainer);
    // Killed while writing the next iteration's records: each file ends in a torn copy
    // of its last record.
    let events = dir.join(EVENT_FILE);
    let bytes = std::fs::read(&events).unwrap();
    let last = tfrecord::records(&bytes).last().unwrap().0.clone();
    append(&events, &bytes[last.start..last.end - 5]);
    let metrics = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    let line = metrics.lines().last().unwrap();
    append(
        &dir.join("metrics.jsonl"),
        &line.as_bytes()[..line.len() / 2],
    );

    let mut trainer = logged(
        CartTrainer::restore(config(), nets, envs(), state).unwrap(),
        dir,
    );
    while !trainer.is_done() {
        trainer.iterate().unwrap();
    }
    let mut eval_envs = envs();
    let stats = ppo::evaluate::<_, Mirror, _>(
        trainer.nets(),
        &mut eval_envs,
        |i, env| env.reset(&mut StdRng::seed_from_u64(100 + i as u64)),
        ActionChoice::Greedy,
        0,
        |_, _, _| {},
    )
    .unwrap();
    trainer.log_evaluation(&stats).unwrap();
}

fn append(path: &Path, bytes: &[u8]) {
    let mut file = std::fs::OpenOptions::new().append(true).open(path).unwrap();
    file.write_all(bytes).unwrap();
}

#[test]
fn tensorboard_reads_the_curves_of_a_killed_and_resumed_run() {
    let dir: PathBuf =
        std::env::temp_dir().join(format!("symrl-tensorboard-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    killed_and_resumed_run(&dir);

    // The JSON lines: one line per iteration, 1 to 6, and one evaluation at the end.
    let metrics = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = metrics
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let iterations: Vec<u64> = lines
        .iter()
        .map(|l| l["iteration"].as_u64().unwrap())
        .collect();
    assert_eq!(
        iterations,
        (1..=6).collect::<Vec<_>>(),
        "not one continuous run"
    );
    let steps: Vec<u64> = lines
        .iter()
        .map(|l| l["env_steps"].as_u64().unwrap())
        .collect();
    assert_eq!(steps, (1..=6).map(|i| i * 1024).collect::<Vec<_>>());
    let evals = std::fs::read_to_string(dir.join("evaluations.jsonl")).unwrap();
    assert_eq!(evals.lines().count(), 1);

    // The tags CartPole has values of, CleanRL's names first.
    let tags = tensorboard_support::trainer_tags(0);
    let evaluated = ["eval/episodic_return"];
    for tag in CLEANRL_AND_SYMRL_TAGS.iter().chain(&evaluated) {
        let (file, key) = tags
            .get(*tag)
            .unwrap_or_else(|| panic!("no {tag} in {tags:?}"));
        let text = std::fs::read_to_string(dir.join(file)).unwrap();
        let present =
            |l: &str| !serde_json::from_str::<serde_json::Value>(l).unwrap()[key].is_null();
        assert!(
            text.lines().any(present),
            "{tag}: no value of {key} in {file}"
        );
    }
    if let Some(report) = tensorboard_support::check_events(&dir, &tags) {
        assert_curves(&report, &CLEANRL_AND_SYMRL_TAGS);
        assert_curves(&report, &evaluated);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn continuous_policies_report_their_standard_deviations() {
    let std_of = |kind| {
        let dev = Cpu::seed_from_u64(2);
        let io = |outputs| MlpIo { inputs: 3, outputs };
        let nets = ActorCritic {
            actor: GaussianHead::new(&dev, Mlp::new(&dev, &MlpConfig::default(), io(1)), 1),
            critic: Mlp::new(&dev, &MlpConfig::default(), io(1)),
            kind,
        };
        let envs = (0..8).map(|_| Pendulum::new()).collect();
        let config = PpoConfig::classic_control_gaussian(2048);
        let mut trainer = Trainer::<_, Mirror, _, _>::new(config, nets, envs, 3).unwrap();
        let report = trainer.iterate().unwrap();
        let record = iteration_record(&report, 1.0, 1.0);
        let tags: Vec<&str> = record.scalars().iter().filter_map(|s| s.tag()).collect();
        assert!(tags.contains(&"charts/action_std_0"), "{tags:?}");
        report.action_stds
    };
    // The untrained head's log-std is 0: one member's std is 1 on every step; the mirrored
    // members' mixture is wider by the spread of their means.
    assert_eq!(std_of(AgentKind::Baseline), [1.0]);
    let ensemble = std_of(AgentKind::Ensemble);
    assert!(ensemble.len() == 1 && ensemble[0] > 1.0, "{ensemble:?}");
}
