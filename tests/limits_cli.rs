//! Limits before work (issue 38), through the programs themselves: values that would hang
//! or exhaust memory are refused up front with the reason (`bench` options, rollouts,
//! configurations); a GIF is encoded frame by frame, and refused when even one frame cannot
//! fit; a build without MPI started by `mpirun`, another program's run directory and a
//! loop of symbolic links as `--out` are named as such. Each refusal is exit status 1 and a
//! message, never a panic or an abort.
//!
//! The programs are the example binaries that `cargo test` builds beside the test binaries
//! (see `cli_support`).

mod cli_support;

#[allow(dead_code, unused_imports, unused_macros)] // only the presets are used here
#[path = "../examples/uav_cpp/run_config.rs"]
mod run_config;

use cli_support::{program, refused, run, scratch, stderr, succeeded};
use std::path::Path;
use std::process::{Command, Output, Stdio};

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn benchmark_options_that_would_never_end_are_refused() {
    let bin = program("uav_cpp");
    for seconds in ["nan", "inf", "-inf", "0", "1e9"] {
        let out = run(&bin, &["bench", "env", &format!("--seconds={seconds}")]);
        refused(&out, &["--seconds", "(0, 3600]"]);
    }
    for (args, fragments) in [
        (
            &["bench", "workers", "--iterations", "0"][..],
            &["--iterations", "1..=1000"][..],
        ),
        (
            &["bench", "workers", "--epochs", "1000000"],
            &["--epochs", "1..=100"],
        ),
        (
            &["bench", "workers", "--gbits", "nan"],
            &["--gbits", "(0, 1e6]"],
        ),
        (
            &["bench", "train", "--iterations", "100000"],
            &["--iterations", "1..=1000"],
        ),
    ] {
        refused(&run(&bin, args), fragments);
    }
}

#[test]
fn a_rollout_that_cannot_fit_in_memory_is_refused_before_it_is_allocated() {
    let bin = program("uav_cpp");
    // Once an abort after 23 s of allocating: 1.6e9 steps of 1538 floats are 9.8 TB.
    let out = run(&bin, &["bench", "workers", "--rollout-steps", "1600000000"]);
    refused(
        &out,
        &[
            "9843.2 GB",
            "1600000000 steps of 1538 floats",
            "lower `--rollout-steps`",
        ],
    );
}

#[test]
fn configurations_that_would_hang_are_refused_before_the_run_directory_is_made() {
    let bin = program("uav_cpp");
    let dir = scratch("limits-config");
    let run_dir = dir.join("run");
    for (i, (config, fragments)) in [
        (
            r#"{"env": {"targets": {"shape_range": [1, 4294967295]}}}"#,
            &["shape_range [1, 4294967295]", "more than 64 shapes"][..],
        ),
        (
            r#"{"net": {"kernel_size": 1000, "kernels": 1}}"#,
            &["net.kernel_size", "1000", "use at most 31"],
        ),
        (
            r#"{"env": {"charge_amount": 4294967295}}"#,
            &["charge_amount 4294967295 exceeds 1000000000"],
        ),
        (
            r#"{"ppo": {"entropy_coef": -1000}}"#,
            &["`entropy_coef` (-1000) must lie in [0, inf)"],
        ),
        (
            r#"{"net": {"kernel": 64}}"#,
            &["`net.kernel`: unknown field `kernel`"],
        ),
        (
            r#"{"ppo": {"epochs": 2, "epochs": 3}}"#,
            &["duplicate key `ppo.epochs`"],
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let file = dir.join(format!("config{i}.json"));
        std::fs::write(&file, config).unwrap();
        let out = run(
            &bin,
            &["train", "--config", path(&file), "--out", path(&run_dir)],
        );
        refused(&out, fragments);
        assert!(!run_dir.exists(), "{config}: the run directory was made");
    }
    let toml = dir.join("nan.toml");
    std::fs::write(&toml, "[ppo]\ngae_lambda = nan\n").unwrap();
    let out = run(
        &bin,
        &["train", "--config", path(&toml), "--out", path(&run_dir)],
    );
    refused(&out, &["`ppo.gae_lambda` is NaN", "must be finite"]);
}

#[test]
fn another_programs_run_directory_or_configuration_is_named_as_such() {
    let (uav, cartpole, pendulum) = (program("uav_cpp"), program("cartpole"), program("pendulum"));
    let dir = scratch("limits-programs");
    let cartpole_run = dir.join("cartpole");
    succeeded(&run(
        &cartpole,
        &[
            "train",
            "--steps",
            "1",
            "--quiet",
            "--out",
            path(&cartpole_run),
        ],
    ));
    let config = cartpole_run.join("config.json");
    let out = run(
        &uav,
        &[
            "train",
            "--config",
            path(&config),
            "--out",
            path(&dir.join("u")),
        ],
    );
    refused(
        &out,
        &["config.json: this is the configuration of a cartpole run, not of a uav_cpp run"],
    );
    let holds = format!("{} holds a cartpole run", cartpole_run.display());
    for args in [
        &["train", "--out", path(&cartpole_run)][..],
        &["eval", "--run", path(&cartpole_run)],
        &["render", "agent", "--run", path(&cartpole_run)],
    ] {
        let text = refused(&run(&uav, args), &[&holds, "not a uav_cpp run"]);
        assert!(!text.contains("unknown field"), "{text}");
    }
    let out = run(
        &pendulum,
        &["train", "--steps", "1", "--out", path(&cartpole_run)],
    );
    refused(&out, &[&holds, "not a pendulum run"]);

    // A UAV run's configuration, as `uav_cpp train` writes it, given to CartPole: once
    // "unknown field `kernels`".
    let uav_run = dir.join("uav");
    std::fs::create_dir_all(&uav_run).unwrap();
    let written = serde_json::to_vec_pretty(&run_config::RunConfig::default()).unwrap();
    std::fs::write(uav_run.join("config.json"), written).unwrap();
    let out = run(
        &cartpole,
        &["train", "--steps", "1", "--out", path(&uav_run)],
    );
    let text = refused(&out, &["holds a uav_cpp run", "not a cartpole run"]);
    assert!(!text.contains("unknown field"), "{text}");
}

#[cfg(unix)]
#[test]
fn a_loop_of_symbolic_links_as_out_is_named_as_such() {
    use std::os::unix::fs::symlink;
    let (uav, cartpole) = (program("uav_cpp"), program("cartpole"));
    let dir = scratch("limits-links");
    let (looped, dangling) = (dir.join("loop"), dir.join("dangling"));
    symlink("loop", &looped).unwrap();
    symlink("nowhere", &dangling).unwrap();
    let out = run(&uav, &["train", "--steps", "1", "--out", path(&looped)]);
    refused(&out, &["--out", "loop of symbolic links"]);
    let out = run(
        &cartpole,
        &["train", "--steps", "1", "--out", path(&looped)],
    );
    refused(&out, &["--out", "loop of symbolic links"]);
    let out = run(&uav, &["train", "--steps", "1", "--out", path(&dangling)]);
    refused(
        &out,
        &["is a symbolic link to", "nowhere, which does not exist"],
    );
    // Output directories other than a run's: once "File exists".
    let small10 = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/small10.txt");
    let out = run(
        &uav,
        &["maps", "preview", path(&small10), "--out", path(&looped)],
    );
    refused(&out, &["--out", "loop of symbolic links"]);
    let out = run(
        &cartpole,
        &["study", "--root", path(&looped), "--seeds", "1"],
    );
    refused(&out, &["loop of symbolic links"]);
}

/// `bin args` with the environment variables `vars` set, as an MPI launcher sets them.
#[cfg(not(feature = "mpi"))]
fn launched(bin: &Path, args: &[&str], vars: &[(&str, &str)]) -> Output {
    Command::new(bin)
        .args(args)
        .envs(vars.iter().copied())
        .stdin(Stdio::null())
        .output()
        .expect("the program starts")
}

#[cfg(not(feature = "mpi"))]
#[test]
fn a_build_without_mpi_started_by_an_mpi_launcher_says_so() {
    let (uav, cartpole) = (program("uav_cpp"), program("cartpole"));
    let dir = scratch("limits-mpi");
    let out = dir.join("run");
    let openmpi = [("OMPI_COMM_WORLD_SIZE", "2"), ("OMPI_COMM_WORLD_RANK", "1")];
    let mpich = [("PMI_SIZE", "2"), ("PMI_RANK", "0")];
    for (bin, args, vars) in [
        (
            &cartpole,
            &["train", "--steps", "1", "--out", path(&out)][..],
            &openmpi[..],
        ),
        (
            &uav,
            &["train", "--steps", "1", "--out", path(&out)],
            &mpich,
        ),
        (&uav, &["bench", "workers"], &openmpi),
    ] {
        let text = refused(
            &launched(bin, args, vars),
            &[
                "built without the `mpi` feature",
                "as one of 2 processes",
                "--features mpi",
            ],
        );
        assert!(
            text.contains(&format!("{}={}", vars[0].0, vars[0].1)),
            "{text}"
        );
        assert!(!text.contains("lock"), "{text}");
    }
    assert!(!out.exists(), "nothing was trained");
    // `mpirun -n 1` starts the whole run in one process, as without a launcher.
    let single = [("OMPI_COMM_WORLD_SIZE", "1"), ("OMPI_COMM_WORLD_RANK", "0")];
    let args = ["train", "--steps", "1", "--quiet", "--out", path(&out)];
    succeeded(&launched(&cartpole, &args, &single));
}

/// `bin args` with an address-space limit of `kib` KiB (`ulimit -v`).
#[cfg(target_os = "linux")]
fn limited(kib: u64, bin: &Path, args: &[&str]) -> Output {
    Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {kib} && exec \"$0\" \"$@\""))
        .arg(bin)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("sh starts")
}

#[cfg(target_os = "linux")]
#[test]
fn gifs_are_encoded_frame_by_frame_and_refused_when_a_frame_cannot_fit() {
    let bin = program("uav_cpp");
    let dir = scratch("limits-gif");
    let maps = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps");
    // 48 frames of 0.6 million pixels: 83 MB when every frame was rasterised before
    // encoding, a few MB frame by frame.
    let gif = dir.join("small12.gif");
    let small12 = maps.join("small12.txt");
    let args = [
        "render",
        "heuristic",
        "--map",
        path(&small12),
        "--cell-pixels",
        "32",
    ];
    let out = limited(56_000, &bin, &[&args[..], &["--out", path(&gif)]].concat());
    assert!(out.status.success(), "{:?}: {}", out.status, stderr(&out));
    let bytes = std::fs::read(&gif).unwrap();
    assert_eq!(&bytes[..6], b"GIF89a");
    // The same animation without the limit, byte for byte.
    let free = dir.join("free.gif");
    succeeded(&run(&bin, &[&args[..], &["--out", path(&free)]].concat()));
    assert!(std::fs::read(&free).unwrap() == bytes);

    // city50 at 64 pixels a cell: frames of 15 million pixels, more than the limit allows.
    let city50 = maps.join("city50.png");
    for name in ["city50.gif", "city50.png"] {
        let target = dir.join(name);
        let args = [
            "render",
            "heuristic",
            "--map",
            path(&city50),
            "--cell-pixels",
            "64",
        ];
        let out = limited(
            56_000,
            &bin,
            &[&args[..], &["--out", path(&target)]].concat(),
        );
        refused(
            &out,
            &[
                "--cell-pixels 64",
                "GB at once",
                "use a smaller --cell-pixels",
            ],
        );
        assert!(!target.exists(), "{name} was written");
    }
}
