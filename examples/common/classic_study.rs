//! A study of the agents (the five, or those of `--agents`) over many seeds on a
//! single-task environment (CartPole, Pendulum), reported with the statistics of `rliable`:
//! runs are trained one after the other and reused when finished, so an interrupted study
//! resumes where it stopped.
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
//! The report (`results.md` and the figures, named as the UAV study's) holds nothing but
//! what the runs' files say (no wall times), so a study split into the shards of a job
//! array (`--shard I/N`, then `--report-only`: see [`crate::shard`]) reports byte for byte
//! as one process would. A run counts only when its files are the study's run
//! ([`crate::run_check`]): its configuration, from `config.json` or its checkpoint, is its
//! place's, and its curve ends where its checkpoint does; anything else stops the report,
//! naming the file.

use crate::budget::Budget;
use crate::classic_run::{Evaluation, PlanFn};
use crate::rliable_plots::{self, Axes};
use crate::run_check::{self, Expected};
use crate::shard::Sharding;
use crate::study_dir::{self, MAX_SEEDS};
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
    /// Seeds per agent (1 to 10000).
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=MAX_SEEDS))]
    pub seeds: u64,
    /// Environment steps per run, rounded up to whole rollouts (the report says the steps
    /// the runs trained).
    #[arg(long, default_value_t = 100_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: u64,
    /// Agents to train, each once, in the order of the report: baseline, augment, ensemble,
    /// regularized, ens-reg.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "baseline,augment,ensemble,regularized,ens-reg"
    )]
    pub agents: Vec<AgentKind>,
    /// Directory of the study's runs (`<out>/<agent>/seed-<k>/`) and, unless `--report`
    /// says otherwise, of its report (default `runs/<example>-study`).
    #[arg(long, alias = "root")]
    pub out: Option<PathBuf>,
    /// Where the report (results.md and the figures) goes (default: `--out`). The figures
    /// of the documentation are `docs/results/<example>`: pass it to refresh them.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Which of the runs this process trains.
    #[command(flatten)]
    pub sharding: Sharding,
}

/// What a study of one environment is: its name, its returns and its runs.
pub struct Setting {
    /// The program's name, such as `cartpole` (for the default directory).
    pub name: &'static str,
    /// The environment's name in titles, such as `CartPole-v1`.
    pub env: &'static str,
    /// The training return that counts as solved.
    pub threshold: f64,
    /// The range of returns, for the figures.
    pub return_range: (f64, f64),
    /// The returns an episode can have: an evaluation outside them is refused.
    pub return_bounds: (f64, f64),
    /// The configuration of a run.
    pub plan: PlanFn,
}

/// Runs the agents over `args.seeds` seeds with `train(agent, seed, steps, dir)`
/// (finished runs are reused), reports them and prints the report.
///
/// # Errors
/// A bad option, the first error of a run or of the report.
pub fn run_study(
    args: &StudyArgs,
    setting: &Setting,
    train: impl Fn(AgentKind, u64, u64, &Path) -> Result<Evaluation, Box<dyn Error>>,
) -> Result<std::process::ExitCode, Box<dyn Error>> {
    let Some(&first) = args.agents.first() else {
        return Err("--agents names no agent".into());
    };
    if let Some(twice) = args
        .agents
        .iter()
        .enumerate()
        .find_map(|(i, a)| args.agents[..i].contains(a).then_some(a))
    {
        return Err(format!("--agents names {twice} twice: each agent is trained once").into());
    }
    let root = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/{}-study", setting.name)));
    let planned = (setting.plan)(&crate::classic_run::Args::of_study(
        first, 0, args.steps, &root,
    ));
    let study = Study {
        env: setting.env,
        agents: args.agents.clone(),
        seeds: args.seeds,
        steps: args.steps,
        budget: Budget::of(&planned.ppo, "--steps")?,
        report: args.report.clone().unwrap_or_else(|| root.clone()),
        root,
        threshold: setting.threshold,
        return_range: setting.return_range,
        return_bounds: setting.return_bounds,
        plan: setting.plan,
    };
    let runs = study.runs();
    let dirs: Vec<PathBuf> = runs.iter().map(|&(a, s)| study.run_dir(a, s)).collect();
    study_dir::refuse_run_dir(&study.root, "--out", &[])?;
    study_dir::refuse_run_dir(&study.report, "--report", &dirs)?;
    symrl::io::run_dir::check_writable(&study.report, "--report")?;
    let sharding = &args.sharding;
    if !sharding.report_only {
        study_dir::pin_options(&study.root, &study.options(), sharding.shard.is_some())?;
        if let Some(note) = study.budget.note("each run") {
            println!("{note}");
        }
    }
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
    println!("wrote {}", report.join(REPORT_FILE).display());
    Ok(std::process::ExitCode::SUCCESS)
}

/// The report's Markdown file in `--report` (as the UAV study's).
pub const REPORT_FILE: &str = "results.md";

/// What a study trains and how it reports.
pub struct Study {
    /// The environment's name in titles, such as `CartPole-v1`.
    pub env: &'static str,
    /// The agents, in the order of the report.
    pub agents: Vec<AgentKind>,
    /// Seeds `0..seeds`.
    pub seeds: u64,
    /// Environment steps asked for every run (`--steps`).
    pub steps: u64,
    /// The steps every run trains.
    pub budget: Budget,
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
    /// The configuration of a run.
    pub plan: PlanFn,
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

    /// Refuses a run directory that is not `agent`'s run of `seed` for the study's budget
    /// (a directory copied from elsewhere, a study re-run with other `--steps`), as
    /// `config.json` or its checkpoint say ([`run_check::check_run`]). A directory with
    /// neither has not started.
    fn check_arm(&self, dir: &Path, agent: AgentKind, seed: u64) -> Result<(), Box<dyn Error>> {
        let config = self.config(agent, seed);
        run_check::check_run(&Expected {
            dir,
            place: format!("{agent} seed {seed}"),
            config: &config,
            budget: true,
            result: dir.join("eval.json"),
        })?;
        Ok(())
    }

    /// The configuration of the run of `agent` and `seed`, as its `config.json` holds it.
    fn config(&self, agent: AgentKind, seed: u64) -> serde_json::Value {
        let args =
            crate::classic_run::Args::of_study(agent, seed, self.steps, &self.run_dir(agent, seed));
        (self.plan)(&args).config
    }

    /// The options that define the study's runs and their order, as its shards must share
    /// them.
    fn options(&self) -> Vec<(&'static str, String)> {
        let agents: Vec<&str> = self.agents.iter().map(|a| a.name()).collect();
        vec![
            ("--steps", self.steps.to_string()),
            ("--seeds", self.seeds.to_string()),
            ("--agents", agents.join(",")),
        ]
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
        // Every counted run's curve ends at this step (`run_check::read_curve`).
        let budget = self.budget.trained;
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
            &out.join("curve_return.svg"),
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
        let md = format!(
            "{} agents x {} seeds; each run trains {}.\n\n{md}",
            self.agents.len(),
            self.seeds,
            self.budget
        );
        let table = out.join(REPORT_FILE);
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

    /// A finished run: its evaluation and its curve ([`run_check::read_curve`]), every
    /// mean return inside the environment's range.
    fn read_run(&self, dir: &Path) -> Result<Run, Box<dyn Error>> {
        let eval = self.read_eval(dir)?;
        let points: Vec<Metrics> = run_check::read_curve(dir)?;
        let (lo, hi) = self.return_bounds;
        if let Some((line, m)) = points
            .iter()
            .enumerate()
            .find(|(_, m)| m.mean_return.is_some_and(|r| !(lo..=hi).contains(&r)))
        {
            return Err(format!(
                "{}:{}: `mean_return` is {:?}, outside {}'s returns [{lo}, {hi}]",
                dir.join(symrl::logging::METRICS_FILE).display(),
                line + 1,
                m.mean_return.unwrap_or_default(),
                self.env
            )
            .into());
        }
        let curve = points
            .iter()
            .map(|m| (m.env_steps, m.mean_return))
            .collect();
        Ok(Run { eval, curve })
    }
}
