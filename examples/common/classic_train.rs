//! The training loop of the classic-control programs: a run directory that resumes from
//! its newest checkpoint, a progress bar, the trainer's logs, and the evaluation; in one
//! process, or over the MPI processes of [`Launch`].

use crate::budget::Budget;
use crate::classic_run::{self, Args, Evaluation, Log, RunPlan, EVAL_EPISODES};
use crate::launch::Launch;
use crate::run_check;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::error::Error;
use std::path::PathBuf;
use std::time::Instant;
use symrl::model::Network;
use symrl::ppo::{
    checkpoint, ActorCritic, ObservationNormalizer, PpoConfig, SymmetricEnv, Trainer,
};
use symrl::prelude::Mirror;

/// What a classic-control program trains: the configuration of a run (written to
/// `config.json` and beside every checkpoint), its networks and its environments.
pub trait Task: Serialize + DeserializeOwned + PartialEq {
    /// The environment the agent trains on.
    type Env: SymmetricEnv<Mirror, Self::Actor, Self::Critic>;
    /// The actor.
    type Actor: Network;
    /// The critic.
    type Critic: Network<Input = <Self::Actor as Network>::Input>;

    /// The program's name (`cartpole`): its run directory is `runs/<name>` unless `--out`
    /// says otherwise, and another program's run directory is refused by it.
    const PROGRAM: &'static str;

    /// The configuration of `args`.
    fn of(args: &Args) -> Self;

    /// PPO's hyperparameters.
    fn ppo(&self) -> &PpoConfig;

    /// The run's seed.
    fn seed(&self) -> u64;

    /// Freshly initialised networks.
    fn nets(&self) -> ActorCritic<Self::Actor, Self::Critic>;

    /// The run's environment `index` (of `ppo().num_envs`).
    fn env(&self, index: usize) -> Self::Env;

    /// The evaluation's mean returns, on the fixed start states and mirrored
    /// ([`classic_run::mirrored_returns`]).
    ///
    /// # Errors
    /// When the observations do not fit the networks or the normaliser.
    fn evaluate(
        nets: &ActorCritic<Self::Actor, Self::Critic>,
        normalizer: Option<&ObservationNormalizer>,
    ) -> Result<(f64, f64), Box<dyn Error>>;
}

/// The configuration `T` gives the run `args` describe ([`classic_run::PlanFn`]).
pub fn plan<T: Task>(args: &Args) -> RunPlan {
    let config = T::of(args);
    RunPlan {
        config: run_check::as_written(&config),
        ppo: config.ppo().clone(),
    }
}

/// Trains as `args` say (continuing a run of the same configuration found in `--out`),
/// evaluates, and writes everything into `--out`; `None` on the workers other than the
/// leader, which evaluates.
///
/// # Errors
/// A run directory that cannot be used, a checkpoint that cannot be read or written, a
/// failed or diverged update.
pub fn train<T: Task>(
    args: &Args,
    launch: &mut Launch,
) -> Result<Option<Evaluation>, Box<dyn Error>> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(T::PROGRAM));
    let config = T::of(args);
    let budget = Budget::of(config.ppo(), "--steps")?;
    let envs = launch.envs(config.ppo().num_envs)?;
    // Held: the leader's lock on the run directory.
    let (_dir, resume) = launch.lead(
        || classic_run::prepare(T::PROGRAM, &out, &config, args.fresh),
        |run| run.resume.clone(),
    )?;
    let mut nets = config.nets();
    let envs = envs.map(|i| config.env(i)).collect();
    let (ppo, workers) = (config.ppo().clone(), launch.workers());
    let trainer = match &resume {
        Some(ckpt) => {
            checkpoint::load_nets(ckpt, &mut nets)?;
            let state = checkpoint::read_state(ckpt)?;
            Trainer::<_, Mirror, _, _>::restore_worker(workers, ppo, nets, envs, state)?
        }
        None => Trainer::<_, Mirror, _, _>::new_worker(workers, ppo, nets, envs, config.seed())?,
    };
    if trainer.is_done() && launch.is_leader() {
        if let Some(eval) = classic_run::finished(&out, args.quiet)? {
            return Ok(Some(eval));
        }
    }
    let trained_from = trainer.progress().env_steps;
    let started = Instant::now();
    let mut trainer = trainer.with_logger(classic_run::logger(&out))?;
    for repair in trainer.log_repairs() {
        eprintln!("warning: {repair}");
    }
    let quiet = args.quiet || !launch.is_leader();
    if let (false, Some(note)) = (quiet, budget.note("the run")) {
        println!("{note}");
    }
    let mut log = Log::open(trained_from, config.ppo().total_steps, quiet);
    while !trainer.is_done() {
        let report = trainer.iterate()?;
        log.record(&report)?;
        let every = args.checkpoint_every;
        let due = classic_run::checkpoint_due(report.progress.iteration, every, trainer.is_done());
        if due && launch.is_leader() {
            checkpoint::save(&out, trainer.nets(), &trainer.state(), &config, 2)?;
        }
    }
    log.finish();
    if !launch.is_leader() {
        return Ok(None);
    }
    let train_seconds = started.elapsed().as_secs_f64();
    let trained = trainer.progress().env_steps - trained_from;
    let (mean_return, mirrored_mean_return) =
        T::evaluate(trainer.nets(), trainer.observation_normalizer())?;
    let eval = Evaluation {
        episodes: EVAL_EPISODES,
        mean_return,
        mirrored_mean_return,
        train_seconds,
        env_steps_per_second: trained as f64 / train_seconds.max(1e-9),
    };
    classic_run::report(&out, &eval, args.quiet)?;
    Ok(Some(eval))
}
