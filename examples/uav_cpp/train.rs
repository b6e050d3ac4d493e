//! `train`: PPO on the UAV CPP environment, with a progress bar, metrics, checkpoints and
//! automatic resume.

use crate::run_config::{with_group, GroupChoice, Preset, RunConfig};
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::VecDeque;
use std::error::Error;
use std::io::IsTerminal;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;
use symrl::envs::uav_cpp::{CppEnv, MapSet};
use symrl::io::run_dir::{Layout, RunDir};
use symrl::logging::{JsonLines, TensorBoard, CURVE_FILES};
use symrl::nn::MapNet;
use symrl::ppo::divergence::{check_update, DivergenceLimits};
use symrl::ppo::{checkpoint, ActorCritic, AgentKind, Trainer};
use symrl::prelude::*;
use symrl_examples::budget::Budget;
use symrl_examples::launch::Launch;
use symrl_examples::memory::{self, gb};
use symrl_examples::programs::refuse_foreign_run;

/// Arguments of `train`.
#[derive(clap::Args, Clone, Debug)]
pub struct Args {
    /// A run configuration (JSON or TOML, the format of `config.json` in a run directory);
    /// replaces the preset.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Preset to start from.
    #[arg(long, value_enum, default_value_t = Preset::Small)]
    pub preset: Preset,
    /// Agent configuration: baseline, augment, ensemble, regularized or ens-reg (default:
    /// the configuration file's, or ens-reg).
    #[arg(long)]
    pub agent: Option<AgentKind>,
    /// Symmetry group of the ensemble and regularizers.
    #[arg(long, value_enum)]
    pub group: Option<GroupChoice>,
    /// Training maps (PNG or text files), replacing the preset's.
    #[arg(long, num_args = 1..)]
    pub maps: Vec<PathBuf>,
    /// Seed of the run (default: the configuration file's, or 0).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Environment steps to train for, rounded up to whole rollouts.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: Option<u64>,
    /// Directory for the configuration, metrics, checkpoints and results (nothing else: a
    /// directory holding other files is refused). A run of the same configuration found
    /// there is continued from its last checkpoint.
    #[arg(long, default_value = "runs/uav_cpp")]
    pub out: PathBuf,
    /// Discard the run found in `--out` (only the files a run writes) and start over.
    #[arg(long)]
    pub fresh: bool,
    /// Draw no progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl Args {
    /// The arguments of a plain `train`, every option at its default.
    pub fn defaults() -> Self {
        /// `train`'s arguments as a whole command line.
        #[derive(clap::Parser)]
        struct Line {
            #[command(flatten)]
            train: Args,
        }
        <Line as clap::Parser>::parse_from(["train"]).train
    }

    /// The run configuration these arguments ask for.
    pub fn run_config(&self) -> Result<RunConfig, Box<dyn Error>> {
        let mut config = match &self.config {
            Some(path) => RunConfig::read(path)?,
            None => RunConfig::preset(self.preset, AgentKind::EnsReg, 0),
        };
        if let Some(agent) = self.agent {
            config.agent = agent;
        }
        if let Some(seed) = self.seed {
            config.seed = seed;
        }
        if let Some(group) = self.group {
            config.group = group;
        }
        if !self.maps.is_empty() {
            config.maps = self.maps.clone();
        }
        if let Some(steps) = self.steps {
            config.ppo.total_steps = steps;
        }
        config.validate()?;
        Ok(config)
    }
}

/// A finished training run.
pub struct Trained {
    /// Its configuration.
    pub config: RunConfig,
    /// The trained networks.
    pub nets: ActorCritic<MapNet>,
    /// The environment steps it trained, in all (its budget in whole rollouts).
    pub steps: u64,
    /// Seconds of training in this process.
    pub seconds: f64,
    /// Environment steps per second in this process.
    pub steps_per_second: f64,
}

/// Runs `train`: in one process, or as one of the MPI processes `mpirun` started (built
/// with the `mpi` feature), each stepping its share of the environments.
pub fn run(args: Args) -> Result<std::process::ExitCode, Box<dyn Error>> {
    if let Some(trained) = train_on(&args, &mut Launch::this_process()?, true)? {
        println!(
            "trained {} for {} steps in {:.0} s; results in {}",
            trained.config.agent,
            trained.steps,
            trained.seconds,
            args.out.display()
        );
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// Whether two configurations describe the same run, up to its length.
fn same_run(a: &RunConfig, b: &RunConfig) -> bool {
    let mut b = b.clone();
    b.ppo.total_steps = a.ppo.total_steps;
    *a == b
}

/// Trains as `args` say in this process: a new run, or the continuation of the run of
/// the same configuration in `args.out` (nothing is lost when a run is interrupted).
///
/// The run directory is locked for as long as this runs: a second `train` on the same
/// `--out` is refused (the lock dies with its process, however it ends).
pub fn train(args: &Args, note_budget: bool) -> Result<Trained, Box<dyn Error>> {
    train_on(args, &mut Launch::single(), note_budget)?
        .ok_or_else(|| "one process trains the whole run".into())
}

/// What the leader found in the run directory, for every worker.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Found {
    /// The checkpoint to resume from.
    resume_from: Option<PathBuf>,
    /// Its configuration.
    previous: Option<RunConfig>,
}

/// [`train`] as one of the workers of `launch` (the leader, worker 0, locks and prepares
/// the run directory, checkpoints and returns the trained run; the others return `None`).
fn train_on(
    args: &Args,
    launch: &mut Launch,
    note_budget: bool,
) -> Result<Option<Trained>, Box<dyn Error>> {
    let config = args.run_config()?;
    // Everything that can be checked is, before the run directory is touched.
    let source = if args.steps.is_some() {
        "--steps"
    } else {
        "`ppo.total_steps`"
    };
    let budget = Budget::of(&config.ppo, source)?;
    let set = config.train_set(&config.load_maps()?)?;
    check_memory(&config, &set, memory::available(), "ppo.rollout_steps")?;
    let envs = launch.envs(config.ppo.num_envs)?;
    let (run, found) = launch.lead(
        || prepare(args, &config),
        |(_, found): &(RunDir, Found)| Found {
            resume_from: found.resume_from.clone(),
            previous: found.previous.clone(),
        },
    )?;
    // Held: the leader's lock on the run directory.
    let _run = run.map(|(run, _)| run);
    let noted = note_budget && !args.quiet && launch.is_leader();
    if let (true, Some(note)) = (noted, budget.note("the run")) {
        println!("{note}");
    }
    let total = budget.trained;
    with_group!(config.group, G => train_with::<G>(config, total, &set, args, &found, launch, envs))
}

/// Locks and prepares the run directory of `args` for `config`: what it holds to resume.
fn prepare(args: &Args, config: &RunConfig) -> Result<(RunDir, Found), Box<dyn Error>> {
    refuse_foreign_run("uav_cpp", "--out", &args.out)?;
    let run = RunDir::open(&args.out, LAYOUT)?;
    if args.fresh {
        run.clear()?;
    }
    let resume_from = checkpoint::latest(&args.out)
        .map_err(|e| format!("{e}; `train --fresh` starts the run afresh"))?;
    if let Some(ckpt) = &resume_from {
        let found: RunConfig = checkpoint::read_sidecar(ckpt)?;
        if !same_run(config, &found) {
            return Err(format!(
                "{} holds a run of another configuration ({} on {} maps); choose another --out, \
                 or pass --fresh to discard it",
                args.out.display(),
                found.agent,
                found.maps.len()
            )
            .into());
        }
    }
    symrl::io::write_atomic(
        &args.out.join("config.json"),
        &serde_json::to_vec_pretty(config)?,
    )?;
    let previous = resume_from
        .as_deref()
        .map(checkpoint::read_sidecar::<RunConfig>)
        .transpose()?;
    Ok((
        run,
        Found {
            resume_from,
            previous,
        },
    ))
}

/// Refuses a run whose rollout alone (the observations of `ppo.rollout_steps` steps)
/// needs more than `available` bytes, with the estimate and what to lower (`rollout`, the
/// setting of the rollout's length: `ppo.rollout_steps`, `--rollout-steps`).
pub fn check_memory(
    config: &RunConfig,
    set: &Arc<MapSet>,
    available: Option<u64>,
    rollout: &str,
) -> Result<(), Box<dyn Error>> {
    use symrl::env::Env;
    let Some(available) = available else {
        return Ok(());
    };
    let obs = CppEnv::new(config.env.clone(), set.clone())?.observe();
    let floats = (obs.map.as_slice().len() + obs.scalars.len()) as u64;
    let needed = (config.ppo.rollout_steps as u64).saturating_mul(floats * 4);
    if needed <= available {
        return Ok(());
    }
    Err(format!(
        "the rollout's observations alone need about {:.1} GB ({} steps of {floats} floats, \
         {}x{} frames), and {:.1} GB are available; lower `{rollout}` or train on smaller \
         maps",
        gb(needed),
        config.ppo.rollout_steps,
        set.side(),
        set.side(),
        gb(available)
    )
    .into())
}

/// What a UAV run writes into its directory: its curves as JSON lines and a TensorBoard
/// event file among them (`eval` writes its tables there too, and a study its evaluation
/// into `study/`).
pub const LAYOUT: Layout = Layout::new(
    "--out",
    &["config.json", "eval.csv", "eval.md"],
    &["checkpoints", "study"],
)
.with_files(CURVE_FILES);

/// The mean, if there are values.
fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// Refuses to report a run that trained for more steps than `config` asks for as if it had
/// trained for them (`previous` asked for more, and `trained` went past `config`'s).
fn refuse_shorter(
    out: &Path,
    config: &RunConfig,
    previous: Option<&RunConfig>,
    trained: u64,
) -> Result<(), Box<dyn Error>> {
    let asked = config.ppo.total_steps;
    match previous {
        Some(p) if p.ppo.total_steps > asked && trained > asked => Err(format!(
            "{} holds a run trained for {trained} steps (of {}), more than --steps {asked}; \
             pass --steps {} or more, choose another --out, or pass --fresh",
            out.display(),
            p.ppo.total_steps,
            p.ppo.total_steps
        )
        .into()),
        _ => Ok(()),
    }
}

fn progress_bar(total: u64, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30.cyan/blue} {human_pos}/{human_len} steps, {per_sec}, ETA {eta} | {msg}",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar
}

/// Trains this worker's environments `envs` of the run (`total` steps: its budget in whole
/// rollouts), resuming from what the leader `found` in the run directory.
fn train_with<G: GridSymmetry>(
    config: RunConfig,
    total: u64,
    set: &Arc<MapSet>,
    args: &Args,
    found: &Found,
    launch: &mut Launch,
    envs: Range<usize>,
) -> Result<Option<Trained>, Box<dyn Error>> {
    let out = args.out.as_path();
    let all: Vec<CppEnv> = config.envs(set)?;
    let mut nets = config.nets(&all[0]);
    let envs: Vec<CppEnv> = all.into_iter().take(envs.end).skip(envs.start).collect();
    let (ppo, workers) = (config.ppo.clone(), launch.workers());
    let mut trainer = match &found.resume_from {
        Some(ckpt) => {
            checkpoint::load_nets(ckpt, &mut nets)?;
            let state = checkpoint::read_state(ckpt)?;
            refuse_shorter(
                out,
                &config,
                found.previous.as_ref(),
                state.progress.env_steps,
            )?;
            Trainer::<CppEnv, G, MapNet>::restore_worker(workers, ppo, nets, envs, state)?
        }
        None => Trainer::<CppEnv, G, MapNet>::new_worker(workers, ppo, nets, envs, config.seed)?,
    }
    // A resumed run's logs keep what they hold up to its checkpoint.
    .with_logger((JsonLines::new(out), TensorBoard::new(out)))?;
    for repair in trainer.log_repairs() {
        eprintln!("warning: {repair}");
    }
    let quiet = args.quiet || !launch.is_leader();
    let bar = progress_bar(total, quiet);
    let start_steps = trainer.progress().env_steps;
    bar.set_position(start_steps);
    let started = Instant::now();
    let mut recent: VecDeque<(bool, f64)> = VecDeque::new();
    let mut last_print = 0u64;
    let limits = DivergenceLimits::default();
    while !trainer.is_done() {
        let report = trainer.iterate()?;
        // A diverged update is neither logged nor checkpointed: the last checkpoint stays
        // the run's newest, and resuming from it is exact.
        check_update(&report.update, report.progress.iteration, &limits)?;
        let wall = started.elapsed().as_secs_f64();
        let done_steps = report.progress.env_steps - start_steps;
        let sps = done_steps as f64 / wall.max(1e-9);
        for e in &report.episodes {
            recent.push_back((e.solved, e.progress));
            if recent.len() > 200 {
                recent.pop_front();
            }
        }
        let solved = mean(recent.iter().map(|(s, _)| f64::from(u8::from(*s)))).unwrap_or(0.0);
        let coverage = mean(recent.iter().map(|(_, c)| *c)).unwrap_or(0.0);
        bar.set_position(report.progress.env_steps.min(total));
        bar.set_message(format!(
            "solved {solved:.2} | coverage {coverage:.2} | {} episodes",
            report.progress.episodes
        ));
        if bar.is_hidden() && !quiet && report.progress.env_steps >= last_print + total / 10 {
            last_print = report.progress.env_steps;
            eprintln!(
                "{:>10} / {total} steps, {sps:.0} steps/s, solved {solved:.2}, coverage {coverage:.2}",
                report.progress.env_steps
            );
        }
        let due = report.progress.iteration % config.checkpoint_every == 0 || trainer.is_done();
        if due && launch.is_leader() {
            checkpoint::save(out, trainer.nets(), &trainer.state(), &config, 2)?;
        }
    }
    bar.finish_and_clear();
    if !launch.is_leader() {
        return Ok(None);
    }
    let seconds = started.elapsed().as_secs_f64();
    let steps = trainer.progress().env_steps - start_steps;
    Ok(Some(Trained {
        nets: trainer.nets().clone(),
        config,
        steps: trainer.progress().env_steps,
        seconds,
        steps_per_second: steps as f64 / seconds.max(1e-9),
    }))
}
