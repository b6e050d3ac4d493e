//! The options of the training programs and their studies, driven as a user drives them
//! (issues 37 and 38):
//!
//! - a budget that is not whole rollouts trains whole rollouts, and every program says the
//!   steps it trains (`--steps 1500` with rollouts of 1024 trains 2048);
//! - counts no machine could work through (`--seeds 18446744073709551615`) and an agent
//!   named twice are refused before any work;
//! - a shard given other options than its study's is refused before it trains, naming the
//!   option, and a run directory is never a study's `--out` or `--report`;
//! - the classic studies and `uav_cpp study` share one grammar: `--out` names the study's
//!   directory (`--root` stays an alias), `--agents` chooses the agents, and both write
//!   `results.md` and `curve_*.svg`.

mod cli_support;

use cli_support::{refused, run, scratch, stderr, succeeded};
use serde_json::{json, Value};
use std::path::Path;
use std::time::{Duration, Instant};

fn cartpole() -> std::path::PathBuf {
    cli_support::program("cartpole")
}

fn uav_cpp() -> std::path::PathBuf {
    cli_support::program("uav_cpp")
}

/// The run directories below `dir` (those with a `config.json`).
fn run_dirs(dir: &Path) -> Vec<String> {
    let mut found = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries {
            let path = e.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.ends_with("config.json") {
                found.push(d.strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    found.sort();
    found
}

/// The steps of the last line of a run's `metrics.jsonl`.
fn last_step(run_dir: &Path) -> u64 {
    let text = std::fs::read_to_string(run_dir.join("metrics.jsonl")).unwrap();
    let last: Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    last["env_steps"].as_u64().unwrap()
}

#[test]
fn a_classic_budget_is_said_in_the_whole_rollouts_it_trains() {
    let bin = cartpole();
    let dir = scratch("classic-budget");
    let out = dir.join("run");
    let out_arg = out.to_str().unwrap();
    let text = succeeded(&run(&bin, &["train", "--steps", "1500", "--out", out_arg]));
    let rounded =
        "2048 environment steps (--steps 1500 rounded up to whole rollouts of 1024 steps)";
    assert!(
        text.contains(&format!("note: the run trains {rounded}")),
        "{text}"
    );
    assert_eq!(last_step(&out), 2048);
    let whole = dir.join("whole");
    let text = succeeded(&run(
        &bin,
        &["train", "--steps", "2048", "--out", whole.to_str().unwrap()],
    ));
    assert!(!text.contains("note:"), "{text}");

    let study = dir.join("study");
    let args = [
        "study", "--seeds", "1", "--steps", "1500", "--agents", "baseline", "--out",
    ];
    let text = succeeded(&run(
        &bin,
        &[&args[..], &[study.to_str().unwrap()]].concat(),
    ));
    assert!(
        text.contains(&format!("note: each run trains {rounded}")),
        "{text}"
    );
    let results = std::fs::read_to_string(study.join("results.md")).unwrap();
    assert!(
        results.starts_with(&format!("1 agents x 1 seeds; each run trains {rounded}.")),
        "{results}"
    );
    // A budget that rounds past 64 bits is refused before anything is written.
    let huge = dir.join("huge");
    refused(
        &run(
            &bin,
            &[
                "train",
                "--steps",
                "18446744073709551615",
                "--out",
                huge.to_str().unwrap(),
            ],
        ),
        &[
            "--steps 18446744073709551615",
            "does not fit in 64 bits",
            "18446744073709550592",
        ],
    );
    assert!(!huge.exists(), "the run directory was touched");
}

#[test]
fn a_uav_budget_is_said_in_the_whole_rollouts_it_trains() {
    let bin = uav_cpp();
    let dir = scratch("uav-budget");
    let config = json!({
        "ppo": {"num_envs": 2, "rollout_steps": 64, "batch_size": 32, "epochs": 1,
                "total_steps": 100},
        "net": {"kernels": 2, "blocks": 1, "hidden_size": 8, "hidden_layers": 1}
    });
    let file = dir.join("tiny.json");
    std::fs::write(&file, config.to_string()).unwrap();
    let train = |out: &str, extra: &[&str]| {
        let args = ["train", "--config", file.to_str().unwrap(), "--out"];
        run(
            &bin,
            &[&args[..], &[dir.join(out).to_str().unwrap()], extra].concat(),
        )
    };
    let text = succeeded(&train("from-config", &[]));
    assert!(
        text.contains(
            "note: the run trains 128 environment steps (`ppo.total_steps` 100 rounded up to \
             whole rollouts of 64 steps)"
        ),
        "{text}"
    );
    assert!(text.contains("for 128 steps"), "{text}");
    assert_eq!(last_step(&dir.join("from-config")), 128);
    let text = succeeded(&train("from-option", &["--steps", "129"]));
    assert!(
        text.contains("(--steps 129 rounded up to whole rollouts of 64 steps)")
            && text.contains("for 192 steps"),
        "{text}"
    );

    // A study's messages and report say the trained steps.
    let out = dir.join("study");
    let study = cli_support::uav_study(&bin, ("5000", "1", "baseline"), &out, &[]);
    let text = succeeded(&study);
    let rounded =
        "8192 environment steps (--steps 5000 rounded up to whole rollouts of 4096 steps)";
    assert!(
        text.contains(&format!("note: each run trains {rounded}")),
        "{text}"
    );
    assert!(
        text.contains("training baseline, seed 0 (8192 steps)"),
        "{text}"
    );
    assert!(!text.contains("5000 steps"), "{text}");
    let results = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(results.contains(&format!(
        "1 arms x 1 seeds; each run trains {rounded}, 1 scenarios"
    )));
    assert!(results.contains("per 409-step bin"), "{results}");
    assert_eq!(last_step(&out.join("runs/baseline-s0")), 8192);
}

#[test]
fn counts_no_machine_works_through_and_agents_named_twice_are_refused_up_front() {
    let (classic, uav) = (cartpole(), uav_cpp());
    let dir = scratch("study-limits");
    let out = dir.join("study");
    let out = out.to_str().unwrap();
    let both: &[&Path] = &[&classic, &uav];
    let (classic, uav): (&[&Path], &[&Path]) = (&[&classic], &[&uav]);
    let seeds = ["--seeds", "18446744073709551615", "--report-only"];
    let huge = ["--steps", "18446744073709551615"];
    let cases: [(&[&Path], &[&str], &[&str]); 6] = [
        (
            both,
            &seeds,
            &["--seeds", "18446744073709551615", "1..=10000"],
        ),
        (
            both,
            &huge,
            &["--steps 18446744073709551615", "does not fit in 64 bits"],
        ),
        (
            classic,
            &["--agents", "baseline,baseline"],
            &["--agents names baseline twice"],
        ),
        (
            uav,
            &["--agents", "baseline,baseline"],
            &["--agents names the arm baseline twice"],
        ),
        (
            uav,
            &["--agents", "ens-reg,ens-reg:c4"],
            &["ens-reg and ens-reg:c4 train over the same group"],
        ),
        (
            uav,
            &["--episodes", "100001"],
            &["--episodes", "100001", "1..=100000"],
        ),
    ];
    for (programs, options, fragments) in cases {
        for bin in programs {
            let args = [&["study"][..], options, &["--out", out]].concat();
            let started = Instant::now();
            refused(&run(bin, &args), fragments);
            let elapsed = started.elapsed();
            assert!(
                elapsed < Duration::from_secs(10),
                "{args:?} worked before refusing"
            );
        }
    }
    assert!(!dir.join("study").exists(), "a study was started");
}

#[test]
fn a_shard_with_other_options_than_its_study_is_refused_before_it_trains() {
    let bin = cartpole();
    let dir = scratch("shard-options");
    let root = dir.join("study");
    // The study: one seed of two agents, one iteration per run, split into two shards.
    let study = |steps: &str, seeds: &str, agents: &str, shard: &str| {
        let args = [
            "study", "--steps", steps, "--seeds", seeds, "--agents", agents, "--shard", shard,
            "--out",
        ];
        run(&bin, &[&args[..], &[root.to_str().unwrap()]].concat())
    };
    succeeded(&study("1024", "1", "baseline,augment", "0/2"));
    assert_eq!(run_dirs(&root), ["baseline/seed-0"]);
    for (options, fragment) in [
        (
            ["1024", "1", "augment,baseline", "1/2"],
            "--agents is augment,baseline in this shard and baseline,augment in the study",
        ),
        (
            ["2048", "1", "baseline,augment", "1/2"],
            "--steps is 2048 in this shard and 1024",
        ),
        (
            ["1024", "2", "baseline,augment", "1/2"],
            "--seeds is 2 in this shard and 1",
        ),
    ] {
        let [steps, seeds, agents, shard] = options;
        let text = refused(&study(steps, seeds, agents, shard), &[fragment]);
        assert!(text.contains("study/study.json"), "{text}");
        assert_eq!(run_dirs(&root), ["baseline/seed-0"], "{options:?} trained");
    }
    let last = succeeded(&study("1024", "1", "baseline,augment", "1/2"));
    assert!(last.contains("wrote"), "{last}");
    assert_eq!(run_dirs(&root), ["augment/seed-0", "baseline/seed-0"]);
}

#[test]
fn a_uav_shard_with_other_options_is_refused_and_no_run_directory_is_a_studys() {
    let bin = uav_cpp();
    let dir = scratch("uav-shard-options");
    let out = dir.join("study");
    let study = |out: &Path, extra: &[&str]| {
        cli_support::uav_study(&bin, ("4096", "1", "baseline,augment"), out, extra)
    };
    succeeded(&study(&out, &["--shard", "0/2"]));
    assert_eq!(run_dirs(&out), ["runs/baseline-s0"]);
    refused(
        &study(&out, &["--sampled", "--shard", "1/2"]),
        &[
            "--sampled is true in this shard and false in the study",
            "study.json",
        ],
    );
    assert_eq!(run_dirs(&out), ["runs/baseline-s0"], "the shard trained");
    // A run directory is never the study's --out or --report.
    let run_dir = out.join("runs/baseline-s0");
    refused(
        &study(&run_dir, &[]),
        &["--out", "is a run directory", "metrics.jsonl"],
    );
    for report in [
        run_dir.clone(),
        run_dir.join("study"),
        out.join("runs/augment-s0"),
    ] {
        let args = ["--report", report.to_str().unwrap(), "--report-only"];
        refused(&study(&out, &args), &["--report", "is a run directory"]);
    }
    assert!(!run_dir.join("results.md").exists() && !run_dir.join("runs").exists());
    assert_eq!(run_dirs(&out), ["runs/baseline-s0"]);

    let classic = cartpole();
    let train = dir.join("cartpole-run");
    succeeded(&run(
        &classic,
        &[
            "train",
            "--steps",
            "1024",
            "--quiet",
            "--out",
            train.to_str().unwrap(),
        ],
    ));
    let elsewhere = dir.join("cartpole-study");
    let (train_arg, elsewhere_arg) = (train.to_str().unwrap(), elsewhere.to_str().unwrap());
    for (dirs, option) in [
        (vec!["--out", train_arg], "--out"),
        (
            vec!["--out", elsewhere_arg, "--report", train_arg],
            "--report",
        ),
    ] {
        let args = [&["study", "--seeds", "1", "--steps", "1024"][..], &dirs].concat();
        refused(&run(&classic, &args), &[option, "is a run directory"]);
    }
    assert!(!elsewhere.exists(), "the study started");
    assert_eq!(
        run_dirs(&train),
        [""],
        "a study wrote into the run directory"
    );
}

#[test]
fn the_studies_share_one_grammar_and_one_set_of_report_names() {
    let (classic, uav) = (cartpole(), uav_cpp());
    let dir = scratch("study-grammar");
    let (out, root) = (dir.join("out"), dir.join("root"));
    let study = |flag: &str, dir: &Path| {
        let args = [
            "study",
            "--seeds",
            "1",
            "--steps",
            "1024",
            "--agents",
            "ens-reg,baseline",
            flag,
        ];
        run(&classic, &[&args[..], &[dir.to_str().unwrap()]].concat())
    };
    succeeded(&study("--out", &out));
    // `--root` stays, as a hidden alias.
    succeeded(&study("--root", &root));
    cli_support::assert_same_report(&out, &root);
    assert_eq!(run_dirs(&out), ["baseline/seed-0", "ens-reg/seed-0"]);
    let results = std::fs::read_to_string(out.join("results.md")).unwrap();
    let rows: Vec<&str> = results
        .lines()
        .filter(|l| l.starts_with("| ens-reg |") || l.starts_with("| baseline |"))
        .collect();
    assert!(
        rows[0].starts_with("| ens-reg |") && rows[1].starts_with("| baseline |"),
        "{results}"
    );
    assert!(results.contains("| ens-reg | baseline |"), "{results}");
    assert!(out.join("curve_return.svg").is_file() && out.join("iqm.svg").is_file());

    let help = succeeded(&run(&classic, &["study", "--help"]));
    assert!(
        help.contains("--out <OUT>") && help.contains("--agents <AGENTS>"),
        "{help}"
    );
    assert!(!help.contains("--root"), "{help}");
    let uav_help = succeeded(&run(&uav, &["study", "--help"]));
    for option in [
        "--out <OUT>",
        "--agents <AGENTS>",
        "--report <REPORT>",
        "--seeds <SEEDS>",
    ] {
        assert!(
            help.contains(option) && uav_help.contains(option),
            "{option}"
        );
    }
    let out_arg = out.to_str().unwrap();
    refused(
        &run(&classic, &["--out", out_arg, "study"]),
        &["study --out DIR"],
    );
    // Bad arguments exit with status 1, as every other bad input does.
    let bad = run(&classic, &["study", "--agents", "nobody"]);
    assert_eq!(bad.status.code(), Some(1), "{}", stderr(&bad));
}
