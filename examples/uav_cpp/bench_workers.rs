//! `bench workers`: the cost of one data-parallel iteration in this process or, under
//! `mpirun -n K` (the `mpi` feature), on each of `K` workers: seconds per iteration, the
//! share spent exchanging, and the gradient bytes all-reduced; and what that predicts for
//! more workers over a network.

use crate::run_config::{with_group, Preset, RunConfig};
use crate::train::check_memory;
use std::error::Error;
use symrl::envs::uav_cpp::CppEnv;
use symrl::nn::MapNet;
use symrl::ppo::{AgentKind, IterationReport, Trainer};
use symrl::prelude::*;
use symrl_examples::launch::Launch;
use symrl_examples::memory;

/// Arguments of `bench workers`.
#[derive(clap::Args, Clone, Debug)]
pub struct Args {
    /// The run configuration timed.
    #[arg(long, value_enum, default_value_t = Preset::Small)]
    pub preset: Preset,
    /// The agent (every agent all-reduces the same gradient sizes).
    #[arg(long, default_value_t = AgentKind::EnsReg)]
    pub agent: AgentKind,
    /// Rollout steps per iteration in place of the preset's (a multiple of its
    /// environments), to time a paper-sized network on fewer minibatches.
    #[arg(long)]
    pub rollout_steps: Option<usize>,
    /// Epochs per iteration in place of the preset's (1 to 100).
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100))]
    pub epochs: Option<usize>,
    /// Iterations timed (after one untimed warm-up iteration; 1 to 1000).
    #[arg(long, default_value_t = 2, value_parser = crate::bench_train::iterations())]
    pub iterations: u64,
    /// The network bandwidth of the prediction, in Gbit/s (more than 0, at most 1e6).
    #[arg(long, default_value_t = 10.0, value_parser = gbits)]
    pub gbits: f64,
    /// The number of workers of the prediction (2 to 1e6).
    #[arg(
        long,
        default_value_t = 16,
        value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(2..=1_000_000)
    )]
    pub predict_workers: usize,
}

/// Parses `--gbits`: a bandwidth in `(0, 1e6]` Gbit/s.
fn gbits(text: &str) -> Result<f64, String> {
    let gbits: f64 = text.parse().map_err(|e| format!("{e}"))?;
    if gbits > 0.0 && gbits <= 1e6 {
        Ok(gbits)
    } else {
        Err(format!("{gbits} is not a bandwidth in (0, 1e6] Gbit/s"))
    }
}

/// Runs `bench workers`.
pub fn run(args: Args) -> Result<std::process::ExitCode, Box<dyn Error>> {
    let mut launch = Launch::this_process()?;
    let config = RunConfig::preset(args.preset, args.agent, 0);
    let full = config.ppo.clone();
    let mut ppo = config.ppo.clone();
    ppo.total_steps = u64::MAX;
    ppo.rollout_steps = args.rollout_steps.unwrap_or(ppo.rollout_steps);
    ppo.epochs = args.epochs.unwrap_or(ppo.epochs);
    ppo.validate()?;
    let set = config.train_set(&config.load_maps()?)?;
    let timed = RunConfig {
        ppo: ppo.clone(),
        ..config.clone()
    };
    check_memory(&timed, &set, memory::available(), "--rollout-steps")?;
    let all = config.envs(&set)?;
    let nets = config.nets(&all[0]);
    let range = launch.envs(ppo.num_envs)?;
    let envs: Vec<CppEnv> = all.into_iter().take(range.end).skip(range.start).collect();
    let workers = launch.workers();
    let reports = with_group!(config.group, G => {
        let trainer = Trainer::<CppEnv, G, MapNet>::new_worker(workers, ppo.clone(), nets, envs, 0)?;
        time(trainer, args.iterations)
    })?;
    if launch.is_leader() {
        let minibatches = ppo.epochs * ppo.rollout_steps / ppo.batch_size;
        let full_minibatches = full.epochs * full.rollout_steps / full.batch_size;
        print(
            &args,
            launch.count(),
            minibatches,
            full_minibatches,
            &reports,
        );
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// `iterations` iterations after an untimed one.
fn time<G: GridSymmetry>(
    mut trainer: Trainer<CppEnv, G, MapNet>,
    iterations: u64,
) -> Result<Vec<IterationReport>, Box<dyn Error>> {
    trainer.iterate()?;
    Ok((0..iterations)
        .map(|_| trainer.iterate())
        .collect::<Result<_, _>>()?)
}

/// The figures, as Markdown, and the prediction for `args.predict_workers` workers.
fn print(
    args: &Args,
    workers: usize,
    minibatches: usize,
    full_minibatches: usize,
    reports: &[IterationReport],
) {
    let n = reports.len() as f64;
    let mean = |f: fn(&IterationReport) -> f64| reports.iter().map(f).sum::<f64>() / n;
    let collect = mean(|r| r.collect_seconds);
    let update = mean(|r| r.update_seconds);
    let exchange = mean(|r| r.exchange_seconds);
    let bytes = mean(|r| r.reduced_bytes as f64);
    // Two networks per minibatch: the actor's and the critic's gradients (nothing is
    // all-reduced in one process).
    let per_minibatch = bytes / minibatches as f64;
    println!(
        "| preset | workers | minibatches | collect s | update s | exchange s | MB all-reduced | MB per minibatch |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    println!(
        "| {:?} | {workers} | {minibatches} | {collect:.3} | {update:.3} | {exchange:.3} | {:.2} | {:.4} |",
        args.preset,
        bytes / 1e6,
        per_minibatch / 1e6,
    );
    if workers > 1 {
        // A ring all-reduce sends and receives 2 (K - 1) / K of the buffer per worker.
        let k = args.predict_workers as f64;
        let link = args.gbits * 1e9 / 8.0;
        let per_reduce = 2.0 * (k - 1.0) / k * per_minibatch / link;
        println!(
            "prediction at {} workers over {} Gbit/s (ring all-reduce, bandwidth alone): \
             {:.3} ms per minibatch, {:.2} s per iteration of the preset ({full_minibatches} \
             minibatches of {:.4} MB)",
            args.predict_workers,
            args.gbits,
            1e3 * per_reduce,
            per_reduce * full_minibatches as f64,
            per_minibatch / 1e6
        );
    }
    println!(
        "update_seconds_per_minibatch: {:.4}",
        update / minibatches as f64
    );
    println!(
        "exchange_seconds_per_minibatch: {:.4}",
        exchange / minibatches as f64
    );
}
