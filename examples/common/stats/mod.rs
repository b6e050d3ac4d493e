//! Statistics for comparing agents over a few runs, as the field reports them.
//!
//! The definitions are those of Agarwal et al., "Deep Reinforcement Learning at the Edge of
//! the Statistical Precipice" (NeurIPS 2021), and of its library `rliable`
//! (`rliable/metrics.py`, `rliable/library.py`):
//!
//! - [`Scores`]: the final scores of one agent, a matrix with one row per run (seed) and one
//!   column per task (or evaluation set); a single-task study is one column
//!   ([`Scores::from_runs`]). Every score is finite and the matrix is never empty.
//! - Point estimates: the interquartile mean [`iqm`] (the 25% trimmed mean of all run-task
//!   scores), [`mean`], [`median`] (of the task means), [`optimality_gap`], the
//!   [`probability_of_improvement`] of one agent over another, and the
//!   [`performance_profile`] (the fraction of run-task scores above each threshold).
//! - Uncertainty: [`Bootstrap`] gives percentile confidence intervals ([`Interval`]) of any
//!   of them by the *stratified* bootstrap: each resample draws, for every task, as many runs
//!   as there are, with replacement, independently per task. A seed makes it reproducible.
//!
//! Errors (empty or ragged matrices, non-finite scores, agents on different tasks, invalid
//! bootstrap settings) are one [`StatsError`].
//!
//! ```
//! use symrl_examples::stats::{self, Bootstrap, Scores, StatsError};
//!
//! // Final returns of two agents over five seeds on one task.
//! let a = Scores::from_runs(&[0.9, 0.8, 1.0, 0.7, 0.95])?;
//! let b = Scores::from_runs(&[0.5, 0.6, 0.9, 0.4, 0.55])?;
//!
//! // IQM: five scores, int(0.25 * 5) = 1 cut from each end: (0.8 + 0.9 + 0.95) / 3.
//! assert!((stats::iqm(&a) - 2.65 / 3.0).abs() < 1e-12);
//!
//! // 95% stratified-bootstrap interval of the IQM, 1000 resamples, seed 7.
//! let boot = Bootstrap::new(1000, 7);
//! let ci = boot.interval(&a, stats::iqm)?;
//! assert!(ci.lo <= ci.point && ci.point <= ci.hi);
//! assert_eq!(ci, boot.interval(&a, stats::iqm)?); // same seed, same interval
//!
//! // P(a > b): of the 25 pairs, a wins 22 and ties one (0.9 = 0.9), so 22.5 / 25.
//! let p = boot.probability_of_improvement(&a, &b)?;
//! assert!((p.point - 0.9).abs() < 1e-12);
//!
//! // Fraction of runs with a score above 0.0, 0.85 and 1.0.
//! let profile = boot.performance_profile(&a, &[0.0, 0.85, 1.0])?;
//! let fractions: Vec<f64> = profile.iter().map(|i| i.point).collect();
//! assert_eq!(fractions, [1.0, 0.6, 0.0]);
//!
//! // Other aggregates are closures over the scores.
//! let gap = boot.interval(&a, |s| stats::optimality_gap(s, 1.0))?;
//! assert!((gap.point - 0.13).abs() < 1e-12);
//! # Ok::<(), StatsError>(())
//! ```

mod aggregate;
mod bootstrap;

pub use aggregate::{
    iqm, mean, median, optimality_gap, performance_profile, probability_of_improvement,
};
pub use bootstrap::{Bootstrap, Interval};

/// Why scores or a statistic were refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// No runs, or no tasks.
    #[error("no scores: at least one run and one task are needed")]
    Empty,
    /// Row `row` has `len` scores where row 0 has `expected`.
    #[error("ragged scores: row {row} has {len} tasks, row 0 has {expected}")]
    Ragged {
        /// The index of the offending row.
        row: usize,
        /// Its number of scores.
        len: usize,
        /// The number of scores of row 0.
        expected: usize,
    },
    /// A score is NaN or infinite.
    #[error("the score of run {run} on task {task} is {value}, not finite")]
    NonFinite {
        /// The run (row) of the score.
        run: usize,
        /// The task (column) of the score.
        task: usize,
        /// The score.
        value: f64,
    },
    /// Two agents compared on different numbers of tasks.
    #[error("agents compared on different tasks: X has {x} tasks, Y has {y}")]
    TaskMismatch {
        /// The number of tasks of agent X.
        x: usize,
        /// The number of tasks of agent Y.
        y: usize,
    },
    /// A threshold of a performance profile is NaN.
    #[error("performance-profile threshold {index} is NaN")]
    NanThreshold {
        /// Its index in the list of thresholds.
        index: usize,
    },
    /// A bootstrap with zero resamples.
    #[error("a bootstrap needs at least one resample")]
    NoResamples,
    /// A confidence level not strictly between 0 and 1.
    #[error("confidence level {0} is not strictly between 0 and 1")]
    Confidence(f64),
}

/// The final scores of one agent: `runs x tasks`, one row per run (seed), one column per
/// task or evaluation set, all finite, at least one of each.
///
/// Every task has the same number of runs, as in `rliable`'s score matrices.
#[derive(Clone, Debug, PartialEq)]
pub struct Scores {
    /// Row-major: the score of run `n` on task `m` is `values[n * tasks + m]`.
    values: Vec<f64>,
    runs: usize,
    tasks: usize,
}

impl Scores {
    /// Scores from their rows: `rows[n][m]` is the score of run `n` on task `m`.
    ///
    /// # Errors
    /// [`StatsError::Empty`] without rows or with empty rows, [`StatsError::Ragged`] when
    /// rows differ in length, [`StatsError::NonFinite`] for a NaN or infinite score.
    pub fn from_rows<R: AsRef<[f64]>>(rows: &[R]) -> Result<Self, StatsError> {
        let tasks = rows.first().map_or(0, |r| r.as_ref().len());
        if tasks == 0 {
            return Err(StatsError::Empty);
        }
        let mut values = Vec::with_capacity(rows.len() * tasks);
        for (run, row) in rows.iter().enumerate() {
            let row = row.as_ref();
            if row.len() != tasks {
                return Err(StatsError::Ragged {
                    row: run,
                    len: row.len(),
                    expected: tasks,
                });
            }
            for (task, &value) in row.iter().enumerate() {
                if !value.is_finite() {
                    return Err(StatsError::NonFinite { run, task, value });
                }
            }
            values.extend_from_slice(row);
        }
        Ok(Scores {
            values,
            runs: rows.len(),
            tasks,
        })
    }

    /// The scores of a single-task study: one column, `runs[n]` the score of run `n`.
    ///
    /// # Errors
    /// [`StatsError::Empty`] without runs, [`StatsError::NonFinite`] for a NaN or infinite
    /// score.
    pub fn from_runs(runs: &[f64]) -> Result<Self, StatsError> {
        let rows: Vec<[f64; 1]> = runs.iter().map(|&v| [v]).collect();
        Scores::from_rows(&rows)
    }

    /// The number of runs (rows).
    pub fn runs(&self) -> usize {
        self.runs
    }

    /// The number of tasks (columns).
    pub fn tasks(&self) -> usize {
        self.tasks
    }

    /// The score of run `run` on task `task`.
    ///
    /// # Panics
    /// If `run >= self.runs()` or `task >= self.tasks()`.
    pub fn get(&self, run: usize, task: usize) -> f64 {
        assert!(
            run < self.runs && task < self.tasks,
            "score ({run}, {task}) out of a {} x {} matrix",
            self.runs,
            self.tasks
        );
        self.values[run * self.tasks + task]
    }

    /// All run-task scores, row by row (run 0's tasks first).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The scores of every run on task `task`, in run order.
    ///
    /// # Panics
    /// If `task >= self.tasks()`.
    pub fn task(&self, task: usize) -> impl ExactSizeIterator<Item = f64> + '_ {
        assert!(task < self.tasks, "task {task} out of {}", self.tasks);
        self.values.iter().skip(task).step_by(self.tasks).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two agents on three tasks, with ties within and across agents, 21 and 15 scores.
    pub(super) fn study() -> (Scores, Scores) {
        let x = Scores::from_rows(&[
            [0.12, 0.50, 0.91],
            [0.40, 0.50, 0.33],
            [0.40, 0.75, 0.10],
            [0.95, 0.20, 0.62],
            [0.05, 0.50, 0.62],
            [0.66, 0.81, 0.47],
            [0.30, 0.02, 0.88],
        ])
        .unwrap();
        let y = Scores::from_rows(&[
            [0.40, 0.50, 0.20],
            [0.10, 0.60, 0.62],
            [0.70, 0.50, 0.05],
            [0.40, 0.11, 0.90],
            [0.25, 0.80, 0.33],
        ])
        .unwrap();
        (x, y)
    }

    #[test]
    fn rows_are_stored_run_major() {
        let s = Scores::from_rows(&[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]).unwrap();
        assert_eq!((s.runs(), s.tasks()), (2, 3));
        assert_eq!(s.values(), &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(s.get(1, 0), 4.0);
        assert_eq!(s.task(2).collect::<Vec<_>>(), [3.0, 6.0]);
        assert_eq!(s.task(0).len(), 2);
        let one = Scores::from_runs(&[7.0, 8.0]).unwrap();
        assert_eq!((one.runs(), one.tasks()), (2, 1));
        assert_eq!(one.task(0).collect::<Vec<_>>(), [7.0, 8.0]);
    }

    #[test]
    fn bad_matrices_are_refused() {
        let no_rows: [[f64; 2]; 0] = [];
        assert_eq!(Scores::from_rows(&no_rows), Err(StatsError::Empty));
        let empty_rows: [[f64; 0]; 3] = [[], [], []];
        assert_eq!(Scores::from_rows(&empty_rows), Err(StatsError::Empty));
        assert_eq!(Scores::from_runs(&[]), Err(StatsError::Empty));
        let ragged = vec![vec![1.0, 2.0], vec![3.0, 4.0], vec![5.0]];
        assert_eq!(
            Scores::from_rows(&ragged),
            Err(StatsError::Ragged {
                row: 2,
                len: 1,
                expected: 2
            })
        );
        assert!(matches!(
            Scores::from_rows(&[[1.0, 2.0], [3.0, f64::NAN]]),
            Err(StatsError::NonFinite {
                run: 1,
                task: 1,
                ..
            })
        ));
        assert_eq!(
            Scores::from_runs(&[0.0, f64::NEG_INFINITY]),
            Err(StatsError::NonFinite {
                run: 1,
                task: 0,
                value: f64::NEG_INFINITY
            })
        );
    }

    #[test]
    fn errors_say_what_is_wrong() {
        let e = StatsError::Ragged {
            row: 2,
            len: 1,
            expected: 2,
        };
        assert_eq!(
            e.to_string(),
            "ragged scores: row 2 has 1 tasks, row 0 has 2"
        );
        let e = StatsError::NonFinite {
            run: 0,
            task: 3,
            value: f64::INFINITY,
        };
        assert_eq!(
            e.to_string(),
            "the score of run 0 on task 3 is inf, not finite"
        );
    }

    #[test]
    #[should_panic(expected = "out of a 2 x 1 matrix")]
    fn get_outside_panics() {
        Scores::from_runs(&[1.0, 2.0]).unwrap().get(2, 0);
    }
}
