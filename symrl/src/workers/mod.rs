//! The workers of one data-parallel training run and what they exchange.
//!
//! A run split over `K` workers steps `num_envs / K` environments in each worker and, for
//! every minibatch, computes the gradients of the worker's share of it; the workers then sum
//! their gradients ([`Workers::sum_f32`]) and apply the same optimiser step, so the weights
//! stay identical everywhere. [`Trainer::new_worker`](crate::ppo::Trainer::new_worker)
//! trains one worker; [`Single`] is the one-process run every other constructor uses.
//!
//! Three transports implement [`Workers`]:
//! - [`Single`]: one worker, every exchange is the identity;
//! - [`Threads`]: `K` workers in one process (threads), for tests and for a machine's cores;
//! - `Mpi` (cargo feature `mpi`): one worker per MPI process, as `mpirun -n K` starts them,
//!   summing with `MPI_Allreduce`.

mod threads;

#[cfg(feature = "mpi")]
mod mpi;

#[cfg(feature = "mpi")]
pub use self::mpi::Mpi;
pub use threads::Threads;

/// Why an exchange between workers failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WorkerError {
    /// Another worker stopped (it returned, panicked or was killed) before the exchange.
    #[error("worker {rank} of {count} cannot exchange with the others: a worker has stopped")]
    Stopped {
        /// This worker's rank.
        rank: usize,
        /// The number of workers.
        count: usize,
    },
    /// The workers disagree where they must agree.
    #[error("the workers disagree: {0}")]
    Disagree(String),
}

/// The collective operations of the workers of one run. Every worker calls the same
/// operations in the same order; each call returns once every worker has made it.
///
/// Only [`gather`](Workers::gather) is required; the sums are built on it (adding the
/// workers' values in rank order, so that every worker gets the same bits), and a transport
/// with a native all-reduce overrides them.
pub trait Workers: Send + Sync {
    /// This worker's rank, `0..count()`.
    fn rank(&self) -> usize;

    /// The number of workers.
    fn count(&self) -> usize;

    /// Every worker's `bytes`, in rank order (an all-gather).
    ///
    /// # Errors
    /// When a worker has stopped.
    fn gather(&mut self, bytes: &[u8]) -> Result<Vec<Vec<u8>>, WorkerError>;

    /// Replaces `values` by their element-wise sum over the workers (an all-reduce). Every
    /// worker must pass as many values.
    ///
    /// # Errors
    /// When a worker has stopped, or the workers passed different lengths.
    fn sum_f32(&mut self, values: &mut [f32]) -> Result<(), WorkerError> {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let all = self.gather(&bytes)?;
        sum_into(values, &all, f32::from_le_bytes)
    }

    /// As [`sum_f32`](Workers::sum_f32), for `f64`.
    ///
    /// # Errors
    /// As [`sum_f32`](Workers::sum_f32).
    fn sum_f64(&mut self, values: &mut [f64]) -> Result<(), WorkerError> {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let all = self.gather(&bytes)?;
        sum_into(values, &all, f64::from_le_bytes)
    }
}

/// `values` replaced by the sum, in rank order, of the workers' little-endian `parts`.
fn sum_into<T, const W: usize>(
    values: &mut [T],
    parts: &[Vec<u8>],
    read: fn([u8; W]) -> T,
) -> Result<(), WorkerError>
where
    T: Copy + std::ops::Add<Output = T>,
{
    if let Some(bad) = parts.iter().position(|p| p.len() != values.len() * W) {
        return Err(WorkerError::Disagree(format!(
            "worker {bad} summed {} values where this worker summed {}",
            parts[bad].len() / W,
            values.len()
        )));
    }
    for (i, v) in values.iter_mut().enumerate() {
        let at = |p: &Vec<u8>| read(p[i * W..(i + 1) * W].try_into().expect("W bytes"));
        let mut sum = at(&parts[0]);
        for p in &parts[1..] {
            sum = sum + at(p);
        }
        *v = sum;
    }
    Ok(())
}

/// The run in one process: one worker, every exchange the identity.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Single;

impl Workers for Single {
    fn rank(&self) -> usize {
        0
    }

    fn count(&self) -> usize {
        1
    }

    fn gather(&mut self, bytes: &[u8]) -> Result<Vec<Vec<u8>>, WorkerError> {
        Ok(vec![bytes.to_vec()])
    }

    fn sum_f32(&mut self, _: &mut [f32]) -> Result<(), WorkerError> {
        Ok(())
    }

    fn sum_f64(&mut self, _: &mut [f64]) -> Result<(), WorkerError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_add_in_rank_order_and_refuse_other_lengths() {
        let parts = vec![
            [1.0f32, 2.0].iter().flat_map(|v| v.to_le_bytes()).collect(),
            [0.5f32, -4.0]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect(),
        ];
        let mut values = [0.0f32; 2];
        sum_into(&mut values, &parts, f32::from_le_bytes).unwrap();
        assert_eq!(values, [1.5, -2.0]);
        let mut three = [0.0f32; 3];
        let err = sum_into(&mut three, &parts, f32::from_le_bytes).unwrap_err();
        assert!(
            err.to_string().contains("worker 0 summed 2 values"),
            "{err}"
        );
    }
}
