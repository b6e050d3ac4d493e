//! `replay`: replays uavSim traces and reports mismatches.

use std::error::Error;
use std::path::PathBuf;
use std::process::ExitCode;
use symrl::envs::replay::Report;
use symrl::envs::uav_cpp::replay::{default_maps_dir, replay_file};

/// Arguments of `replay`.
#[derive(clap::Args)]
pub struct Args {
    /// Trace files (JSON lines: step traces, heuristic runs or edge cases).
    #[arg(long, required = true, num_args = 1..)]
    trace: Vec<PathBuf>,
    /// Folder of the maps, looked up by name (default: `maps/` in or beside the trace's
    /// folder, else uavSim's maps as they ship with the project, `maps/uavsim`).
    #[arg(long)]
    maps: Option<PathBuf>,
}

/// Replays every file, prints the first mismatch of each episode and the summary line;
/// fails when anything mismatched.
pub fn run(args: Args) -> Result<ExitCode, Box<dyn Error>> {
    let mut total = Report::default();
    for trace in &args.trace {
        let maps = args.maps.clone().unwrap_or_else(|| {
            Some(default_maps_dir(trace))
                .filter(|d| d.is_dir())
                .unwrap_or_else(crate::run_config::reference_maps_dir)
        });
        let summary = replay_file(trace, &maps)?;
        for m in &summary.mismatches {
            println!("{}: {m}", trace.display());
        }
        total.absorb(summary);
    }
    println!("{total}");
    Ok(if total.mismatches.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
