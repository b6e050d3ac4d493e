//! Reproducible test values for the unit tests of the kernels.

/// `n` values in `[-1, 1)` from a fixed sequence, different for each `seed`.
pub(crate) fn values(n: usize, seed: usize) -> Vec<f64> {
    (0..n)
        .map(|i| ((i * 7919 + seed * 104_729) % 2001) as f64 / 1000.0 - 1.0)
        .collect()
}
