//! What a training run logs: the records of its iterations and evaluations, with
//! CleanRL's TensorBoard tags where CleanRL has the quantity.
//!
//! | JSON key | TensorBoard tag | what |
//! | --- | --- | --- |
//! | `iteration`, `env_steps` | (the step) | counters after the iteration |
//! | `episodes` | `charts/episodes` | episodes finished since the run began |
//! | `rollout_episodes` | `charts/rollout_episodes` | episodes finished in the rollout |
//! | `solved_ratio` | `charts/solved_ratio` | share of them solved (0 with none) |
//! | `coverage_ratio` | `charts/coverage_ratio` | their mean [`EpisodeStats::progress`] (UAV CPP: the coverage ratio; 0 with none) |
//! | `steps_to_solve` | `charts/steps_to_solve` | mean length of the solved ones |
//! | `gamma` | `charts/discount` | the discount of the success-based schedule |
//! | `actor_loss`, `critic_loss` | `losses/actor_loss`, `losses/critic_loss` | the losses optimised, regularizers included |
//! | `actor_reg`, `critic_reg` | `losses/actor_regularizer`, `losses/critic_regularizer` | the regularizers before their weights: the members' disagreement with the ensemble |
//! | `entropy`, `approx_kl`, `clip_fraction` | `losses/entropy`, `losses/approx_kl`, `losses/clipfrac` | as CleanRL's |
//! | `steps_per_second` | `charts/SPS` | environment steps per second since the process began the run |
//! | `collect_seconds`, `update_seconds` | `perf/collect_seconds`, `perf/update_seconds` | the iteration's time |
//! | `wall_seconds` | (the wall time) | seconds since the process began the run |
//! | `mean_return`, `mean_length` | `charts/episodic_return`, `charts/episodic_length` | means over the rollout's finished episodes (absent with none) |
//! | `policy_loss`, `value_loss` | `losses/policy_loss`, `losses/value_loss` | the clipped objective and the critic's loss alone |
//! | `explained_variance` | `losses/explained_variance` | of the returns by the rollout's values (absent when the returns are constant) |
//! | `learning_rate`, `critic_learning_rate` | `charts/learning_rate`, `charts/critic_learning_rate` | the actor's and the critic's |
//! | `action_std_0`, ... | `charts/action_std_0`, ... | continuous policies' standard deviations per action entry, means over the rollout |
//!
//! Evaluations ([`Trainer::log_evaluation`](super::Trainer::log_evaluation)) have
//! `env_steps`, `episodes`, `mean_return`, `mean_length`, `solved_ratio` and
//! `coverage_ratio`, tagged `eval/episodic_return`, `eval/episodic_length`,
//! `eval/solved_ratio` and `eval/coverage_ratio`.

use super::report::{IterationReport, Progress};
use crate::env::EpisodeStats;
use crate::logging::{unix_time, LogError, Logger, Record, Repair, Stream, Value};
use std::time::Instant;

/// The record of one iteration, `wall_seconds` after the process began the run, at
/// `steps_per_second` since then.
pub fn iteration_record(
    report: &IterationReport,
    wall_seconds: f64,
    steps_per_second: f64,
) -> Record {
    let eps = &report.episodes;
    let u = &report.update;
    let p = &report.progress;
    let losses = |name: &str| format!("losses/{name}");
    let mut r = Record::new(Stream::Iteration, p.env_steps, unix_time());
    r.push("iteration", None, Value::Count(p.iteration))
        .push("env_steps", None, Value::Count(p.env_steps))
        .push(
            "episodes",
            Some("charts/episodes"),
            Value::Count(p.episodes),
        )
        .push(
            "rollout_episodes",
            Some("charts/rollout_episodes"),
            Value::Count(eps.len() as u64),
        );
    push_episodes(&mut r, "charts", eps, false);
    r.push(
        "gamma",
        Some("charts/discount"),
        Value::Double(report.gamma),
    );
    for (key, tag, value) in [
        ("actor_loss", "actor_loss", u.actor_loss),
        ("critic_loss", "critic_loss", u.critic_loss),
        ("actor_reg", "actor_regularizer", u.actor_reg),
        ("critic_reg", "critic_regularizer", u.critic_reg),
        ("entropy", "entropy", u.entropy),
        ("approx_kl", "approx_kl", u.approx_kl),
        ("clip_fraction", "clipfrac", u.clip_fraction),
    ] {
        r.push(key, Some(&losses(tag)), Value::Single(value));
    }
    r.push(
        "steps_per_second",
        Some("charts/SPS"),
        Value::Double(steps_per_second),
    )
    .push(
        "collect_seconds",
        Some("perf/collect_seconds"),
        Value::Double(report.collect_seconds),
    )
    .push(
        "update_seconds",
        Some("perf/update_seconds"),
        Value::Double(report.update_seconds),
    )
    .push("wall_seconds", None, Value::Double(wall_seconds));
    push_returns(&mut r, "charts", eps);
    r.push(
        "policy_loss",
        Some("losses/policy_loss"),
        Value::Single(u.policy_loss),
    )
    .push(
        "value_loss",
        Some("losses/value_loss"),
        Value::Single(u.value_loss),
    )
    .push(
        "explained_variance",
        Some("losses/explained_variance"),
        report
            .explained_variance
            .map_or(Value::Missing, Value::Single),
    )
    .push(
        "learning_rate",
        Some("charts/learning_rate"),
        Value::Double(report.learning_rates.0),
    )
    .push(
        "critic_learning_rate",
        Some("charts/critic_learning_rate"),
        Value::Double(report.learning_rates.1),
    );
    for (i, &std) in report.action_stds.iter().enumerate() {
        r.push(
            format!("action_std_{i}"),
            Some(&format!("charts/action_std_{i}")),
            Value::Single(std),
        );
    }
    r
}

/// The record of an evaluation's `episodes` at the run's `progress`.
pub fn evaluation_record(progress: Progress, episodes: &[EpisodeStats]) -> Record {
    let mut r = Record::new(Stream::Evaluation, progress.env_steps, unix_time());
    r.push("env_steps", None, Value::Count(progress.env_steps))
        .push("episodes", None, Value::Count(episodes.len() as u64));
    push_returns(&mut r, "eval", episodes);
    push_episodes(&mut r, "eval", episodes, true);
    r
}

/// The mean return and length of `episodes`, tagged under `section`.
fn push_returns(r: &mut Record, section: &str, episodes: &[EpisodeStats]) {
    let returns = mean(episodes.iter().map(|e| e.total_reward));
    let lengths = mean(episodes.iter().map(|e| f64::from(e.steps)));
    r.push(
        "mean_return",
        Some(&format!("{section}/episodic_return")),
        Value::maybe(returns),
    )
    .push(
        "mean_length",
        Some(&format!("{section}/episodic_length")),
        Value::maybe(lengths),
    );
}

/// The solved and coverage ratios of `episodes` (0 with none), tagged under `section`,
/// and, unless `short`, the mean length of the solved ones.
fn push_episodes(r: &mut Record, section: &str, episodes: &[EpisodeStats], short: bool) {
    let solved = mean(episodes.iter().map(|e| f64::from(u8::from(e.solved))));
    let coverage = mean(episodes.iter().map(|e| e.progress));
    r.push(
        "solved_ratio",
        Some(&format!("{section}/solved_ratio")),
        Value::Double(solved.unwrap_or(0.0)),
    )
    .push(
        "coverage_ratio",
        Some(&format!("{section}/coverage_ratio")),
        Value::Double(coverage.unwrap_or(0.0)),
    );
    if !short {
        let to_solve = mean(
            episodes
                .iter()
                .filter(|e| e.solved)
                .map(|e| f64::from(e.steps)),
        );
        r.push(
            "steps_to_solve",
            Some(&format!("{section}/steps_to_solve")),
            Value::maybe(to_solve),
        );
    }
}

/// The mean, if there are values.
fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// A trainer's logger with the clock of the run's steps per second.
pub(super) struct TrainingLog {
    logger: Box<dyn Logger>,
    started: Instant,
    start_steps: u64,
    /// What opening the logger found damaged in its files.
    repairs: Vec<Repair>,
}

impl TrainingLog {
    /// Opens `logger` for a run at `progress` (a new run when no iteration is done).
    pub(super) fn open(mut logger: Box<dyn Logger>, progress: Progress) -> Result<Self, LogError> {
        logger.open((progress.iteration > 0).then_some(progress.env_steps))?;
        Ok(TrainingLog {
            repairs: logger.take_repairs(),
            logger,
            started: Instant::now(),
            start_steps: progress.env_steps,
        })
    }

    /// What opening the logger found damaged in its files, and what it did.
    pub(super) fn repairs(&self) -> &[Repair] {
        &self.repairs
    }

    /// Logs an iteration.
    pub(super) fn iteration(&mut self, report: &IterationReport) -> Result<(), LogError> {
        let wall = self.started.elapsed().as_secs_f64();
        let steps = report.progress.env_steps - self.start_steps;
        let sps = steps as f64 / wall.max(1e-9);
        self.logger.log(&iteration_record(report, wall, sps))
    }

    /// Logs an evaluation.
    pub(super) fn evaluation(
        &mut self,
        progress: Progress,
        episodes: &[EpisodeStats],
    ) -> Result<(), LogError> {
        self.logger.log(&evaluation_record(progress, episodes))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::logging::Scalar;

    fn episode(steps: u32, total_reward: f64, solved: bool, progress: f64) -> EpisodeStats {
        EpisodeStats {
            steps,
            total_reward,
            solved,
            progress,
        }
    }

    fn report(episodes: Vec<EpisodeStats>) -> IterationReport {
        IterationReport {
            progress: Progress {
                iteration: 2,
                env_steps: 2048,
                episodes: 9,
                solved: 1,
            },
            episodes,
            update: Default::default(),
            gamma: 0.99,
            collect_seconds: 1.0,
            update_seconds: 2.0,
            explained_variance: Some(0.5),
            learning_rates: (1e-3, 2e-3),
            action_stds: vec![0.5, 0.25],
            reduced_bytes: 0,
            exchange_seconds: 0.0,
        }
    }

    fn value(record: &Record, key: &str) -> Value {
        record
            .scalars()
            .iter()
            .find(|s| s.key() == key)
            .unwrap_or_else(|| panic!("no {key}"))
            .value()
    }

    #[test]
    fn the_fields_of_the_uav_metrics_come_first_in_their_order() {
        let record = iteration_record(&report(Vec::new()), 3.0, 700.0);
        let keys: Vec<&str> = record.scalars().iter().map(Scalar::key).collect();
        assert_eq!(
            keys[..21],
            [
                "iteration",
                "env_steps",
                "episodes",
                "rollout_episodes",
                "solved_ratio",
                "coverage_ratio",
                "steps_to_solve",
                "gamma",
                "actor_loss",
                "critic_loss",
                "actor_reg",
                "critic_reg",
                "entropy",
                "approx_kl",
                "clip_fraction",
                "steps_per_second",
                "collect_seconds",
                "update_seconds",
                "wall_seconds",
                "mean_return",
                "mean_length",
            ]
        );
        assert_eq!(record.step(), 2048);
        assert_eq!(value(&record, "mean_return"), Value::Missing);
        assert_eq!(value(&record, "solved_ratio"), Value::Double(0.0));
        assert_eq!(value(&record, "learning_rate"), Value::Double(1e-3));
        assert_eq!(value(&record, "action_std_1"), Value::Single(0.25));
    }

    #[test]
    fn episode_means_and_tags() {
        let eps = vec![episode(10, 5.0, true, 1.0), episode(30, 1.0, false, 0.5)];
        let record = iteration_record(&report(eps.clone()), 3.0, 700.0);
        assert_eq!(value(&record, "mean_return"), Value::Double(3.0));
        assert_eq!(value(&record, "mean_length"), Value::Double(20.0));
        assert_eq!(value(&record, "steps_to_solve"), Value::Double(10.0));
        assert_eq!(value(&record, "coverage_ratio"), Value::Double(0.75));
        let tag = |r: &Record, key: &str| {
            r.scalars()
                .iter()
                .find(|s| s.key() == key)
                .and_then(|s| s.tag().map(str::to_owned))
        };
        assert_eq!(
            tag(&record, "mean_return").as_deref(),
            Some("charts/episodic_return")
        );
        assert_eq!(
            tag(&record, "clip_fraction").as_deref(),
            Some("losses/clipfrac")
        );
        assert_eq!(tag(&record, "iteration"), None);
        let eval = evaluation_record(report(Vec::new()).progress, &eps);
        assert_eq!(eval.stream(), Stream::Evaluation);
        assert_eq!(value(&eval, "solved_ratio"), Value::Double(0.5));
        assert_eq!(
            tag(&eval, "mean_return").as_deref(),
            Some("eval/episodic_return")
        );
    }
}
