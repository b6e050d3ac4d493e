//! Every exchange between the workers of a data-parallel run, behind one seam: the split
//! of the environments, every worker's values gathered in rank order (observations for the
//! normaliser, rewards, finished and running episodes, the weights' hash), sums (gradients,
//! statistics) and the rollout's moments over every worker.
//!
//! One encoding serves every gather (JSON, whose floats round-trip exactly) and one error
//! every failure ([`WorkerError`]). With one worker ([`Single`](crate::workers::Single))
//! every exchange is the identity: nothing is encoded or sent, and the run is the
//! one-process run.

use super::policy::ActorCritic;
use crate::model::Network;
use crate::optim::for_each_gradient;
use crate::visit::{each_tensor, EachTensor};
use crate::workers::{WorkerError, Workers};
use dfdx::nn::tensor_collection::TensorCollection;
use dfdx::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::time::Instant;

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

/// The exchanges of one worker with the others, timed, with the bytes of gradients summed.
pub(super) struct Exchange {
    workers: Box<dyn Workers>,
    share: EnvShare,
    /// Gradient bytes summed and seconds spent exchanging since [`Exchange::restart`].
    counters: (u64, f64),
}

impl Exchange {
    /// The exchanges of `workers` in a run of `num_envs` environments (`workers.count()`
    /// divides it).
    pub(super) fn new(workers: Box<dyn Workers>, num_envs: usize) -> Self {
        let share = EnvShare::new(workers.rank(), workers.count(), num_envs);
        Exchange {
            workers,
            share,
            counters: (0, 0.0),
        }
    }

    /// This worker's rank.
    pub(super) fn rank(&self) -> usize {
        self.workers.rank()
    }

    /// The number of workers.
    pub(super) fn count(&self) -> usize {
        self.workers.count()
    }

    /// This worker's environments.
    pub(super) fn share(&self) -> EnvShare {
        self.share
    }

    /// Starts counting afresh (at the start of an iteration).
    pub(super) fn restart(&mut self) {
        self.counters = (0, 0.0);
    }

    /// The gradient bytes summed and the seconds spent exchanging since the last
    /// [`restart`](Self::restart).
    pub(super) fn counters(&self) -> (u64, f64) {
        self.counters
    }

    /// Runs `f` on the workers, timed.
    fn timed<T>(
        &mut self,
        f: impl FnOnce(&mut dyn Workers) -> Result<T, WorkerError>,
    ) -> Result<T, WorkerError> {
        let started = Instant::now();
        let result = f(self.workers.as_mut());
        self.counters.1 += started.elapsed().as_secs_f64();
        result
    }

    /// Every worker's `mine`, in rank order; `[mine]` in one process.
    ///
    /// # Errors
    /// When a worker has stopped, or sent something that does not read as a `T` (`what`
    /// names it).
    pub(super) fn gather<T: Serialize + DeserializeOwned>(
        &mut self,
        what: &str,
        mine: T,
    ) -> Result<Vec<T>, WorkerError> {
        if self.count() == 1 {
            return Ok(vec![mine]);
        }
        let bytes = serde_json::to_vec(&mine).map_err(|e| {
            WorkerError::Disagree(format!("this worker cannot encode its {what}: {e}"))
        })?;
        let parts = self.timed(|w| w.gather(&bytes))?;
        parts
            .iter()
            .enumerate()
            .map(|(rank, part)| {
                serde_json::from_slice(part).map_err(|e| {
                    WorkerError::Disagree(format!("worker {rank} sent unreadable {what}: {e}"))
                })
            })
            .collect()
    }

    /// Replaces `values` by their sums over the workers.
    pub(super) fn sum_f32(&mut self, values: &mut [f32]) -> Result<(), WorkerError> {
        self.timed(|w| w.sum_f32(values))
    }

    /// Replaces `values` by their sums over the workers.
    pub(super) fn sum_f64(&mut self, values: &mut [f64]) -> Result<(), WorkerError> {
        self.timed(|w| w.sum_f64(values))
    }

    /// Shifts and scales `values` (this worker's part of the run's) to the mean 0 and
    /// standard deviation 1 of every worker's values together.
    pub(super) fn normalize(&mut self, values: &mut [f32]) -> Result<(), WorkerError> {
        let [n, mean, var] = self.moments(values.iter().map(|&v| f64::from(v)))?;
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
        &mut self,
        values: &[f32],
        returns: &[f32],
    ) -> Result<Option<f32>, WorkerError> {
        let [_, _, of_returns] = self.moments(returns.iter().map(|&r| f64::from(r)))?;
        let residuals = returns
            .iter()
            .zip(values)
            .map(|(&r, &v)| f64::from(r) - f64::from(v));
        let [_, _, of_residuals] = self.moments(residuals)?;
        Ok((of_returns > 0.0).then(|| (1.0 - of_residuals / of_returns) as f32))
    }

    /// The count, mean and population variance of every worker's `xs` (two passes).
    fn moments(&mut self, xs: impl Iterator<Item = f64> + Clone) -> Result<[f64; 3], WorkerError> {
        let mut sums = [0.0, 0.0];
        for x in xs.clone() {
            sums[0] += 1.0;
            sums[1] += x;
        }
        self.sum_f64(&mut sums)?;
        let n = sums[0].max(1.0);
        let mean = sums[1] / n;
        let mut squares = [xs.map(|x| (x - mean).powi(2)).sum::<f64>()];
        self.sum_f64(&mut squares)?;
        Ok([sums[0], mean, squares[0] / n])
    }

    /// Replaces the gradients of `model`'s trained tensors in `grads` by their sums over
    /// the workers (nothing to do in one process).
    pub(super) fn sum_gradients<M: TensorCollection<f32, Cpu>>(
        &mut self,
        model: &M,
        grads: &mut Gradients<f32, Cpu>,
    ) -> Result<(), WorkerError> {
        if self.count() == 1 {
            return Ok(());
        }
        let mut flat = Vec::new();
        for_each_gradient(model, grads, |g| flat.extend_from_slice(g));
        self.sum_f32(&mut flat)?;
        let mut at = 0;
        for_each_gradient(model, grads, |g| {
            g.copy_from_slice(&flat[at..at + g.len()]);
            at += g.len();
        });
        self.counters.0 += 4 * flat.len() as u64;
        Ok(())
    }

    /// Checks that every worker's networks hold the same weights after `iteration`
    /// (nothing to check in one process).
    pub(super) fn check_weights<N, C>(
        &mut self,
        nets: &ActorCritic<N, C>,
        iteration: u64,
    ) -> Result<(), WorkerError>
    where
        N: Network,
        C: Network,
    {
        if self.count() == 1 {
            return Ok(());
        }
        let hash = weights_hash(&nets.critic, weights_hash(&nets.actor, HASH_START));
        let hashes = self.gather("weights' hash", hash)?;
        match hashes.iter().position(|&h| h != hashes[0]) {
            None => Ok(()),
            Some(rank) => Err(WorkerError::Disagree(format!(
                "after iteration {iteration} the weights of worker {rank} (hash {:016x}) differ \
                 from worker 0's ({:016x}): the workers no longer train the same networks",
                hashes[rank], hashes[0]
            ))),
        }
    }
}

/// Where [`weights_hash`] starts (FNV-1a's offset basis).
const HASH_START: u64 = 0xcbf2_9ce4_8422_2325;

/// `hash` (FNV-1a) continued over the bits of every tensor of `model`, trained or not.
fn weights_hash<M: TensorCollection<f32, Cpu>>(model: &M, hash: u64) -> u64 {
    struct Hash(u64);
    impl EachTensor for Hash {
        fn tensor<S: Shape>(&mut self, _: bool, t: &Tensor<S, f32, Cpu>) -> Result<(), CpuError> {
            for v in t.as_vec() {
                for b in v.to_bits().to_le_bytes() {
                    self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
                }
            }
            Ok(())
        }
    }
    let mut h = Hash(hash);
    each_tensor(model, &mut h);
    h.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::workers::Single;

    fn single() -> Exchange {
        Exchange::new(Box::new(Single), 4)
    }

    #[test]
    fn explained_variance_as_cleanrl_computes_it() {
        let w = &mut single();
        let returns = [1.0, 2.0, 3.0, 6.0];
        assert_eq!(w.explained_variance(&returns, &returns), Ok(Some(1.0)));
        assert_eq!(w.explained_variance(&[0.0; 4], &returns), Ok(Some(0.0)));
        // Residuals (0, 1, 0, -1): variance 0.5 of the returns' 3.5.
        let values = [1.0, 1.0, 3.0, 7.0];
        let ev = w.explained_variance(&values, &returns).unwrap().unwrap();
        assert!((ev - (1.0 - 0.5 / 3.5)).abs() < 1e-6, "{ev}");
        assert_eq!(w.explained_variance(&values, &[2.0; 4]), Ok(None));
    }

    #[test]
    fn one_process_gathers_itself_and_threads_gather_in_rank_order() {
        assert_eq!(
            single().gather("values", vec![1.5, 2.0]),
            Ok(vec![vec![1.5, 2.0]])
        );
        let gathered = std::thread::scope(|scope| {
            let handles: Vec<_> = crate::workers::Threads::team(3)
                .into_iter()
                .map(|w| {
                    scope.spawn(move || {
                        let mut exchange = Exchange::new(Box::new(w), 6);
                        let rank = exchange.rank();
                        exchange.gather("ranks", (rank, 0.1 * rank as f64))
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap())
                .collect::<Vec<_>>()
        });
        for got in gathered {
            assert_eq!(got, Ok(vec![(0, 0.0), (1, 0.1), (2, 0.2)]));
        }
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
        single().normalize(&mut v).unwrap();
        let mean = v.iter().sum::<f32>() / 4.0;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / 4.0;
        assert!(
            mean.abs() < 1e-6 && (var - 1.0).abs() < 1e-5,
            "{mean} {var}"
        );
    }
}
