//! `bench train` and the training half of `bench nn`: environment steps per second
//! including learning, and the cost of an ensemble update against a plain one.

use crate::run_config::{with_group, RunConfig};
use std::error::Error;
use symrl::envs::uav_cpp::CppEnv;
use symrl::nn::MapNet;
use symrl::ppo::{AgentKind, Trainer};
use symrl::prelude::*;

/// Arguments of `bench train`.
#[derive(clap::Args, Clone, Debug)]
pub struct Args {
    /// Iterations timed per agent (after one untimed warm-up iteration; 1 to 1000).
    #[arg(long, default_value_t = 3, value_parser = iterations())]
    pub iterations: u64,
    /// Agents to time.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "baseline,augment,ensemble,regularized,ens-reg"
    )]
    pub agents: Vec<AgentKind>,
}

/// `--iterations` of the benchmarks: 1 to 1000 (each takes seconds).
pub fn iterations() -> clap::builder::RangedU64ValueParser<u64> {
    clap::builder::RangedU64ValueParser::new().range(1..=1000)
}

/// Mean seconds per iteration of one agent on the default (small) run configuration.
#[derive(Clone, Copy, Debug)]
pub struct Cost {
    /// Collecting a rollout (environment steps and behaviour-policy inference).
    pub collect: f64,
    /// Updating the networks on it.
    pub update: f64,
    /// Environment steps per iteration.
    pub steps: u64,
}

impl Cost {
    /// Environment steps per second including learning.
    pub fn steps_per_second(&self) -> f64 {
        self.steps as f64 / (self.collect + self.update)
    }
}

/// The trainer of `agent` on the default (small) run configuration, for group `G`.
fn trainer<G: GridSymmetry>(
    agent: AgentKind,
) -> Result<Trainer<CppEnv, G, MapNet>, Box<dyn Error>> {
    let config = RunConfig::small(agent, 0);
    let maps = config.load_maps()?;
    let envs = config.envs(&config.train_set(&maps)?)?;
    let nets = config.nets(&envs[0]);
    let mut ppo = config.ppo.clone();
    ppo.total_steps = u64::MAX;
    Ok(Trainer::new(ppo, nets, envs, 0)?)
}

/// Times `iterations` iterations of `agent` after a warm-up one.
pub fn measure(agent: AgentKind, iterations: u64) -> Result<Cost, Box<dyn Error>> {
    with_group!(RunConfig::small(agent, 0).group, G => time(trainer::<G>(agent)?, iterations))
}

fn time<G: GridSymmetry>(
    mut trainer: Trainer<CppEnv, G, MapNet>,
    iterations: u64,
) -> Result<Cost, Box<dyn Error>> {
    trainer.iterate()?;
    let (mut collect, mut update) = (0.0, 0.0);
    for _ in 0..iterations.max(1) {
        let report = trainer.iterate()?;
        collect += report.collect_seconds;
        update += report.update_seconds;
    }
    let n = iterations.max(1) as f64;
    Ok(Cost {
        collect: collect / n,
        update: update / n,
        steps: trainer.config().rollout_steps as u64,
    })
}

/// The best update time of each of `agents` (one trainer each, on the small run
/// configuration's group) over `rounds` iterations taken in turns, after a warm-up one
/// each: every agent meets the same disturbances of a shared machine, and the best time
/// is the least disturbed.
fn best_updates<G: GridSymmetry>(
    agents: &[AgentKind],
    rounds: u64,
) -> Result<Vec<f64>, Box<dyn Error>> {
    let mut trainers = agents
        .iter()
        .map(|&agent| trainer::<G>(agent))
        .collect::<Result<Vec<_>, _>>()?;
    let mut best = vec![f64::INFINITY; agents.len()];
    for round in 0..=rounds.max(1) {
        for (trainer, best) in trainers.iter_mut().zip(&mut best) {
            let report = trainer.iterate()?;
            if round > 0 {
                *best = best.min(report.update_seconds);
            }
        }
    }
    Ok(best)
}

/// Prints the cost of an ensemble update (C4, the same minibatches of states) against a
/// plain one, best times of `rounds` iterations taken in turns, ending with
/// `ensemble_step_ratio: R`.
pub fn ensemble_step_ratio(rounds: u64) -> Result<f64, Box<dyn Error>> {
    let agents = [AgentKind::Baseline, AgentKind::Ensemble, AgentKind::EnsReg];
    let group = RunConfig::small(AgentKind::Baseline, 0).group;
    let best = with_group!(group, G => best_updates::<G>(&agents, rounds))?;
    let config = RunConfig::small(AgentKind::Baseline, 0).ppo;
    let steps = config.epochs * config.rollout_steps / config.batch_size;
    println!(
        "training steps of a rollout: {steps} minibatches of {} states, actor and critic \
         (best of {rounds} rounds)",
        config.batch_size
    );
    for (name, update) in ["plain", "ensemble (C4)", "ensemble + regularizers"]
        .iter()
        .zip(&best)
    {
        println!(
            "  {name:<24} {:8.2} ms per step",
            1e3 * update / steps as f64
        );
    }
    let ratio = best[1] / best[0];
    println!("ens_reg_step_ratio: {:.3}", best[2] / best[0]);
    println!("ensemble_step_ratio: {ratio:.3}");
    Ok(ratio)
}

/// Runs `bench train`.
pub fn run(args: Args) -> Result<std::process::ExitCode, Box<dyn Error>> {
    println!(
        "training throughput on the default run (small maps, {} environments)",
        RunConfig::small(AgentKind::Baseline, 0).ppo.num_envs
    );
    println!("| agent | collect s | update s | env steps/s |\n|---|---|---|---|");
    let mut lines = Vec::new();
    let mut baseline = None;
    for agent in args.agents {
        let cost = measure(agent, args.iterations)?;
        let sps = cost.steps_per_second();
        if agent == AgentKind::Baseline {
            baseline = Some(sps);
        }
        let share = baseline.map_or(String::new(), |b| {
            format!(" ({:.0}% of baseline)", 100.0 * sps / b)
        });
        println!(
            "| {agent} | {:.2} | {:.2} | {sps:.0}{share} |",
            cost.collect, cost.update
        );
        lines.push(format!("sps_{}: {sps:.0}", agent.name().replace('-', "_")));
    }
    for line in lines {
        println!("{line}");
    }
    Ok(std::process::ExitCode::SUCCESS)
}
