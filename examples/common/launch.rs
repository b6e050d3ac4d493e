//! Where this process stands in a training run: the whole run, or (built with the `mpi`
//! feature and started by `mpirun -n K`) one of the run's `K` workers, each stepping
//! `num_envs / K` of its environments ([`Trainer::new_worker`]).
//!
//! Worker 0, the leader, owns the run directory: it locks and prepares it, writes the
//! checkpoints and logs, and evaluates; the others read the checkpoint to resume from.
//!
//! [`Trainer::new_worker`]: symrl::ppo::Trainer::new_worker

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::error::Error;
use std::ops::Range;
use symrl::workers::{Single, Workers};

/// This process's place in a run.
pub struct Launch {
    workers: Option<Box<dyn Workers>>,
    rank: usize,
    count: usize,
}

impl Launch {
    /// The whole run in this process.
    pub fn single() -> Self {
        Self::of(Box::new(Single))
    }

    fn of(workers: Box<dyn Workers>) -> Self {
        Launch {
            rank: workers.rank(),
            count: workers.count(),
            workers: Some(workers),
        }
    }

    /// One of the MPI processes that `mpirun` (OpenMPI) or `mpiexec` (MPICH) started, when
    /// this program was built with the `mpi` feature and started so; the whole run otherwise.
    ///
    /// # Errors
    /// When MPI cannot be initialised.
    pub fn this_process() -> Result<Self, Box<dyn Error>> {
        #[cfg(feature = "mpi")]
        if ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"]
            .iter()
            .any(|v| std::env::var_os(v).is_some())
        {
            return Ok(Self::of(Box::new(symrl::workers::Mpi::init()?)));
        }
        Ok(Self::single())
    }

    /// Whether this process is worker 0, which owns the run directory.
    pub fn is_leader(&self) -> bool {
        self.rank == 0
    }

    /// The number of workers.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The global indices of this worker's environments among the run's `num_envs`.
    ///
    /// # Errors
    /// When the workers do not divide `num_envs`.
    pub fn envs(&self, num_envs: usize) -> Result<Range<usize>, Box<dyn Error>> {
        if !num_envs.is_multiple_of(self.count) {
            return Err(format!(
                "num_envs ({num_envs}) must be a multiple of the number of MPI processes ({}): \
                 each steps num_envs / processes environments",
                self.count
            )
            .into());
        }
        let local = num_envs / self.count;
        Ok(self.rank * local..(self.rank + 1) * local)
    }

    /// Runs `prepare` on the leader alone and gives every worker what `share` takes of its
    /// result (the leader's is `Some`); the other workers wait for the leader, and fail
    /// with its error when it fails.
    ///
    /// # Errors
    /// The leader's error, or a failed exchange.
    pub fn lead<T, S>(
        &mut self,
        prepare: impl FnOnce() -> Result<T, Box<dyn Error>>,
        share: impl FnOnce(&T) -> S,
    ) -> Result<(Option<T>, S), Box<dyn Error>>
    where
        S: Serialize + DeserializeOwned,
    {
        let workers = self
            .workers
            .as_mut()
            .ok_or("the workers were handed over")?;
        if self.count == 1 {
            let prepared = prepare()?;
            let shared = share(&prepared);
            return Ok((Some(prepared), shared));
        }
        let (prepared, message) = if self.rank == 0 {
            match prepare() {
                Ok(p) => {
                    let shared: Result<S, String> = Ok(share(&p));
                    (Some(p), serde_json::to_vec(&shared)?)
                }
                Err(e) => (None, serde_json::to_vec(&Err::<S, _>(e.to_string()))?),
            }
        } else {
            (None, Vec::new())
        };
        let parts = workers.gather(&message)?;
        let shared: Result<S, String> = serde_json::from_slice(&parts[0])?;
        match shared {
            Ok(s) => Ok((prepared, s)),
            Err(e) if self.rank == 0 => Err(e.into()),
            Err(e) => Err(format!("worker 0 failed: {e}").into()),
        }
    }

    /// The workers, for the trainer.
    ///
    /// # Panics
    /// When called twice.
    pub fn workers(&mut self) -> Box<dyn Workers> {
        self.workers
            .take()
            .expect("the workers are handed over once")
    }
}
