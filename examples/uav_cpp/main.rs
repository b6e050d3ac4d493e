//! The UAV coverage path planning program. Without a subcommand it trains an `ens-reg`
//! agent on the shipped small maps, evaluates it and prints a summary; the subcommands
//! train and evaluate other configurations, render episodes, replay reference traces and
//! run the benchmarks.
//!
//! ```text
//! cargo run --release --example uav_cpp
//! cargo run --release --example uav_cpp -- train --agent baseline --out runs/baseline
//! cargo run --release --example uav_cpp -- eval --run runs/baseline
//! cargo run --release --example uav_cpp -- render agent --run runs/baseline --out episode.png
//! cargo run --release --example uav_cpp -- replay --trace tests/reference/uavsim/traces/manhattan32.jsonl
//! cargo run --release --example uav_cpp -- bench env
//! mpirun -n 2 target/release/examples/uav_cpp bench workers   # built with --features mpi
//! cargo run --release --example uav_cpp -- render heuristic --map maps/small12.txt --out episode.png
//! cargo run --release --example uav_cpp -- maps generate --side 32 --seed 1 --out city32.png
//! cargo run --release --example uav_cpp -- maps preview maps/small10.txt --out previews
//! ```

mod bench_env;
mod bench_nn;
mod bench_train;
mod bench_workers;
mod default_run;
mod eval;
mod maps;
mod render;
mod replay;
mod run_config;
mod study;
mod study_report;
mod table2_figure;
mod train;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "uav_cpp", about = "UAV coverage path planning with symrl")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Without a subcommand: where the run writes its results.
    #[arg(long)]
    out: Option<std::path::PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Train an agent with PPO.
    Train(train::Args),
    /// Evaluate a trained agent on in-distribution, rotated and out-of-distribution maps.
    Eval(eval::Args),
    /// The paper's experiments at laptop scale: every agent, several seeds, Tables I and II,
    /// training curves.
    Study(study::Args),
    /// Replay recorded uavSim traces and check every field.
    Replay(replay::Args),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(Bench),
    /// Generate, check and preview maps.
    #[command(subcommand)]
    Maps(maps::Maps),
    /// Render episodes as PNG or SVG pictures and GIF animations.
    #[command(subcommand)]
    Render(render::Render),
}

#[derive(Subcommand)]
enum Bench {
    /// Environment steps per second with random valid actions.
    Env(bench_env::Args),
    /// Convolutions against their GEMMs, network costs, ensemble against plain updates.
    Nn(bench_nn::Args),
    /// Training throughput (environment steps per second, learning included) per agent.
    Train(bench_train::Args),
    /// One data-parallel iteration's cost and all-reduced bytes, in this process or on each
    /// of the processes of `mpirun -n K` (the `mpi` feature).
    Workers(bench_workers::Args),
}

fn main() -> ExitCode {
    // Bad arguments exit with status 1 like every other bad input (clap's default is 2);
    // `--help` and `--version` still exit 0.
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if e.use_stderr() => {
            let _ = e.print();
            return ExitCode::FAILURE;
        }
        Err(e) => e.exit(),
    };
    let Some(command) = cli.command else {
        return report(default_run::run(cli.out));
    };
    if cli.out.is_some() {
        eprintln!(
            "error: --out before a subcommand is the default run's; write it after the subcommand"
        );
        return ExitCode::FAILURE;
    }
    let result = match command {
        Command::Train(args) => train::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Study(args) => study::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Bench(Bench::Env(args)) => bench_env::run(args),
        Command::Bench(Bench::Nn(args)) => bench_nn(args),
        Command::Bench(Bench::Train(args)) => bench_train::run(args),
        Command::Bench(Bench::Workers(args)) => bench_workers::run(args),
        Command::Maps(m) => maps::run(m),
        Command::Render(r) => render::run(r),
    };
    report(result)
}

/// `bench nn`: the convolution and network figures, then the ensemble's update cost (or,
/// with `--tf-only`, the figures compared with TensorFlow alone; with `--profile`, one of
/// them run alone).
fn bench_nn(args: bench_nn::Args) -> Result<ExitCode, Box<dyn std::error::Error>> {
    if let Some(case) = &args.profile {
        bench_nn::profile(case, args.seconds.unwrap_or(bench_nn::PROFILE_SECONDS))?;
        return Ok(ExitCode::SUCCESS);
    }
    bench_nn::against_tensorflow();
    if args.tf_only {
        return Ok(ExitCode::SUCCESS);
    }
    bench_nn::network_costs();
    bench_nn::batch_scaling();
    let ratio = bench_nn::conv_vs_gemm();
    bench_train::ensemble_step_ratio(4)?;
    println!("conv_vs_gemm: {ratio:.3}");
    Ok(ExitCode::SUCCESS)
}

/// The exit code of a command, printing its error.
fn report(result: Result<ExitCode, Box<dyn std::error::Error>>) -> ExitCode {
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
