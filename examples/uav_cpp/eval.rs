//! `eval`: a trained agent on sets of maps (in-distribution, rotated, out-of-distribution),
//! reporting the coverage ratio (CR), the solved ratio, episode steps and the relative
//! deviation (RD) from the greedy heuristic, as CSV and Markdown.

use crate::run_config::{with_group, RunConfig};
use rand::rngs::StdRng;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::error::Error;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use symrl::envs::uav_cpp::generator::{generate, GeneratorConfig, GeneratorError};
use symrl::envs::uav_cpp::{CppEnv, GreedyHeuristic, MapLayers, MapSet, Scenario};
use symrl::nn::MapNet;
use symrl::ppo::{self, checkpoint, ActionChoice, ActorCritic};
use symrl::prelude::*;

/// Arguments of `eval`.
#[derive(clap::Args, Clone, Debug)]
pub struct Args {
    /// A run directory (its latest checkpoint is evaluated).
    #[arg(long, default_value = "runs/uav_cpp")]
    pub run: PathBuf,
    /// In-distribution maps; by default the run's training maps.
    #[arg(long, num_args = 1..)]
    pub maps: Vec<PathBuf>,
    /// Out-of-distribution maps; by default maps from the procedural generator.
    #[arg(long, num_args = 1..)]
    pub ood: Vec<PathBuf>,
    /// Scenarios per map (1 to 100000).
    #[arg(long, default_value_t = 20, value_parser = episodes())]
    pub episodes: usize,
    /// Skip the rotated copies of the in-distribution maps.
    #[arg(long)]
    pub no_rotations: bool,
    /// Sample actions from the policy instead of taking the most probable one.
    #[arg(long)]
    pub sample: bool,
    /// Seed of the scenarios.
    #[arg(long, default_value_t = 1_000_000)]
    pub seed: u64,
    /// Where to write `eval.csv` and `eval.md`; by default the run directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `--episodes`: 1 to 100000.
pub fn episodes() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::new().range(1..=100_000)
}

/// One row of the evaluation table.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SetResult {
    /// The map set, e.g. `in-distribution` or `rotated 90`.
    pub set: String,
    /// Maps in the set.
    pub maps: usize,
    /// Episodes run.
    pub episodes: usize,
    /// Share of episodes solved (everything seen, landed).
    pub solved: f64,
    /// Mean coverage ratio (1 for solved episodes).
    pub coverage: f64,
    /// Mean episode length.
    pub steps: f64,
    /// Mean `(agent steps - heuristic steps) / heuristic steps` over solved episodes.
    pub rd: Option<f64>,
}

/// A set of maps to evaluate on, with the transformation applied to its scenarios.
pub struct EvalSet {
    /// Name of the row.
    pub name: String,
    /// The maps.
    pub maps: Vec<MapLayers>,
    /// Quarter turns applied to every scenario (for the rotated sets).
    pub quarter_turns: u8,
    /// Scenarios per map, when this set takes fewer than the evaluation's default (large
    /// maps cost more per episode).
    pub episodes: Option<usize>,
}

/// The sets of a standard evaluation: the maps, their three rotations, and `ood`.
pub fn standard_sets(id: Vec<MapLayers>, ood: Vec<MapLayers>, rotations: bool) -> Vec<EvalSet> {
    let mut sets = vec![EvalSet {
        name: "in-distribution".into(),
        maps: id.clone(),
        quarter_turns: 0,
        episodes: None,
    }];
    if rotations {
        for k in 1..4u8 {
            sets.push(EvalSet {
                name: format!("rotated {}", 90 * u32::from(k)),
                maps: id.clone(),
                quarter_turns: k,
                episodes: None,
            });
        }
    }
    if !ood.is_empty() {
        sets.push(EvalSet {
            name: "out-of-distribution".into(),
            maps: ood,
            quarter_turns: 0,
            episodes: None,
        });
    }
    sets
}

/// Maps from the procedural generator that no shipped configuration trains on, of the
/// sides given.
pub fn generated_maps(
    config: &RunConfig,
    sides: &[usize],
) -> Result<Vec<MapLayers>, GeneratorError> {
    let rules = config.rules();
    sides
        .iter()
        .enumerate()
        .map(|(i, &side)| {
            let generator = GeneratorConfig {
                side,
                ..GeneratorConfig::default()
            };
            generate(
                &format!("generated{side}-{i}"),
                &generator,
                9000 + i as u64,
                &rules,
            )
        })
        .collect()
}

/// Evaluates `nets` on every set: `episodes` scenarios per map, the same scenarios (turned)
/// on the rotated sets; the ensemble, if the agent uses it, over the run's group.
pub fn evaluate(
    nets: &ActorCritic<MapNet>,
    config: &RunConfig,
    sets: &[EvalSet],
    episodes: usize,
    seed: u64,
    choice: ActionChoice,
) -> Result<Vec<SetResult>, Box<dyn Error>> {
    if episodes == 0 {
        return Err("an evaluation needs at least 1 episode per map (--episodes)".into());
    }
    with_group!(config.group, G => evaluate_sets::<G>(nets, config, sets, episodes, seed, choice))
}

fn evaluate_sets<G: GridSymmetry>(
    nets: &ActorCritic<MapNet>,
    config: &RunConfig,
    sets: &[EvalSet],
    episodes: usize,
    seed: u64,
    choice: ActionChoice,
) -> Result<Vec<SetResult>, Box<dyn Error>> {
    let mut rows = Vec::new();
    for set in sets {
        let maps = MapSet::new(&set.maps, &config.env)?;
        config.check_network(&maps)?;
        let scenarios: Vec<Scenario> = maps
            .scenes()
            .iter()
            .enumerate()
            .flat_map(|(m, scene)| {
                (0..set.episodes.unwrap_or(episodes).min(episodes)).map(move |k| {
                    let mut rng = StdRng::seed_from_u64(seed ^ ((m as u64) << 32) ^ k as u64);
                    Scenario::random(scene, &config.env, &mut rng).act(C4::new(set.quarter_turns))
                })
            })
            .collect();
        let mut heuristics: HashMap<String, GreedyHeuristic> = HashMap::new();
        let cfg = Arc::new(config.env.clone());
        let heuristic_steps: Vec<Option<u32>> = scenarios
            .iter()
            .map(|s| {
                let planner = heuristics
                    .entry(s.scene.name().to_string())
                    .or_insert_with(|| GreedyHeuristic::new(s.scene.clone()));
                let run = planner.run(cfg.clone(), s);
                run.solved.then(|| run.steps())
            })
            .collect();
        let set_maps = Arc::new(maps);
        let mut stats = Vec::with_capacity(scenarios.len());
        for chunk in scenarios.chunks(64) {
            let mut envs = (0..chunk.len())
                .map(|_| CppEnv::new(config.env.clone(), set_maps.clone()))
                .collect::<Result<Vec<_>, _>>()?;
            stats.extend(ppo::evaluate::<_, G, _>(
                nets,
                &mut envs,
                |i, env| env.reset_to(&chunk[i]),
                choice,
                seed,
                |_, _, _| {},
            )?);
        }
        let n = stats.len().max(1) as f64;
        let deviations: Vec<f64> = stats
            .iter()
            .zip(&heuristic_steps)
            .filter_map(|(s, h)| match (s.solved, h) {
                (true, Some(h)) => Some((f64::from(s.steps) - f64::from(*h)) / f64::from(*h)),
                _ => None,
            })
            .collect();
        rows.push(SetResult {
            set: set.name.clone(),
            maps: set.maps.len(),
            episodes: stats.len(),
            solved: stats.iter().filter(|s| s.solved).count() as f64 / n,
            coverage: stats
                .iter()
                .map(|s| if s.solved { 1.0 } else { s.progress })
                .sum::<f64>()
                / n,
            steps: stats.iter().map(|s| f64::from(s.steps)).sum::<f64>() / n,
            rd: (!deviations.is_empty())
                .then(|| deviations.iter().sum::<f64>() / deviations.len() as f64),
        });
    }
    Ok(rows)
}

/// The table as Markdown.
pub fn markdown(rows: &[SetResult]) -> String {
    let mut out = String::from(
        "| map set | maps | episodes | solved | CR | steps | RD |\n|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let rd = r.rd.map_or("-".to_string(), |v| format!("{v:+.3}"));
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.3} | {:.3} | {:.1} | {rd} |",
            r.set, r.maps, r.episodes, r.solved, r.coverage, r.steps
        );
    }
    out
}

/// The table as CSV.
pub fn csv(rows: &[SetResult]) -> String {
    let mut out = String::from("set,maps,episodes,solved,coverage,steps,rd\n");
    for r in rows {
        let rd = r.rd.map_or(String::new(), |v| format!("{v:.6}"));
        let _ = writeln!(
            out,
            "{},{},{},{:.6},{:.6},{:.3},{rd}",
            r.set, r.maps, r.episodes, r.solved, r.coverage, r.steps
        );
    }
    out
}

/// Writes `eval.csv` and `eval.md` into `dir`.
pub fn write_tables(dir: &Path, rows: &[SetResult]) -> Result<(), Box<dyn Error>> {
    std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    symrl::io::write_atomic(&dir.join("eval.csv"), csv(rows).as_bytes())?;
    symrl::io::write_atomic(&dir.join("eval.md"), markdown(rows).as_bytes())?;
    Ok(())
}

/// Loads the latest checkpoint of a run: its configuration and networks.
pub fn load_run(run: &Path) -> Result<(RunConfig, ActorCritic<MapNet>), Box<dyn Error>> {
    symrl_examples::programs::refuse_foreign_run("uav_cpp", "--run", run)?;
    let ckpt = checkpoint::latest(run)?
        .ok_or_else(|| format!("{} holds no checkpoint (train first)", run.display()))?;
    let config: RunConfig = checkpoint::read_sidecar(&ckpt)?;
    let maps = config.load_maps()?;
    let set = config.train_set(&maps)?;
    let env = CppEnv::new(config.env.clone(), set)?;
    let mut nets = config.nets(&env);
    checkpoint::load_nets(&ckpt, &mut nets)?;
    Ok((config, nets))
}

/// Loads maps by path with the run's rules.
pub fn load_maps(config: &RunConfig, paths: &[PathBuf]) -> Result<Vec<MapLayers>, Box<dyn Error>> {
    let rules = config.rules();
    paths
        .iter()
        .map(|p| MapLayers::load(p, &rules).map_err(|e| e.into()))
        .collect()
}

/// Runs `eval`.
pub fn run(args: Args) -> Result<std::process::ExitCode, Box<dyn Error>> {
    let (config, nets) = load_run(&args.run)?;
    let id = if args.maps.is_empty() {
        config.load_maps()?
    } else {
        load_maps(&config, &args.maps)?
    };
    let ood = if args.ood.is_empty() {
        generated_maps(&config, &[12, 14, 16, 16])?
    } else {
        load_maps(&config, &args.ood)?
    };
    let sets = standard_sets(id, ood, !args.no_rotations);
    let choice = if args.sample {
        ActionChoice::Sample
    } else {
        ActionChoice::Greedy
    };
    let rows = evaluate(&nets, &config, &sets, args.episodes, args.seed, choice)?;
    print!("{}", markdown(&rows));
    let out = args.out.unwrap_or(args.run);
    write_tables(&out, &rows)?;
    println!(
        "wrote {} and {}",
        out.join("eval.csv").display(),
        out.join("eval.md").display()
    );
    Ok(std::process::ExitCode::SUCCESS)
}
