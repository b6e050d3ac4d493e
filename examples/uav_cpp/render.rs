//! `render`: pictures of episodes.

use rand::rngs::SmallRng;
use rand::SeedableRng;
use std::error::Error;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use symrl::envs::uav_cpp::render::{render_episode, DEFAULT_CELL_PIXELS};
use symrl::envs::uav_cpp::{
    CppConfig, CppState, GreedyHeuristic, MapLayers, MapRules, MapSet, Scenario,
};

/// What to render.
#[derive(clap::Subcommand)]
pub enum Render {
    /// An episode of the greedy heuristic on a random scenario of a map.
    Heuristic(HeuristicArgs),
}

/// Arguments of `render heuristic`.
#[derive(clap::Args)]
pub struct HeuristicArgs {
    /// The map (`.png` or `.txt`).
    #[arg(long)]
    map: PathBuf,
    /// Seed of the scenario (start cell, battery, targets).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output PNG.
    #[arg(long, default_value = "heuristic_episode.png")]
    out: PathBuf,
    /// Pixels per cell.
    #[arg(long, default_value_t = DEFAULT_CELL_PIXELS)]
    cell_pixels: u32,
}

pub fn run(render: Render) -> Result<ExitCode, Box<dyn Error>> {
    match render {
        Render::Heuristic(args) => heuristic(args),
    }
}

fn heuristic(args: HeuristicArgs) -> Result<ExitCode, Box<dyn Error>> {
    let config = Arc::new(CppConfig::default());
    let map = MapLayers::load(&args.map, &MapRules::default())?;
    let maps = MapSet::new(
        std::slice::from_ref(&map),
        &CppConfig {
            min_size: 0,
            ..CppConfig::default()
        },
    );
    let scene = maps.scenes()[0].clone();
    let scenario = Scenario::random(&scene, &config, &mut SmallRng::seed_from_u64(args.seed));
    let episode = GreedyHeuristic::new(scene).run(config.clone(), &scenario);
    let start = CppState::new(config, &scenario);
    render_episode(&start, &episode.actions, args.cell_pixels).save(&args.out)?;
    println!(
        "{}: {} steps, solved: {}, coverage {:.3}; wrote {}",
        map.name(),
        episode.steps(),
        episode.solved,
        episode.state.collection_ratio(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
