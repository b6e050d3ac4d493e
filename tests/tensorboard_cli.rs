//! The example programs' curves read back by TensorBoard's own reader
//! (`tests/tensorboard_support/check_events.py`): a short `cartpole` run, and a `uav_cpp
//! train` killed with SIGKILL after a checkpoint and resumed, leave event files whose
//! every tag, step and value equals `metrics.jsonl`'s, with steps strictly increasing
//! (after the kill: one curve, no step twice, none missing).
//!
//! The programs are the example binaries that `cargo test` builds beside the test binaries
//! (see `cli_support`); without Python and the `tensorboard` package, the reader's half of
//! each test says that it skips (`.ci/run` provides both).

mod cli_support;
mod tensorboard_support;

use cli_support::{run, scratch, succeeded};
use serde_json::{json, Value};
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use symrl::logging::{tfrecord, EVENT_FILE};
use tensorboard_support::{assert_curves, check_events, trainer_tags, CLEANRL_AND_SYMRL_TAGS};

/// The iterations of a run's `metrics.jsonl`, in order.
fn iterations(run_dir: &Path) -> Vec<u64> {
    std::fs::read_to_string(run_dir.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            serde_json::from_str::<Value>(l).unwrap()["iteration"]
                .as_u64()
                .unwrap()
        })
        .collect()
}

#[test]
fn a_cartpole_run_leaves_every_curve_for_tensorboard() {
    let bin = cli_support::program("cartpole");
    let dir = scratch("tb-cartpole");
    let out = dir.join("run");
    let out_arg = out.to_str().unwrap();
    let args = ["train", "--steps", "3072", "--quiet", "--out", out_arg];
    succeeded(&run(&bin, &args));
    assert_eq!(iterations(&out), [1, 2, 3]);
    assert!(out.join(EVENT_FILE).is_file());
    if let Some(report) = check_events(&out, &trainer_tags(0)) {
        assert_curves(&report, &CLEANRL_AND_SYMRL_TAGS);
    }
}

/// A tiny UAV configuration of 64 steps per iteration, checkpointed every fourth, with
/// episodes of at most 16 steps (so that every iteration has finished episodes).
fn tiny_uav_config(dir: &Path) -> String {
    let config = json!({
        "ppo": {"num_envs": 2, "rollout_steps": 64, "batch_size": 32, "epochs": 1,
                "total_steps": 64_000_000},
        "env": {"timeout_steps": 16},
        "checkpoint_every": 4,
        "net": {"kernels": 2, "blocks": 1, "hidden_size": 8, "hidden_layers": 1}
    });
    let path = dir.join("tiny.json");
    std::fs::write(&path, config.to_string()).unwrap();
    path.display().to_string()
}

/// Appends the first half of the last record of each log file: a kill in the middle of
/// a write.
fn tear_the_last_records(run_dir: &Path) {
    let append = |path: &Path, bytes: &[u8]| {
        let mut file = std::fs::OpenOptions::new().append(true).open(path).unwrap();
        file.write_all(bytes).unwrap();
    };
    let events = run_dir.join(EVENT_FILE);
    let bytes = std::fs::read(&events).unwrap();
    let last = tfrecord::records(&bytes).last().unwrap().0.clone();
    append(&events, &bytes[last.start..last.start + last.len() / 2]);
    let metrics = std::fs::read_to_string(run_dir.join("metrics.jsonl")).unwrap();
    let line = metrics.lines().last().unwrap();
    append(
        &run_dir.join("metrics.jsonl"),
        &line.as_bytes()[..line.len() / 2],
    );
}

#[test]
fn a_uav_run_killed_and_resumed_shows_one_continuous_curve() {
    let bin = cli_support::program("uav_cpp");
    let dir = scratch("tb-uav-kill");
    let config = tiny_uav_config(&dir);
    let run_dir = dir.join("run");
    let run_arg = run_dir.to_str().unwrap();
    let mut child = Command::new(&bin)
        .args(["train", "--config", &config, "--out", run_arg, "--quiet"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Killed between checkpoints: after the first one, with one or two iterations logged
    // past the newest.
    let latest = run_dir.join("checkpoints/LATEST");
    let started = Instant::now();
    loop {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no checkpoint"
        );
        let logged =
            std::fs::read_to_string(run_dir.join("metrics.jsonl")).map_or(0, |t| t.lines().count());
        if latest.exists() && logged > 4 && matches!(logged % 4, 1 | 2) {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let checkpoint: u64 = std::fs::read_to_string(&latest).unwrap()["iter-".len()..]
        .parse()
        .unwrap();
    let logged = iterations(&run_dir);
    assert!(
        logged.len() as u64 > checkpoint,
        "the kill lost no iteration: {logged:?}, checkpoint {checkpoint}"
    );
    tear_the_last_records(&run_dir);

    let resumed = checkpoint + 3;
    let steps = (resumed * 64).to_string();
    succeeded(&run(
        &bin,
        &[
            "train", "--config", &config, "--out", run_arg, "--steps", &steps, "--quiet",
        ],
    ));
    assert_eq!(
        iterations(&run_dir),
        (1..=resumed).collect::<Vec<_>>(),
        "not one continuous run"
    );
    if let Some(report) = check_events(&run_dir, &trainer_tags(0)) {
        assert_curves(&report, &CLEANRL_AND_SYMRL_TAGS);
        let last = format!("steps 64..{}", resumed * 64);
        assert!(
            report.contains(&format!("losses/approx_kl: {resumed} points, {last}")),
            "{report}"
        );
    }
}
