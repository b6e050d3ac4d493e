//! What the classic-control examples (CartPole, Pendulum) share around their trainers: the
//! arguments of `train`, the run directory (configuration, resume, metrics, evaluation),
//! the evaluation on mirrored start states and the progress bar. Each example keeps what
//! is its own: the environment, the networks, the hyperparameters and the evaluation. The
//! command line over runs and studies is [`crate::classic_cli`].

use indicatif::{ProgressBar, ProgressStyle};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::error::Error;
use std::fs;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use symrl::io::run_dir::{Layout, RunDir};
use symrl::logging::{JsonLines, Logger, TensorBoard, CURVE_FILES};
use symrl::ppo::divergence::{check_update, DivergenceLimits};
use symrl::ppo::{checkpoint, AgentKind, IterationReport, PpoConfig};

/// The configuration of the run `args` describe.
pub type PlanFn = fn(&Args) -> RunPlan;

/// What a run is before it trains.
pub struct RunPlan {
    /// Its configuration, as its `config.json` and checkpoints hold it.
    pub config: serde_json::Value,
    /// PPO's hyperparameters in it.
    pub ppo: PpoConfig,
}

/// Episodes of the evaluation (and as many mirrored ones).
pub const EVAL_EPISODES: usize = 20;

/// Arguments of `train`.
#[derive(clap::Args, Clone, Debug)]
pub struct Args {
    /// Agent configuration: baseline, augment, ensemble, regularized or ens-reg.
    #[arg(long, default_value_t = AgentKind::Ensemble)]
    pub agent: AgentKind,
    /// Seed of the run.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Environment steps to train for, rounded up to whole rollouts (default: the
    /// example's).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: Option<u64>,
    /// Directory for the configuration, metrics, checkpoints and results (nothing else:
    /// a directory holding other files is refused); a finished run of the same
    /// configuration there is reported again without training (default: `runs/<example>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Discard the run found in `--out` (only the files a run writes) and start over.
    #[arg(long)]
    pub fresh: bool,
    /// Iterations between checkpoints (a run killed between them resumes, exactly, from
    /// the last one).
    #[arg(long, default_value_t = 25, value_parser = clap::value_parser!(u64).range(1..))]
    pub checkpoint_every: u64,
    /// Normalise the observations by their running statistics, symmetrised over the
    /// mirror (`PpoConfig::normalize_observations`).
    #[arg(long)]
    pub normalize_observations: bool,
    /// Draw no progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl Args {
    /// The arguments of a study's run of `agent` and `seed` for `steps`, in `out`.
    pub fn of_study(agent: AgentKind, seed: u64, steps: u64, out: &Path) -> Self {
        Args {
            agent,
            seed,
            steps: Some(steps),
            quiet: true,
            ..Args::defaults(out.to_path_buf())
        }
    }

    /// The arguments of the default run, writing to `out`.
    pub fn defaults(out: PathBuf) -> Self {
        Args {
            agent: AgentKind::Ensemble,
            seed: 0,
            steps: None,
            out: Some(out),
            fresh: false,
            checkpoint_every: 25,
            normalize_observations: false,
            quiet: false,
        }
    }
}

/// The evaluation written to `eval.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Evaluation {
    /// Evaluation episodes.
    pub episodes: usize,
    /// The policy's mean return (greedy, or the mean action).
    pub mean_return: f64,
    /// The same on the mirrored start states.
    pub mirrored_mean_return: f64,
    /// Seconds of training in this process.
    pub train_seconds: f64,
    /// Environment steps per second of training in this process.
    pub env_steps_per_second: f64,
}

/// What a classic run writes into its directory: its curves as JSON lines and a
/// TensorBoard event file among them.
pub const LAYOUT: Layout =
    Layout::new("--out", &["config.json", "eval.json"], &["checkpoints"]).with_files(CURVE_FILES);

/// The run directory `out`, locked, prepared for `config`.
pub struct Prepared {
    // Held: the directory stays locked until this is dropped.
    _dir: RunDir,
    /// The checkpoint to resume from, if any.
    pub resume: Option<PathBuf>,
}

/// Prepares the run directory `out` of the program `program` for `config`: refuses
/// another program's run, locks it (refusing a directory that holds files no run writes,
/// or that another process holds), clears the run found there with `fresh`, refuses a run
/// of another configuration, writes `config.json`.
///
/// # Errors
/// File-system errors, another program's run, a foreign or busy directory, a run of
/// another configuration.
pub fn prepare<C>(
    program: &'static str,
    out: &Path,
    config: &C,
    fresh: bool,
) -> Result<Prepared, Box<dyn Error>>
where
    C: Serialize + DeserializeOwned + PartialEq,
{
    crate::programs::refuse_foreign_run(program, "--out", out)?;
    let dir = RunDir::open(out, LAYOUT)?;
    if fresh {
        dir.clear()?;
    }
    let resume = checkpoint::latest(out)
        .map_err(|e| format!("{e}; `train --fresh` starts the run afresh"))?;
    if let Some(ckpt) = &resume {
        let found: C = checkpoint::read_sidecar(ckpt)?;
        if found != *config {
            return Err(format!(
                "{} holds a run of another configuration (see its config.json); choose another --out, or pass --fresh",
                out.display()
            )
            .into());
        }
    }
    symrl::io::write_atomic(
        &out.join("config.json"),
        &serde_json::to_vec_pretty(config)?,
    )?;
    Ok(Prepared { _dir: dir, resume })
}

/// The evaluation of a finished run in `out`, as it was written when the run finished (a
/// finished run is not evaluated again, so its timings stay those of its training).
///
/// # Errors
/// An `eval.json` that cannot be read.
pub fn finished(out: &Path, quiet: bool) -> Result<Option<Evaluation>, Box<dyn Error>> {
    let path = out.join("eval.json");
    let bytes = match fs::read(&path) {
        Ok(bytes) => bytes,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("reading {}: {e}", path.display()).into()),
    };
    let eval: Evaluation =
        serde_json::from_slice(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    if !quiet {
        println!(
            "{} holds this run, finished: reporting it again",
            out.display()
        );
        print_summary(out, &eval);
    }
    Ok(Some(eval))
}

/// The training loop's progress bar, with the mean return of the last 20 episodes (the
/// trainer's logger writes the curves: `metrics.jsonl` and the TensorBoard event file).
pub struct Log {
    bar: ProgressBar,
    recent: Vec<f64>,
}

impl Log {
    /// The progress bar of a run that has trained `from` of `total` steps.
    pub fn open(from: u64, total: u64, quiet: bool) -> Self {
        let bar = if quiet || !std::io::stderr().is_terminal() {
            ProgressBar::hidden()
        } else {
            let bar = ProgressBar::new(total);
            bar.set_style(
                ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] {pos}/{len} steps ({per_sec}, ETA {eta}) {msg}",
                )
                .expect("a valid template")
                .progress_chars("=> "),
            );
            bar
        };
        bar.set_position(from);
        Log {
            bar,
            recent: Vec::new(),
        }
    }

    /// Checks an iteration for divergence (a diverged run stops before its checkpoint, so
    /// the previous one stays the newest), then shows it.
    ///
    /// # Errors
    /// A diverged update.
    pub fn record(&mut self, report: &IterationReport) -> Result<(), Box<dyn Error>> {
        check_update(
            &report.update,
            report.progress.iteration,
            &DivergenceLimits::default(),
        )?;
        let returns: Vec<f64> = report.episodes.iter().map(|e| e.total_reward).collect();
        self.recent.extend(&returns);
        let keep = self.recent.len().saturating_sub(20);
        self.recent.drain(..keep);
        self.bar.set_position(report.progress.env_steps);
        self.bar
            .set_message(format!("return {:.1}", mean(&self.recent).unwrap_or(0.0)));
        Ok(())
    }

    /// Clears the progress bar.
    pub fn finish(self) {
        self.bar.finish_and_clear();
    }
}

/// Writes `eval.json` and prints the summary lines (`mirrored_mean_return:`,
/// `mean_return:`).
///
/// # Errors
/// When `eval.json` cannot be written.
pub fn report(out: &Path, eval: &Evaluation, quiet: bool) -> Result<(), Box<dyn Error>> {
    symrl::io::write_atomic(&out.join("eval.json"), &serde_json::to_vec_pretty(eval)?)?;
    if !quiet {
        print_summary(out, eval);
    }
    Ok(())
}

/// Prints the summary lines of a run's evaluation.
fn print_summary(out: &Path, eval: &Evaluation) {
    println!(
        "trained at {:.0} steps/s; results in {}",
        eval.env_steps_per_second,
        out.display()
    );
    println!("mirrored_mean_return: {:.1}", eval.mirrored_mean_return);
    println!("mean_return: {:.1}", eval.mean_return);
}

/// The logger of the run in `out`: `metrics.jsonl`, `evaluations.jsonl` and the
/// TensorBoard event file.
pub fn logger(out: &Path) -> impl Logger {
    (JsonLines::new(out), TensorBoard::new(out))
}

/// Whether a run checkpoints after iteration `iteration` (every `every`-th, and the last).
pub fn checkpoint_due(iteration: u64, every: u64, done: bool) -> bool {
    done || iteration.is_multiple_of(every)
}

/// The mean, if there are values.
pub fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}
