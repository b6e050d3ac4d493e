//! `study`: the paper's experiments at laptop scale. Trains every agent configuration with
//! several seeds on the same maps, evaluates each on the training maps, their rotations and
//! maps no agent trained on, and writes the analogues of the paper's Table I (solved ratio
//! and RD; CR out of distribution), Table II (action distributions and value deviations
//! over the rotations of chosen states) and training curves.

use crate::eval::{self, EvalSet, SetResult};
use crate::run_config::{self, RunConfig};
use crate::study_report::{self, RunResult};
use crate::train::{self, Args as TrainArgs};
use std::error::Error;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;
use symrl::envs::uav_cpp::MapLayers;
use symrl::ppo::{ActionChoice, AgentKind};

/// Arguments of `study`.
#[derive(clap::Args, Clone, Debug)]
pub struct Args {
    /// A few minutes instead of hours: fewer steps, seeds and episodes.
    #[arg(long)]
    pub quick: bool,
    /// Environment steps per agent and seed (default: the small preset's 330k; 20k with
    /// --quick).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Seeds per agent (default 3; 2 with --quick).
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Agents to train.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "baseline,augment,ensemble,regularized,ens-reg"
    )]
    pub agents: Vec<AgentKind>,
    /// Scenarios per map in the evaluations (default 20; 2 with --quick).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// uavSim's maps, for the out-of-distribution set `map32` .. `map50` (5 scenarios per
    /// map at most; skipped, with a message, when absent).
    #[arg(long)]
    pub reference_maps: Option<PathBuf>,
    /// Directory of the study's runs and results.
    #[arg(long, default_value = "runs/study")]
    pub out: PathBuf,
}

/// uavSim's out-of-distribution maps (the paper's Figure "Out-of-distribution maps").
const REFERENCE_OOD: [&str; 10] = [
    "map32", "map34", "map36", "map38", "map40", "map42", "map44", "map46", "map48", "map50",
];

/// The study's settings after defaults.
pub struct Plan {
    /// Steps per run.
    pub steps: u64,
    /// Seeds per agent.
    pub seeds: u64,
    /// Agents.
    pub agents: Vec<AgentKind>,
    /// Scenarios per map.
    pub episodes: usize,
    /// Where everything goes.
    pub out: PathBuf,
    /// The command line that reproduces the study.
    pub command: String,
}

impl Plan {
    fn new(args: &Args) -> Self {
        let command = std::env::args().skip(1).collect::<Vec<_>>().join(" ");
        Plan {
            steps: args.steps.unwrap_or(if args.quick {
                20_000
            } else {
                run_config::SMALL_STEPS
            }),
            seeds: args.seeds.unwrap_or(if args.quick { 2 } else { 3 }),
            agents: args.agents.clone(),
            episodes: args.episodes.unwrap_or(if args.quick { 2 } else { 20 }),
            out: args.out.clone(),
            command: format!("cargo run --release --example uav_cpp -- {command}"),
        }
    }
}

/// Loads the reference's OOD maps, or says why not.
fn reference_ood(dir: PathBuf, config: &RunConfig) -> Result<Vec<MapLayers>, String> {
    if !dir.is_dir() {
        return Err(format!("{} not found", dir.display()));
    }
    let paths: Vec<PathBuf> = REFERENCE_OOD
        .iter()
        .map(|m| dir.join(format!("{m}.png")))
        .collect();
    eval::load_maps(config, &paths).map_err(|e| e.to_string())
}

/// Runs `study`.
pub fn run(args: Args) -> Result<ExitCode, Box<dyn Error>> {
    let started = Instant::now();
    let plan = Plan::new(&args);
    let total = plan.agents.len() as u64 * plan.seeds;
    let mut results = Vec::new();
    for (k, (agent, seed)) in plan
        .agents
        .iter()
        .flat_map(|&a| (0..plan.seeds).map(move |s| (a, s)))
        .enumerate()
    {
        let dir = plan.out.join("runs").join(format!("{agent}-s{seed}"));
        println!(
            "[{}/{total}] training {agent}, seed {seed} ({} steps) in {}",
            k + 1,
            plan.steps,
            dir.display()
        );
        let train_args = TrainArgs {
            agent: Some(agent),
            seed: Some(seed),
            steps: Some(plan.steps),
            out: dir.clone(),
            ..TrainArgs::defaults()
        };
        let trained = train::train(&train_args)?;
        results.push((trained, dir));
    }
    let config = &results[0].0.config;
    let ood_generated = eval::generated_maps(config, &[12, 14, 16, 16])?;
    let reference = reference_ood(
        args.reference_maps
            .clone()
            .unwrap_or_else(run_config::reference_maps_dir),
        config,
    );
    if let Err(why) = &reference {
        println!("skipping the reference's out-of-distribution maps: {why}");
    }
    let mut sets = eval::standard_sets(config.load_maps()?, ood_generated, true);
    if let Ok(maps) = reference {
        sets.push(EvalSet {
            name: "out-of-distribution (uavSim)".into(),
            maps,
            quarter_turns: 0,
            episodes: Some(5),
        });
    }
    let mut runs = Vec::new();
    for (k, (trained, dir)) in results.iter().enumerate() {
        println!(
            "[{}/{total}] evaluating {} (seed {})",
            k + 1,
            trained.config.agent,
            trained.config.seed
        );
        let rows: Vec<SetResult> = eval::evaluate(
            &trained.nets,
            &trained.config,
            &sets,
            plan.episodes,
            1_000_000,
            ActionChoice::Greedy,
        )?;
        eval::write_tables(dir, &rows)?;
        runs.push(RunResult {
            agent: trained.config.agent,
            seed: trained.config.seed,
            dir: dir.clone(),
            rows,
            nets: trained.nets.clone(),
            config: trained.config.clone(),
        });
    }
    let report = study_report::write(&plan, &runs, started.elapsed().as_secs_f64())?;
    print!("{report}");
    println!("wrote {}", plan.out.join("results.md").display());
    Ok(ExitCode::SUCCESS)
}
