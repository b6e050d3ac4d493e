//! The program without a subcommand: train an `ens-reg` agent on the shipped small maps,
//! evaluate it, print a summary. Running it again continues an interrupted run.

use crate::eval::{self, markdown, standard_sets, write_tables};
use crate::train::{self, Args as TrainArgs};
use std::error::Error;
use std::process::ExitCode;
use std::time::Instant;
use symrl::ppo::ActionChoice;

/// Scenarios per map in the final evaluation.
const EPISODES_PER_MAP: usize = 20;

/// Trains, evaluates and prints the summary ending with `solved_ratio:`,
/// `coverage_ratio:` and `wall_s:` lines.
pub fn run(out: Option<std::path::PathBuf>) -> Result<ExitCode, Box<dyn Error>> {
    let started = Instant::now();
    let mut args = TrainArgs::defaults();
    if let Some(out) = out {
        args.out = out;
    }
    let trained = train::train(&args, true)?;
    println!(
        "trained {} for {} steps in {:.0} s ({:.0} steps/s); evaluating...",
        trained.config.agent, trained.steps, trained.seconds, trained.steps_per_second
    );
    let config = &trained.config;
    let ood = eval::generated_maps(config, &[12, 14, 16, 16])?;
    let sets = standard_sets(config.load_maps()?, ood, true);
    let rows = eval::evaluate(
        &trained.nets,
        config,
        &sets,
        EPISODES_PER_MAP,
        1_000_000,
        ActionChoice::Greedy,
    )?;
    write_tables(&args.out, &rows)?;
    println!();
    print!("{}", markdown(&rows));
    println!();
    println!("results in {}", args.out.display());
    let id = &rows[0];
    println!("solved_ratio: {:.4}", id.solved);
    println!("coverage_ratio: {:.4}", id.coverage);
    println!("wall_s: {:.1}", started.elapsed().as_secs_f64());
    Ok(ExitCode::SUCCESS)
}
