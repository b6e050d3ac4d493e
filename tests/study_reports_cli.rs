//! A study's report counts only the runs whose files are the study's (issue 38): run
//! directories copied into other places are refused by their checkpoints even without
//! `config.json`, an emptied, shortened, appended or edited `metrics.jsonl` is refused
//! naming the file and the line, and the UAV study's `evaluation.json` is checked field by
//! field. Driven through the `cartpole` and `uav_cpp` programs with studies of one or two
//! iterations per run (the UAV study of the two cheapest agents).

mod cli_support;

use cli_support::{refused, run, scratch, succeeded};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Copies the directory `from` to `to` (replacing it), as a user's `cp -r` does.
fn copy_dir(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    let copied = Command::new("cp").arg("-r").arg(from).arg(to).status();
    assert!(copied.unwrap().success(), "cp -r {}", from.display());
}

/// Rewrites `file` with `edit` applied to its lines.
fn edit_lines(file: &Path, edit: impl FnOnce(&mut Vec<String>)) {
    let text = std::fs::read_to_string(file).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    edit(&mut lines);
    let joined: String = lines.iter().map(|l| format!("{l}\n")).collect();
    std::fs::write(file, joined).unwrap();
}

/// Sets `field` of line `k` (from 0) of a JSON-lines file.
fn set_field(file: &Path, k: usize, field: &str, value: Value) {
    edit_lines(file, |lines| {
        let mut line: Value = serde_json::from_str(&lines[k]).unwrap();
        line[field] = value;
        lines[k] = line.to_string();
    });
}

/// A copy of the study `whole` in `dir/name` without its report, for one edit.
fn copy_of(whole: &Path, dir: &Path, name: &str) -> PathBuf {
    let copy = dir.join(name);
    copy_dir(whole, &copy);
    std::fs::remove_file(copy.join("results.md")).unwrap();
    copy
}

/// A CartPole study of two agents and two seeds, two iterations per run, in `root`.
fn cartpole_study(bin: &Path, root: &Path, extra: &[&str]) -> std::process::Output {
    let root = root.to_str().unwrap();
    let mut args = vec![
        "study",
        "--seeds",
        "2",
        "--steps",
        "2048",
        "--agents",
        "baseline,ensemble",
        "--out",
        root,
    ];
    args.extend_from_slice(extra);
    run(bin, &args)
}

#[test]
fn a_classic_report_counts_only_runs_whose_files_are_the_studys() {
    let bin = cli_support::program("cartpole");
    let dir = scratch("classic-checks");
    let whole = dir.join("whole");
    succeeded(&cartpole_study(&bin, &whole, &[]));
    let report = |root: &Path| cartpole_study(&bin, root, &["--report-only"]);

    // A run without its config.json is still the study's run: its checkpoint says so.
    let copy = copy_of(&whole, &dir, "no-config");
    std::fs::remove_file(copy.join("ensemble/seed-1/config.json")).unwrap();
    succeeded(&report(&copy));

    // A seed copied into the next seed's place, config.json removed: its checkpoint names
    // seed 0, and the report refuses to count it twice.
    let copy = copy_of(&whole, &dir, "copied-seed");
    copy_dir(&copy.join("baseline/seed-0"), &copy.join("baseline/seed-1"));
    std::fs::remove_file(copy.join("baseline/seed-1/config.json")).unwrap();
    refused(
        &report(&copy),
        &[
            "baseline/seed-1/checkpoints/iter-000002/run.json",
            "a run of baseline seed 0, in the place of baseline seed 1",
        ],
    );
    // The ensemble's run copied into the baseline's place is not reported as baseline.
    let copy = copy_of(&whole, &dir, "copied-agent");
    copy_dir(&copy.join("ensemble/seed-0"), &copy.join("baseline/seed-0"));
    std::fs::remove_file(copy.join("baseline/seed-0/config.json")).unwrap();
    refused(
        &report(&copy),
        &["a run of ensemble seed 0, in the place of baseline seed 0"],
    );
    // An evaluation that nothing vouches for.
    let copy = copy_of(&whole, &dir, "unvouched");
    let run_dir = copy.join("ensemble/seed-0");
    std::fs::remove_file(run_dir.join("config.json")).unwrap();
    std::fs::remove_dir_all(run_dir.join("checkpoints")).unwrap();
    refused(
        &report(&copy),
        &[
            "ensemble/seed-0/eval.json",
            "no config.json and no checkpoint",
        ],
    );

    // The curve of a run, emptied, shortened, appended to, damaged or edited.
    type Edit = fn(&Path);
    let edits: [(&str, Edit, &[&str]); 5] = [
        (
            "emptied",
            |f| std::fs::write(f, "").unwrap(),
            &["holds 0 lines", "iteration 2 at step 2048"],
        ),
        (
            "shortened",
            |f| edit_lines(f, |l| l.truncate(1)),
            &["holds 1 lines (to step 1024)"],
        ),
        (
            "appended",
            |f| edit_lines(f, |l| l.push(l[1].clone())),
            &[
                "metrics.jsonl:3",
                "iteration 2 at step 2048 where iteration 3 was due",
            ],
        ),
        (
            "damaged",
            |f| edit_lines(f, |l| l[0] = "garbage".into()),
            &["metrics.jsonl:1", "expected value"],
        ),
        (
            "edited",
            |f| set_field(f, 1, "mean_return", json!(1e9)),
            &[
                "metrics.jsonl:2",
                "`mean_return` is 1000000000.0",
                "CartPole-v1",
            ],
        ),
    ];
    for (name, edit, fragments) in edits {
        let copy = copy_of(&whole, &dir, name);
        edit(&copy.join("ensemble/seed-1/metrics.jsonl"));
        let text = refused(&report(&copy), fragments);
        assert!(
            text.contains("ensemble/seed-1/metrics.jsonl"),
            "{name}: {text}"
        );
        assert!(!copy.join("results.md").exists(), "{name}: reported");
    }
}

/// A UAV study of two arms and two seeds, one iteration per run, in `out`.
fn uav_study(bin: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    cli_support::uav_study(bin, ("4096", "2", "baseline,augment"), out, extra)
}

/// Edits the study evaluation of one run.
fn edit_evaluation(run_dir: &Path, edit: impl FnOnce(&mut Value)) {
    let file = run_dir.join("study/evaluation.json");
    let mut evaluation: Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    edit(&mut evaluation);
    std::fs::write(&file, evaluation.to_string()).unwrap();
}

#[test]
fn a_uav_report_counts_only_runs_whose_files_and_evaluations_are_the_studys() {
    let bin = cli_support::program("uav_cpp");
    let dir = scratch("uav-checks");
    let whole = dir.join("whole");
    succeeded(&uav_study(&bin, &whole, &[]));
    let report = |out: &Path| uav_study(&bin, out, &["--report-only"]);
    let runs = |out: &Path, name: &str| out.join("runs").join(name);

    let copy = copy_of(&whole, &dir, "no-config");
    std::fs::remove_file(runs(&copy, "augment-s1").join("config.json")).unwrap();
    let text = succeeded(&report(&copy));
    assert!(text.contains("Compute:"), "{text}");

    let copy = copy_of(&whole, &dir, "copied-seed");
    copy_dir(&runs(&copy, "baseline-s0"), &runs(&copy, "baseline-s1"));
    std::fs::remove_file(runs(&copy, "baseline-s1").join("config.json")).unwrap();
    refused(
        &report(&copy),
        &[
            "baseline-s1/checkpoints",
            "run.json",
            "a run of baseline:c4 seed 0, in the place of baseline seed 1",
        ],
    );
    let copy = copy_of(&whole, &dir, "copied-agent");
    copy_dir(&runs(&copy, "augment-s0"), &runs(&copy, "baseline-s0"));
    std::fs::remove_file(runs(&copy, "baseline-s0").join("config.json")).unwrap();
    refused(
        &report(&copy),
        &["a run of augment:c4 seed 0, in the place of baseline seed 0"],
    );

    // Evaluations out of their ranges, without their sets, or evaluated otherwise.
    type Edit = fn(&mut Value);
    let edits: [(&str, Edit, &[&str]); 5] = [
        (
            "solved",
            |e| e["greedy"][0]["solved"] = json!(7.0),
            &["`greedy[0]` (in-distribution): `solved` is 7.0, outside [0, 1]"],
        ),
        (
            "coverage",
            |e| e["greedy"][4]["coverage"] = json!(-3.0),
            &["`greedy[4]` (out-of-distribution): `coverage` is -3.0, outside"],
        ),
        (
            "sets",
            |e| {
                let rows = e["greedy"].as_array_mut().unwrap();
                rows.retain(|r| !r["set"].as_str().unwrap().starts_with("rotated"));
            },
            &[
                "`greedy` holds the sets [in-distribution, out-of-distribution]",
                "rotated 90",
            ],
        ),
        (
            "episodes",
            |e| e["greedy"][1]["episodes"] = json!(30),
            &["`greedy[1]` (rotated 90): holds 3 maps and 30 episodes"],
        ),
        (
            "rd",
            |e| e["greedy"][0]["rd"] = json!(-2.0),
            &["`greedy[0]` (in-distribution): `rd` is -2.0, outside [-1, inf)"],
        ),
    ];
    for (name, edit, fragments) in edits {
        let copy = copy_of(&whole, &dir, name);
        edit_evaluation(&runs(&copy, "augment-s1"), edit);
        let text = refused(&report(&copy), fragments);
        assert!(
            text.contains("augment-s1/study/evaluation.json"),
            "{name}: {text}"
        );
        assert!(!copy.join("results.md").exists(), "{name}: reported");
    }
    // One run with uavSim's maps among runs without: Table I would mix them.
    let copy = copy_of(&whole, &dir, "mixed-sets");
    edit_evaluation(&runs(&copy, "baseline-s1"), |e| {
        let rows = e["greedy"].as_array_mut().unwrap();
        let mut reference = rows[4].clone();
        reference["set"] = json!("out-of-distribution (uavSim)");
        (reference["maps"], reference["episodes"]) = (json!(10), json!(10));
        rows.push(reference);
    });
    refused(
        &report(&copy),
        &[
            "baseline-s0/study/evaluation.json holds no `out-of-distribution (uavSim)` set",
            "baseline-s1",
        ],
    );

    // Curves appended to, or edited so that they claim hours of compute.
    let copy = copy_of(&whole, &dir, "appended");
    edit_lines(&runs(&copy, "baseline-s0").join("metrics.jsonl"), |l| {
        l.push(l[0].clone())
    });
    refused(
        &report(&copy),
        &[
            "baseline-s0/metrics.jsonl:2",
            "lines are missing, repeated or out of order",
        ],
    );
    let copy = copy_of(&whole, &dir, "hours");
    set_field(
        &runs(&copy, "baseline-s0").join("metrics.jsonl"),
        0,
        "collect_seconds",
        json!(1e5),
    );
    let out = report(&copy);
    refused(
        &out,
        &["baseline-s0/metrics.jsonl:1", "exceed `wall_seconds`"],
    );
    assert!(!String::from_utf8_lossy(&out.stdout).contains("Compute:"));
}
