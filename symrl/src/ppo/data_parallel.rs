//! What the workers of a data-parallel run share: the split of the environments, each
//! worker's part of a minibatch, the rollout's moments over every worker, gradients summed
//! over the workers, and the check that the weights stayed identical.
//!
//! With one worker ([`Single`](crate::workers::Single)) every exchange is the identity and
//! the run is the one-process run.

use crate::optim::for_each_gradient;
use crate::workers::{WorkerError, Workers};
use dfdx::nn::tensor_collection::{
    RecursiveWalker, TensorCollection, TensorOptions, TensorVisitor, ViewTensorRef,
};
use dfdx::prelude::*;

/// The environments of one worker: `local` of the run's `total`, from global index
/// `first`. A rollout of the run is step-major over the global environments (sample
/// `t * total + env`); each worker holds its environments' samples, step-major too.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct EnvShare {
    first: usize,
    local: usize,
    total: usize,
}

impl EnvShare {
    /// The share of worker `rank` of `count` in `total` environments (`count` divides
    /// `total`).
    pub(super) fn new(rank: usize, count: usize, total: usize) -> Self {
        let local = total / count;
        EnvShare {
            first: rank * local,
            local,
            total,
        }
    }

    /// The global index of the first local environment.
    pub(super) fn first(&self) -> usize {
        self.first
    }

    /// This worker's index of the run's sample `global`, when this worker holds it.
    pub(super) fn local_sample(&self, global: usize) -> Option<usize> {
        let (t, env) = (global / self.total, global % self.total);
        (self.first..self.first + self.local)
            .contains(&env)
            .then(|| t * self.local + env - self.first)
    }
}

/// Shifts and scales `values` (this worker's part of the run's) to the mean 0 and standard
/// deviation 1 of every worker's values together.
pub(super) fn normalize(values: &mut [f32], workers: &mut dyn Workers) -> Result<(), WorkerError> {
    let [n, mean, var] = moments(values.iter().map(|&v| f64::from(v)), workers)?;
    let (mean, std) = (mean as f32, var.sqrt() as f32);
    if n > 0.0 {
        for v in values.iter_mut() {
            *v = (*v - mean) / (std + 1e-8);
        }
    }
    Ok(())
}

/// `1 - Var(returns - values) / Var(returns)` over every worker's samples (CleanRL's
/// `explained_variance`), in `f64`; `None` when the returns are constant.
pub(super) fn explained_variance(
    values: &[f32],
    returns: &[f32],
    workers: &mut dyn Workers,
) -> Result<Option<f32>, WorkerError> {
    let [_, _, of_returns] = moments(returns.iter().map(|&r| f64::from(r)), workers)?;
    let residuals = returns
        .iter()
        .zip(values)
        .map(|(&r, &v)| f64::from(r) - f64::from(v));
    let [_, _, of_residuals] = moments(residuals, workers)?;
    Ok((of_returns > 0.0).then(|| (1.0 - of_residuals / of_returns) as f32))
}

/// The count, mean and population variance of every worker's `xs` (two passes).
fn moments(
    xs: impl Iterator<Item = f64> + Clone,
    workers: &mut dyn Workers,
) -> Result<[f64; 3], WorkerError> {
    let mut sums = [0.0, 0.0];
    for x in xs.clone() {
        sums[0] += 1.0;
        sums[1] += x;
    }
    workers.sum_f64(&mut sums)?;
    let n = sums[0].max(1.0);
    let mean = sums[1] / n;
    let mut squares = [xs.map(|x| (x - mean).powi(2)).sum::<f64>()];
    workers.sum_f64(&mut squares)?;
    Ok([sums[0], mean, squares[0] / n])
}

/// Replaces the gradients of `model`'s trained tensors in `grads` by their sums over the
/// workers; returns the bytes this worker summed.
pub(super) fn sum_gradients<M: TensorCollection<f32, Cpu>>(
    model: &M,
    grads: &mut Gradients<f32, Cpu>,
    workers: &mut dyn Workers,
) -> Result<u64, WorkerError> {
    let mut flat = Vec::new();
    for_each_gradient(model, grads, |g| flat.extend_from_slice(g));
    workers.sum_f32(&mut flat)?;
    let mut at = 0;
    for_each_gradient(model, grads, |g| {
        g.copy_from_slice(&flat[at..at + g.len()]);
        at += g.len();
    });
    Ok(4 * flat.len() as u64)
}

/// Where [`weights_hash`] starts (FNV-1a's offset basis).
pub(super) const HASH_START: u64 = 0xcbf2_9ce4_8422_2325;

/// `hash` (FNV-1a) continued over the bits of every tensor of `model`, trained or not.
pub(super) fn weights_hash<M: TensorCollection<f32, Cpu>>(model: &M, hash: u64) -> u64 {
    struct Hash(u64);
    impl TensorVisitor<f32, Cpu> for Hash {
        type Viewer = ViewTensorRef;
        type Err = <Cpu as HasErr>::Err;
        type E2 = f32;
        type D2 = Cpu;

        fn visit<S: Shape>(
            &mut self,
            _: TensorOptions<S, f32, Cpu>,
            t: &Tensor<S, f32, Cpu>,
        ) -> Result<Option<Tensor<S, f32, Cpu>>, Self::Err> {
            for v in t.as_vec() {
                for b in v.to_bits().to_le_bytes() {
                    self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
                }
            }
            Ok(None)
        }
    }
    let mut h = Hash(hash);
    M::iter_tensors(&mut RecursiveWalker {
        m: model,
        f: &mut h,
    })
    .expect("the CPU device does not fail");
    h.0
}

/// Checks that every worker's weights hash to `hash` after `iteration`.
pub(super) fn check_same_weights(
    hash: u64,
    iteration: u64,
    workers: &mut dyn Workers,
) -> Result<(), WorkerError> {
    let hashes: Vec<u64> = workers
        .gather(&hash.to_le_bytes())?
        .into_iter()
        .map(|b| u64::from_le_bytes(b.try_into().unwrap_or_default()))
        .collect();
    match hashes.iter().position(|&h| h != hashes[0]) {
        None => Ok(()),
        Some(rank) => Err(WorkerError::Disagree(format!(
            "after iteration {iteration} the weights of worker {rank} (hash {:016x}) differ from \
             worker 0's ({:016x}): the workers no longer train the same networks",
            hashes[rank], hashes[0]
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::workers::Single;

    #[test]
    fn explained_variance_as_cleanrl_computes_it() {
        let w = &mut Single;
        let returns = [1.0, 2.0, 3.0, 6.0];
        assert_eq!(explained_variance(&returns, &returns, w), Ok(Some(1.0)));
        assert_eq!(explained_variance(&[0.0; 4], &returns, w), Ok(Some(0.0)));
        // Residuals (0, 1, 0, -1): variance 0.5 of the returns' 3.5.
        let values = [1.0, 1.0, 3.0, 7.0];
        let ev = explained_variance(&values, &returns, w).unwrap().unwrap();
        assert!((ev - (1.0 - 0.5 / 3.5)).abs() < 1e-6, "{ev}");
        assert_eq!(explained_variance(&values, &[2.0; 4], w), Ok(None));
    }

    #[test]
    fn shares_split_each_step_by_environment() {
        // 6 environments over 3 workers: worker 1 holds environments 2 and 3.
        let share = EnvShare::new(1, 3, 6);
        assert_eq!(share.first(), 2);
        let held: Vec<(usize, usize)> = (0..12)
            .filter_map(|g| share.local_sample(g).map(|l| (g, l)))
            .collect();
        assert_eq!(held, [(2, 0), (3, 1), (8, 2), (9, 3)]);
    }

    #[test]
    fn normalized_values_have_mean_zero_and_unit_spread() {
        let mut v = [1.0f32, 2.0, 3.0, 6.0];
        normalize(&mut v, &mut Single).unwrap();
        let mean = v.iter().sum::<f32>() / 4.0;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / 4.0;
        assert!(
            mean.abs() < 1e-6 && (var - 1.0).abs() < 1e-5,
            "{mean} {var}"
        );
    }
}
