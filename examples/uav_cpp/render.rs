//! `render`: pictures of episodes (PNG or SVG) and animations (GIF), each with a title,
//! the outcome, a legend and the battery over time.

use crate::run_config::with_group;
use rand::rngs::SmallRng;
use rand::SeedableRng;
use std::error::Error;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use symrl::envs::uav_cpp::render::{
    render_animation, render_episode, Caption, Picture, DEFAULT_CELL_PIXELS, MAX_CELL_PIXELS,
};
use symrl::envs::uav_cpp::{
    CppAction, CppConfig, CppEnv, CppState, GreedyHeuristic, MapLayers, MapRules, MapSet, Scenario,
};
use symrl::ppo::{self, ActionChoice};
use symrl::prelude::*;
use symrl_examples::memory::{self, gb};

/// What to render.
#[derive(clap::Subcommand)]
pub enum Render {
    /// An episode of the greedy heuristic on a random scenario of a map.
    Heuristic(HeuristicArgs),
    /// An episode of a trained agent on a random scenario of a map.
    Agent(AgentArgs),
}

/// Arguments of `render agent`.
#[derive(clap::Args)]
pub struct AgentArgs {
    /// The run directory of the agent (its latest checkpoint).
    #[arg(long, default_value = "runs/uav_cpp")]
    run: PathBuf,
    /// The map (`.png` or `.txt`); by default the run's first training map.
    #[arg(long)]
    map: Option<PathBuf>,
    /// Seed of the scenario (start cell, battery, targets).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Quarter turns (counter-clockwise) applied to the scenario.
    #[arg(long, default_value_t = 0)]
    rotate: u8,
    /// Output file: a `.gif` is an animation of the episode, an `.svg` an SVG picture,
    /// anything else a PNG picture.
    #[arg(long, default_value = "agent_episode.png")]
    out: PathBuf,
    /// Pixels per cell.
    #[arg(long, default_value_t = DEFAULT_CELL_PIXELS, value_parser = cell_pixels())]
    cell_pixels: u32,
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
    /// Output file: a `.gif` is an animation of the episode, an `.svg` an SVG picture,
    /// anything else a PNG picture.
    #[arg(long, default_value = "heuristic_episode.png")]
    out: PathBuf,
    /// Pixels per cell.
    #[arg(long, default_value_t = DEFAULT_CELL_PIXELS, value_parser = cell_pixels())]
    cell_pixels: u32,
}

/// `--cell-pixels`: 1 to [`MAX_CELL_PIXELS`].
pub fn cell_pixels() -> clap::builder::RangedU64ValueParser<u32> {
    clap::builder::RangedU64ValueParser::new().range(1..=u64::from(MAX_CELL_PIXELS))
}

/// The longest side of a picture, in pixels.
pub const MAX_IMAGE_SIDE: u64 = 8192;

/// Refuses pictures of a `side x side` map with more than [`MAX_IMAGE_SIDE`] pixels a side.
pub fn check_image_size(side: usize, cell_pixels: u32) -> Result<(), String> {
    let pixels = side as u64 * u64::from(cell_pixels);
    if pixels > MAX_IMAGE_SIDE {
        return Err(format!(
            "--cell-pixels {cell_pixels}: a {side}x{side} map would be {pixels} pixels wide; \
             at most {MAX_IMAGE_SIDE} are allowed (use --cell-pixels {} or less)",
            (MAX_IMAGE_SIDE / side.max(1) as u64).max(1)
        ));
    }
    Ok(())
}

pub fn run(render: Render) -> Result<ExitCode, Box<dyn Error>> {
    match render {
        Render::Heuristic(args) => heuristic(args),
        Render::Agent(args) => agent(args),
    }
}

/// Writes the episode from `start` through `actions` to `out`: an animation when its
/// extension is `gif`, an SVG picture when it is `svg`, a PNG picture otherwise.
fn save(
    start: &CppState,
    actions: &[CppAction],
    caption: &Caption,
    cell_pixels: u32,
    out: &Path,
) -> Result<(), Box<dyn Error>> {
    let is = |ext: &str| out.extension().is_some_and(|e| e.eq_ignore_ascii_case(ext));
    let written = if is("gif") {
        let animation = render_animation(start, actions, caption, cell_pixels);
        let (width, height) = animation.size();
        check_memory(
            animation.encoding_bytes(),
            &format!("the animation's {width}x{height} frames"),
            cell_pixels,
            memory::available(),
        )?;
        animation.save(out)
    } else {
        let picture = render_episode(start, actions, caption, cell_pixels);
        if !is("svg") {
            check_picture_memory(&picture, cell_pixels)?;
        }
        picture.save(out)
    };
    written.map_err(|e| format!("writing {}: {e}", out.display()).into())
}

/// Bytes per pixel of a PNG picture while it is written: its pixels and about as much
/// again for the encoded file.
const PNG_BYTES_PER_PIXEL: u64 = 6;

/// Refuses to rasterise `picture` as PNG when its pixels cannot fit in memory.
pub fn check_picture_memory(picture: &Picture, cell_pixels: u32) -> Result<(), String> {
    let (width, height) = (picture.width(), picture.height());
    check_memory(
        u64::from(width) * u64::from(height) * PNG_BYTES_PER_PIXEL,
        &format!("the {width}x{height} picture"),
        cell_pixels,
        memory::available(),
    )
}

/// Refuses a render that holds `needed` bytes at once (`what` says of what) when only
/// `available` are, naming `--cell-pixels`.
fn check_memory(
    needed: u64,
    what: &str,
    cell_pixels: u32,
    available: Option<u64>,
) -> Result<(), String> {
    match available {
        Some(available) if needed > available => Err(format!(
            "--cell-pixels {cell_pixels}: writing {what} holds about {:.2} GB at once, and \
             {:.2} GB are available; use a smaller --cell-pixels",
            gb(needed),
            gb(available)
        )),
        _ => Ok(()),
    }
}

fn agent(args: AgentArgs) -> Result<ExitCode, Box<dyn Error>> {
    let (config, nets) = crate::eval::load_run(&args.run)?;
    let path = args.map.clone().unwrap_or_else(|| config.maps[0].clone());
    let map = MapLayers::load(&path, &config.rules())?;
    let maps = Arc::new(MapSet::new(std::slice::from_ref(&map), &config.env)?);
    config.check_network(&maps)?;
    check_image_size(maps.side(), args.cell_pixels)?;
    let scenario = Scenario::random(
        &maps.scenes()[0],
        &config.env,
        &mut SmallRng::seed_from_u64(args.seed),
    )
    .act(C4::new(args.rotate));
    let mut actions = Vec::new();
    let mut envs = vec![CppEnv::new(config.env.clone(), maps)?];
    let (choice, reset) = (ActionChoice::Greedy, |_: usize, e: &mut CppEnv| {
        e.reset_to(&scenario)
    });
    let record = |_: usize, _: &CppEnv, a| actions.push(a);
    let stats = with_group!(config.group, G => ppo::evaluate::<_, G, _>(&nets, &mut envs, reset, choice, 0, record))?
        [0];
    let start = CppState::new(Arc::new(config.env.clone()), &scenario);
    let caption = Caption::new(
        map.name(),
        args.seed,
        &format!("agent {}", config.agent),
        args.rotate,
    );
    save(&start, &actions, &caption, args.cell_pixels, &args.out)?;
    println!(
        "{} ({}): {} steps, solved: {}, coverage {:.3}; wrote {}",
        map.name(),
        config.agent,
        stats.steps,
        stats.solved,
        stats.progress,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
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
    )?;
    check_image_size(maps.side(), args.cell_pixels)?;
    let scene = maps.scenes()[0].clone();
    let scenario = Scenario::random(&scene, &config, &mut SmallRng::seed_from_u64(args.seed));
    let episode = GreedyHeuristic::new(scene).run(config.clone(), &scenario);
    let start = CppState::new(config, &scenario);
    let caption = Caption::new(map.name(), args.seed, "greedy heuristic", 0);
    save(
        &start,
        &episode.actions,
        &caption,
        args.cell_pixels,
        &args.out,
    )?;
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
