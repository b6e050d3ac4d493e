//! `study`: the paper's experiments at laptop scale. Trains every arm (an agent
//! configuration over a symmetry group) with several seeds on the same maps, evaluates each
//! on the training maps, their rotations and maps no agent trained on, and writes the
//! analogues of the paper's Table I (solved ratio and RD; CR out of distribution), Table II
//! (action distributions and value deviations over the rotations of chosen states), the
//! statistics of `rliable` and training curves.
//!
//! A study resumes: a run that finished training is not trained again, and its evaluation
//! (`<run>/study/evaluation.json`) is reused when it was made after the same number of
//! steps with the same number of scenarios (a longer `--steps` continues the runs and
//! evaluates them again). Several processes may work through one study at once: each claims a run by
//! locking `<run>/study/` (`symrl::io::DirLock`), skips the runs others hold, and only a
//! process that found every run evaluated writes the report.
//!
//! On a cluster the study is a job array instead: `--shard I/N` trains and evaluates the
//! runs of one shard (see [`symrl_examples::shard`]), and `--report-only` then writes the report of
//! whatever has finished, naming the runs that are missing. The report holds nothing that
//! depends on which process wrote it or how long the runs took (the compute they took is
//! printed, not written), so the shards report byte for byte as one process would.
//!
//! A run counts only when its files are the study's run: its configuration, in
//! `config.json` and in its checkpoint ([`symrl_examples::run_check`]), its curve against
//! its checkpoint, and its evaluation set by set and value by value; anything else stops
//! the report, naming the file.

use crate::eval::{self, EvalSet, SetResult};
use crate::run_config::{self, GroupChoice, RunConfig};
use crate::study_report;
use crate::train::{self, Args as TrainArgs};
use serde::{Deserialize, Serialize};
use std::error::Error;
use std::fmt::{self, Write as _};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::str::FromStr;
use std::time::Instant;
use symrl::envs::uav_cpp::MapLayers;
use symrl::io::run_dir::RunDirError;
use symrl::io::{DirLock, LockError};
use symrl::ppo::{ActionChoice, AgentKind};
use symrl_examples::budget::Budget;
use symrl_examples::run_check::{self, Expected};
use symrl_examples::shard::Sharding;
use symrl_examples::study_dir::{self, MAX_SEEDS};

/// One arm of a study: an agent configuration and the group its ensemble and regularizer
/// use (the study's `--group`, or the preset's C4, unless named). Written `ens-reg` or
/// `ens-reg:d4`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Arm {
    agent: AgentKind,
    group: Option<GroupChoice>,
}

impl Arm {
    /// The arm's run directory for `seed`, below `out`: `ens-reg-s3`, `ens-reg-d4-s3`.
    fn run_dir(self, out: &Path, seed: u64) -> PathBuf {
        let name = self.to_string().replace(':', "-");
        out.join("runs").join(format!("{name}-s{seed}"))
    }
}

impl fmt::Display for Arm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.agent)?;
        match self.group {
            Some(GroupChoice::C4) => f.write_str(":c4"),
            Some(GroupChoice::D4) => f.write_str(":d4"),
            None => Ok(()),
        }
    }
}

impl FromStr for Arm {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (agent, group) = match s.split_once(':') {
            Some((agent, group)) => (
                agent,
                Some(
                    <GroupChoice as clap::ValueEnum>::from_str(group, true)
                        .map_err(|_| format!("`{group}` in `{s}` is not a group (c4 or d4)"))?,
                ),
            ),
            None => (s, None),
        };
        let agent = agent.parse::<AgentKind>().map_err(|e| e.to_string())?;
        Ok(Arm { agent, group })
    }
}

/// Arguments of `study`.
#[derive(clap::Args, Clone, Debug)]
pub struct Args {
    /// A few minutes instead of hours: fewer steps, seeds and episodes.
    #[arg(long)]
    pub quick: bool,
    /// Environment steps per arm and seed, rounded up to whole rollouts (default: the
    /// small preset's 330k; 20k with --quick).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Seeds per arm, 1 to 10000 (default 3; 2 with --quick).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=MAX_SEEDS))]
    pub seeds: Option<u64>,
    /// Arms to train, each once: agent configurations (baseline, augment, ensemble,
    /// regularized, ens-reg), each optionally over another group than `--group`'s
    /// (`ens-reg:d4`).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "baseline,augment,ensemble,regularized,ens-reg"
    )]
    pub agents: Vec<Arm>,
    /// Scenarios per map in the evaluations, 1 to 100000 (default 20; 2 with --quick).
    #[arg(long, value_parser = eval::episodes())]
    pub episodes: Option<usize>,
    /// uavSim's maps, for the out-of-distribution set `map32` .. `map50` (5 scenarios per
    /// map at most; skipped, with a message, when absent).
    #[arg(long)]
    pub reference_maps: Option<PathBuf>,
    /// Symmetry group of the arms that name none (default: the preset's, C4).
    #[arg(long, value_enum)]
    pub group: Option<GroupChoice>,
    /// Also evaluate every run with sampled actions (an ensemble's argmax can loop where
    /// sampling finishes): a second Table I and its statistics.
    #[arg(long)]
    pub sampled: bool,
    /// Directory of the study's runs (`<out>/runs/`) and, unless `--report` says otherwise,
    /// of its results.
    #[arg(long, default_value = "runs/study")]
    pub out: PathBuf,
    /// Directory of the results (`results.md`, tables, figures), when not `--out`: a
    /// report on some of a study's arms, such as `ens-reg,ens-reg:d4`, beside the main one.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Which of the runs this process trains.
    #[command(flatten)]
    pub sharding: Sharding,
}

/// The sides of the generated out-of-distribution maps of a study's evaluation.
const GENERATED_SIDES: [usize; 4] = [12, 14, 16, 16];

/// The name of the set of uavSim's out-of-distribution maps.
const REFERENCE_SET: &str = "out-of-distribution (uavSim)";

/// Scenarios per map of uavSim's out-of-distribution maps at most (large maps cost more per
/// episode).
const REFERENCE_EPISODES: usize = 5;

/// uavSim's out-of-distribution maps (the paper's Figure "Out-of-distribution maps").
const REFERENCE_OOD: [&str; 10] = [
    "map32", "map34", "map36", "map38", "map40", "map42", "map44", "map46", "map48", "map50",
];

/// The study's settings after defaults.
pub struct Plan {
    /// Steps asked for per run (`--steps`).
    pub steps: u64,
    /// The steps every run trains.
    pub budget: Budget,
    /// Seeds per arm.
    pub seeds: u64,
    /// Arms, in the order of the tables.
    pub agents: Vec<Arm>,
    /// Scenarios per map.
    pub episodes: usize,
    /// Where the runs are.
    pub out: PathBuf,
    /// Where the results go.
    pub report: PathBuf,
    /// The command line that reproduces the study's runs and tables (its settings after
    /// defaults, without the directories).
    pub command: String,
    /// Whether the runs are also evaluated with sampled actions.
    pub sampled: bool,
    /// Where uavSim's maps are looked for, when not the default place.
    pub reference_maps: Option<PathBuf>,
}

impl Plan {
    /// The plan of `args`, every count checked before any work.
    fn new(args: &Args) -> Result<Self, Box<dyn Error>> {
        let steps = args.steps.unwrap_or(if args.quick {
            20_000
        } else {
            run_config::SMALL_STEPS
        });
        let seeds = args.seeds.unwrap_or(if args.quick { 2 } else { 3 });
        let episodes = args.episodes.unwrap_or(if args.quick { 2 } else { 20 });
        for (option, value) in [
            ("--steps", steps),
            ("--seeds", seeds),
            ("--episodes", episodes as u64),
        ] {
            if value == 0 {
                return Err(format!("{option} must be at least 1").into());
            }
        }
        let agents: Vec<Arm> = args
            .agents
            .iter()
            .map(|&arm| Arm {
                group: arm.group.or(args.group),
                ..arm
            })
            .collect();
        // Each arm's configuration (of seed 0): the group it trains over, and the budget.
        let configs = agents
            .iter()
            .map(|&arm| train_args(&args.out, steps, arm, 0).run_config())
            .collect::<Result<Vec<_>, _>>()?;
        let Some(first) = configs.first() else {
            return Err("--agents names no arm".into());
        };
        refuse_twice(&agents, &configs)?;
        let budget = Budget::of(&first.ppo, "--steps")?;
        let arms: Vec<String> = agents.iter().map(Arm::to_string).collect();
        let mut command = format!(
            "cargo run --release --example uav_cpp -- study --steps {steps} --seeds {seeds} \
             --episodes {episodes} --agents {}",
            arms.join(",")
        );
        if args.sampled {
            command.push_str(" --sampled");
        }
        if let Some(dir) = &args.reference_maps {
            let _ = write!(command, " --reference-maps {}", dir.display());
        }
        Ok(Plan {
            steps,
            budget,
            seeds,
            agents,
            episodes,
            out: args.out.clone(),
            report: args.report.clone().unwrap_or_else(|| args.out.clone()),
            command,
            sampled: args.sampled,
            reference_maps: args.reference_maps.clone(),
        })
    }

    /// Refuses a run directory that is not the run of `arm` and `seed` (a directory copied
    /// from another arm's place), as its `config.json` or checkpoint say, or, with
    /// `budget`, not trained for the plan's steps ([`run_check::check_run`]).
    fn check_arm(&self, (arm, seed): (Arm, u64), budget: bool) -> Result<(), Box<dyn Error>> {
        let dir = arm.run_dir(&self.out, seed);
        let config = run_check::as_written(&self.train_args(arm, seed).run_config()?);
        run_check::check_run(&Expected {
            dir: &dir,
            place: format!("{arm} seed {seed}"),
            config: &config,
            budget,
            result: dir.join("study").join(Evaluation::FILE),
        })?;
        Ok(())
    }

    /// The options that define the study's runs and their order, as its shards must share
    /// them (`--quick` and `--group` are in the steps, seeds, episodes and arms).
    fn options(&self) -> Vec<(&'static str, String)> {
        let arms: Vec<String> = self.agents.iter().map(Arm::to_string).collect();
        let maps = self
            .reference_maps
            .as_ref()
            .map_or("(the default place)".to_string(), |d| {
                d.display().to_string()
            });
        vec![
            ("--steps", self.steps.to_string()),
            ("--seeds", self.seeds.to_string()),
            ("--agents", arms.join(",")),
            ("--episodes", self.episodes.to_string()),
            ("--sampled", self.sampled.to_string()),
            ("--reference-maps", maps),
        ]
    }

    /// The study's runs in the order it trains them: seed by seed (so that an interrupted
    /// study has as many seeds of every arm), in each seed the arms in order.
    fn runs(&self) -> Vec<(Arm, u64)> {
        (0..self.seeds)
            .flat_map(|seed| self.agents.iter().map(move |&arm| (arm, seed)))
            .collect()
    }

    /// `train`'s arguments for one run of the study.
    fn train_args(&self, arm: Arm, seed: u64) -> TrainArgs {
        train_args(&self.out, self.steps, arm, seed)
    }
}

/// `train`'s arguments for the run of `arm` and `seed` of `steps` in the study in `out`.
fn train_args(out: &Path, steps: u64, arm: Arm, seed: u64) -> TrainArgs {
    TrainArgs {
        agent: Some(arm.agent),
        seed: Some(seed),
        steps: Some(steps),
        group: arm.group,
        out: arm.run_dir(out, seed),
        ..TrainArgs::defaults()
    }
}

/// Refuses an arm named twice in `agents` (whose run configurations are `configs`): the
/// same agent over the same group, also when one names the group and the other takes it
/// from `--group` or the preset.
fn refuse_twice(agents: &[Arm], configs: &[RunConfig]) -> Result<(), Box<dyn Error>> {
    for (i, (&arm, config)) in agents.iter().zip(configs).enumerate() {
        let earlier = agents[..i]
            .iter()
            .zip(configs)
            .find(|(a, c)| a.agent == arm.agent && c.group == config.group);
        if let Some((&first, _)) = earlier {
            let same = if first == arm {
                String::new()
            } else {
                format!(" ({first} and {arm} train over the same group)")
            };
            return Err(format!(
                "--agents names the arm {arm} twice{same}: each arm is trained once"
            )
            .into());
        }
    }
    Ok(())
}

/// One trained and evaluated run, as the report reads it.
pub struct RunResult {
    /// Its arm.
    pub arm: Arm,
    /// Seed.
    pub seed: u64,
    /// Run directory (with `metrics.jsonl`).
    pub dir: PathBuf,
    /// Its evaluations.
    pub evaluation: Evaluation,
    /// The trained networks.
    pub nets: symrl::ppo::ActorCritic<symrl::nn::MapNet>,
    /// Its configuration.
    pub config: RunConfig,
    /// Its training curve, checked against its checkpoint.
    pub curve: Vec<study_report::Point>,
}

/// A run's evaluation by the study, kept in `<run>/study/evaluation.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Evaluation {
    /// Environment steps the run had trained for (0 in files without it: evaluated again).
    #[serde(default)]
    pub steps: u64,
    /// Scenarios per map it ran.
    pub episodes: usize,
    /// With the most probable action.
    pub greedy: Vec<SetResult>,
    /// With sampled actions, when asked for.
    pub sampled: Option<Vec<SetResult>>,
    /// Seconds the evaluations took.
    pub seconds: f64,
}

impl Evaluation {
    const FILE: &'static str = "evaluation.json";

    /// The evaluation stored in `dir`, when there is one.
    fn read(dir: &Path) -> Result<Option<Self>, Box<dyn Error>> {
        let path = dir.join(Self::FILE);
        match std::fs::read(&path) {
            Ok(bytes) => Ok(Some(
                serde_json::from_slice(&bytes).map_err(|e| format!("{}: {e}", path.display()))?,
            )),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(format!("reading {}: {e}", path.display()).into()),
        }
    }

    /// Refuses an evaluation (in `file`) of `config`'s run that is not what the study's
    /// evaluation writes: every set, greedy and sampled alike, once and in order (the
    /// training maps, their three rotations, the generated maps, and uavSim's maps when they
    /// were found), each with the plan's maps and scenarios and values in their ranges
    /// ([`check_row`]), and a duration.
    fn check(&self, plan: &Plan, config: &RunConfig, file: &Path) -> Result<(), Box<dyn Error>> {
        let bad = |what: String| -> Box<dyn Error> { format!("{}: {what}", file.display()).into() };
        if !(self.seconds.is_finite() && self.seconds >= 0.0) {
            return Err(bad(format!(
                "`seconds` is {}, not a duration",
                self.seconds
            )));
        }
        let expected = expected_sets(plan, config, self.has_reference());
        let wanted: Vec<&str> = expected.iter().map(|e| e.name.as_str()).collect();
        let parts = std::iter::once(("greedy", &self.greedy))
            .chain(self.sampled.as_ref().map(|s| ("sampled", s)));
        for (part, rows) in parts {
            let names: Vec<&str> = rows.iter().map(|r| r.set.as_str()).collect();
            if names != wanted {
                return Err(bad(format!(
                    "`{part}` holds the sets [{}], and a study's evaluation holds [{}] (with \
                     `{REFERENCE_SET}` last when uavSim's maps are found, greedy and sampled \
                     alike); remove the file to evaluate the run again",
                    names.join(", "),
                    wanted.join(", ")
                )));
            }
            for (k, (row, set)) in rows.iter().zip(&expected).enumerate() {
                let timeout = f64::from(config.env.timeout_steps);
                check_row(row, set, timeout)
                    .map_err(|what| bad(format!("`{part}[{k}]` ({}): {what}", set.name)))?;
            }
        }
        Ok(())
    }

    /// Whether it holds uavSim's out-of-distribution set.
    fn has_reference(&self) -> bool {
        self.greedy.iter().any(|r| r.set == REFERENCE_SET)
    }

    /// Whether its greedy part answers `plan`: the same training steps and scenarios.
    fn matches(&self, plan: &Plan) -> bool {
        self.steps == plan.steps && self.episodes == plan.episodes
    }

    /// Whether it answers `plan` entirely, with sampled actions if `sampled`.
    fn serves(&self, plan: &Plan, sampled: bool) -> bool {
        self.matches(plan) && (!sampled || self.sampled.is_some())
    }
}

/// A set of a study's evaluation as the study runs it.
struct ExpectedSet {
    name: String,
    maps: usize,
    /// Scenarios on each map.
    per_map: usize,
}

/// The sets of the study's evaluation of `config`'s run, in order: the training maps,
/// their three rotations, the generated maps and, `with_reference`, uavSim's.
fn expected_sets(plan: &Plan, config: &RunConfig, with_reference: bool) -> Vec<ExpectedSet> {
    let set = |name: &str, maps, per_map| ExpectedSet {
        name: name.to_string(),
        maps,
        per_map,
    };
    let ids = config.maps.len();
    let mut sets = vec![set("in-distribution", ids, plan.episodes)];
    for k in 1..4 {
        sets.push(set(&format!("rotated {}", 90 * k), ids, plan.episodes));
    }
    sets.push(set(
        "out-of-distribution",
        GENERATED_SIDES.len(),
        plan.episodes,
    ));
    if with_reference {
        let per_map = plan.episodes.min(REFERENCE_EPISODES);
        sets.push(set(REFERENCE_SET, REFERENCE_OOD.len(), per_map));
    }
    sets
}

/// Refuses a row of an evaluation that is not `set`'s: other maps or scenarios, a ratio
/// outside [0, 1] or a coverage below the solved ratio, episode lengths outside the time
/// limit `timeout`, an RD below -1 or over no solved episode.
fn check_row(row: &SetResult, set: &ExpectedSet, timeout: f64) -> Result<(), String> {
    if row.maps != set.maps || row.episodes != set.maps * set.per_map {
        return Err(format!(
            "holds {} maps and {} episodes, and the study's evaluation runs {} scenarios on \
             each of {} maps",
            row.maps, row.episodes, set.per_map, set.maps
        ));
    }
    for (field, value, lo, hi) in [
        ("solved", row.solved, 0.0, 1.0),
        ("coverage", row.coverage, row.solved.clamp(0.0, 1.0), 1.0),
        ("steps", row.steps, 0.0, timeout),
    ] {
        if !(lo..=hi).contains(&value) {
            return Err(format!("`{field}` is {value:?}, outside [{lo}, {hi}]"));
        }
    }
    match row.rd {
        Some(rd) if !(rd.is_finite() && rd >= -1.0) => {
            Err(format!("`rd` is {rd:?}, outside [-1, inf)"))
        }
        Some(rd) if row.solved == 0.0 => Err(format!(
            "`rd` is {rd}, and no episode was solved: RD averages solved episodes"
        )),
        _ => Ok(()),
    }
}

/// Loads the reference's OOD maps, or says why not.
fn reference_ood(dir: PathBuf, config: &RunConfig) -> Result<Vec<MapLayers>, String> {
    if !dir.is_dir() {
        return Err(format!("{} not found", dir.display()));
    }
    let paths: Vec<PathBuf> = REFERENCE_OOD
        .iter()
        .map(|m| dir.join(format!("{m}.png")))
        .collect();
    eval::load_maps(config, &paths).map_err(|e| e.to_string())
}

/// The study's evaluation sets: the training maps, their rotations, generated maps and,
/// when found, uavSim's out-of-distribution maps.
fn eval_sets(args: &Args, config: &RunConfig) -> Result<Vec<EvalSet>, Box<dyn Error>> {
    let ood_generated = eval::generated_maps(config, &GENERATED_SIDES)?;
    let reference = reference_ood(
        args.reference_maps
            .clone()
            .unwrap_or_else(run_config::reference_maps_dir),
        config,
    );
    let mut sets = eval::standard_sets(config.load_maps()?, ood_generated, true);
    match reference {
        Ok(maps) => sets.push(EvalSet {
            name: REFERENCE_SET.into(),
            maps,
            quarter_turns: 0,
            episodes: Some(REFERENCE_EPISODES),
        }),
        Err(why) => println!("skipping the reference's out-of-distribution maps: {why}"),
    }
    Ok(sets)
}

/// Whether an error is another process's lock on a directory.
fn is_busy(e: &(dyn Error + 'static)) -> bool {
    matches!(e.downcast_ref::<LockError>(), Some(LockError::Busy { .. }))
        || matches!(
            e.downcast_ref::<RunDirError>(),
            Some(RunDirError::Lock(LockError::Busy { .. }))
        )
}

/// Trains and evaluates one run unless that is done already or another process holds it.
fn settle(
    plan: &Plan,
    sets: &[EvalSet],
    sampled: bool,
    (arm, seed): (Arm, u64),
    label: &str,
) -> Result<(), Box<dyn Error>> {
    plan.check_arm((arm, seed), false)?;
    let dir = arm.run_dir(&plan.out, seed);
    let study_dir = dir.join("study");
    let _claim = match DirLock::acquire(&study_dir) {
        Ok(lock) => lock,
        Err(e) if is_busy(&e) => return Ok(()),
        Err(e) => return Err(e.into()),
    };
    let stored = Evaluation::read(&study_dir)?.filter(|e| e.matches(plan));
    if stored.as_ref().is_some_and(|e| e.serves(plan, sampled)) {
        return Ok(());
    }
    // A run with an evaluation finished training: load it rather than resume it.
    let (config, nets) = if stored.is_some() {
        eval::load_run(&dir)?
    } else {
        println!(
            "[{label}] training {arm}, seed {seed} ({} steps) in {}",
            plan.budget.trained,
            dir.display()
        );
        match train::train(&plan.train_args(arm, seed), false) {
            Ok(trained) => (trained.config, trained.nets),
            Err(e) if is_busy(e.as_ref()) => return Ok(()),
            Err(e) => return Err(e),
        }
    };
    println!("[{label}] evaluating {arm}, seed {seed}");
    let started = Instant::now();
    let evaluate = |choice| eval::evaluate(&nets, &config, sets, plan.episodes, 1_000_000, choice);
    let (greedy, before) = match stored {
        Some(e) => (e.greedy, e.seconds),
        None => (evaluate(ActionChoice::Greedy)?, 0.0),
    };
    eval::write_tables(&dir, &greedy)?;
    let sampled = if sampled {
        Some(evaluate(ActionChoice::Sample)?)
    } else {
        None
    };
    let evaluation = Evaluation {
        steps: plan.steps,
        episodes: plan.episodes,
        greedy,
        sampled,
        seconds: before + started.elapsed().as_secs_f64(),
    };
    symrl::io::write_atomic(
        &study_dir.join(Evaluation::FILE),
        &serde_json::to_vec_pretty(&evaluation)?,
    )?;
    Ok(())
}

/// Reads a settled run back for the report, every file checked: its configuration
/// (`config.json` and its checkpoint's), its evaluation, and its curve.
fn load(plan: &Plan, (arm, seed): (Arm, u64)) -> Result<RunResult, Box<dyn Error>> {
    plan.check_arm((arm, seed), true)?;
    let dir = arm.run_dir(&plan.out, seed);
    let study_dir = dir.join("study");
    let file = study_dir.join(Evaluation::FILE);
    let evaluation = Evaluation::read(&study_dir)?
        .ok_or_else(|| format!("{} holds no evaluation", study_dir.display()))?;
    let (config, nets) = eval::load_run(&dir)?;
    if evaluation.steps != plan.steps || config.ppo.total_steps != plan.steps {
        return Err(format!(
            "{}: evaluated after {} steps of a run of {}, and this study asks for --steps {}",
            file.display(),
            evaluation.steps,
            config.ppo.total_steps,
            plan.steps
        )
        .into());
    }
    evaluation.check(plan, &config, &file)?;
    let curve = study_report::read_curve(&dir)?;
    Ok(RunResult {
        arm,
        seed,
        dir,
        evaluation,
        nets,
        config,
        curve,
    })
}

/// Refuses runs evaluated some with uavSim's maps and some without (on machines that found
/// them and machines that did not), which Table I would mix.
fn refuse_mixed_sets(plan: &Plan, results: &[RunResult]) -> Result<(), Box<dyn Error>> {
    let with = results.iter().find(|r| r.evaluation.has_reference());
    let without = results.iter().find(|r| !r.evaluation.has_reference());
    if let (Some(with), Some(without)) = (with, without) {
        let file = |r: &RunResult| r.dir.join("study").join(Evaluation::FILE);
        return Err(format!(
            "{} holds no `{REFERENCE_SET}` set, and {} does: the runs were evaluated with and \
             without uavSim's maps; remove the evaluations without it and run the study where \
             the maps are found ({})",
            file(without).display(),
            file(with).display(),
            plan.reference_maps
                .clone()
                .unwrap_or_else(run_config::reference_maps_dir)
                .display()
        )
        .into());
    }
    Ok(())
}

/// Runs `study`: trains and evaluates the runs this process is given (all of them, or a
/// shard's, or none with `--report-only`), then writes the report when every run is
/// evaluated, or with `--report-only` of those that are.
pub fn run(args: Args) -> Result<ExitCode, Box<dyn Error>> {
    let plan = Plan::new(&args)?;
    let runs = plan.runs();
    let dirs: Vec<PathBuf> = runs.iter().map(|&(a, s)| a.run_dir(&plan.out, s)).collect();
    study_dir::refuse_run_dir(&plan.out, "--out", &[])?;
    study_dir::refuse_run_dir(&plan.report, "--report", &dirs)?;
    symrl::io::run_dir::check_writable(&plan.report, "--report")?;
    let sharding = &args.sharding;
    if !sharding.report_only {
        study_dir::pin_options(&plan.out, &plan.options(), sharding.shard.is_some())?;
        if let Some(note) = plan.budget.note("each run") {
            println!("{note}");
        }
        let first = plan.agents[0];
        let sets = eval_sets(&args, &plan.train_args(first, 0).run_config()?)?;
        if let Some(shard) = sharding.shard {
            let mine = (0..runs.len()).filter(|&k| shard.holds(k)).count();
            println!("shard {shard}: {mine} of the study's {} runs", runs.len());
        }
        for (k, &run) in runs.iter().enumerate() {
            if sharding.trains(k) {
                let label = format!("{}/{}", k + 1, runs.len());
                settle(&plan, &sets, args.sampled, run, &label)?;
            }
        }
    }
    // Counted after this process's last evaluation was written: of processes sharing the
    // study, the one that finishes last finds nothing missing and reports.
    let mut missing = Vec::new();
    for &(arm, seed) in &runs {
        let study_dir = arm.run_dir(&plan.out, seed).join("study");
        if !Evaluation::read(&study_dir)?.is_some_and(|e| e.serves(&plan, args.sampled)) {
            missing.push((arm, seed));
        }
    }
    if !missing.is_empty() && !sharding.report_only {
        println!(
            "{} runs are being trained or evaluated by other processes or shards; the last \
             process to finish writes the report",
            missing.len()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let results = runs
        .iter()
        .filter(|run| !missing.contains(run))
        .map(|&run| load(&plan, run))
        .collect::<Result<Vec<_>, _>>()?;
    if results.is_empty() {
        return Err(format!(
            "no run of the study in {} has been evaluated: nothing to report",
            plan.out.display()
        )
        .into());
    }
    refuse_mixed_sets(&plan, &results)?;
    // An arm without a finished run is left out of the tables (and named missing).
    let agents = plan
        .agents
        .iter()
        .copied()
        .filter(|&arm| results.iter().any(|r| r.arm == arm))
        .collect();
    let plan = Plan { agents, ..plan };
    std::fs::create_dir_all(&plan.report)
        .map_err(|e| format!("creating {}: {e}", plan.report.display()))?;
    let report = study_report::write(&plan, &results, &missing)?;
    print!("{report}");
    println!("{}", study_report::compute(&results));
    println!(
        "wrote {}",
        plan.report.join(study_report::REPORT_FILE).display()
    );
    Ok(ExitCode::SUCCESS)
}
