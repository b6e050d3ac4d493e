//! Trains PPO on a small D4-symmetric grid world, with and without the equivariant
//! ensemble, and reports how often each solves unseen rooms.
//!
//! ```sh
//! cargo run --release --example grid_world -- --steps 24000
//! ```
//!
//! Each agent's curves (`metrics.jsonl` and a TensorBoard event file) go into
//! `--out`/`<agent>` (default `runs/grid_world/baseline`, ...): `tensorboard --logdir
//! runs/grid_world` shows the agents side by side. A second run into the same directory
//! starts them afresh.
//!
//! `env.rs` is the file to copy when adding symmetries to your own environment.

#[allow(dead_code)] // the state accessors serve the tests of the MDP's symmetry
mod env;

use clap::Parser;
use dfdx::prelude::*;
use env::{GridWorld, Move};
use rand::rngs::StdRng;
use rand::SeedableRng;
use std::path::PathBuf;
use std::time::Instant;
use symrl::env::Env;
use symrl::io::run_dir::{Layout, RunDir};
use symrl::logging::{JsonLines, TensorBoard, CURVE_FILES};
use symrl::nn::{MapNet, MapNetConfig, MapNetIo};
use symrl::ppo::{self, ActionChoice, ActorCritic, AgentKind, PpoConfig, Trainer};
use symrl::prelude::*;

/// Command-line options.
#[derive(Parser, Debug)]
#[command(about = "PPO with and without equivariant ensembles on a D4-symmetric grid world")]
struct Args {
    /// Environment steps per agent.
    #[arg(long, default_value_t = 24_000, value_parser = clap::value_parser!(u64).range(1..))]
    steps: u64,
    /// Side of the square room, 2 to 32.
    #[arg(long, default_value_t = 5, value_parser = parse_size)]
    size: usize,
    /// Wall cells per room (at most all but two of the room's cells). Rooms are drawn
    /// again until the goal can be reached in time, so every room can be solved.
    #[arg(long, default_value_t = 2)]
    walls: usize,
    /// Agents to train, by name.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "baseline,ensemble,ens-reg"
    )]
    agents: Vec<AgentKind>,
    /// Seed of the run.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Directory of the agents' curves, one subdirectory per agent (nothing else: a
    /// subdirectory holding other files is refused).
    #[arg(long, default_value = "runs/grid_world")]
    out: PathBuf,
}

/// What a grid-world run writes into its directory: its curves.
const LAYOUT: Layout = Layout::new("--out", CURVE_FILES, &[]);

/// Prints `error` and exits with status `code`.
fn fail(error: impl std::fmt::Display, code: i32) -> ! {
    eprintln!("error: {error}");
    std::process::exit(code)
}

/// Parses `--size`: a side from 2 (a start and a goal) to 32.
fn parse_size(text: &str) -> Result<usize, String> {
    let size: usize = text.parse().map_err(|e| format!("{e}"))?;
    if (2..=32).contains(&size) {
        Ok(size)
    } else {
        Err(format!("{size} is not in 2..=32"))
    }
}

fn main() {
    let args = Args::parse();
    if args.walls + 2 > args.size * args.size {
        eprintln!(
            "error: --walls {} leaves a {s}x{s} room no two free cells for the start and the \
             goal (at most {})",
            args.walls,
            args.size * args.size - 2,
            s = args.size
        );
        std::process::exit(1);
    }
    let time_limit = 4 * args.size as u32;
    let room = || GridWorld::new(args.size, args.walls, time_limit);
    let probe = room()
        .observe()
        .input(&Cpu::default())
        .expect("a grid world observation is an input");
    let net = MapNetConfig {
        kernels: 8,
        blocks: 1,
        hidden_size: 32,
        hidden_layers: 1,
        ..MapNetConfig::default()
    };
    println!("| agent | solved (greedy, 200 rooms) | mean steps | train seconds |");
    println!("|---|---|---|---|");
    for kind in args.agents {
        let dev = Cpu::seed_from_u64(args.seed);
        let nets = ActorCritic {
            actor: MapNet::new(&dev, &net, MapNetIo::of(&probe, Move::count())),
            critic: MapNet::new(&dev, &net, MapNetIo::of(&probe, 1)),
            kind,
        };
        let config = PpoConfig {
            total_steps: args.steps,
            num_envs: 8,
            rollout_steps: 512,
            batch_size: 64,
            ..PpoConfig::default()
        };
        let envs = (0..config.num_envs).map(|_| room()).collect();
        let started = Instant::now();
        let dir = args.out.join(kind.to_string());
        // Held: the directory stays locked while the agent trains.
        let _run = RunDir::open(&dir, LAYOUT).unwrap_or_else(|e| fail(e, 1));
        let mut trainer = Trainer::<_, D4, _>::new(config, nets, envs, args.seed)
            .unwrap_or_else(|e| fail(e, 2))
            .with_logger((JsonLines::new(&dir), TensorBoard::new(&dir)))
            .unwrap_or_else(|e| fail(e, 1));
        while !trainer.is_done() {
            if let Err(e) = trainer.iterate() {
                fail(e, 1);
            }
        }
        let seconds = started.elapsed().as_secs_f64();
        let mut eval: Vec<GridWorld> = (0..200).map(|_| room()).collect();
        let seeds: Vec<u64> = (0..200).map(|i| 1_000_000 + i).collect();
        let stats = ppo::evaluate::<_, D4, _>(
            trainer.nets(),
            &mut eval,
            |i, env| env.reset(&mut StdRng::seed_from_u64(seeds[i])),
            ActionChoice::Greedy,
            0,
            |_, _, _| {},
        )
        .expect("grid world observations fit the networks");
        let solved = stats.iter().filter(|s| s.solved).count() as f64 / stats.len() as f64;
        let steps = stats.iter().map(|s| f64::from(s.steps)).sum::<f64>() / stats.len() as f64;
        println!("| {kind} | {solved:.2} | {steps:.1} | {seconds:.1} |");
    }
}
