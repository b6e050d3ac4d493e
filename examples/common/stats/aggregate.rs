//! Point estimates over score matrices, as `rliable/metrics.py` and the profiles of
//! `rliable/library.py` define them.

use super::{Scores, StatsError};

/// The arithmetic mean of a non-empty slice.
fn average(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// The mean score of each task over its runs.
fn task_means(scores: &Scores) -> Vec<f64> {
    (0..scores.tasks())
        .map(|m| scores.task(m).sum::<f64>() / scores.runs() as f64)
        .collect()
}

/// The interquartile mean (IQM) of all run-task scores, `rliable`'s `aggregate_iqm`:
/// `scipy.stats.trim_mean(scores, 0.25, axis=None)`.
///
/// With the `N = runs * tasks` scores sorted, `x_(1) <= ... <= x_(N)`, and `k = ⌊N / 4⌋`
/// (scipy cuts `int(0.25 * N)` from each end):
///
/// `IQM = 1 / (N - 2k) * Σ_{i = k+1}^{N-k} x_(i)`
///
/// So 1 to 3 scores are averaged whole, 5 scores keep the middle 3, 6 the middle 4, 8 the
/// middle 4.
pub fn iqm(scores: &Scores) -> f64 {
    let mut sorted = scores.values().to_vec();
    sorted.sort_unstable_by(f64::total_cmp);
    let cut = sorted.len() / 4;
    average(&sorted[cut..sorted.len() - cut])
}

/// The mean over tasks of the task means, `rliable`'s `aggregate_mean`:
///
/// `mean = 1 / M * Σ_m (1 / N * Σ_n x_{n,m})`
///
/// for `N` runs and `M` tasks (the mean of all run-task scores).
pub fn mean(scores: &Scores) -> f64 {
    average(&task_means(scores))
}

/// The median over tasks of the task means, `rliable`'s `aggregate_median`:
///
/// `median = median_m (1 / N * Σ_n x_{n,m})`
///
/// with numpy's median (the mean of the two middle values for an even number of tasks).
/// For a single task this is the mean of its runs, not their median.
pub fn median(scores: &Scores) -> f64 {
    let mut means = task_means(scores);
    means.sort_unstable_by(f64::total_cmp);
    let half = means.len() / 2;
    if means.len() % 2 == 1 {
        means[half]
    } else {
        (means[half - 1] + means[half]) / 2.0
    }
}

/// The optimality gap at `gamma`, `rliable`'s `aggregate_optimality_gap`: how far the
/// scores fall short of `gamma` on average, scores above `gamma` counting as `gamma`:
///
/// `gap = gamma - 1 / (N M) * Σ_{n,m} min(x_{n,m}, gamma)`
///
/// Lower is better; `gamma` is usually the normalised score of a solved task (1).
pub fn optimality_gap(scores: &Scores, gamma: f64) -> f64 {
    let clipped: Vec<f64> = scores.values().iter().map(|&x| x.min(gamma)).collect();
    gamma - average(&clipped)
}

/// The probability that agent X scores higher than agent Y on a task, averaged over tasks,
/// `rliable`'s `probability_of_improvement`.
///
/// On task `m`, with X's runs `x_1..x_{N_x}` and Y's runs `y_1..y_{N_y}`, it is the
/// Mann-Whitney U statistic of X normalised by the number of pairs, ties counting one half:
///
/// `P_m(X > Y) = 1 / (N_x N_y) * Σ_i Σ_j ( [x_i > y_j] + 1/2 [x_i = y_j] )`
///
/// and `P(X > Y) = 1 / M * Σ_m P_m(X > Y)`. The agents may have different numbers of runs.
/// `P(X > Y) + P(Y > X) = 1`, and an agent against itself gives exactly 1/2 (the case
/// `rliable` special-cases).
///
/// # Errors
/// [`StatsError::TaskMismatch`] when X and Y have different numbers of tasks.
pub fn probability_of_improvement(x: &Scores, y: &Scores) -> Result<f64, StatsError> {
    check_same_tasks(x, y)?;
    Ok(improvement_unchecked(x, y))
}

/// Refuses two agents evaluated on different numbers of tasks.
pub(super) fn check_same_tasks(x: &Scores, y: &Scores) -> Result<(), StatsError> {
    if x.tasks() == y.tasks() {
        Ok(())
    } else {
        Err(StatsError::TaskMismatch {
            x: x.tasks(),
            y: y.tasks(),
        })
    }
}

/// [`probability_of_improvement`] of two agents known to share their tasks.
pub(super) fn improvement_unchecked(x: &Scores, y: &Scores) -> f64 {
    let per_task: Vec<f64> = (0..x.tasks())
        .map(|m| {
            let mut ys: Vec<f64> = y.task(m).collect();
            ys.sort_unstable_by(f64::total_cmp);
            // For each x_i: the y_j below it win, the y_j equal to it tie.
            let wins: f64 = x
                .task(m)
                .map(|xi| {
                    let below = ys.partition_point(|&yj| yj < xi);
                    let not_above = ys.partition_point(|&yj| yj <= xi);
                    below as f64 + 0.5 * (not_above - below) as f64
                })
                .sum();
            wins / (x.runs() * y.runs()) as f64
        })
        .collect();
    average(&per_task)
}

/// The performance profile (score distribution) at each threshold `tau`, `rliable`'s
/// `run_score_deviation`: the fraction of all run-task scores strictly above `tau`,
///
/// `F(tau) = 1 / (N M) * Σ_{n,m} [x_{n,m} > tau]`
///
/// one value per threshold, in the order given. `F` is non-increasing in `tau`.
///
/// # Errors
/// [`StatsError::NanThreshold`] for a NaN threshold (infinite ones are allowed).
pub fn performance_profile(scores: &Scores, taus: &[f64]) -> Result<Vec<f64>, StatsError> {
    check_thresholds(taus)?;
    Ok(profile_unchecked(scores, taus))
}

/// Refuses NaN thresholds.
pub(super) fn check_thresholds(taus: &[f64]) -> Result<(), StatsError> {
    match taus.iter().position(|t| t.is_nan()) {
        Some(index) => Err(StatsError::NanThreshold { index }),
        None => Ok(()),
    }
}

/// [`performance_profile`] at thresholds known not to be NaN.
pub(super) fn profile_unchecked(scores: &Scores, taus: &[f64]) -> Vec<f64> {
    let mut sorted = scores.values().to_vec();
    sorted.sort_unstable_by(f64::total_cmp);
    let n = sorted.len() as f64;
    taus.iter()
        .map(|&tau| {
            let not_above = sorted.partition_point(|&x| x <= tau);
            (sorted.len() - not_above) as f64 / n
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::tests::study;
    use super::*;

    fn column(values: &[f64]) -> Scores {
        Scores::from_runs(values).unwrap()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn iqm_cuts_a_quarter_rounded_down_from_each_end() {
        // n < 4: nothing cut, the plain mean.
        assert!(close(iqm(&column(&[5.0])), 5.0));
        assert!(close(iqm(&column(&[1.0, 100.0])), 50.5));
        assert!(close(iqm(&column(&[3.0, 0.0, 30.0])), 11.0));
        // n = 4: one cut from each end: (2 + 3) / 2.
        assert!(close(iqm(&column(&[4.0, 1.0, 3.0, 2.0])), 2.5));
        // n = 5: one cut: sorted 1 2 3 10 100, (2 + 3 + 10) / 3.
        assert!(close(iqm(&column(&[10.0, 1.0, 2.0, 3.0, 100.0])), 5.0));
        // n = 6: one cut: (2 + 3 + 4 + 5) / 4.
        assert!(close(iqm(&column(&[600.0, 2.0, 3.0, 4.0, 5.0, -9.0])), 3.5));
        // n = 7: one cut: (1 + 2 + 3 + 4 + 5) / 5.
        assert!(close(
            iqm(&column(&[70.0, 5.0, 4.0, 3.0, 2.0, 1.0, 0.0])),
            3.0
        ));
        // n = 8: two cut: (2 + 3 + 4 + 5) / 4, the outliers ignored.
        let eight = [-1e6, 0.0, 2.0, 3.0, 4.0, 5.0, 7.0, 1e6];
        assert!(close(iqm(&column(&eight)), 3.5));
        // n = 9: two cut: (2 + 3 + 4 + 5 + 6) / 5.
        let nine = [9.0, 8.0, 7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0];
        assert!(close(iqm(&column(&nine)), 5.0));
    }

    #[test]
    fn iqm_pools_all_runs_and_tasks() {
        // 2 runs x 3 tasks, six scores: sorted 0 1 2 4 8 50, one cut: (1 + 2 + 4 + 8) / 4.
        let s = Scores::from_rows(&[[8.0, 0.0, 2.0], [1.0, 50.0, 4.0]]).unwrap();
        assert!(close(iqm(&s), 3.75));
    }

    #[test]
    fn mean_and_median_are_over_task_means() {
        // Task means 1, 5, 3 (runs 2): mean 3, median 3.
        let s = Scores::from_rows(&[[0.0, 4.0, 3.0], [2.0, 6.0, 3.0]]).unwrap();
        assert!(close(mean(&s), 3.0));
        assert!(close(median(&s), 3.0));
        // Task means 1, 10, 2, 4: median (2 + 4) / 2.
        let s = Scores::from_rows(&[[1.0, 10.0, 2.0, 4.0]]).unwrap();
        assert!(close(median(&s), 3.0));
        assert!(close(mean(&s), 4.25));
        // One task: the median is the mean of its runs, like rliable's.
        assert!(close(median(&column(&[0.0, 0.0, 9.0])), 3.0));
    }

    #[test]
    fn optimality_gap_clips_at_gamma() {
        // min(x, 1): 0.5 1 1 0, mean 0.625.
        let s = column(&[0.5, 1.5, 1.0, 0.0]);
        assert!(close(optimality_gap(&s, 1.0), 0.375));
        assert!(close(optimality_gap(&s, 2.0), 2.0 - 0.75));
    }

    #[test]
    fn improvement_counts_ties_as_half() {
        // x 1 2 3 against y 2 2 4: x=1 wins 0; x=2 ties 2 (1); x=3 wins 2. 3 of 9 pairs.
        let x = column(&[1.0, 2.0, 3.0]);
        let y = column(&[2.0, 4.0, 2.0]);
        assert!(close(
            probability_of_improvement(&x, &y).unwrap(),
            1.0 / 3.0
        ));
        assert!(close(
            probability_of_improvement(&y, &x).unwrap(),
            2.0 / 3.0
        ));
        // All tied: one half.
        let c = column(&[1.0, 1.0]);
        assert!(close(
            probability_of_improvement(&c, &column(&[1.0])).unwrap(),
            0.5
        ));
        // Against itself: one half, whatever the scores.
        assert!(close(probability_of_improvement(&x, &x).unwrap(), 0.5));
    }

    #[test]
    fn improvement_averages_tasks_and_allows_other_run_counts() {
        // Task 0: x 1 2 3 against y 2 4: x=1 wins 0, x=2 ties 1 (0.5), x=3 wins 1: 1.5 of
        // 6 pairs. Task 1: x 5 5 5 beats y 1 4 on all 6 pairs.
        let x = Scores::from_rows(&[[1.0, 5.0], [2.0, 5.0], [3.0, 5.0]]).unwrap();
        let y = Scores::from_rows(&[[2.0, 1.0], [4.0, 4.0]]).unwrap();
        let p = probability_of_improvement(&x, &y).unwrap();
        assert!(close(p, (0.25 + 1.0) / 2.0));
        assert!(close(p + probability_of_improvement(&y, &x).unwrap(), 1.0));
        let one_task = column(&[1.0]);
        assert_eq!(
            probability_of_improvement(&x, &one_task),
            Err(StatsError::TaskMismatch { x: 2, y: 1 })
        );
    }

    #[test]
    fn matches_rliable_on_a_study_with_ties() {
        // The values of rliable's definitions on `study()`, from numpy 2.4.6 and scipy
        // 1.17.1: trim_mean(x, 0.25, axis=None), np.mean / np.median of the task means,
        // 0.6 - np.mean(np.minimum(x, 0.6)), mannwhitneyu(.., alternative='greater')
        // / (n_x n_y) averaged over tasks, np.mean(x > tau).
        let (x, y) = study();
        let near = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(near(iqm(&x), 0.481_818_181_818_181_87));
        assert!(near(iqm(&y), 0.422_222_222_222_222_2));
        assert!(near(mean(&x), 0.480_476_190_476_190_45));
        assert!(near(median(&x), 0.468_571_428_571_428_6));
        assert!(near(optimality_gap(&x, 0.6), 0.186_190_476_190_476_18));
        let p = probability_of_improvement(&x, &y).unwrap();
        assert!(near(p, 0.538_095_238_095_238_1));
        assert!(near(
            probability_of_improvement(&y, &x).unwrap(),
            0.461_904_761_904_761_9
        ));
        let taus = [0.0, 0.1, 0.4, 0.5, 0.62, 0.9, 1.0];
        let want = [21.0, 18.0, 12.0, 8.0, 6.0, 2.0, 0.0].map(|k| k / 21.0);
        let got = performance_profile(&x, &taus).unwrap();
        for (g, w) in got.iter().zip(want) {
            assert!(near(*g, w), "{got:?}");
        }
    }

    #[test]
    fn profile_counts_scores_strictly_above() {
        let s = Scores::from_rows(&[[0.0, 0.5], [0.5, 1.0]]).unwrap();
        let taus = [-1.0, 0.0, 0.25, 0.5, 0.99, 1.0, f64::INFINITY];
        let f = performance_profile(&s, &taus).unwrap();
        assert_eq!(f, [1.0, 0.75, 0.75, 0.25, 0.25, 0.0, 0.0]);
        assert_eq!(
            performance_profile(&s, &[0.0, f64::NAN]),
            Err(StatsError::NanThreshold { index: 1 })
        );
    }
}
