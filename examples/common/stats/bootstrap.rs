//! Stratified-bootstrap confidence intervals, as `rliable/library.py`'s
//! `StratifiedBootstrap` and `get_interval_estimates` with `method='percentile'`.

use super::aggregate::{
    check_same_tasks, check_thresholds, improvement_unchecked, profile_unchecked,
};
use super::{Scores, StatsError};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// A point estimate with its confidence interval `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// The statistic on the scores themselves.
    pub point: f64,
    /// The lower bound: the `(1 - confidence) / 2` percentile of the bootstrap estimates.
    pub lo: f64,
    /// The upper bound: the `(1 + confidence) / 2` percentile of the bootstrap estimates.
    pub hi: f64,
}

impl Interval {
    /// `hi - lo`.
    pub fn width(&self) -> f64 {
        self.hi - self.lo
    }

    /// Whether `lo <= value <= hi`.
    pub fn contains(&self, value: f64) -> bool {
        self.lo <= value && value <= self.hi
    }
}

/// Percentile confidence intervals by the stratified bootstrap over runs.
///
/// Each of the `resamples` bootstrap samples of a `runs x tasks` matrix `x` is
///
/// `x*_{n,m} = x_{I(n,m), m}`, with every `I(n,m)` uniform on `0..runs`, independent,
///
/// that is, for every task its runs are drawn with replacement, independently of the other
/// tasks (`rliable`'s `StratifiedBootstrap`, without its task bootstrap). The statistic
/// `T` is computed on each sample, `T*_1..T*_B`, and the interval of level `c` is
///
/// `[q_{(1-c)/2}(T*), q_{(1+c)/2}(T*)]`
///
/// with `q_p` numpy's default percentile: on the sorted `T*`, the value at fractional
/// index `p (B - 1)`, linearly interpolated (arch's `conf_int(method='percentile')`, which
/// `rliable` calls).
///
/// Every call starts a fresh `StdRng` from `seed`, so a call's result depends only on its
/// inputs and the settings, not on earlier calls. (`StdRng`'s stream is fixed within a
/// `rand` version, not across them.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bootstrap {
    /// The number of bootstrap samples `B`, at least 1. `rliable` uses 2000 for profiles
    /// and 50000 for interval estimates.
    pub resamples: usize,
    /// The coverage `c` of the intervals, strictly between 0 and 1.
    pub confidence: f64,
    /// The seed of the resampling.
    pub seed: u64,
}

impl Default for Bootstrap {
    /// 2000 resamples, 95% intervals, seed 0.
    fn default() -> Self {
        Bootstrap {
            resamples: 2000,
            confidence: 0.95,
            seed: 0,
        }
    }
}

impl Bootstrap {
    /// 95% intervals from `resamples` samples drawn from `seed`.
    pub fn new(resamples: usize, seed: u64) -> Self {
        Bootstrap {
            resamples,
            seed,
            ..Bootstrap::default()
        }
    }

    /// The interval of a scalar aggregate of one agent's scores, such as
    /// [`iqm`](super::iqm), [`mean`](super::mean), [`median`](super::median), or a closure
    /// `|s| optimality_gap(s, 1.0)`.
    ///
    /// # Errors
    /// [`StatsError::NoResamples`] or [`StatsError::Confidence`] for invalid settings.
    pub fn interval(
        &self,
        scores: &Scores,
        aggregate: impl Fn(&Scores) -> f64,
    ) -> Result<Interval, StatsError> {
        let intervals = self.estimate(&[scores], |s| vec![aggregate(&s[0])])?;
        Ok(intervals[0])
    }

    /// The intervals of a vector-valued aggregate, one per component, all components
    /// computed on the same bootstrap samples (`rliable`'s `get_interval_estimates` with a
    /// function returning an array).
    ///
    /// # Errors
    /// [`StatsError::NoResamples`] or [`StatsError::Confidence`] for invalid settings.
    ///
    /// # Panics
    /// If `aggregate` returns vectors of different lengths on different samples.
    pub fn intervals(
        &self,
        scores: &Scores,
        aggregate: impl Fn(&Scores) -> Vec<f64>,
    ) -> Result<Vec<Interval>, StatsError> {
        self.estimate(&[scores], |s| aggregate(&s[0]))
    }

    /// [`probability_of_improvement`](super::probability_of_improvement) of X over Y with
    /// its interval; each sample resamples the runs of both agents, independently
    /// (`rliable`'s `StratifiedIndependentBootstrap`).
    ///
    /// # Errors
    /// [`StatsError::TaskMismatch`] when X and Y have different numbers of tasks;
    /// [`StatsError::NoResamples`] or [`StatsError::Confidence`] for invalid settings.
    pub fn probability_of_improvement(
        &self,
        x: &Scores,
        y: &Scores,
    ) -> Result<Interval, StatsError> {
        check_same_tasks(x, y)?;
        let intervals = self.estimate(&[x, y], |s| vec![improvement_unchecked(&s[0], &s[1])])?;
        Ok(intervals[0])
    }

    /// The [`performance_profile`](super::performance_profile) at each threshold of `taus`
    /// with its pointwise interval (`rliable`'s `create_performance_profile`). Every sample's
    /// profile is non-increasing, so the bands `lo` and `hi` are non-increasing in `tau`
    /// too.
    ///
    /// # Errors
    /// [`StatsError::NanThreshold`] for a NaN threshold; [`StatsError::NoResamples`] or
    /// [`StatsError::Confidence`] for invalid settings.
    pub fn performance_profile(
        &self,
        scores: &Scores,
        taus: &[f64],
    ) -> Result<Vec<Interval>, StatsError> {
        check_thresholds(taus)?;
        self.estimate(&[scores], |s| profile_unchecked(&s[0], taus))
    }

    /// The intervals of `statistic`, a vector-valued function of several agents' scores,
    /// each agent resampled independently.
    fn estimate(
        &self,
        samples: &[&Scores],
        statistic: impl Fn(&[Scores]) -> Vec<f64>,
    ) -> Result<Vec<Interval>, StatsError> {
        if self.resamples == 0 {
            return Err(StatsError::NoResamples);
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(StatsError::Confidence(self.confidence));
        }
        let mut resampled: Vec<Scores> = samples.iter().map(|&s| s.clone()).collect();
        let points = statistic(&resampled);
        let mut estimates = vec![Vec::with_capacity(self.resamples); points.len()];
        let mut rng = StdRng::seed_from_u64(self.seed);
        for _ in 0..self.resamples {
            for (original, sample) in samples.iter().zip(&mut resampled) {
                original.resample_into(&mut rng, sample);
            }
            let values = statistic(&resampled);
            assert_eq!(
                values.len(),
                points.len(),
                "the aggregate returned vectors of different lengths"
            );
            for (column, value) in estimates.iter_mut().zip(values) {
                column.push(value);
            }
        }
        let tail = (1.0 - self.confidence) / 2.0;
        Ok(points
            .into_iter()
            .zip(estimates)
            .map(|(point, mut column)| {
                column.sort_unstable_by(f64::total_cmp);
                Interval {
                    point,
                    lo: percentile(&column, tail),
                    hi: percentile(&column, 1.0 - tail),
                }
            })
            .collect())
    }
}

impl Scores {
    /// Overwrites `sample` (of the same shape) with a stratified bootstrap sample of `self`:
    /// for each task, its runs drawn uniformly with replacement.
    fn resample_into(&self, rng: &mut StdRng, sample: &mut Scores) {
        for task in 0..self.tasks {
            for run in 0..self.runs {
                let from = rng.gen_range(0..self.runs);
                sample.values[run * self.tasks + task] = self.values[from * self.tasks + task];
            }
        }
    }
}

/// numpy's default (`linear`) percentile `p` in `[0, 1]` of non-empty sorted values: the
/// value at index `p (len - 1)`, interpolated between its two neighbours.
fn percentile(sorted: &[f64], p: f64) -> f64 {
    let position = p * (sorted.len() - 1) as f64;
    let below = position.floor() as usize;
    let above = (below + 1).min(sorted.len() - 1);
    let t = position - below as f64;
    sorted[below] + t * (sorted[above] - sorted[below])
}

#[cfg(test)]
mod tests {
    use super::super::tests::study;
    use super::super::{iqm, mean, optimality_gap, performance_profile};
    use super::*;

    fn column(values: &[f64]) -> Scores {
        Scores::from_runs(values).unwrap()
    }

    /// `runs x tasks` scores, uniform on `[0, 1)`, from `seed`.
    fn random_scores(runs: usize, tasks: usize, seed: u64) -> Scores {
        let mut rng = StdRng::seed_from_u64(seed);
        let rows: Vec<Vec<f64>> = (0..runs)
            .map(|_| (0..tasks).map(|_| rng.gen::<f64>()).collect())
            .collect();
        Scores::from_rows(&rows).unwrap()
    }

    #[test]
    fn percentile_interpolates_like_numpy() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        // np.percentile(v, [0, 2.5, 50, 97.5, 100]) = [1, 1.1, 3, 4.9, 5].
        let expected = [
            (0.0, 1.0),
            (0.025, 1.1),
            (0.5, 3.0),
            (0.975, 4.9),
            (1.0, 5.0),
        ];
        for (p, want) in expected {
            assert!((percentile(&v, p) - want).abs() < 1e-12, "{p}");
        }
        assert_eq!(percentile(&[7.0], 0.975), 7.0);
        // np.percentile(w, [2.5, 97.5, 50, 16]) from numpy 2.4.6.
        let mut w = [0.3, 0.1, 0.7, 0.2, 0.9, 0.5, 0.45];
        w.sort_unstable_by(f64::total_cmp);
        let expected = [(0.025, 0.115), (0.975, 0.87), (0.5, 0.45), (0.16, 0.196)];
        for (p, want) in expected {
            assert!((percentile(&w, p) - want).abs() < 1e-12, "{p}");
        }
    }

    #[test]
    fn two_runs_give_the_hand_computed_interval() {
        // A resample of runs {0, 1} has mean 0, 1/2 or 1 with probabilities 1/4, 1/2, 1/4:
        // the 2.5% and 97.5% percentiles are 0 and 1.
        let ci = Bootstrap::new(2000, 3)
            .interval(&column(&[0.0, 1.0]), mean)
            .unwrap();
        assert_eq!(
            ci,
            Interval {
                point: 0.5,
                lo: 0.0,
                hi: 1.0
            }
        );
        // A 40% interval keeps the middle value only.
        let narrow = Bootstrap {
            confidence: 0.4,
            ..Bootstrap::new(2000, 3)
        };
        let ci = narrow.interval(&column(&[0.0, 1.0]), mean).unwrap();
        assert_eq!((ci.lo, ci.hi), (0.5, 0.5));
    }

    #[test]
    fn one_run_has_no_spread() {
        let ci = Bootstrap::new(50, 1)
            .interval(&Scores::from_rows(&[[0.3, 0.9]]).unwrap(), mean)
            .unwrap();
        assert!((ci.point - 0.6).abs() < 1e-12);
        assert_eq!((ci.lo, ci.hi), (ci.point, ci.point));
    }

    #[test]
    fn intervals_contain_the_estimate_and_shrink_with_more_runs() {
        let boot = Bootstrap::new(1000, 11);
        let few = boot.interval(&random_scores(10, 2, 5), iqm).unwrap();
        let many = boot.interval(&random_scores(160, 2, 5), iqm).unwrap();
        for ci in [few, many] {
            assert!(ci.contains(ci.point), "{ci:?}");
            assert!(ci.width() > 0.0, "{ci:?}");
        }
        // 16 times the runs: about a quarter of the width.
        assert!(many.width() < 0.5 * few.width(), "{few:?} {many:?}");
        let gap = boot
            .interval(&random_scores(10, 2, 5), |s| optimality_gap(s, 0.8))
            .unwrap();
        assert!(gap.contains(gap.point) && gap.width() > 0.0, "{gap:?}");
    }

    #[test]
    fn agrees_with_a_reference_bootstrap() {
        // rliable's resampling written in numpy 2.4.6 (x[np.random.choice(n, (n, m)),
        // np.arange(m)], 200000 samples, np.percentile(.., [2.5, 97.5])) on `study()`:
        // IQM of X in [0.3336, 0.6255], P(X > Y) in [0.3476, 0.7238]. Independent streams,
        // so equal up to the sampling error of the percentiles (a few thousandths here).
        let (x, y) = study();
        let boot = Bootstrap::new(20_000, 1);
        let near = |a: f64, b: f64| (a - b).abs() < 0.01;
        let ci = boot.interval(&x, iqm).unwrap();
        assert!(near(ci.lo, 0.3336) && near(ci.hi, 0.6255), "{ci:?}");
        let p = boot.probability_of_improvement(&x, &y).unwrap();
        assert!(near(p.lo, 0.3476) && near(p.hi, 0.7238), "{p:?}");
    }

    #[test]
    fn a_seed_fixes_the_result() {
        let scores = random_scores(8, 3, 2);
        let a = Bootstrap::new(300, 42).interval(&scores, iqm).unwrap();
        let b = Bootstrap::new(300, 42).interval(&scores, iqm).unwrap();
        let c = Bootstrap::new(300, 43).interval(&scores, iqm).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.point, c.point);
        assert_ne!((a.lo, a.hi), (c.lo, c.hi));
    }

    #[test]
    fn resampling_stays_within_each_task() {
        // Task 0 scores in {0, 1}, task 1 in {10, 11}: every resample must keep them apart.
        let scores = Scores::from_rows(&[[0.0, 10.0], [1.0, 11.0], [0.0, 11.0]]).unwrap();
        let intervals = Bootstrap::new(500, 9)
            .intervals(&scores, |s| {
                let task0 = s.task(0).all(|v| v <= 1.0);
                let task1 = s.task(1).all(|v| v >= 10.0);
                vec![f64::from(u8::from(task0 && task1)), s.task(0).sum::<f64>()]
            })
            .unwrap();
        assert_eq!((intervals[0].lo, intervals[0].hi), (1.0, 1.0));
        // ... and still resample the runs: task 0's sum varies from 0 to 3.
        assert_eq!(
            (intervals[1].point, intervals[1].lo, intervals[1].hi),
            (1.0, 0.0, 3.0)
        );
    }

    #[test]
    fn improvement_resamples_both_agents() {
        let boot = Bootstrap::new(2000, 4);
        // X has one run, so only resampling Y spreads the estimate: Y's samples {0, 0},
        // {0, 1}, {1, 1} give 1, 1/2, 0.
        let x = column(&[0.5]);
        let y = column(&[0.0, 1.0]);
        let p = boot.probability_of_improvement(&x, &y).unwrap();
        assert_eq!(
            p,
            Interval {
                point: 0.5,
                lo: 0.0,
                hi: 1.0
            }
        );
        let q = boot.probability_of_improvement(&y, &x).unwrap();
        assert_eq!(
            q,
            Interval {
                point: 0.5,
                lo: 0.0,
                hi: 1.0
            }
        );
        // A dominating agent wins in every sample.
        let strong = random_scores(6, 2, 1);
        let weak = Scores::from_rows(&[[-1.0, -1.0], [-2.0, -0.5]]).unwrap();
        let p = boot.probability_of_improvement(&strong, &weak).unwrap();
        assert_eq!(
            p,
            Interval {
                point: 1.0,
                lo: 1.0,
                hi: 1.0
            }
        );
        assert_eq!(
            boot.probability_of_improvement(&strong, &x),
            Err(StatsError::TaskMismatch { x: 2, y: 1 })
        );
    }

    #[test]
    fn improvement_of_overlapping_agents_is_uncertain() {
        let boot = Bootstrap::new(1000, 8);
        let x = random_scores(12, 1, 20);
        let y = random_scores(12, 1, 21);
        let p = boot.probability_of_improvement(&x, &y).unwrap();
        assert!(p.contains(p.point) && p.lo < 0.5 && p.hi > 0.5, "{p:?}");
        assert!(p.lo >= 0.0 && p.hi <= 1.0, "{p:?}");
    }

    #[test]
    fn profile_bands_are_non_increasing_and_around_the_profile() {
        let scores = random_scores(10, 3, 6);
        let taus: Vec<f64> = (0..=20).map(|i| f64::from(i) / 20.0).collect();
        let profile = Bootstrap::new(500, 2)
            .performance_profile(&scores, &taus)
            .unwrap();
        let points: Vec<f64> = profile.iter().map(|i| i.point).collect();
        assert_eq!(points, performance_profile(&scores, &taus).unwrap());
        assert_eq!((points[0], points[20]), (1.0, 0.0));
        for pair in profile.windows(2) {
            assert!(pair[1].point <= pair[0].point, "{pair:?}");
            assert!(pair[1].lo <= pair[0].lo, "{pair:?}");
            assert!(pair[1].hi <= pair[0].hi, "{pair:?}");
        }
        for ci in &profile {
            assert!(
                ci.contains(ci.point) && ci.lo >= 0.0 && ci.hi <= 1.0,
                "{ci:?}"
            );
        }
        assert!(profile.iter().any(|ci| ci.width() > 0.0));
    }

    #[test]
    fn invalid_settings_are_refused() {
        let s = column(&[1.0, 2.0]);
        let zero = Bootstrap::new(0, 0);
        assert_eq!(zero.interval(&s, mean), Err(StatsError::NoResamples));
        for confidence in [0.0, 1.0, f64::NAN, 95.0] {
            let boot = Bootstrap {
                confidence,
                ..Bootstrap::default()
            };
            assert!(matches!(
                boot.interval(&s, mean),
                Err(StatsError::Confidence(_))
            ));
        }
        assert_eq!(
            Bootstrap::default().performance_profile(&s, &[f64::NAN]),
            Err(StatsError::NanThreshold { index: 0 })
        );
    }

    #[test]
    #[should_panic(expected = "different lengths")]
    fn a_vector_aggregate_must_keep_its_length() {
        let s = column(&[1.0, 2.0, 3.0]);
        let _ = Bootstrap::new(10, 0)
            .intervals(&s, |s| vec![0.0; s.task(0).filter(|&v| v > 1.5).count()]);
    }
}
