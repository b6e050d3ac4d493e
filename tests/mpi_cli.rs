//! One training run over two MPI processes (`mpirun -n 2`, the `mpi` feature): the
//! examples train as one process with all the environments, and a killed worker stops the
//! run, which then resumes from its last checkpoint exactly.
//!
//! Built only with the feature (`cargo build --features mpi --examples && cargo test
//! --features mpi --test mpi_cli`; `.ci/run` installs OpenMPI and runs it). Without
//! `mpirun` on the `PATH` the tests fail, saying so. The agent is `baseline`, whose
//! figures agree with one process to 1e-4 relative over a few iterations
//! (tests/data_parallel.rs says why the ensembles' agree less closely). Over tens of
//! iterations the rounding differences grow, so the long run is compared with an
//! uninterrupted run over two workers, which it equals bit for bit.
#![cfg(feature = "mpi")]

mod cli_support;

use cli_support::{program, scratch, stderr, succeeded};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The relative tolerance of the losses (tests/data_parallel.rs).
const TOLERANCE: f64 = 1e-4;
/// The absolute tolerance of the losses: the policy loss and the KL estimate are means of
/// terms of size 1 that nearly cancel (the advantages have mean 0), so their rounding is
/// that of the terms, about 1e-7, whatever their value.
const ABSOLUTE: f64 = 1e-6;

/// `mpirun` from the `PATH`.
///
/// # Panics
///
/// When there is none: the `mpi` feature builds against an MPI library, whose launcher
/// these tests need.
fn mpirun() -> PathBuf {
    std::env::var_os("PATH")
        .and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|p| p.join("mpirun"))
                .find(|p| p.is_file())
        })
        .expect("mpirun is not on the PATH (apt-get install openmpi-bin)")
}

/// `bin args` as `mpirun -n 2` starts it, with `tag` in every process's environment.
fn two_workers(mpirun: &Path, bin: &Path, args: &[&str], tag: &str) -> Command {
    let mut cmd = Command::new(mpirun);
    cmd.args(["-n", "2", "--oversubscribe"])
        .arg(bin)
        .args(args)
        .env("SYMRL_MPI_TEST", tag)
        // The tests may run as root (CI containers); OpenMPI refuses that unless told.
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .stdin(Stdio::null());
    cmd
}

fn output(mut cmd: Command) -> Output {
    cmd.output().expect("the program starts")
}

/// `train` of a classic-control program (`cartpole`, `pendulum`): the baseline agent, a
/// checkpoint after every iteration.
fn classic_args(out: &Path, steps: u64) -> Vec<String> {
    [
        "train",
        "--agent",
        "baseline",
        "--steps",
        &steps.to_string(),
        "--out",
        &out.display().to_string(),
        "--quiet",
        "--checkpoint-every",
        "1",
    ]
    .map(String::from)
    .to_vec()
}

fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

/// The records of a run's `metrics.jsonl`.
fn metrics(run: &Path) -> Vec<Value> {
    let path = run.join("metrics.jsonl");
    std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The same iterations, counts and episodes exactly, losses within `tolerance` relative
/// (0: exactly; otherwise plus [`ABSOLUTE`]), timings ignored.
fn assert_same_metrics(one: &[Value], two: &[Value], tolerance: f64) {
    assert_eq!(one.len(), two.len(), "iterations");
    let timings = [
        "steps_per_second",
        "collect_seconds",
        "update_seconds",
        "wall_seconds",
    ];
    for (a, b) in one.iter().zip(two) {
        let (a, b) = (a.as_object().unwrap(), b.as_object().unwrap());
        assert_eq!(
            a.keys().collect::<Vec<_>>(),
            b.keys().collect::<Vec<_>>(),
            "fields"
        );
        for (key, x) in a {
            let y = &b[key];
            match (x.as_f64(), y.as_f64()) {
                _ if timings.contains(&key.as_str()) => {}
                (Some(x), Some(y)) if x.fract() != 0.0 || y.fract() != 0.0 => {
                    let floor = if tolerance > 0.0 { ABSOLUTE } else { 0.0 };
                    let allowed = tolerance * x.abs().max(y.abs()) + floor;
                    assert!((x - y).abs() <= allowed, "{key}: {x} vs {y} in {a:?}");
                }
                _ => assert_eq!(x, y, "{key}"),
            }
        }
    }
}

#[test]
fn two_processes_train_cartpole_as_one_process_with_all_environments() {
    let (mpirun, bin) = (mpirun(), program("cartpole"));
    let dir = scratch("mpi-cartpole");
    let (one, two) = (dir.join("one"), dir.join("two"));
    succeeded(&cli_support::run(&bin, &strs(&classic_args(&one, 6144))));
    let out = output(two_workers(
        &mpirun,
        &bin,
        &strs(&classic_args(&two, 6144)),
        "same",
    ));
    let stdout = succeeded(&out);
    // The leader alone evaluates and reports.
    assert_eq!(stdout.matches("wall_s:").count(), 1, "{stdout}");
    assert_same_metrics(&metrics(&one), &metrics(&two), TOLERANCE);
    let eval = |run: &Path| -> Value {
        serde_json::from_slice(&std::fs::read(run.join("eval.json")).unwrap()).unwrap()
    };
    for key in ["mean_return", "mirrored_mean_return"] {
        assert_eq!(eval(&one)[key], eval(&two)[key], "{key}");
    }
    // The same files (the leader's alone), the same checkpoints.
    let names = |run: &Path| {
        let mut n: Vec<String> = std::fs::read_dir(run)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        n.sort();
        n
    };
    assert_eq!(names(&one), names(&two));
    assert_eq!(
        names(&one.join("checkpoints")),
        names(&two.join("checkpoints"))
    );
}

#[test]
fn two_processes_train_pendulum_with_normalised_rewards_as_one_process() {
    let (mpirun, bin) = (mpirun(), program("pendulum"));
    let dir = scratch("mpi-pendulum");
    let (one, two) = (dir.join("one"), dir.join("two"));
    succeeded(&cli_support::run(&bin, &strs(&classic_args(&one, 4096))));
    let args = classic_args(&two, 4096);
    succeeded(&output(two_workers(
        &mpirun,
        &bin,
        &strs(&args),
        "pendulum",
    )));
    assert_same_metrics(&metrics(&one), &metrics(&two), TOLERANCE);
}

#[test]
fn two_processes_train_the_uav_agent_as_one_process() {
    let (mpirun, bin) = (mpirun(), program("uav_cpp"));
    let dir = scratch("mpi-uav");
    let args = |out: &Path| {
        [
            "train",
            "--agent",
            "baseline",
            "--steps",
            "8192",
            "--quiet",
            "--out",
            &out.display().to_string(),
        ]
        .map(String::from)
        .to_vec()
    };
    let (one, two) = (dir.join("one"), dir.join("two"));
    succeeded(&cli_support::run(&bin, &strs(&args(&one))));
    succeeded(&output(two_workers(
        &mpirun,
        &bin,
        &strs(&args(&two)),
        "uav",
    )));
    assert_same_metrics(&metrics(&one), &metrics(&two), TOLERANCE);
}

/// The processes whose environment holds `SYMRL_MPI_TEST=tag` and MPI rank `rank`.
fn worker_pids(tag: &str, rank: u32) -> Vec<u32> {
    let wanted = [
        format!("SYMRL_MPI_TEST={tag}"),
        format!("OMPI_COMM_WORLD_RANK={rank}"),
    ];
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            let Ok(env) = std::fs::read(format!("/proc/{pid}/environ")) else {
                return false;
            };
            let vars: Vec<&[u8]> = env.split(|&b| b == 0).collect();
            wanted.iter().all(|w| vars.contains(&w.as_bytes()))
        })
        .collect()
}

/// The iteration of the newest checkpoint in `run`, if any.
fn latest_checkpoint(run: &Path) -> Option<u64> {
    let latest = std::fs::read_to_string(run.join("checkpoints/LATEST")).ok()?;
    latest.trim().strip_prefix("iter-")?.parse().ok()
}

#[test]
fn a_killed_worker_stops_the_run_and_a_resume_continues_from_the_checkpoint() {
    let (mpirun, bin) = (mpirun(), program("cartpole"));
    let dir = scratch("mpi-kill");
    let (straight, killed) = (dir.join("straight"), dir.join("killed"));
    let steps = 60 * 1024;
    let tag = format!("kill-{}", std::process::id());
    let uninterrupted = classic_args(&straight, steps);
    succeeded(&output(two_workers(
        &mpirun,
        &bin,
        &strs(&uninterrupted),
        &tag,
    )));
    let args = classic_args(&killed, steps);
    let mut cmd = two_workers(&mpirun, &bin, &strs(&args), &tag);
    let mut job = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    while latest_checkpoint(&killed).is_none_or(|i| i < 3) {
        assert!(Instant::now() < deadline, "no checkpoint after 120 s");
        assert!(
            job.try_wait().unwrap().is_none(),
            "the run ended before the kill"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let victims = worker_pids(&tag, 1);
    assert_eq!(victims.len(), 1, "worker 1's process: {victims:?}");
    let killed_at = latest_checkpoint(&killed).unwrap();
    let kill = Command::new("kill")
        .args(["-KILL", &victims[0].to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = job.wait_with_output().unwrap();
    assert!(
        !out.status.success(),
        "mpirun succeeded after a worker was killed"
    );
    assert!(
        worker_pids(&tag, 0).is_empty(),
        "worker 0 outlived the run: {}",
        stderr(&out)
    );
    let stopped_at = latest_checkpoint(&killed).unwrap();
    assert!(
        stopped_at >= killed_at && stopped_at < 60,
        "checkpoint {stopped_at}"
    );
    // The resume, over two workers again, continues from the checkpoint to the end, and
    // its curve is the uninterrupted run's, exactly.
    succeeded(&output(two_workers(&mpirun, &bin, &strs(&args), &tag)));
    assert_eq!(latest_checkpoint(&killed), Some(60));
    assert_same_metrics(&metrics(&straight), &metrics(&killed), 0.0);
}
