//! The study's tables and figures: Table I (performance over map sets, median over seeds
//! with the largest deviation), Table II (action distributions and value deviations over
//! the rotations of chosen states), training curves.

use crate::eval::SetResult;
use crate::run_config::{with_group, RunConfig};
use crate::study::{Arm, Plan, RunResult};
use crate::table2_figure::{self, ArmPolicies};
use std::error::Error;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;
use symrl::ensemble::{Ensemble, Readout};
use symrl::envs::uav_cpp::render::{render_state, Caption};
use symrl::envs::uav_cpp::{
    CppAction, CppObservation, CppState, GreedyHeuristic, MapSet, Scenario,
};
use symrl::logging::METRICS_FILE;
use symrl::nn::MapNet;
use symrl::ppo::ActorCritic;
use symrl::prelude::*;
use symrl::stats::{self, Bootstrap, Scores};
use symrl_examples::rliable_plots::{self, Axes};
use symrl_examples::run_check;

/// One evaluation of a run (greedy or sampled actions): the rows of its Table I.
struct Scored<'a> {
    run: &'a RunResult,
    rows: &'a [SetResult],
}

/// The runs with their greedy evaluations, or with their sampled ones when every run has
/// them.
fn scored(runs: &[RunResult], sampled: bool) -> Option<Vec<Scored<'_>>> {
    runs.iter()
        .map(|run| {
            let rows = if sampled {
                run.evaluation.sampled.as_deref()?
            } else {
                &run.evaluation.greedy
            };
            Some(Scored { run, rows })
        })
        .collect()
}

/// Median and largest deviation from it.
fn median_spread(mut values: Vec<f64>) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    let median = if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    };
    let spread = values
        .iter()
        .map(|v| (v - median).abs())
        .fold(0.0, f64::max);
    Some((median, spread))
}

fn cell(values: Vec<f64>, signed: bool) -> String {
    match median_spread(values) {
        Some((m, s)) if signed => format!("{m:+.2} ± {s:.2}"),
        Some((m, s)) => format!("{m:.2} ± {s:.2}"),
        None => "-".into(),
    }
}

/// The rows of `run` whose set name starts with `prefix` pooled by episode (the three
/// rotations pool into one figure): `metric` gives a row's mean and the number of episodes
/// it averages (all of them, or the solved ones for RD), and the pooled value is the mean
/// over all those episodes.
fn pooled(
    run: &Scored,
    prefix: &str,
    metric: impl Fn(&SetResult) -> Option<(f64, f64)>,
) -> Option<f64> {
    let (sum, weight) = run
        .rows
        .iter()
        .filter(|r| r.set.starts_with(prefix))
        .filter_map(metric)
        .fold((0.0, 0.0), |(s, w), (v, n)| (s + v * n, w + n));
    (weight > 0.0).then(|| sum / weight)
}

/// A row's mean of a metric and the number of episodes it averages.
type Weighted = fn(&SetResult) -> Option<(f64, f64)>;

/// An interval estimate of one agent: `(agent, point, lo, hi)`.
type EstimateRow = (String, f64, f64, f64);

/// A row's solved ratio over its episodes.
fn solved(r: &SetResult) -> Option<(f64, f64)> {
    Some((r.solved, r.episodes as f64))
}

/// A row's RD over its solved episodes.
fn rd(r: &SetResult) -> Option<(f64, f64)> {
    r.rd.map(|rd| (rd, r.solved * r.episodes as f64))
}

/// A row's coverage ratio over its episodes.
fn coverage(r: &SetResult) -> Option<(f64, f64)> {
    Some((r.coverage, r.episodes as f64))
}

/// Table I as Markdown and CSV.
fn table_one(agents: &[Arm], runs: &[Scored]) -> (String, String) {
    type Metric = (&'static str, &'static str, Weighted, bool);
    let columns: [Metric; 6] = [
        ("in-distribution", "ID solved", solved, false),
        ("in-distribution", "ID RD", rd, true),
        ("rotated", "rotated solved", solved, false),
        ("rotated", "rotated RD", rd, true),
        (
            "out-of-distribution (generated)",
            "OOD CR (generated)",
            coverage,
            false,
        ),
        (
            "out-of-distribution (uavSim)",
            "OOD CR (uavSim maps)",
            coverage,
            false,
        ),
    ];
    let mut md = String::from("| arm |");
    let mut csv = String::from("arm");
    for (_, name, ..) in &columns {
        let _ = write!(md, " {name} |");
        let _ = write!(csv, ",{name} median,{name} spread");
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(columns.len()));
    md.push('\n');
    csv.push('\n');
    for &agent in agents {
        let mine: Vec<&Scored> = runs.iter().filter(|r| r.run.arm == agent).collect();
        let _ = write!(md, "| {agent} |");
        let _ = write!(csv, "{agent}");
        for (set, _, metric, signed) in &columns {
            let prefix = set.trim_end_matches(" (generated)");
            let values: Vec<f64> = mine
                .iter()
                .filter_map(|r| {
                    if *set == "out-of-distribution (generated)" {
                        r.rows
                            .iter()
                            .find(|row| row.set == "out-of-distribution")
                            .and_then(metric)
                            .map(|(value, _)| value)
                    } else {
                        pooled(r, prefix, metric)
                    }
                })
                .collect();
            let _ = write!(md, " {} |", cell(values.clone(), *signed));
            match median_spread(values) {
                Some((m, s)) => {
                    let _ = write!(csv, ",{m:.6},{s:.6}");
                }
                None => csv.push_str(",,"),
            }
        }
        md.push('\n');
        csv.push('\n');
    }
    (md, csv)
}

/// A state for Table II: a scenario on the map of `maps` stepped along the heuristic for at
/// least `steps` steps, until the drone flies with at least two moves allowed.
fn chosen_state(config: &RunConfig, maps: &MapSet, seed: u64, steps: usize) -> CppState {
    use rand::SeedableRng;
    let scene = maps.scenes()[0].clone();
    let env = Arc::new(config.env.clone());
    let scenario = Scenario::random(
        &scene,
        &config.env,
        &mut rand::rngs::StdRng::seed_from_u64(seed),
    );
    let episode = GreedyHeuristic::new(scene).run(env.clone(), &scenario);
    let mut state = CppState::new(env, &scenario);
    for (i, &a) in episode.actions.iter().enumerate() {
        let mask = state.action_mask();
        if i >= steps && !state.landed() && MOVES.iter().filter(|&&m| mask.allows(m)).count() >= 2 {
            break;
        }
        state.step(a);
    }
    state
}

/// The four moves, in the order of Table II's probabilities.
const MOVES: [CppAction; 4] = [
    CppAction::East,
    CppAction::South,
    CppAction::West,
    CppAction::North,
];

/// The probabilities of [`MOVES`] in a row of log-probabilities.
fn move_probabilities(log_probs: &[f32]) -> [f64; 4] {
    MOVES.map(|a| f64::from(log_probs[a.index()].exp()))
}

/// The agent's move probabilities on each rotation of `obs`, read back into the original
/// frame, and its values' deviations from their mean over the rotations.
fn rotations<G: GridSymmetry>(
    nets: &ActorCritic<MapNet>,
    obs: &CppObservation,
) -> (Vec<[f64; 4]>, Vec<f64>) {
    let dev = dfdx::prelude::Cpu::default();
    let mut probs = Vec::new();
    let mut values = Vec::new();
    for &g in C4::elements() {
        let turned = obs.act(g);
        let inference = nets
            .infer::<G, _, CppAction>(&dev, std::slice::from_ref(&turned), turned.mask.flags())
            .expect("a UAV observation fits its networks");
        let read_back = inference.row(0);
        probs.push(MOVES.map(|a| f64::from(read_back[a.act(g).index()].exp())));
        values.push(f64::from(inference.values[0]));
        debug_assert_eq!(turned.scalars, obs.scalars);
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    (probs, values.iter().map(|v| (v - mean).abs()).collect())
}

/// Every member's move probabilities on `obs` (the network on each transformed state, read
/// back into the original frame) and the ensemble's, their mean, whatever the agent acts
/// with.
fn members<G: GridSymmetry>(
    nets: &ActorCritic<MapNet>,
    obs: &CppObservation,
) -> (Vec<[f64; 4]>, [f64; 4]) {
    let dev = dfdx::prelude::Cpu::default();
    let ensemble = Ensemble::<G>::full();
    let inference = nets
        .infer_with::<G, _, CppAction>(
            &dev,
            &ensemble,
            Readout::Ensemble,
            std::slice::from_ref(obs),
            obs.mask.flags(),
        )
        .expect("a UAV observation fits its networks");
    let members = (0..inference.members)
        .map(|m| move_probabilities(inference.member_row(0, m)))
        .collect();
    (members, move_probabilities(inference.row(0)))
}

/// Table II for the first seed of each agent: Markdown, and a picture per state (SVG and
/// PNG) of the state with each arm's member and ensemble probabilities.
fn table_two(plan: &Plan, agents: &[Arm], runs: &[RunResult]) -> Result<String, Box<dyn Error>> {
    let first = &runs[0].config;
    let id = MapSet::new(&first.load_maps()?[2..3], &first.env)?;
    let ood = MapSet::new(&crate::eval::generated_maps(first, &[16])?, &first.env)?;
    let mut md = String::new();
    for (k, (label, maps, seed)) in [
        ("in-distribution", &id, 5u64),
        ("out-of-distribution", &ood, 7),
    ]
    .into_iter()
    .enumerate()
    {
        let state = chosen_state(first, maps, seed, 12);
        let map = maps.scenes()[0].name();
        let caption = Caption::new(map, seed, &format!("{label} state, heuristic's path"), 0);
        let obs = state.observe();
        let _ = writeln!(
            md,
            "\n**State {k}** ({label}, map `{map}`, {}): probabilities of east, south, west, north on each rotation of the state (0°, 90°, 180°, 270°) read back into the original frame, and `|V - mean V|` over the rotations.\n",
            if state.landed() { "landed" } else { "flying" }
        );
        md.push_str("| arm | 0° | 90° | 180° | 270° | abs(ΔV) |\n|---|---|---|---|---|---|\n");
        let mut panels = Vec::new();
        for &agent in agents {
            let Some(run) = runs.iter().find(|r| r.arm == agent) else {
                continue;
            };
            let (probs, dv) = with_group!(run.config.group, G => rotations::<G>(&run.nets, &obs));
            let fmt = |p: &[f64]| {
                p.iter()
                    .map(|x| format!("{x:.2}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            };
            let _ = writeln!(
                md,
                "| {agent} | {} | {} | {} | {} | {} |",
                fmt(&probs[0]),
                fmt(&probs[1]),
                fmt(&probs[2]),
                fmt(&probs[3]),
                dv.iter()
                    .map(|v| format!("{v:.3}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            );
            let (members, ensemble) =
                with_group!(run.config.group, G => members::<G>(&run.nets, &obs));
            panels.push(ArmPolicies {
                arm: agent.to_string(),
                acts_with_ensemble: run.nets.kind.uses_ensemble(),
                members,
                ensemble,
                value_deviation: dv,
            });
        }
        let picture = table2_figure::figure(&render_state(&state, &caption, 16), &panels);
        for ext in ["svg", "png"] {
            picture.save(plan.report.join(format!("table2_state{k}.{ext}")))?;
        }
        let _ = writeln!(
            md,
            "\n![Table II, state {k}: the state, and per arm each member's and the ensemble's probabilities of the moves](table2_state{k}.png) ([SVG](table2_state{k}.svg))"
        );
    }
    Ok(md)
}

/// What the report reads from one line of `metrics.jsonl`.
#[derive(serde::Deserialize)]
pub struct Point {
    env_steps: u64,
    solved_ratio: f64,
    steps_to_solve: Option<f64>,
    #[serde(rename = "rollout_episodes")]
    episodes: u64,
    /// Seconds the iteration spent collecting and updating.
    collect_seconds: f64,
    update_seconds: f64,
    /// Seconds since the training process opened the log, when the line was written.
    wall_seconds: f64,
}

impl Point {
    /// Seconds the iteration took (collecting and updating).
    fn seconds(&self) -> f64 {
        self.collect_seconds + self.update_seconds
    }
}

/// The curve of the run in `dir`, checked against its checkpoint
/// ([`run_check::read_curve`]) and value by value: a solved ratio in [0, 1], a finite
/// non-negative length to solve, and durations, an iteration's no longer than the time
/// its process had trained when it wrote the line.
pub fn read_curve(dir: &Path) -> Result<Vec<Point>, Box<dyn Error>> {
    let points: Vec<Point> = run_check::read_curve(dir)?;
    let file = dir.join(METRICS_FILE);
    for (k, p) in points.iter().enumerate() {
        // The clocks' values are rounded to f32 in the file: a little slack.
        if p.seconds() > p.wall_seconds * (1.0 + 1e-4) + 1e-3 {
            return Err(format!(
                "{}:{}: `collect_seconds` + `update_seconds` ({}) exceed `wall_seconds` ({}), \
                 the time its process had trained: the line was edited",
                file.display(),
                k + 1,
                p.seconds(),
                p.wall_seconds
            )
            .into());
        }
        let fields = [
            ("solved_ratio", p.solved_ratio, 1.0),
            (
                "steps_to_solve",
                p.steps_to_solve.unwrap_or(0.0),
                f64::INFINITY,
            ),
            ("collect_seconds", p.collect_seconds, f64::INFINITY),
            ("update_seconds", p.update_seconds, f64::INFINITY),
            ("wall_seconds", p.wall_seconds, f64::INFINITY),
        ];
        if let Some((field, value, hi)) = fields
            .into_iter()
            .find(|&(_, v, hi)| !(v.is_finite() && (0.0..=hi).contains(&v)))
        {
            return Err(format!(
                "{}:{}: `{field}` is {value:?}, outside [0, {hi}]",
                file.display(),
                k + 1
            )
            .into());
        }
    }
    Ok(points)
}

/// Bins of the training curves over the step budget.
const BINS: usize = 20;

/// The steps of one bin: the trained budget over [`BINS`].
fn bin_width(plan: &Plan) -> f64 {
    plan.budget.trained as f64 / BINS as f64
}

/// One run's curve of a metric: per bin of the budget the mean over the bin's episodes
/// (`pick` gives an iteration's mean and its weight), `None` where no episode counts.
fn binned(
    plan: &Plan,
    run: &RunResult,
    pick: fn(&Point) -> Option<(f64, f64)>,
) -> Vec<Option<f64>> {
    let width = bin_width(plan);
    let mut sums = vec![(0.0, 0.0); BINS];
    for m in &run.curve {
        if let Some((value, weight)) = pick(m) {
            let bin = (((m.env_steps as f64 - 1.0).max(0.0) / width) as usize).min(BINS - 1);
            sums[bin].0 += value * weight;
            sums[bin].1 += weight;
        }
    }
    sums.iter()
        .map(|&(s, w)| (w > 0.0).then(|| s / w))
        .collect()
}

/// Training curves of one metric: per arm and bin the IQM over seeds with its 95%
/// stratified-bootstrap interval.
fn curves(
    plan: &Plan,
    runs: &[RunResult],
    pick: fn(&Point) -> Option<(f64, f64)>,
) -> Result<Vec<rliable_plots::Banded>, Box<dyn Error>> {
    let boot = Bootstrap::new(500, 0);
    let width = bin_width(plan);
    plan.agents
        .iter()
        .map(|&arm| {
            let per_seed: Vec<Vec<Option<f64>>> = runs
                .iter()
                .filter(|r| r.arm == arm)
                .map(|r| binned(plan, r, pick))
                .collect();
            let mut points = Vec::new();
            for b in 0..BINS {
                let values: Vec<f64> = per_seed.iter().filter_map(|s| s[b]).collect();
                if values.is_empty() {
                    continue;
                }
                let i = boot.interval(&Scores::from_runs(&values)?, stats::iqm)?;
                points.push(((b as f64 + 1.0) * width, i.point, i.lo, i.hi));
            }
            Ok((arm.to_string(), points))
        })
        .collect()
}

/// Whether each arm's training curve has flattened: per seed the least-squares slope of
/// the training solved ratio over the last [`PLATEAU_BINS`] bins of the budget (per 100k
/// steps), and per arm the IQM of the slopes with its 95% stratified-bootstrap interval. A
/// curve counts as flat when the interval includes zero.
fn plateau_table(plan: &Plan, runs: &[RunResult]) -> Result<String, Box<dyn Error>> {
    let boot = Bootstrap::new(2000, 0);
    let width = bin_width(plan);
    let first = BINS - PLATEAU_BINS;
    let mut md = format!(
        "Slope of the training solved ratio from {:.0}k steps to the end, per 100k steps: IQM over seeds [95% CI].\n\n| arm | slope | flat? |\n|---|---|---|\n",
        first as f64 * width / 1e3
    );
    let slope = |r: &RunResult| {
        let points: Vec<(f64, f64)> =
            binned(plan, r, |m| Some((m.solved_ratio, m.episodes as f64)))[first..]
                .iter()
                .enumerate()
                .filter_map(|(k, v)| v.map(|v| ((first + k) as f64 * width / 1e5, v)))
                .collect();
        let n = points.len() as f64;
        let (mx, my) = points
            .iter()
            .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x / n, b + y / n));
        let sxx: f64 = points.iter().map(|&(x, _)| (x - mx).powi(2)).sum();
        let sxy: f64 = points.iter().map(|&(x, y)| (x - mx) * (y - my)).sum();
        (points.len() >= 3).then(|| sxy / sxx)
    };
    for &arm in &plan.agents {
        let slopes: Vec<f64> = runs
            .iter()
            .filter(|r| r.arm == arm)
            .filter_map(slope)
            .collect();
        let Ok(scores) = Scores::from_runs(&slopes) else {
            let _ = writeln!(md, "| {arm} | - | too few points |");
            continue;
        };
        let i = boot.interval(&scores, stats::iqm)?;
        let verdict = if i.contains(0.0) {
            "yes"
        } else if i.lo > 0.0 {
            "no, still rising"
        } else {
            "no, falling"
        };
        let _ = writeln!(
            md,
            "| {arm} | {:+.3} [{:+.3}, {:+.3}] | {verdict} |",
            i.point, i.lo, i.hi
        );
    }
    Ok(md)
}

/// Bins at the end of the budget whose trend decides whether a curve has flattened (the
/// last 30%).
const PLATEAU_BINS: usize = 6;

/// One score per seed of `arm`: `metric` on the set named `prefix` (the rotations pooled
/// by episode for `rotated`; the generated maps are the set named exactly
/// `out-of-distribution`, not uavSim's).
fn arm_scores(
    runs: &[Scored],
    arm: Arm,
    prefix: &str,
    metric: Weighted,
) -> Result<Scores, stats::StatsError> {
    let values: Vec<f64> = runs
        .iter()
        .filter(|r| r.run.arm == arm)
        .filter_map(|r| match prefix {
            "rotated" => pooled(r, prefix, metric),
            _ => r
                .rows
                .iter()
                .find(|row| row.set == prefix)
                .and_then(metric)
                .map(|v| v.0),
        })
        .collect();
    Scores::from_runs(&values)
}

/// Greedy against sampled actions, per arm: the IQMs of the in-distribution and rotated
/// solved ratios and the probability that the sampled evaluation of a seed beats the
/// greedy one of another.
fn greedy_against_sampled(
    plan: &Plan,
    greedy: &[Scored],
    sampled: &[Scored],
) -> Result<String, Box<dyn Error>> {
    let boot = Bootstrap::new(2000, 0);
    let mut md = String::from(
        "| arm | set | greedy, IQM [95% CI] | sampled, IQM [95% CI] | P(sampled > greedy) [95% CI] |\n|---|---|---|---|---|\n",
    );
    for &arm in &plan.agents {
        for (prefix, name) in [
            ("in-distribution", "ID solved"),
            ("rotated", "rotated solved"),
        ] {
            let g = arm_scores(greedy, arm, prefix, solved)?;
            let s = arm_scores(sampled, arm, prefix, solved)?;
            let (gi, si) = (
                boot.interval(&g, stats::iqm)?,
                boot.interval(&s, stats::iqm)?,
            );
            let p = boot.probability_of_improvement(&s, &g)?;
            let _ = writeln!(
                md,
                "| {arm} | {name} | {:.2} [{:.2}, {:.2}] | {:.2} [{:.2}, {:.2}] | {:.2} [{:.2}, {:.2}] |",
                gi.point, gi.lo, gi.hi, si.point, si.lo, si.hi, p.point, p.lo, p.hi
            );
        }
    }
    Ok(md)
}

/// rliable's statistics of Table I's columns: per arm the IQM over seeds with its 95%
/// stratified-bootstrap interval, the probability that one arm's seeds beat another's on
/// the in-distribution solved ratio, and performance profiles of that ratio. Writes
/// `iqm{suffix}.svg`, `probability_of_improvement{suffix}.svg` and
/// `performance_profiles{suffix}.svg`; returns the Markdown.
fn rliable_section(plan: &Plan, runs: &[Scored], suffix: &str) -> Result<String, Box<dyn Error>> {
    let boot = Bootstrap::new(2000, 0);
    let columns: [(&str, &str, Weighted); 3] = [
        ("in-distribution", "ID solved", solved),
        ("rotated", "rotated solved", solved),
        ("out-of-distribution", "OOD CR (generated)", coverage),
    ];
    let scores = |arm: Arm, prefix: &str, metric: Weighted| arm_scores(runs, arm, prefix, metric);
    let mut md = String::from("| arm |");
    for (_, name, _) in &columns {
        let _ = write!(md, " {name}, IQM [95% CI] |");
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(columns.len()));
    md.push('\n');
    let mut panels: Vec<(&str, Vec<EstimateRow>)> = columns
        .iter()
        .map(|(_, name, _)| (*name, Vec::new()))
        .collect();
    for &arm in &plan.agents {
        let _ = write!(md, "| {arm} |");
        for (k, (prefix, _, metric)) in columns.iter().enumerate() {
            let i = boot.interval(&scores(arm, prefix, *metric)?, stats::iqm)?;
            let _ = write!(md, " {:.2} [{:.2}, {:.2}] |", i.point, i.lo, i.hi);
            panels[k].1.push((arm.to_string(), i.point, i.lo, i.hi));
        }
        md.push('\n');
    }
    rliable_plots::interval_estimates(
        &plan.report.join(format!("iqm{suffix}.svg")),
        "IQM over seeds with 95% stratified-bootstrap intervals",
        &panels,
    )?;
    md.push_str("\nP(X > Y) on the in-distribution solved ratio [95% CI]:\n\n| X | Y | P(X > Y) |\n|---|---|---|\n");
    let mut pairs = Vec::new();
    // Each arm against those before it (the baseline first): P(later arm > earlier arm).
    for (i, &y) in plan.agents.iter().enumerate() {
        for &x in &plan.agents[i + 1..] {
            let p = boot.probability_of_improvement(
                &scores(x, "in-distribution", solved)?,
                &scores(y, "in-distribution", solved)?,
            )?;
            let _ = writeln!(
                md,
                "| {x} | {y} | {:.2} [{:.2}, {:.2}] |",
                p.point, p.lo, p.hi
            );
            pairs.push((x.to_string(), y.to_string(), p.point, p.lo, p.hi));
        }
    }
    rliable_plots::probability_of_improvement(
        &plan
            .report
            .join(format!("probability_of_improvement{suffix}.svg")),
        "Probability of improvement (in-distribution solved ratio)",
        &pairs,
    )?;
    let taus: Vec<f64> = (0..=20).map(|k| f64::from(k) / 20.0).collect();
    let profiles = plan
        .agents
        .iter()
        .map(|&arm| {
            let bands =
                boot.performance_profile(&scores(arm, "in-distribution", solved)?, &taus)?;
            let points: Vec<_> = taus
                .iter()
                .zip(bands)
                .map(|(&t, i)| (t, i.point, i.lo, i.hi))
                .collect();
            Ok((arm.to_string(), points))
        })
        .collect::<Result<Vec<_>, Box<dyn Error>>>()?;
    rliable_plots::performance_profiles(
        &plan
            .report
            .join(format!("performance_profiles{suffix}.svg")),
        "Performance profiles (in-distribution solved ratio)",
        "solved ratio (τ)",
        &profiles,
    )?;
    Ok(md)
}

/// The compute the study's runs took, summed over runs: training (every iteration, across
/// resumptions) and evaluation. Printed, not written into the report, which depends only
/// on what the runs computed.
pub fn compute(runs: &[RunResult]) -> String {
    let (train, eval) = runs.iter().fold((0.0, 0.0), |(train, eval), r| {
        let t: f64 = r.curve.iter().map(Point::seconds).sum();
        (train + t, eval + r.evaluation.seconds)
    });
    format!(
        "Compute: {train:.0} s of training and {eval:.0} s of evaluation ({:.1} h), summed over \
         runs.",
        (train + eval) / 3600.0
    )
}

/// The report's note on the runs of the study's `total` that had not been evaluated when it
/// was written (empty when none).
fn missing_note(missing: &[(Arm, u64)], total: usize) -> String {
    if missing.is_empty() {
        return String::new();
    }
    let names: Vec<String> = missing
        .iter()
        .map(|(arm, seed)| format!("{arm} seed {seed}"))
        .collect();
    format!(
        "\n**Missing**: {} of the study's {total} runs had not been evaluated and are left \
         out: {}.\n",
        missing.len(),
        names.join(", ")
    )
}

/// The report's Markdown file in `--report` (as the classic studies').
pub const REPORT_FILE: &str = "results.md";

/// Writes every table and figure and `results.md` of the evaluated `runs` (`missing`: the
/// study's runs that are not, named in the report); returns its Markdown.
pub fn write(
    plan: &Plan,
    runs: &[RunResult],
    missing: &[(Arm, u64)],
) -> Result<String, Box<dyn Error>> {
    let agents = &plan.agents;
    let greedy = scored(runs, false).expect("every run has a greedy evaluation");
    let (t1, t1_csv) = table_one(agents, &greedy);
    symrl::io::write_atomic(&plan.report.join("table1.csv"), t1_csv.as_bytes())?;
    symrl::io::write_atomic(&plan.report.join("table1.md"), t1.as_bytes())?;
    let t2 = table_two(plan, agents, runs)?;
    symrl::io::write_atomic(&plan.report.join("table2.md"), t2.as_bytes())?;
    let rliable = rliable_section(plan, &greedy, "")?;
    symrl::io::write_atomic(&plan.report.join("rliable.md"), rliable.as_bytes())?;
    let sampled_md = match scored(runs, true) {
        Some(sampled) => {
            let (t, csv) = table_one(agents, &sampled);
            symrl::io::write_atomic(&plan.report.join("table1_sampled.csv"), csv.as_bytes())?;
            let r = rliable_section(plan, &sampled, "_sampled")?;
            let versus = greedy_against_sampled(plan, &greedy, &sampled)?;
            format!("\n## Table I with sampled actions\n\nThe same runs and scenarios, each action drawn from the policy instead of its most probable one.\n\n{t}\n{r}\n![IQM, sampled](iqm_sampled.svg)\n\n![profiles, sampled](performance_profiles_sampled.svg)\n\n### Greedy against sampled\n\n{versus}")
        }
        None => String::new(),
    };
    let axes = |y, y_range| Axes {
        x: "environment steps",
        y,
        y_range,
        steps: true,
    };
    rliable_plots::banded_curves(
        &plan.report.join("curve_solved.svg"),
        "Task solved ratio during training",
        &axes("solved ratio", Some((0.0, 1.0))),
        &curves(plan, runs, |m| Some((m.solved_ratio, m.episodes as f64)))?,
    )?;
    rliable_plots::banded_curves(
        &plan.report.join("curve_steps.svg"),
        "Steps to solve during training",
        &axes("episode steps (solved)", None),
        &curves(plan, runs, |m| {
            m.steps_to_solve
                .map(|s| (s, m.solved_ratio * m.episodes as f64))
        })?,
    )?;
    let plateau = plateau_table(plan, runs)?;
    let missing_md = missing_note(missing, runs.len() + missing.len());
    let mut md = format!(
        "# Study results\n\nCommand: `{}`\n\n{} arms x {} seeds; each run trains {}, {} scenarios per map.\n{missing_md}\n## Table I\n\nMedian over seeds ± the largest deviation from it. Solved ratio and RD (relative deviation of the episode length from the greedy heuristic, solved episodes only) on the training maps and on the same scenarios turned by 90°, 180° and 270° (pooled by episode); coverage ratio (CR) on maps no agent trained on.\n\n{t1}\n## Interquartile means and probabilities of improvement\n\nIQM over seeds with 95% stratified-bootstrap intervals (rliable; pooled by episode over the rotations).\n\n{rliable}\n![IQM](iqm.svg)\n\n![P(X > Y)](probability_of_improvement.svg)\n\n![profiles](performance_profiles.svg)\n{sampled_md}\n## Table II\n{t2}\n## Training curves\n\nIQM over seeds per {}-step bin with its 95% stratified-bootstrap interval; per rollout, as the agents trained (sampled actions).\n\n![solved](curve_solved.svg)\n\n![steps](curve_steps.svg)\n\n### Plateau\n\n{plateau}",
        plan.command,
        agents.len(),
        plan.seeds,
        plan.budget,
        plan.episodes,
        plan.budget.trained / BINS as u64,
    );
    md.push_str("\n## Per run\n\n");
    for run in runs {
        let _ = writeln!(
            md,
            "### {} (seed {})\n\n{}",
            run.arm,
            run.seed,
            crate::eval::markdown(&run.evaluation.greedy)
        );
    }
    symrl::io::write_atomic(&plan.report.join(REPORT_FILE), md.as_bytes())?;
    Ok(md)
}
