//! `train`: PPO with Gaussian policies on Pendulum-v1 with a progress bar, metrics, a
//! checkpoint, and a deterministic evaluation (the mean action) on 20 episodes (and on
//! their mirror images).

use dfdx::prelude::*;
use indicatif::{ProgressBar, ProgressStyle};
use rand::rngs::StdRng;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::error::Error;
use std::fs;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;
use symrl::env::{Env, StatefulEnv};
use symrl::envs::pendulum::Pendulum;
use symrl::nn::{GaussianHead, Mlp, MlpConfig, MlpIo};
use symrl::ppo::{
    self, checkpoint, ActionChoice, ActorCritic, AgentKind, CriticLoss, DiscountSchedule,
    LrSchedule, PpoConfig, Trainer,
};
use symrl::prelude::*;

/// Episodes of the evaluation.
const EVAL_EPISODES: usize = 20;

/// The networks: a Gaussian actor with state-independent log-stds, an MLP critic.
pub type Nets = ActorCritic<GaussianHead<Mlp>, Mlp>;

/// Arguments of `train`.
#[derive(clap::Args, Clone, Debug)]
pub struct Args {
    /// Agent configuration: baseline, augment, ensemble, regularized or ens-reg.
    #[arg(long, default_value_t = AgentKind::Ensemble)]
    pub agent: AgentKind,
    /// Seed of the run.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Environment steps to train for.
    #[arg(long, default_value_t = 300_000)]
    pub steps: u64,
    /// Directory for the configuration, metrics, checkpoint and results; a finished run
    /// of the same configuration there is evaluated again without training.
    #[arg(long, default_value = "runs/pendulum")]
    pub out: PathBuf,
    /// Discard a run found in `--out` and start over.
    #[arg(long)]
    pub fresh: bool,
    /// Draw no progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl Args {
    /// The arguments of the default run, writing to `out`.
    pub fn defaults(out: PathBuf) -> Self {
        /// `train`'s arguments as a whole command line.
        #[derive(clap::Parser)]
        struct Line {
            #[command(flatten)]
            train: Args,
        }
        let mut args = <Line as clap::Parser>::parse_from(["train"]).train;
        args.out = out;
        args
    }
}

/// Everything that defines a run, written to `config.json` and beside the checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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

impl RunConfig {
    /// The configuration of `args`: CleanRL's `ppo_continuous_action` (10 epochs, GAE
    /// 0.95, no entropy bonus, normalised rewards) with a shorter horizon (discount 0.95)
    /// and a learning rate of 1e-3 decaying tenfold over the run.
    pub fn of(args: &Args) -> Self {
        let steps = args.steps.max(1);
        let lr = |base| LrSchedule::tenfold_decay(base, steps as f64);
        RunConfig {
            agent: args.agent,
            seed: args.seed,
            net: MlpConfig::default(),
            ppo: PpoConfig {
                total_steps: steps,
                num_envs: 8,
                rollout_steps: 2048,
                epochs: 10,
                batch_size: 256,
                gae_lambda: 0.95,
                entropy_coef: 0.0,
                normalize_rewards: true,
                actor_lr: lr(1e-3),
                critic_lr: lr(1e-3),
                discount: DiscountSchedule {
                    base: 0.95,
                    decay_rate: 1.0,
                    decay_solved: 1.0,
                },
                critic_loss: CriticLoss::Mse,
                ..PpoConfig::default()
            },
        }
    }

    /// Freshly initialised networks.
    pub fn nets(&self) -> Nets {
        let dev = Cpu::seed_from_u64(self.seed);
        let io = |outputs| MlpIo { inputs: 3, outputs };
        ActorCritic {
            actor: GaussianHead::new(&dev, Mlp::new(&dev, &self.net, io(1)), 1),
            critic: Mlp::new(&dev, &self.net, io(1)),
            kind: self.agent,
        }
    }
}

/// The environments of a run. The `augment` agent starts half of them from mirrored
/// states; Pendulum's start distribution is itself mirror-symmetric, so this changes
/// which states are drawn, not their distribution (augmenting Pendulum needs no more).
fn envs(config: &RunConfig) -> Vec<Mirrored> {
    (0..config.ppo.num_envs)
        .map(|i| Mirrored {
            env: Pendulum::new(),
            mirror: config.agent.augments_maps() && i % 2 == 1,
        })
        .collect()
}

/// A pendulum whose resets are mirrored when `mirror` is set.
#[derive(Clone, Debug)]
pub struct Mirrored {
    env: Pendulum,
    mirror: bool,
}

impl Env for Mirrored {
    type Obs = <Pendulum as Env>::Obs;
    type Action = <Pendulum as Env>::Action;

    fn reset(&mut self, rng: &mut dyn rand::RngCore) {
        self.env.reset(rng);
        if self.mirror {
            let state = self.env.state().act(Mirror::Reflect);
            self.env.set_state(&state);
        }
    }

    fn step(&mut self, action: Self::Action) -> symrl::env::Transition {
        self.env.step(action)
    }

    fn observe(&self) -> Self::Obs {
        self.env.observe()
    }

    fn action_mask(&self) -> symrl::action::Unmasked {
        symrl::action::Unmasked
    }

    fn stats(&self) -> symrl::env::EpisodeStats {
        self.env.stats()
    }
}

/// One line of `metrics.jsonl`.
#[derive(Serialize)]
struct MetricsLine {
    iteration: u64,
    env_steps: u64,
    episodes: usize,
    mean_return: Option<f64>,
    actor_loss: f32,
    critic_loss: f32,
    actor_reg: f32,
    critic_reg: f32,
    entropy: f32,
    approx_kl: f32,
}

/// The evaluation written to `eval.json`.
#[derive(Serialize)]
struct Evaluation {
    episodes: usize,
    mean_return: f64,
    mirrored_mean_return: f64,
    train_seconds: f64,
    env_steps_per_second: f64,
}

/// Runs `train`: trains (or reuses a finished run), evaluates and prints the summary.
pub fn run(args: Args) -> Result<ExitCode, Box<dyn Error>> {
    let started = Instant::now();
    let config = RunConfig::of(&args);
    if args.fresh && args.out.exists() {
        fs::remove_dir_all(&args.out)
            .map_err(|e| format!("removing {}: {e}", args.out.display()))?;
    }
    fs::create_dir_all(&args.out).map_err(|e| format!("creating {}: {e}", args.out.display()))?;
    let mut nets = config.nets();
    let mut trainer = match checkpoint::latest(&args.out)? {
        Some(ckpt) => {
            let found: RunConfig = checkpoint::read_sidecar(&ckpt)?;
            if found != config {
                return Err(format!(
                    "{} holds a run of another configuration ({} seed {}); choose another --out, or pass --fresh",
                    args.out.display(),
                    found.agent,
                    found.seed
                )
                .into());
            }
            checkpoint::load_nets(&ckpt, &mut nets)?;
            Trainer::<_, Mirror, _, _>::restore(
                config.ppo.clone(),
                nets,
                envs(&config),
                checkpoint::read_state(&ckpt)?,
            )?
        }
        None => {
            Trainer::<_, Mirror, _, _>::new(config.ppo.clone(), nets, envs(&config), config.seed)?
        }
    };
    symrl::io::write_atomic(
        &args.out.join("config.json"),
        &serde_json::to_vec_pretty(&config)?,
    )?;
    let trained_from = trainer.progress().env_steps;
    let train_started = Instant::now();
    let bar = progress_bar(config.ppo.total_steps, args.quiet);
    bar.set_position(trained_from);
    // A run resumes from its checkpoint: the metrics of the iterations after it are lost
    // with the process, and a fresh run starts a fresh file.
    let mut metrics = fs::OpenOptions::new()
        .create(true)
        .append(trained_from > 0)
        .write(true)
        .truncate(trained_from == 0)
        .open(args.out.join("metrics.jsonl"))?;
    let mut recent: Vec<f64> = Vec::new();
    while !trainer.is_done() {
        let report = trainer.iterate()?;
        let returns: Vec<f64> = report.episodes.iter().map(|e| e.total_reward).collect();
        recent.extend(&returns);
        let keep = recent.len().saturating_sub(20);
        recent.drain(..keep);
        let u = report.update;
        let line = MetricsLine {
            iteration: report.progress.iteration,
            env_steps: report.progress.env_steps,
            episodes: returns.len(),
            mean_return: mean(&returns),
            actor_loss: u.actor_loss,
            critic_loss: u.critic_loss,
            actor_reg: u.actor_reg,
            critic_reg: u.critic_reg,
            entropy: u.entropy,
            approx_kl: u.approx_kl,
        };
        writeln!(metrics, "{}", serde_json::to_string(&line)?)?;
        bar.set_position(report.progress.env_steps);
        bar.set_message(format!("return {:.1}", mean(&recent).unwrap_or(0.0)));
    }
    bar.finish_and_clear();
    let train_seconds = train_started.elapsed().as_secs_f64();
    let trained = trainer.progress().env_steps - trained_from;
    checkpoint::save(&args.out, trainer.nets(), &trainer.state(), &config, 2)?;
    let (mean_return, mirrored_mean_return) = evaluate(trainer.nets())?;
    let eval = Evaluation {
        episodes: EVAL_EPISODES,
        mean_return,
        mirrored_mean_return,
        train_seconds,
        env_steps_per_second: trained as f64 / train_seconds.max(1e-9),
    };
    symrl::io::write_atomic(
        &args.out.join("eval.json"),
        &serde_json::to_vec_pretty(&eval)?,
    )?;
    println!(
        "{} trained for {} steps ({} in this process, {:.0} steps/s); results in {}",
        config.agent,
        trainer.progress().env_steps,
        trained,
        eval.env_steps_per_second,
        args.out.display()
    );
    println!("mirrored_mean_return: {mirrored_mean_return:.1}");
    println!("mean_return: {mean_return:.1}");
    println!("wall_s: {:.1}", started.elapsed().as_secs_f64());
    Ok(ExitCode::SUCCESS)
}

/// The deterministic policy's mean return on the evaluation episodes and on their mirror
/// images.
fn evaluate(nets: &Nets) -> Result<(f64, f64), Box<dyn Error>> {
    let starts: Vec<_> = (0..EVAL_EPISODES)
        .map(|i| {
            let mut env = Pendulum::new();
            env.reset(&mut StdRng::seed_from_u64(1_000_000 + i as u64));
            env.state()
        })
        .collect();
    let mut returns = [0.0; 2];
    for (k, mirror) in Mirror::ELEMENTS.iter().enumerate() {
        let mut envs: Vec<Pendulum> = (0..EVAL_EPISODES).map(|_| Pendulum::new()).collect();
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

fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

fn progress_bar(total: u64, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} steps ({per_sec}, ETA {eta}) {msg}",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar
}
