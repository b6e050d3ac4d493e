//! A run resumed over damaged curves keeps every intact record up to its checkpoint and
//! says what it found (issue 38): a flipped byte in the middle of the TensorBoard event file
//! costs that one record, not the ones after it, and a garbage line in `metrics.jsonl`
//! stays in its place, so that the two logs keep the same steps. Driven through `cartpole
//! train`, ten iterations of 1024 steps.

mod cli_support;

use cli_support::{run, scratch, stderr, succeeded};
use std::path::Path;
use symrl::logging::{tfrecord, EVENT_FILE};

/// The steps of the summary events of a run's event file, in order.
fn event_steps(run_dir: &Path) -> Vec<u64> {
    let bytes = std::fs::read(run_dir.join(EVENT_FILE)).unwrap();
    tfrecord::records(&bytes)
        .into_iter()
        .filter_map(|(_, event)| tfrecord::summary_step(event))
        .collect()
}

#[test]
fn a_run_resumed_over_damaged_curves_keeps_every_intact_record_and_says_what_it_found() {
    let bin = cli_support::program("cartpole");
    let dir = scratch("resume-damaged");
    let out = dir.join("run");
    let out_arg = out.to_str().unwrap();
    let train = [
        "train",
        "--steps",
        "10240",
        "--checkpoint-every",
        "6",
        "--quiet",
        "--out",
        out_arg,
    ];
    succeeded(&run(&bin, &train));
    // As if killed before its last checkpoint: it resumes from iteration 6.
    std::fs::remove_dir_all(out.join("checkpoints/iter-000010")).unwrap();
    std::fs::remove_file(out.join("eval.json")).unwrap();
    std::fs::write(out.join("checkpoints/LATEST"), "iter-000006").unwrap();

    // One flipped byte in the event of step 3072, one garbage line for iteration 2.
    let events = out.join(EVENT_FILE);
    let mut bytes = std::fs::read(&events).unwrap();
    let third = tfrecord::records(&bytes)[3].0.clone();
    assert_eq!(event_steps(&out)[2], 3072);
    bytes[(third.start + third.end) / 2] ^= 0x04;
    std::fs::write(&events, &bytes).unwrap();
    let metrics = out.join("metrics.jsonl");
    let mut lines: Vec<String> = std::fs::read_to_string(&metrics)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect();
    let garbage = "{\"iteration\":2,\"env_steps\":20#damaged";
    lines[1] = garbage.to_string();
    std::fs::write(&metrics, lines.join("\n") + "\n").unwrap();

    let resumed = run(&bin, &train);
    succeeded(&resumed);
    let said = stderr(&resumed);
    for fragment in [
        "warning: ",
        "metrics.jsonl: line 2 is not JSON",
        "kept as it is, between the records of steps 1024 and 3072: repair or remove it",
        "events.out.tfevents.symrl: bytes",
        "hold no intact record, between the records of steps 2048 and 4096: dropped; every \
         intact record around them is kept",
    ] {
        assert!(said.contains(fragment), "{fragment:?} missing from: {said}");
    }
    let every: Vec<u64> = (1..=10).map(|k| k * 1024).collect();
    let intact: Vec<u64> = every.iter().copied().filter(|&s| s != 3072).collect();
    assert_eq!(event_steps(&out), intact);
    let text = std::fs::read_to_string(&metrics).unwrap();
    let kept: Vec<&str> = text.lines().collect();
    assert_eq!(kept.len(), 10, "{text}");
    assert_eq!(kept[1], garbage);
    let steps: Vec<u64> = kept
        .iter()
        .filter(|l| **l != garbage)
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["env_steps"]
                .as_u64()
                .unwrap()
        })
        .collect();
    let without_second: Vec<u64> = every.iter().copied().filter(|&s| s != 2048).collect();
    assert_eq!(steps, without_second);

    // Resumed again over intact curves: nothing more to say.
    std::fs::remove_file(out.join("eval.json")).unwrap();
    std::fs::write(out.join("checkpoints/LATEST"), "iter-000006").unwrap();
    std::fs::remove_dir_all(out.join("checkpoints/iter-000010")).unwrap();
    let again = run(&bin, &train);
    succeeded(&again);
    let said = stderr(&again);
    assert!(
        said.contains("line 2 is not JSON") && !said.contains("no intact record"),
        "{said}"
    );
}
