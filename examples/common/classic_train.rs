//! The training loop of the classic-control programs: a run directory that resumes from
//! its newest checkpoint, a progress bar, the trainer's logs, and the evaluation; in one
//! process, or over the MPI processes of [`Launch`].

use crate::budget::Budget;
use crate::classic_run::{self, Args, Evaluation, Log, RunPlan, EVAL_EPISODES};
use crate::launch::Launch;
use crate::run_check;
use serde::{Deserialize, Serialize};
use std::error::Error;
use std::path::PathBuf;
use std::time::Instant;
use symrl::env::{Env, StatefulEnv};
use symrl::group::Group;
use symrl::nn::MlpConfig;
use symrl::ppo::{
    self, checkpoint, ActionChoice, AgentKind, NetsOf, NormalizedEnv, ObservationNormalizer,
    PpoConfig, TrainerOf,
};
use symrl::prelude::{GroupAction, Mirror};

/// Everything that defines a classic-control run, written to `config.json` and beside
/// every checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The agent.
    pub agent: AgentKind,
    /// The seed.
    pub seed: u64,
    /// The networks (actor and critic alike).
    pub net: MlpConfig,
    /// PPO's hyperparameters.
    pub ppo: PpoConfig,
}

/// What a classic-control program trains: its environment and networks (the library's
/// [`ppo::Task`], under the mirror), PPO's settings for a budget and the evaluation
/// environment. Everything else of a run, its [`RunConfig`], is the same for every
/// program.
pub trait Task: ppo::Task<Group = Mirror> {
    /// The program's name (`cartpole`): its run directory is `runs/<name>` unless `--out`
    /// says otherwise, and another program's run directory is refused by it.
    const PROGRAM: &'static str;

    /// Environment steps of a run unless `--steps` says otherwise.
    const DEFAULT_STEPS: u64;

    /// The environment of the evaluation (the plain one, which the mirrored start states
    /// are set in).
    type Plain: StatefulEnv<State: GroupAction<Mirror>>
        + ppo::SymmetricEnv<Mirror, Self::Actor, Self::Critic>;

    /// PPO's hyperparameters for a run of `total_steps`.
    fn ppo(total_steps: u64) -> PpoConfig;

    /// Freshly initialised networks of `config`.
    fn nets(config: &RunConfig) -> NetsOf<Self>;

    /// The run's environment `index` (of `config.ppo.num_envs`).
    fn env(config: &RunConfig, index: usize) -> Self::Env;

    /// A fresh evaluation environment.
    fn plain() -> Self::Plain;
}

impl RunConfig {
    /// The configuration of the run `args` describe for the program `T`: `T`'s PPO
    /// settings, tanh MLPs of 64 and 64 units.
    pub fn of<T: Task>(args: &Args) -> Self {
        RunConfig {
            agent: args.agent,
            seed: args.seed,
            net: MlpConfig::default(),
            ppo: PpoConfig {
                normalize_observations: args.normalize_observations,
                ..T::ppo(args.steps.unwrap_or(T::DEFAULT_STEPS).max(1))
            },
        }
    }
}

/// The configuration `T` gives the run `args` describe ([`classic_run::PlanFn`]).
pub fn plan<T: Task>(args: &Args) -> RunPlan {
    let config = RunConfig::of::<T>(args);
    RunPlan {
        config: run_check::as_written(&config),
        ppo: config.ppo.clone(),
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
    let config = RunConfig::of::<T>(args);
    let budget = Budget::of(&config.ppo, "--steps")?;
    let envs = launch.envs(config.ppo.num_envs)?;
    // Held: the leader's lock on the run directory.
    let (_dir, resume) = launch.lead(
        || classic_run::prepare(T::PROGRAM, &out, &config, args.fresh),
        |run| run.resume.clone(),
    )?;
    let mut nets = T::nets(&config);
    let envs = envs.map(|i| T::env(&config, i)).collect();
    let (ppo, workers) = (config.ppo.clone(), launch.workers());
    let trainer = match &resume {
        Some(ckpt) => {
            checkpoint::load_nets(ckpt, &mut nets)?;
            let state = checkpoint::read_state(ckpt)?;
            TrainerOf::<T>::restore_worker(workers, ppo, nets, envs, state)?
        }
        None => TrainerOf::<T>::new_worker(workers, ppo, nets, envs, config.seed)?,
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
    let mut log = Log::open(trained_from, config.ppo.total_steps, quiet);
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
        mirrored_returns::<T>(trainer.nets(), T::plain, trainer.observation_normalizer())?;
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

/// The mean return of `nets`' policy (greedy, or the mean action) on the evaluation
/// episodes from fixed start states, and on the same start states mirrored; the
/// observations normalised by `normalizer` (the run's statistics) when it trained so.
///
/// # Errors
/// When the observations do not fit the networks or the normaliser.
pub fn mirrored_returns<T: Task>(
    nets: &NetsOf<T>,
    new_env: impl Fn() -> T::Plain,
    normalizer: Option<&ObservationNormalizer>,
) -> Result<(f64, f64), Box<dyn Error>> {
    match normalizer {
        None => returns_from_fixed_starts::<(T::Plain, Mirror, T::Actor, T::Critic)>(nets, new_env),
        Some(n) => {
            NormalizedEnv::new(new_env(), n.clone())?;
            let normalized = || NormalizedEnv::new(new_env(), n.clone()).expect("checked above");
            returns_from_fixed_starts::<(NormalizedEnv<T::Plain>, Mirror, T::Actor, T::Critic)>(
                nets, normalized,
            )
        }
    }
}

/// [`mirrored_returns`] on the environments `new_env` makes.
fn returns_from_fixed_starts<U>(
    nets: &NetsOf<U>,
    new_env: impl Fn() -> U::Env,
) -> Result<(f64, f64), Box<dyn Error>>
where
    U: ppo::Task<Group = Mirror, Env: StatefulEnv<State: GroupAction<Mirror>>>,
{
    use rand::SeedableRng;
    let starts: Vec<_> = (0..EVAL_EPISODES)
        .map(|i| {
            let mut env = new_env();
            env.reset(&mut rand::rngs::StdRng::seed_from_u64(1_000_000 + i as u64));
            env.state()
        })
        .collect();
    let mut returns = [0.0; 2];
    for (k, mirror) in Mirror::elements().iter().enumerate() {
        let mut envs: Vec<U::Env> = (0..EVAL_EPISODES).map(|_| new_env()).collect();
        let stats = ppo::evaluate::<_, Mirror, _>(
            nets,
            &mut envs,
            |i, env| env.set_state(&starts[i].act(*mirror)),
            ActionChoice::Greedy,
            0,
            |_, _, _| {},
        )?;
        returns[k] = stats.iter().map(|s| s.total_reward).sum::<f64>() / stats.len() as f64;
    }
    Ok((returns[0], returns[1]))
}
