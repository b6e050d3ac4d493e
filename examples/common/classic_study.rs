//! A study of the five agents over many seeds on a single-task environment (CartPole,
//! Pendulum), reported with the statistics of `rliable`: runs are trained one after the
//! other and reused when finished, so an interrupted study resumes where it stopped.
//!
//! Each run writes `metrics.jsonl` (one line per iteration with `env_steps` and the mean
//! `mean_return` of the episodes that ended in it) and `eval.json` (`mean_return` of the
//! greedy policy, `mirrored_mean_return` on the mirrored start states,
//! `train_seconds`). The report turns them into:
//!
//! - the IQM of the final return with its 95% stratified-bootstrap interval, per agent, on
//!   the evaluation episodes and on their mirror images;
//! - the environment steps until the training return first reaches the threshold (runs that
//!   never do count as the full budget: a censored value, said in the table);
//! - the probability of improvement of each pair of agents on the final return;
//! - performance profiles of the final return and learning curves (IQM over seeds at each
//!   iteration, with its interval).
//!
//! The report holds nothing but what the runs' files say (no wall times), so a study split
//! into the shards of a job array (`--shard I/N`, then `--report-only`: see
//! [`crate::shard`]) reports byte for byte as one process would.

use crate::classic_run::Evaluation;
use crate::rliable_plots::{self, Axes};
use crate::shard::Sharding;
use serde::Deserialize;
use std::error::Error;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use symrl::io::run_dir::RunDirError;
use symrl::io::LockError;
use symrl::ppo::AgentKind;
use symrl::stats::{self, Bootstrap, Interval, Scores};

/// The `study` subcommand's arguments.
#[derive(clap::Args, Clone, Debug)]
pub struct StudyArgs {
    /// Seeds per agent.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
    pub seeds: u64,
    /// Environment steps per run.
    #[arg(long, default_value_t = 100_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: u64,
    /// Where the runs live (default `runs/<example>-study`).
    #[arg(long)]
    pub root: Option<PathBuf>,
    /// Where the report (table.md and the figures) goes (default: `--root`). The figures
    /// of the documentation are `docs/results/<example>`: pass it to refresh them.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Which of the runs this process trains.
    #[command(flatten)]
    pub sharding: Sharding,
}

/// Runs the five agents over `args.seeds` seeds with `train(agent, seed, steps, dir)`
/// (finished runs are reused), reports them and prints the report.
///
/// # Errors
/// The first error of a run or of the report.
pub fn run_study(
    args: &StudyArgs,
    name: &str,
    env: &'static str,
    threshold: f64,
    return_range: (f64, f64),
    return_bounds: (f64, f64),
    train: impl Fn(AgentKind, u64, u64, &Path) -> Result<Evaluation, Box<dyn Error>>,
) -> Result<std::process::ExitCode, Box<dyn Error>> {
    let root = args
        .root
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/{name}-study")));
    let study = Study {
        env,
        agents: AgentKind::ALL.to_vec(),
        seeds: args.seeds,
        steps: args.steps,
        report: args.report.clone().unwrap_or_else(|| root.clone()),
        root,
        threshold,
        return_range,
        return_bounds,
    };
    symrl::io::run_dir::check_writable(&study.report, "--report")?;
    let sharding = &args.sharding;
    let runs = study.runs();
    let mine: Vec<(AgentKind, u64)> = runs
        .iter()
        .copied()
        .enumerate()
        .filter_map(|(k, run)| sharding.trains(k).then_some(run))
        .collect();
    if let Some(shard) = sharding.shard {
        println!(
            "shard {shard}: {} of the study's {} runs",
            mine.len(),
            runs.len()
        );
    }
    study.run(&mine, |agent, seed, dir| {
        train(agent, seed, args.steps, dir)
    })?;
    // Counted after this process's last run finished: of processes sharing the study, the
    // one that finishes last finds nothing missing and reports.
    let missing = study.unfinished()?;
    if !missing.is_empty() && !sharding.report_only {
        println!(
            "{} runs are still training in other processes or shards; the last to finish \
             writes the report",
            missing.len()
        );
        return Ok(std::process::ExitCode::SUCCESS);
    }
    let report = &study.report;
    print!("{}", study.report(report)?);
    println!("report in {}", report.display());
    Ok(std::process::ExitCode::SUCCESS)
}

/// What a study trains and how it reports.
pub struct Study {
    /// The environment's name in titles, such as `CartPole-v1`.
    pub env: &'static str,
    /// The agents, in the paper's order.
    pub agents: Vec<AgentKind>,
    /// Seeds `0..seeds`.
    pub seeds: u64,
    /// Environment steps of every run.
    pub steps: u64,
    /// Where the runs live: `root/<agent>/seed-<k>/`.
    pub root: PathBuf,
    /// Where the report goes.
    pub report: PathBuf,
    /// The training return that counts as solved.
    pub threshold: f64,
    /// The range of returns, for the figures.
    pub return_range: (f64, f64),
    /// The returns an episode can have: an evaluation outside them is refused.
    pub return_bounds: (f64, f64),
}

/// What a run is, as its `config.json` says (the fields the study checks against its arm).
#[derive(Deserialize)]
struct RunIdentity {
    agent: AgentKind,
    seed: u64,
    ppo: Budget,
}

/// The budget part of a run's PPO configuration.
#[derive(Deserialize)]
struct Budget {
    total_steps: u64,
}

/// One line of `metrics.jsonl`.
#[derive(Deserialize)]
struct Metrics {
    env_steps: u64,
    mean_return: Option<f64>,
}

/// A finished run.
struct Run {
    eval: Evaluation,
    /// `(env_steps, mean return of the iteration's episodes)`, in order.
    curve: Vec<(u64, Option<f64>)>,
}

impl Study {
    /// The directory of one run.
    pub fn run_dir(&self, agent: AgentKind, seed: u64) -> PathBuf {
        self.root.join(agent.name()).join(format!("seed-{seed}"))
    }

    /// The study's runs in the order it trains them: seed by seed, in each seed the agents
    /// in order (the order that `--shard` partitions).
    pub fn runs(&self) -> Vec<(AgentKind, u64)> {
        (0..self.seeds)
            .flat_map(|seed| self.agents.iter().map(move |&agent| (agent, seed)))
            .collect()
    }

    /// Trains every run of `runs` that has not finished, printing one line per run; a
    /// finished run is reported again by `train` without training. Each run is locked while
    /// it trains (by `train`, through its run directory), so several processes may work
    /// through the same study: each skips the runs another holds, and a killed process's
    /// lock goes with it. A run whose `config.json` is another arm's or another budget's is
    /// refused.
    ///
    /// # Errors
    /// The first error of `train` (other than another process's lock) or of a run's files.
    pub fn run(
        &self,
        runs: &[(AgentKind, u64)],
        train: impl Fn(AgentKind, u64, &Path) -> Result<Evaluation, Box<dyn Error>>,
    ) -> Result<(), Box<dyn Error>> {
        for &(agent, seed) in runs {
            let dir = self.run_dir(agent, seed);
            self.check_arm(&dir, agent, seed)?;
            match train(agent, seed, &dir) {
                Ok(eval) => println!(
                    "{} seed {seed}: mean_return {:.1} (mirrored {:.1}) in {:.0} s",
                    agent, eval.mean_return, eval.mirrored_mean_return, eval.train_seconds
                ),
                Err(e) if is_busy(e.as_ref()) => {}
                Err(e) => return Err(format!("{}: {e}", dir.display()).into()),
            }
        }
        Ok(())
    }

    /// The runs without an evaluation (still training in other processes or shards, or
    /// not started), in the study's order.
    ///
    /// # Errors
    /// A run of another arm or budget, an unreadable file.
    pub fn unfinished(&self) -> Result<Vec<(AgentKind, u64)>, Box<dyn Error>> {
        let mut missing = Vec::new();
        for (agent, seed) in self.runs() {
            let dir = self.run_dir(agent, seed);
            self.check_arm(&dir, agent, seed)?;
            if !dir.join("eval.json").exists() {
                missing.push((agent, seed));
            }
        }
        Ok(missing)
    }

    /// Refuses a run directory whose `config.json` is not `agent`'s run of `seed` for the
    /// study's budget (a directory copied from elsewhere, a study re-run with other
    /// `--steps`). A directory without `config.json` has not started.
    fn check_arm(&self, dir: &Path, agent: AgentKind, seed: u64) -> Result<(), Box<dyn Error>> {
        let path = dir.join("config.json");
        let bytes = match fs::read(&path) {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => return Err(format!("reading {}: {e}", path.display()).into()),
        };
        let found: RunIdentity =
            serde_json::from_slice(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
        if found.agent != agent || found.seed != seed {
            return Err(format!(
                "{}: a run of {} seed {}, in the place of {agent} seed {seed}; move it back or \
                 remove it",
                path.display(),
                found.agent,
                found.seed
            )
            .into());
        }
        if found.ppo.total_steps != self.steps {
            return Err(format!(
                "{}: a run of {} steps, and this study asks for --steps {}; pass --steps {}, \
                 choose another --root, or remove {}",
                path.display(),
                found.ppo.total_steps,
                self.steps,
                found.ppo.total_steps,
                dir.display()
            )
            .into());
        }
        Ok(())
    }

    /// Writes the report of the finished runs (an agent without one is left out) into
    /// `out` and returns the markdown; the table ends naming the runs that are missing.
    /// The report depends on nothing but the runs' files, so that the shards of a study
    /// report as one process would.
    ///
    /// # Errors
    /// No finished run, unreadable runs, file-system errors.
    pub fn report(&self, out: &Path) -> Result<String, Box<dyn Error>> {
        let missing = self.unfinished()?;
        if missing.len() == self.runs().len() {
            return Err(format!(
                "no run of the study in {} has finished: nothing to report",
                self.root.display()
            )
            .into());
        }
        fs::create_dir_all(out).map_err(|e| format!("--report {}: {e}", out.display()))?;
        let boot = Bootstrap::new(2000, 0);
        let mut runs: Vec<(AgentKind, Vec<Run>)> = Vec::new();
        for &agent in &self.agents {
            let list = (0..self.seeds)
                .filter(|&seed| !missing.contains(&(agent, seed)))
                .map(|seed| self.read_run(&self.run_dir(agent, seed)))
                .collect::<Result<Vec<_>, _>>()?;
            if !list.is_empty() {
                runs.push((agent, list));
            }
        }
        let budget = runs
            .iter()
            .flat_map(|(_, r)| r.iter().filter_map(|run| run.curve.last().map(|c| c.0)))
            .max()
            .unwrap_or(0);
        let final_scores =
            |pick: fn(&Run) -> f64| -> Result<Vec<(AgentKind, Scores)>, Box<dyn Error>> {
                runs.iter()
                    .map(|(a, r)| {
                        Ok((
                            *a,
                            Scores::from_runs(&r.iter().map(pick).collect::<Vec<_>>())?,
                        ))
                    })
                    .collect()
            };
        let finals = final_scores(|r| r.eval.mean_return)?;
        let mirrored = final_scores(|r| r.eval.mirrored_mean_return)?;
        let to_threshold = |r: &Run| {
            r.curve
                .iter()
                .find(|(_, ret)| ret.is_some_and(|v| v >= self.threshold))
                .map_or(budget as f64, |(s, _)| *s as f64)
        };
        let steps: Vec<(AgentKind, Scores)> = runs
            .iter()
            .map(|(a, r)| {
                Ok((
                    *a,
                    Scores::from_runs(&r.iter().map(to_threshold).collect::<Vec<_>>())?,
                ))
            })
            .collect::<Result<_, Box<dyn Error>>>()?;

        let mut md = String::new();
        writeln!(
            md,
            "| agent | final return, IQM [95% CI] | mirrored starts, IQM [95% CI] | steps to {:.0}, IQM [95% CI] | runs reaching {:.0} |",
            self.threshold, self.threshold
        )?;
        writeln!(md, "|---|---|---|---|---|")?;
        let mut rows = (Vec::new(), Vec::new());
        for (i, (agent, list)) in runs.iter().enumerate() {
            let f = boot.interval(&finals[i].1, stats::iqm)?;
            let m = boot.interval(&mirrored[i].1, stats::iqm)?;
            let s = boot.interval(&steps[i].1, stats::iqm)?;
            let reached = list
                .iter()
                .filter(|r| to_threshold(r) < budget as f64)
                .count();
            writeln!(
                md,
                "| {agent} | {} | {} | {} | {reached} of {} |",
                show(&f, 1),
                show(&m, 1),
                show(&s, 0),
                list.len()
            )?;
            rows.0.push((agent.name().to_string(), f.point, f.lo, f.hi));
            rows.1.push((agent.name().to_string(), s.point, s.lo, s.hi));
        }
        rliable_plots::interval_estimates(
            &out.join("iqm.svg"),
            "IQM with 95% stratified-bootstrap intervals",
            &[("final return", rows.0), ("steps to threshold", rows.1)],
        )?;

        writeln!(
            md,
            "\nProbability of improvement, P(X > Y) on the final return [95% CI]:\n"
        )?;
        writeln!(md, "| X | Y | P(X > Y) |")?;
        writeln!(md, "|---|---|---|")?;
        let mut pairs = Vec::new();
        for (i, (x, sx)) in finals.iter().enumerate() {
            for (y, sy) in finals.iter().skip(i + 1) {
                let p = boot.probability_of_improvement(sx, sy)?;
                writeln!(md, "| {x} | {y} | {} |", show(&p, 2))?;
                pairs.push((
                    x.name().to_string(),
                    y.name().to_string(),
                    p.point,
                    p.lo,
                    p.hi,
                ));
            }
        }
        rliable_plots::probability_of_improvement(
            &out.join("probability_of_improvement.svg"),
            &format!("{}: probability of improvement (final return)", self.env),
            &pairs,
        )?;

        let (lo, hi) = self.return_range;
        let taus: Vec<f64> = (0..=40).map(|k| lo + (hi - lo) * k as f64 / 40.0).collect();
        let profiles = finals
            .iter()
            .map(|(a, s)| {
                let bands = boot.performance_profile(s, &taus)?;
                let points: Vec<_> = taus
                    .iter()
                    .zip(bands)
                    .map(|(&t, i)| (t, i.point, i.lo, i.hi))
                    .collect();
                Ok((a.name().to_string(), points))
            })
            .collect::<Result<Vec<_>, Box<dyn Error>>>()?;
        rliable_plots::performance_profiles(
            &out.join("performance_profiles.svg"),
            &format!("{}: performance profiles", self.env),
            "final return (τ)",
            &profiles,
        )?;

        let curve_boot = Bootstrap::new(500, 0);
        let curves = runs
            .iter()
            .map(|(a, list)| Ok((a.name().to_string(), learning_curve(list, &curve_boot)?)))
            .collect::<Result<Vec<rliable_plots::Banded>, Box<dyn Error>>>()?;
        rliable_plots::banded_curves(
            &out.join("learning_curves.svg"),
            &format!("{}: training return, IQM over seeds (95% CI)", self.env),
            &Axes {
                x: "environment steps",
                y: "mean episode return",
                y_range: Some((lo, hi)),
                steps: true,
            },
            &curves,
        )?;
        if !missing.is_empty() {
            let names: Vec<String> = missing
                .iter()
                .map(|(agent, seed)| format!("{agent} seed {seed}"))
                .collect();
            writeln!(
                md,
                "\nMissing: {} of the study's {} runs had not finished and are left out: {}.",
                missing.len(),
                self.runs().len(),
                names.join(", ")
            )?;
        }
        let table = out.join("table.md");
        fs::write(&table, &md).map_err(|e| format!("writing {}: {e}", table.display()))?;
        Ok(md)
    }
}

/// The IQM over runs of each iteration's training return, with its interval; iterations
/// in which some run finished no episode carry that run's last value forward.
fn learning_curve(
    runs: &[Run],
    boot: &Bootstrap,
) -> Result<Vec<rliable_plots::BandPoint>, Box<dyn Error>> {
    let len = runs.iter().map(|r| r.curve.len()).min().unwrap_or(0);
    let filled: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| {
            let mut last = 0.0;
            r.curve[..len]
                .iter()
                .map(|(_, v)| {
                    last = v.unwrap_or(last);
                    last
                })
                .collect()
        })
        .collect();
    (0..len)
        .map(|k| {
            let at: Vec<f64> = filled.iter().map(|c| c[k]).collect();
            let i = boot.interval(&Scores::from_runs(&at)?, stats::iqm)?;
            Ok((runs[0].curve[k].0 as f64, i.point, i.lo, i.hi))
        })
        .collect()
}

fn show(i: &Interval, digits: usize) -> String {
    format!(
        "{:.*} [{:.*}, {:.*}]",
        digits, i.point, digits, i.lo, digits, i.hi
    )
}

/// Whether an error is another process's lock on a run directory.
fn is_busy(e: &(dyn Error + 'static)) -> bool {
    matches!(
        e.downcast_ref::<RunDirError>(),
        Some(RunDirError::Lock(LockError::Busy { .. }))
    )
}

impl Study {
    /// A run's `eval.json`, its values checked: finite returns inside the environment's
    /// range, a non-negative training time.
    fn read_eval(&self, dir: &Path) -> Result<Evaluation, Box<dyn Error>> {
        let path = dir.join("eval.json");
        let text = fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let eval: Evaluation =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let (lo, hi) = self.return_bounds;
        for (field, value) in [
            ("mean_return", eval.mean_return),
            ("mirrored_mean_return", eval.mirrored_mean_return),
        ] {
            if !(lo..=hi).contains(&value) {
                return Err(format!(
                    "{}: `{field}` is {value:?}, outside {}'s returns [{lo}, {hi}]",
                    path.display(),
                    self.env
                )
                .into());
            }
        }
        if !(eval.train_seconds.is_finite() && eval.train_seconds >= 0.0) {
            return Err(format!(
                "{}: `train_seconds` is {}, not a duration",
                path.display(),
                eval.train_seconds
            )
            .into());
        }
        Ok(eval)
    }

    fn read_run(&self, dir: &Path) -> Result<Run, Box<dyn Error>> {
        let eval = self.read_eval(dir)?;
        let path = dir.join("metrics.jsonl");
        let text = fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let curve = text
            .lines()
            .enumerate()
            .map(|(i, line)| {
                let m: Metrics = serde_json::from_str(line)
                    .map_err(|e| format!("{}:{}: {e}", path.display(), i + 1))?;
                Ok((m.env_steps, m.mean_return))
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(Run { eval, curve })
    }
}
