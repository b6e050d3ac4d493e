//! The command line of a classic-control example (CartPole, Pendulum): without a
//! subcommand the default run, `train` one run ([`crate::classic_train`]), `study` the
//! agents over many seeds ([`crate::classic_study`]), `replay` a Gymnasium trace.

use crate::classic_run::{Args, Evaluation, PlanFn};
use crate::classic_study::{self, StudyArgs};
use crate::launch::Launch;
use clap::{CommandFactory, FromArgMatches, Subcommand};
use std::error::Error;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use symrl::envs::gymnasium::{self, Replay};

/// The command line of a classic-control example.
#[derive(clap::Parser)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Without a subcommand: where the run writes its results (default `runs/<example>`).
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Train an agent and evaluate it.
    Train(Args),
    /// Train the agents (the five, or those of `--agents`) over many seeds (finished runs
    /// are reused) and report them with rliable's statistics.
    Study(StudyArgs),
    /// Replay a Gymnasium trace and compare every value bit for bit.
    Replay {
        /// A JSON-lines trace in the format of `reference/gymnasium`.
        #[arg(long)]
        trace: PathBuf,
    },
}

/// What distinguishes one classic-control example from another.
pub struct Example<R> {
    /// The program's name, such as `cartpole`.
    pub name: &'static str,
    /// Its one-line description.
    pub about: &'static str,
    /// The Gymnasium id, such as `CartPole-v1`.
    pub env: &'static str,
    /// The training return that counts as solved, for the study.
    pub threshold: f64,
    /// The range of returns, for the study's figures.
    pub return_range: (f64, f64),
    /// The returns an episode can have, for checking a study's evaluations.
    pub return_bounds: (f64, f64),
    /// A fresh environment, for replays.
    pub replay_env: fn() -> R,
    /// Trains (or reports again) the run `args` describe, in one process or as one of
    /// the workers of [`Launch`] (`None` on the workers but the leader).
    pub train: TrainFn,
    /// The configuration of the run `args` describe, for a study's checks.
    pub plan: PlanFn,
}

/// How a program trains the run `args` describe (`None` on the workers but the leader).
pub type TrainFn = fn(&Args, &mut Launch) -> Result<Option<Evaluation>, Box<dyn Error>>;

impl<R: Replay> Example<R> {
    /// Parses the command line and runs it: without a subcommand the default run (train,
    /// evaluate, then `wall_s:`), `train`, `study` or `replay`.
    pub fn main(&self) -> ExitCode {
        // Bad arguments exit with status 1 like every other bad input (clap's default is
        // 2), as `uav_cpp` does; `--help` and `--version` still exit 0.
        let parsed = Cli::command()
            .name(self.name)
            .about(self.about)
            .try_get_matches()
            .and_then(|matches| Cli::from_arg_matches(&matches));
        let cli = match parsed {
            Ok(cli) => cli,
            Err(e) if e.use_stderr() => {
                let _ = e.print();
                return ExitCode::FAILURE;
            }
            Err(e) => e.exit(),
        };
        let default_out = || PathBuf::from(format!("runs/{}", self.name));
        let result = match (cli.command, cli.out) {
            (None, out) => self.run(&Args::defaults(out.unwrap_or_else(default_out))),
            (Some(Command::Train(mut args)), out) => match (&args.out, out) {
                (Some(_), Some(_)) => Err("--out is given twice (before and after `train`)".into()),
                (_, out) => {
                    args.out = args.out.take().or(out);
                    self.run(&args)
                }
            },
            (Some(_), Some(_)) => Err(format!(
                "--out before a subcommand is the default run's; write it after the \
                 subcommand (`{} study --out DIR`; `{} replay` writes nothing)",
                self.name, self.name
            )
            .into()),
            (Some(Command::Study(args)), None) => classic_study::run_study(
                &args,
                &classic_study::Setting {
                    name: self.name,
                    env: self.env,
                    threshold: self.threshold,
                    return_range: self.return_range,
                    return_bounds: self.return_bounds,
                    plan: self.plan,
                },
                |agent, seed, steps, out| {
                    let args = Args::of_study(agent, seed, steps, out);
                    (self.train)(&args, &mut Launch::single())?
                        .ok_or_else(|| "one process evaluates its run".into())
                },
            ),
            (Some(Command::Replay { trace }), None) => self.replay(&trace),
        };
        result.unwrap_or_else(|e| {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        })
    }

    /// Trains and evaluates, then prints the wall time.
    fn run(&self, args: &Args) -> Result<ExitCode, Box<dyn Error>> {
        let started = std::time::Instant::now();
        if (self.train)(args, &mut Launch::this_process()?)?.is_some() {
            println!("wall_s: {:.1}", started.elapsed().as_secs_f64());
        }
        Ok(ExitCode::SUCCESS)
    }

    /// Replays `trace`; fails when a value differs.
    fn replay(&self, trace: &Path) -> Result<ExitCode, Box<dyn Error>> {
        let report = gymnasium::replay(&mut (self.replay_env)(), trace)?;
        for mismatch in report.mismatches.iter().take(10) {
            eprintln!("{mismatch}");
        }
        println!("{report}");
        Ok(if report.mismatches.is_empty() {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        })
    }
}
