//! The hostile inputs of issue 13, run through the `uav_cpp` program itself: each bad
//! input ends with exit status 1 and a message naming the file, field or value, never a
//! panic; damaged or edited checkpoints are refused; a diverging run stops; a second
//! `train` on a locked run directory is refused. And a small `study` that resumes without
//! training or evaluating again, and that reports as one process when split into shards.
//!
//! The program is the example binary that `cargo test` builds beside the test binaries
//! (`target/<profile>/examples/uav_cpp`); `cargo test --workspace` always builds it first
//! (see `cli_support`).

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod cli_support;

use cli_support::{assert_same_report, refused, run, scratch, succeeded};

/// The `uav_cpp` example binary.
fn program() -> PathBuf {
    cli_support::program("uav_cpp")
}

/// Runs `study` for `steps` environment steps, one seed and one evaluation episode, with
/// the reference maps of `maps` (a missing folder: none), into `out`, with `extra` after.
fn run_study(bin: &Path, steps: &str, maps: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "study",
        "--steps",
        steps,
        "--seeds",
        "1",
        "--episodes",
        "1",
        "--reference-maps",
        maps.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    run(bin, &args)
}

/// A run of four iterations of 64 steps on the shipped small maps with a tiny network
/// (well under a second), with `ppo` fields added.
fn tiny_config(ppo: Value) -> Value {
    let mut config = json!({
        "ppo": {"num_envs": 2, "rollout_steps": 64, "batch_size": 32, "epochs": 1,
                "total_steps": 256},
        "checkpoint_every": 1,
        "net": {"kernels": 2, "blocks": 1, "hidden_size": 8, "hidden_layers": 1}
    });
    for (k, v) in ppo.as_object().unwrap() {
        config["ppo"][k] = v.clone();
    }
    config
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn write_json(path: &Path, value: &Value) -> String {
    std::fs::write(path, value.to_string()).unwrap();
    path.display().to_string()
}

/// Trains the tiny configuration into `dir/run` and returns the run directory.
fn tiny_run(bin: &Path, dir: &Path) -> PathBuf {
    let config = write_json(&dir.join("tiny.json"), &tiny_config(json!({})));
    let run_dir = dir.join("run");
    succeeded(&run(
        bin,
        &[
            "train",
            "--config",
            &config,
            "--out",
            run_dir.to_str().unwrap(),
            "--quiet",
        ],
    ));
    run_dir
}

fn latest(run_dir: &Path) -> String {
    std::fs::read_to_string(run_dir.join("checkpoints/LATEST")).unwrap()
}

#[test]
fn networks_too_deep_or_without_kernels_are_config_errors() {
    let bin = program();
    let dir = scratch("net");
    for (net, fragments) in [
        (
            json!({"blocks": 10}),
            ["net.blocks", "smallest map side is 16"],
        ),
        (json!({"kernels": 0}), ["net.kernels", "at least 1"]),
    ] {
        let config = write_json(&dir.join("net.json"), &json!({ "net": net }));
        let out_dir = dir.join("never");
        let out = run(
            &bin,
            &[
                "train",
                "--config",
                &config,
                "--out",
                out_dir.to_str().unwrap(),
            ],
        );
        refused(&out, &fragments);
        assert!(!out_dir.exists(), "a refused run touched its directory");
    }
}

#[test]
fn out_of_range_options_name_the_option_and_range() {
    let bin = program();
    let dir = scratch("options");
    let png = dir.join("m.png");
    let png = png.to_str().unwrap();
    for side in ["0", "100000"] {
        let out = run(&bin, &["maps", "generate", "--side", side, "--out", png]);
        refused(&out, &["--side", side, "1..=256"]);
    }
    refused(
        &run(&bin, &["eval", "--episodes", "0"]),
        &["--episodes", "1..=100000"],
    );
    let map = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/small10.txt");
    let map = map.to_str().unwrap();
    let out = run(
        &bin,
        &[
            "render",
            "heuristic",
            "--map",
            map,
            "--cell-pixels",
            "100000",
            "--out",
            png,
        ],
    );
    refused(&out, &["--cell-pixels", "100000", "1..=64"]);
}

/// One trace line of an episode on the shipped map `small10`.
fn trace_line(position: [i64; 2], steps: Value) -> String {
    let mut target = vec!["0000000000".to_owned(); 10];
    target[5] = "1111000000".to_owned();
    json!({
        "map": "small10", "width": 10, "height": 10, "gym_size": [10, 10],
        "init": {"position": position, "budget": 80, "landed": true, "target": target},
        "init_remaining": 4, "num_steps": 1, "steps": steps,
        "final": {"total_steps": 1}
    })
    .to_string()
}

#[test]
fn bad_traces_are_errors_naming_file_line_and_field() {
    let bin = program();
    let dir = scratch("replay");
    let maps = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps");
    let replay = |name: &str, text: String| {
        let trace = dir.join(name);
        std::fs::write(&trace, text).unwrap();
        let out = run(
            &bin,
            &[
                "replay",
                "--trace",
                trace.to_str().unwrap(),
                "--maps",
                maps.to_str().unwrap(),
            ],
        );
        (trace.display().to_string(), out)
    };
    let (file, out) = replay(
        "outside.jsonl",
        format!("\n{}\n", trace_line([1000, 1000], json!([{"action": 5}]))),
    );
    refused(
        &out,
        &[
            &format!("{file}:2:"),
            "init.position",
            "[1000, 1000]",
            "outside",
        ],
    );
    let (file, out) = replay("actions.jsonl", trace_line([1, 1], json!([{"action": 5}])));
    refused(
        &out,
        &[&format!("{file}:1:"), "steps[0] lacks field \"mask\""],
    );
    let (file, out) = replay("empty.jsonl", String::new());
    refused(&out, &[&file, "no episodes"]);
}

#[test]
fn damaged_checkpoints_are_refused_by_eval_and_train() {
    let bin = program();
    let dir = scratch("damaged");
    let run_dir = tiny_run(&bin, &dir);
    let run_arg = run_dir.to_str().unwrap();
    let config = dir.join("tiny.json");
    let config = config.to_str().unwrap();
    succeeded(&run(&bin, &["eval", "--run", run_arg, "--episodes", "1"]));
    let actor = run_dir
        .join("checkpoints")
        .join(latest(&run_dir))
        .join("actor.safetensors");
    let mut bytes = std::fs::read(&actor).unwrap();
    let middle = bytes.len() - 40;
    bytes[middle] ^= 0x5a;
    std::fs::write(&actor, bytes).unwrap();
    let expected = [actor.to_str().unwrap(), "changed or damaged", "SHA-256"];
    refused(
        &run(&bin, &["eval", "--run", run_arg, "--episodes", "1"]),
        &expected,
    );
    let resume = [
        "train", "--config", config, "--out", run_arg, "--steps", "512", "--quiet",
    ];
    refused(&run(&bin, &resume), &expected);
}

#[test]
fn an_edited_state_is_inconsistent_with_its_checkpoint() {
    let bin = program();
    let dir = scratch("edited");
    let run_dir = tiny_run(&bin, &dir);
    let state = run_dir
        .join("checkpoints")
        .join(latest(&run_dir))
        .join("state.json");
    let text = std::fs::read_to_string(&state).unwrap();
    assert!(text.contains("\"iteration\": 4"), "{text}");
    std::fs::write(
        &state,
        text.replace("\"iteration\": 4", "\"iteration\": 40"),
    )
    .unwrap();
    let config = dir.join("tiny.json");
    let out = run(
        &bin,
        &[
            "train",
            "--config",
            config.to_str().unwrap(),
            "--out",
            run_dir.to_str().unwrap(),
            "--steps",
            "512",
            "--quiet",
        ],
    );
    refused(&out, &[state.to_str().unwrap(), "changed or damaged"]);
}

#[test]
fn without_latest_a_run_continues_from_its_newest_complete_checkpoint() {
    let bin = program();
    let dir = scratch("latest");
    let run_dir = tiny_run(&bin, &dir);
    let config = dir.join("tiny.json");
    let checkpoints = run_dir.join("checkpoints");
    std::fs::remove_file(checkpoints.join("LATEST")).unwrap();
    let resume = |steps: &str| {
        run(
            &bin,
            &[
                "train",
                "--config",
                config.to_str().unwrap(),
                "--out",
                run_dir.to_str().unwrap(),
                "--steps",
                steps,
                "--quiet",
            ],
        )
    };
    succeeded(&resume("512"));
    assert_eq!(latest(&run_dir), "iter-000008");
    let metrics = std::fs::read_to_string(run_dir.join("metrics.jsonl")).unwrap();
    let iterations: Vec<u64> = metrics
        .lines()
        .map(|l| {
            serde_json::from_str::<Value>(l).unwrap()["iteration"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert_eq!(
        iterations,
        (1..=8).collect::<Vec<_>>(),
        "not a continuation"
    );

    // With no complete checkpoint left, it says why it cannot continue.
    std::fs::remove_file(checkpoints.join("LATEST")).unwrap();
    for name in ["iter-000007", "iter-000008"] {
        std::fs::remove_file(checkpoints.join(name).join("checksums.json")).unwrap();
    }
    refused(
        &resume("1024"),
        &[
            "LATEST",
            "is missing",
            "iter-000008 lacks checksums.json",
            "--fresh",
        ],
    );
}

#[test]
fn a_diverging_run_stops_and_keeps_its_last_good_checkpoint() {
    let bin = program();
    let dir = scratch("diverge");
    // Learning rates of 10 throw the policy away in the first update.
    let lr10 = json!({"base": 10.0});
    let config = write_json(
        &dir.join("lr10.json"),
        &tiny_config(json!({"actor_lr": lr10, "critic_lr": lr10})),
    );
    let run_dir = dir.join("lr10");
    let out = run(
        &bin,
        &[
            "train",
            "--config",
            &config,
            "--out",
            run_dir.to_str().unwrap(),
            "--quiet",
        ],
    );
    refused(&out, &["training diverged in iteration 1", "ppo.actor_lr"]);
    assert!(!run_dir.join("checkpoints/LATEST").exists());

    // A critic rate of 1.6 diverges after seven good iterations (with this seed; rates
    // that grow are refused at load); the last good checkpoint stays the run's newest and
    // evaluates.
    let mut growing = tiny_config(json!({
        "actor_lr": {"base": 0.01},
        "critic_lr": {"base": 1.6},
        "total_steps": 4096
    }));
    growing["seed"] = json!(3);
    let config = write_json(&dir.join("growing.json"), &growing);
    let run_dir = dir.join("growing");
    let run_arg = run_dir.to_str().unwrap();
    let out = run(
        &bin,
        &["train", "--config", &config, "--out", run_arg, "--quiet"],
    );
    let text = refused(&out, &["training diverged in iteration"]);
    let good = latest(&run_dir);
    assert!(
        !text.contains("iteration 1:") && good != "iter-000000",
        "{good}: {text}"
    );
    succeeded(&run(
        &bin,
        &[
            "eval",
            "--run",
            run_arg,
            "--episodes",
            "1",
            "--no-rotations",
        ],
    ));
}

#[test]
fn a_second_train_on_the_same_directory_is_refused_until_the_first_ends() {
    let bin = program();
    let dir = scratch("lock");
    let run_dir = dir.join("run");
    let run_arg = run_dir.to_str().unwrap();
    let long = ["train", "--out", run_arg, "--steps", "100000000", "--quiet"];
    let mut first = Command::new(&bin)
        .args(long)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let lock = run_dir.join(".lock");
    let started = Instant::now();
    while !std::fs::read_to_string(&lock).is_ok_and(|t| t.starts_with("pid")) {
        assert!(started.elapsed() < Duration::from_secs(60), "no lock taken");
        std::thread::sleep(Duration::from_millis(50));
    }
    let second = run(&bin, &long);
    first.kill().unwrap();
    first.wait().unwrap();
    refused(
        &second,
        &[
            lock.to_str().unwrap(),
            &format!("pid {}", first.id()),
            "another process",
        ],
    );
    // The killed process left its lock file, but not its lock.
    assert!(lock.exists());
    let config = write_json(&dir.join("tiny.json"), &tiny_config(json!({})));
    succeeded(&run(
        &bin,
        &[
            "train", "--config", &config, "--out", run_arg, "--fresh", "--quiet",
        ],
    ));
}

#[test]
fn a_nested_partial_config_changes_only_its_fields() {
    let bin = program();
    let dir = scratch("nested");
    let config = write_json(
        &dir.join("nested.json"),
        &tiny_config(json!({"actor_lr": {"base": 1e-4}})),
    );
    let run_dir = dir.join("run");
    succeeded(&run(
        &bin,
        &[
            "train",
            "--config",
            &config,
            "--out",
            run_dir.to_str().unwrap(),
            "--steps",
            "64",
            "--quiet",
        ],
    ));
    let written: Value = read_json(&run_dir.join("config.json"));
    let lr = &written["ppo"]["actor_lr"];
    assert_eq!(lr["base"], json!(1e-4));
    assert_eq!(
        lr["decay_rate"],
        json!(0.1),
        "the preset's value is kept: {lr}"
    );
    assert_eq!(written["ppo"]["critic_lr"]["base"], json!(1e-3));
}

#[test]
fn a_study_reuses_its_finished_runs_and_reports_some_arms_apart() {
    let bin = program();
    let dir = scratch("study");
    let out = dir.join("study");
    let none = dir.join("no-reference-maps");
    // One iteration per run; `augment:d4` names the group of one arm only.
    let study_of = |steps: &str, extra: &[&str]| run_study(&bin, steps, &none, &out, extra);
    let study = |extra: &[&str]| study_of("4096", extra);
    let first = succeeded(&study(&["--agents", "baseline,augment:d4"]));
    assert!(first.contains("training baseline, seed 0"), "{first}");
    assert!(first.contains("training augment:d4, seed 0"), "{first}");
    let evaluation = out.join("runs/augment-d4-s0/study/evaluation.json");
    let stored: Value = read_json(&evaluation);
    assert_eq!(stored["episodes"], 1);
    assert!(stored["sampled"].is_null());
    let config: Value = read_json(&out.join("runs/augment-d4-s0/config.json"));
    assert_eq!(config["group"], "d4");
    let results = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(results.contains("| augment:d4 |") && results.contains("| baseline |"));

    // Again, with sampled actions: nothing is trained, only the sampled evaluations run.
    let second = succeeded(&study(&["--agents", "baseline,augment:d4", "--sampled"]));
    assert!(!second.contains("] training"), "{second}");
    assert!(second.contains("] evaluating"), "{second}");
    let stored: Value = read_json(&evaluation);
    assert!(stored["sampled"].is_array());
    let third = succeeded(&study(&["--agents", "baseline,augment:d4", "--sampled"]));
    assert!(
        !third.contains("] training") && !third.contains("] evaluating"),
        "{third}"
    );

    // One arm's report beside the study's.
    let apart = dir.join("apart");
    succeeded(&study(&[
        "--agents",
        "augment:d4",
        "--report",
        apart.to_str().unwrap(),
    ]));
    let results = std::fs::read_to_string(apart.join("results.md")).unwrap();
    assert!(results.contains("| augment:d4 |") && !results.contains("| baseline |"));

    refused(&study(&["--agents", "ens-reg:c8"]), &["`c8`", "c4 or d4"]);

    // A smaller budget is refused, not reported as if the runs had trained for it.
    let both = ["--agents", "baseline,augment:d4"];
    refused(
        &study_of("2048", &both),
        &["trained for 4096 steps", "--steps 2048"],
    );
    // The baseline's run copied into the place of augment:d4's is refused.
    let (baseline, augment) = (out.join("runs/baseline-s0"), out.join("runs/augment-d4-s0"));
    std::fs::remove_dir_all(&augment).unwrap();
    let copied = Command::new("cp")
        .arg("-r")
        .arg(&baseline)
        .arg(&augment)
        .status()
        .unwrap();
    assert!(copied.success());
    refused(
        &study(&both),
        &["a run of baseline", "in the place of augment:d4 seed 0"],
    );
}

#[test]
fn fresh_never_removes_a_users_files() {
    let bin = program();
    let dir = scratch("fresh-user");
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let config = write_json(&dir.join("tiny.json"), &tiny_config(json!({})));
    let out = dir.display().to_string();
    let args = [
        "train", "--config", &config, "--out", &out, "--quiet", "--fresh",
    ];
    refused(&run(&bin, &args), &["notes.txt", "--out"]);
    assert_eq!(
        std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
        "mine"
    );
    assert!(dir.join("tiny.json").is_file());
}

#[test]
fn counts_of_zero_and_misplaced_options_are_refused_before_any_work() {
    let bin = program();
    let dir = scratch("zero-counts");
    let out = dir.join("study").display().to_string();
    for (args, option) in [
        (vec!["train", "--steps", "0"], "--steps"),
        (vec!["study", "--seeds", "0", "--out", &out], "--seeds"),
        (
            vec!["study", "--episodes", "0", "--out", &out],
            "--episodes",
        ),
        (vec!["study", "--steps", "0", "--out", &out], "--steps"),
        (vec!["--out", &out, "train"], "--out"),
    ] {
        let started = Instant::now();
        refused(&run(&bin, &args), &[option]);
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "{args:?} worked before refusing"
        );
    }
    assert!(!dir.join("study/runs").exists(), "a run was started");
    let bmp = dir.join("m.bmp").display().to_string();
    refused(
        &run(&bin, &["maps", "generate", "--side", "16", "--out", &bmp]),
        &["m.bmp", ".png or .txt"],
    );
    assert!(!dir.join("m.bmp").exists());
}

#[test]
fn a_rollout_too_large_for_the_memory_is_refused_up_front() {
    let bin = program();
    let dir = scratch("memory");
    let map = dir.join("city128.png").display().to_string();
    let side = [
        "maps", "generate", "--side", "128", "--seed", "1", "--out", &map,
    ];
    succeeded(&run(&bin, &side));
    let out = dir.join("run").display().to_string();
    // 1.2 GB of address space; the small preset's rollout on 128x128 frames needs 1.6.
    let out = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 1200000 && exec \"$0\" train --maps \"$1\" --out \"$2\" --quiet")
        .args([bin.as_os_str(), map.as_ref(), out.as_ref()])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    refused(
        &out,
        &["1.6 GB", "1.2 GB are available", "ppo.rollout_steps"],
    );
    assert!(!dir.join("run").exists(), "the run directory was touched");
}

#[test]
fn a_study_in_two_shards_reports_as_one_process_and_names_its_missing_run() {
    let bin = program();
    let dir = scratch("shards");
    let none = dir.join("no-reference-maps");
    // Two arms of one seed, one iteration per run.
    let study = |out: &Path, extra: &[&str]| {
        let agents = ["--agents", "baseline,augment"];
        run_study(&bin, "4096", &none, out, &[&agents, extra].concat())
    };
    let (whole, split) = (dir.join("whole"), dir.join("split"));
    succeeded(&study(&whole, &[]));
    let first = succeeded(&study(&split, &["--shard", "0/2"]));
    assert!(first.contains("training baseline, seed 0"), "{first}");
    assert!(!first.contains("training augment"), "{first}");
    assert!(!split.join("results.md").exists(), "a shard reported early");
    succeeded(&study(&split, &["--report-only"]));
    let partial = std::fs::read_to_string(split.join("results.md")).unwrap();
    assert!(
        partial.contains(
            "1 of the study's 2 runs had not been evaluated and are left out: augment seed 0."
        ),
        "{partial}"
    );
    assert!(partial.contains("| baseline |") && !partial.contains("| augment |"));
    let last = succeeded(&study(&split, &["--shard", "1/2"]));
    assert!(!last.contains("training baseline"), "{last}");
    assert!(last.contains("wrote"), "{last}");
    let names = assert_same_report(&whole, &split);
    for name in [
        "results.md",
        "table1.csv",
        "table2_state0.png",
        "curve_solved.svg",
    ] {
        assert!(
            names.contains(&name.to_string()),
            "{name} missing: {names:?}"
        );
    }
}

/// The paper preset reads uavSim's maps as they ship with the project (`maps/uavsim`):
/// under an address-space limit of 1.5 GB it loads the ten maps, builds the run and
/// refuses it for its rollout's memory (2.4 GB of 50x50 frames) before training.
#[test]
fn the_paper_preset_starts_from_the_maps_that_ship_with_the_project() {
    let bin = program();
    let out = scratch("paper-preset");
    let output = Command::new("prlimit")
        .arg("--as=1500000000")
        .arg(&bin)
        .args(["train", "--preset", "paper", "--quiet", "--out"])
        .arg(&*out)
        .env_remove("SYMRL_UAVSIM_REFERENCE")
        .stdin(Stdio::null())
        .output()
        .expect("prlimit starts");
    refused(
        &output,
        &[
            "40000 steps of 15002 floats, 50x50 frames",
            "1.5 GB are available",
        ],
    );
}

/// `bench nn --profile` runs one case of the TensorFlow comparison alone and prints its
/// machine-readable line; an unknown case, or a time that is not positive, is refused by
/// name, the message listing the cases.
#[test]
fn bench_nn_profile_runs_one_case_alone_and_refuses_unknown_ones() {
    let bin = program();
    let args = [
        "bench",
        "nn",
        "--profile",
        "default_fwd_bwd_b128",
        "--seconds",
        "0.2",
    ];
    let out = succeeded(&run(&bin, &args));
    let line = out
        .lines()
        .find_map(|l| l.strip_prefix("default_fwd_bwd_ms_per_sample_b128: "))
        .unwrap_or_else(|| panic!("no time per sample in: {out}"));
    let ms: f64 = line.parse().expect("the time is a number");
    assert!(ms > 0.0 && ms.is_finite(), "{ms}");
    assert!(
        !out.contains("paper_") && !out.contains("fma_peak_gflops"),
        "only the case asked for runs: {out}"
    );
    let unknown = run(&bin, &["bench", "nn", "--profile", "paper_fwd_b16"]);
    refused(
        &unknown,
        &[
            "--profile paper_fwd_b16",
            "paper_fwd_b128",
            "default_fwd_bwd_b512",
        ],
    );
    let never = [
        "bench",
        "nn",
        "--profile",
        "paper_fwd_b128",
        "--seconds",
        "0",
    ];
    refused(&run(&bin, &never), &["--seconds 0", "positive"]);
    // `--seconds` belongs to `--profile`: given without it, it is refused, not ignored.
    refused(
        &run(&bin, &["bench", "nn", "--seconds", "2"]),
        &["--profile"],
    );
    let with_tf = ["bench", "nn", "--tf-only", "--seconds", "2"];
    refused(&run(&bin, &with_tf), &["--tf-only", "--seconds"]);
}
