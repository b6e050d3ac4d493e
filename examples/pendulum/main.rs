//! Pendulum-v1 with symrl: PPO with an equivariant ensemble of Gaussian policies over the
//! mirror group.
//!
//! ```text
//! cargo run --release --example pendulum                  # train, evaluate, print the result
//! cargo run --release --example pendulum -- train --agent baseline --out runs/pendulum-baseline
//! cargo run --release --example pendulum -- replay --trace ../shared/reference/gymnasium/pendulum_v1.jsonl
//! ```
//!
//! Without a subcommand it trains the `ensemble` agent (the mixture of the two mirrored
//! Gaussians as actor, the averaged value as critic), evaluates it deterministically (the
//! mixture's mean action) on 20 episodes and ends with `mean_return: X` and `wall_s: Y`;
//! everything it writes goes to `--out` (`runs/pendulum`).

#[path = "../common/classic_run.rs"]
mod classic_run;
#[path = "../common/classic_study.rs"]
mod classic_study;
#[path = "../common/rliable_plots.rs"]
mod rliable_plots;
mod train;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use symrl::envs::gymnasium;
use symrl::envs::pendulum::Pendulum;

#[derive(Parser)]
#[command(name = "pendulum", about = "Pendulum-v1 with symrl")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Without a subcommand: where the run writes its results.
    #[arg(long, default_value = "runs/pendulum")]
    out: PathBuf,
}

#[derive(Subcommand)]
enum Command {
    /// Train an agent and evaluate it.
    Train(classic_run::Args),
    /// Train the five agents over many seeds (finished runs are reused) and report them
    /// with rliable's statistics.
    Study(classic_study::StudyArgs),
    /// Replay a Gymnasium trace and compare every value bit for bit.
    Replay {
        /// A JSON-lines trace in the format of `reference/gymnasium`.
        #[arg(long)]
        trace: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => train::run(classic_run::Args::defaults(cli.out)),
        Some(Command::Train(args)) => train::run(args),
        Some(Command::Study(args)) => classic_study::run_study(
            &args,
            "pendulum",
            "Pendulum-v1",
            -250.0,
            (-1600.0, 0.0),
            |agent, seed, steps, out| {
                let mut args = classic_run::Args::defaults(out.to_path_buf());
                (args.agent, args.seed, args.steps, args.quiet) = (agent, seed, Some(steps), true);
                train::train(&args).map(|_| ())
            },
        ),
        Some(Command::Replay { trace }) => replay(&trace),
    };
    result.unwrap_or_else(|e| {
        eprintln!("error: {e}");
        ExitCode::FAILURE
    })
}

/// Replays `trace`; fails when a value differs.
fn replay(trace: &std::path::Path) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let report = gymnasium::replay(&mut Pendulum::new(), trace)?;
    for mismatch in report.mismatches.iter().take(10) {
        eprintln!("{mismatch}");
    }
    println!("{report}");
    Ok(if report.mismatches.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
