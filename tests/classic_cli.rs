//! The run directories of the classic-control programs (`cartpole`, `pendulum`), driven as
//! a user drives them: `--fresh` and `--out` never delete or overwrite a file no run wrote,
//! one writer per run directory, periodic checkpoints that resume exactly, an interrupted
//! checkpoint replacement that is repaired, finished runs that keep their figures, and
//! studies that report only the runs they asked for, also when split into the shards of a
//! job array. Every budget is a few iterations.

mod cli_support;

use cli_support::{assert_same_report, refused, run, scratch, stderr, succeeded};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn cartpole() -> PathBuf {
    cli_support::program("cartpole")
}

/// Trains a CartPole run of `steps` (1024 per iteration) into `out`, a checkpoint after
/// every iteration, with `extra` options.
fn train(bin: &Path, out: &Path, steps: u64, extra: &[&str]) -> std::process::Output {
    let steps = steps.to_string();
    let out = out.display().to_string();
    let mut args = vec![
        "train",
        "--steps",
        &steps,
        "--out",
        &out,
        "--quiet",
        "--checkpoint-every",
        "1",
    ];
    args.extend_from_slice(extra);
    run(bin, &args)
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The lines of a run's `metrics.jsonl` without the fields that time it.
fn untimed_metrics(run: &Path) -> Vec<serde_json::Value> {
    read(&run.join("metrics.jsonl"))
        .lines()
        .map(|l| {
            let mut line: serde_json::Value = serde_json::from_str(l).unwrap();
            let fields = line.as_object_mut().unwrap();
            for timing in [
                "steps_per_second",
                "collect_seconds",
                "update_seconds",
                "wall_seconds",
            ] {
                assert!(fields.remove(timing).is_some(), "no {timing} in {l}");
            }
            line
        })
        .collect()
}

#[test]
fn fresh_refuses_a_directory_holding_a_users_files_and_keeps_them() {
    for name in ["cartpole", "pendulum"] {
        let bin = cli_support::program(name);
        let dir = scratch(&format!("fresh-{name}"));
        std::fs::write(dir.join("thesis.tex"), "mine").unwrap();
        let out = dir.display().to_string();
        for fresh in [true, false] {
            let mut args = vec!["train", "--steps", "512", "--out", &out, "--quiet"];
            if fresh {
                args.push("--fresh");
            }
            refused(&run(&bin, &args), &["thesis.tex", "--out"]);
        }
        assert_eq!(read(&dir.join("thesis.tex")), "mine");
        assert_eq!(
            std::fs::read_dir(&*dir).unwrap().count(),
            1,
            "nothing added"
        );
    }
}

#[test]
fn fresh_in_the_current_directory_is_refused() {
    let bin = cartpole();
    let dir = scratch("fresh-dot");
    std::fs::write(dir.join("Cargo.toml"), "[package]").unwrap();
    let out = Command::new(&bin)
        .args([
            "train", "--fresh", "--out", ".", "--steps", "512", "--quiet",
        ])
        .current_dir(&*dir)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    refused(&out, &["Cargo.toml"]);
    assert_eq!(read(&dir.join("Cargo.toml")), "[package]");
}

#[test]
fn fresh_removes_only_what_the_run_wrote() {
    let bin = cartpole();
    let dir = scratch("fresh-own");
    let out = dir.join("run");
    succeeded(&train(&bin, &out, 512, &[]));
    succeeded(&train(&bin, &out, 1024, &["--fresh"]));
    let config = read(&out.join("config.json"));
    assert!(config.contains("\"total_steps\": 1024"), "{config}");
}

#[test]
fn a_second_writer_is_refused_while_the_first_runs() {
    let bin = cartpole();
    let dir = scratch("second-writer");
    let out = dir.join("run");
    let mut first = Command::new(&bin)
        .args(["train", "--steps", "100000000", "--quiet", "--out"])
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !out.join("config.json").exists() {
        assert!(started.elapsed() < Duration::from_secs(60), "never started");
        std::thread::sleep(Duration::from_millis(50));
    }
    let second = train(&bin, &out, 512, &["--agent", "baseline"]);
    first.kill().unwrap();
    first.wait().unwrap();
    refused(
        &second,
        &["another process", &format!("pid {}", first.id())],
    );
    assert!(read(&out.join("config.json")).contains("\"ensemble\""));
}

#[test]
fn a_finished_run_keeps_its_checkpoint_and_figures() {
    let bin = cartpole();
    let dir = scratch("finished");
    let out = dir.join("run");
    succeeded(&train(&bin, &out, 2048, &[]));
    let eval = read(&out.join("eval.json"));
    let ckpt = out.join("checkpoints/iter-000002/actor.safetensors");
    let written = std::fs::metadata(&ckpt).unwrap().modified().unwrap();
    succeeded(&train(&bin, &out, 2048, &[]));
    assert_eq!(read(&out.join("eval.json")), eval, "eval.json rewritten");
    assert_eq!(
        std::fs::metadata(&ckpt).unwrap().modified().unwrap(),
        written,
        "an unchanged checkpoint was rewritten"
    );
}

#[test]
fn a_run_killed_between_checkpoints_resumes_exactly() {
    let bin = cartpole();
    let dir = scratch("resume");
    let whole = dir.join("whole");
    succeeded(&train(&bin, &whole, 4096, &[]));
    // The same run "killed" after its third iteration's checkpoint: the fourth's is gone,
    // and so is the evaluation; the log holds a line the checkpoint does not know.
    let cut = dir.join("cut");
    succeeded(&train(&bin, &cut, 4096, &[]));
    let ckpts = cut.join("checkpoints");
    std::fs::remove_dir_all(ckpts.join("iter-000004")).unwrap();
    std::fs::write(ckpts.join("LATEST"), "iter-000003").unwrap();
    std::fs::remove_file(cut.join("eval.json")).unwrap();
    succeeded(&train(&bin, &cut, 4096, &[]));
    assert_eq!(untimed_metrics(&cut), untimed_metrics(&whole));
    let returns = |d: &Path| {
        let v: serde_json::Value = serde_json::from_str(&read(&d.join("eval.json"))).unwrap();
        (v["mean_return"].clone(), v["mirrored_mean_return"].clone())
    };
    assert_eq!(returns(&cut), returns(&whole));
    let kept = std::fs::read_dir(&ckpts).unwrap().count();
    assert_eq!(kept, 3, "two checkpoints and LATEST");
}

#[test]
fn an_interrupted_checkpoint_replacement_is_repaired() {
    let bin = cartpole();
    let dir = scratch("repair");
    let out = dir.join("run");
    succeeded(&train(&bin, &out, 2048, &[]));
    let ckpts = out.join("checkpoints");
    let eval = read(&out.join("eval.json"));
    // Killed after moving the old copy aside (this version), or after removing it with
    // the new one still in its temporary (older versions): `LATEST` names a missing one.
    for hidden in [".iter-000002.old", ".iter-000002.tmp-4000000"] {
        std::fs::rename(ckpts.join("iter-000002"), ckpts.join(hidden)).unwrap();
        succeeded(&train(&bin, &out, 2048, &[]));
        assert!(
            ckpts.join("iter-000002/checksums.json").is_file(),
            "{hidden}"
        );
        assert!(!ckpts.join(hidden).exists(), "{hidden}");
        assert_eq!(read(&out.join("eval.json")), eval);
    }
}

#[test]
fn zero_steps_and_the_out_option_before_the_subcommand() {
    let bin = cartpole();
    let dir = scratch("options");
    for args in [
        &["train", "--steps", "0"][..],
        &["study", "--steps", "0"],
        &["study", "--seeds", "0"],
    ] {
        let out = run(&bin, args);
        assert!(!out.status.success(), "{args:?} accepted");
        let text = stderr(&out);
        assert!(
            text.contains(args[1]) && !text.contains("panicked"),
            "{text}"
        );
    }
    let out = dir.join("before");
    let text = format!("{}", out.display());
    succeeded(&run(
        &bin,
        &["--out", &text, "train", "--steps", "512", "--quiet"],
    ));
    assert!(
        out.join("eval.json").is_file(),
        "--out before train ignored"
    );
    refused(
        &run(&bin, &["--out", &text, "study", "--steps", "512"]),
        &["--out", "study"],
    );
}

/// Runs a CartPole study of one seed and 512 steps per run in `root`.
fn study(bin: &Path, root: &Path, steps: &str, cwd: &Path) -> std::process::Output {
    Command::new(bin)
        .args(["study", "--seeds", "1", "--steps", steps, "--root"])
        .arg(root)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

#[test]
fn a_study_reports_into_its_root_and_refuses_runs_of_another_arm_or_budget() {
    let bin = cartpole();
    let dir = scratch("study");
    let root = dir.join("root");
    succeeded(&study(&bin, &root, "512", &dir));
    assert!(
        root.join("results.md").is_file(),
        "the report goes to --root"
    );
    assert!(!dir.join("docs").exists(), "docs/results written unasked");
    // Another budget: refused, naming the run's file and the option.
    refused(
        &study(&bin, &root, "1024", &dir),
        &["config.json", "--steps 1024", "512"],
    );
    // An edited evaluation: refused, naming the file.
    let eval = root.join("ensemble/seed-0/eval.json");
    let original = read(&eval);
    let v: serde_json::Value = serde_json::from_str(&original).unwrap();
    let edited = original.replace(&v["mean_return"].to_string(), "1e308");
    assert_ne!(edited, original);
    std::fs::write(&eval, edited).unwrap();
    refused(
        &study(&bin, &root, "512", &dir),
        &["eval.json", "mean_return", "1e308"],
    );
    std::fs::write(&eval, original).unwrap();
    // The baseline's run copied into the ensemble's place: refused.
    let ensemble = root.join("ensemble/seed-0");
    std::fs::remove_dir_all(&ensemble).unwrap();
    std::fs::create_dir_all(&ensemble).unwrap();
    for f in ["config.json", "eval.json", "metrics.jsonl"] {
        std::fs::copy(root.join("baseline/seed-0").join(f), ensemble.join(f)).unwrap();
    }
    refused(
        &study(&bin, &root, "512", &dir),
        &["a run of baseline seed 0", "ensemble seed 0"],
    );
}

#[test]
fn of_two_study_processes_the_last_to_finish_reports() {
    let bin = cartpole();
    let dir = scratch("study-two");
    let root = dir.join("root");
    // Another process holds the first run: this study skips it and trains the others.
    let held = root.join("baseline/seed-0");
    let lock = symrl::io::DirLock::acquire(&held).unwrap();
    let other = Command::new(&bin)
        .args(["study", "--seeds", "2", "--steps", "512", "--root"])
        .arg(&root)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !root.join("augment/seed-0/eval.json").exists() {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "the study stalled"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // The holder finishes its run while the study still trains (eight runs left).
    drop(lock);
    succeeded(&train(&bin, &held, 512, &["--agent", "baseline"]));
    let out = other.wait_with_output().unwrap();
    let text = succeeded(&out);
    assert!(root.join("results.md").is_file(), "no report: {text}");
}

#[test]
fn a_full_disk_and_an_unwritable_report_name_their_file_and_option() {
    let bin = cartpole();
    let dir = scratch("full");
    let out = dir.join("run");
    std::fs::create_dir_all(&out).unwrap();
    // `metrics.jsonl` on a device that is always full.
    std::os::unix::fs::symlink("/dev/full", out.join("metrics.jsonl")).unwrap();
    refused(
        &train(&bin, &out, 1024, &[]),
        &["metrics.jsonl", "No space left on device"],
    );
    std::fs::write(dir.join("file"), "").unwrap();
    let report = dir.join("file/report").display().to_string();
    let root = dir.join("root").display().to_string();
    let args = [
        "study", "--seeds", "1", "--steps", "512", "--root", &root, "--report", &report,
    ];
    refused(&run(&bin, &args), &["--report", "file/report"]);
    assert!(
        !dir.join("root").exists(),
        "a run trained before the refusal"
    );
}

/// A CartPole study of two seeds and two iterations per run in `root`, with `extra`.
fn two_seed_study(bin: &Path, root: &Path, extra: &[&str]) -> std::process::Output {
    let root = root.display().to_string();
    let mut args = vec!["study", "--seeds", "2", "--steps", "2048", "--root", &root];
    args.extend_from_slice(extra);
    run(bin, &args)
}

#[test]
fn a_study_in_three_shards_reports_as_one_process_and_names_its_missing_runs() {
    let bin = cartpole();
    let dir = scratch("shards");
    let (whole, split) = (dir.join("whole"), dir.join("split"));
    succeeded(&two_seed_study(&bin, &whole, &[]));
    refused(
        &two_seed_study(&bin, &split, &["--report-only"]),
        &["no run", "nothing to report"],
    );
    // Shard 0 of 3 holds runs 0, 3, 6 and 9 of the study's order (seed by seed, the
    // agents in order), and nothing else is trained.
    let first = succeeded(&two_seed_study(&bin, &split, &["--shard", "0/3"]));
    assert!(
        first.contains("shard 0/3: 4 of the study's 10 runs"),
        "{first}"
    );
    assert!(!split.join("results.md").exists(), "a shard reported early");
    let trained = |agent: &str, seed: u64| {
        split
            .join(format!("{agent}/seed-{seed}/eval.json"))
            .is_file()
    };
    let agents = ["baseline", "augment", "ensemble", "regularized", "ens-reg"];
    for k in 0..10 {
        let (agent, seed) = (agents[k % 5], (k / 5) as u64);
        assert_eq!(trained(agent, seed), k % 3 == 0, "{agent} seed {seed}");
    }
    let partial = succeeded(&two_seed_study(&bin, &split, &["--report-only"]));
    let missing = "Missing: 6 of the study's 10 runs had not finished and are left out: \
                   augment seed 0, ensemble seed 0, ens-reg seed 0, baseline seed 1, \
                   ensemble seed 1, regularized seed 1.";
    assert!(partial.contains(missing), "{partial}");
    let table = std::fs::read_to_string(split.join("results.md")).unwrap();
    assert!(table.contains(missing), "{table}");
    // The other shards, as separate processes: the last reports.
    succeeded(&two_seed_study(&bin, &split, &["--shard", "1/3"]));
    let last = succeeded(&two_seed_study(&bin, &split, &["--shard", "2/3"]));
    assert!(last.contains("wrote"), "{last}");
    let names = assert_same_report(&whole, &split);
    assert!(names.contains(&"curve_return.svg".to_string()), "{names:?}");
    // The report job after the array writes the same report again.
    succeeded(&two_seed_study(&bin, &split, &["--report-only"]));
    assert_same_report(&whole, &split);
    assert!(!std::fs::read_to_string(split.join("results.md"))
        .unwrap()
        .contains("Missing"));
}

#[test]
fn a_shard_that_is_not_one_of_n_is_refused_naming_the_option() {
    let bin = cartpole();
    let dir = scratch("bad-shard");
    let root = dir.join("root");
    for (shard, why) in [
        ("0/0", "at least 1"),
        ("3/2", "0 to 1"),
        ("2/2", "0 to 1"),
        ("a/b", "is not I/N"),
        ("1", "is not I/N"),
    ] {
        let out = two_seed_study(&bin, &root, &["--shard", shard]);
        assert!(!out.status.success(), "--shard {shard} accepted");
        let text = stderr(&out);
        for fragment in ["--shard", shard, why] {
            assert!(text.contains(fragment), "{fragment:?} missing from: {text}");
        }
    }
    let out = two_seed_study(&bin, &root, &["--shard", "0/2", "--report-only"]);
    assert!(
        stderr(&out).contains("cannot be used with"),
        "{}",
        stderr(&out)
    );
    assert!(!root.exists(), "a run was started");
}
