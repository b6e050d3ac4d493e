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

/// What an MPI launcher (`mpirun`, `mpiexec`, `srun`) told this process through its
/// environment.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MpiLauncher {
    /// The variable that says so, with its value (`OMPI_COMM_WORLD_SIZE=2`).
    variable: String,
    /// The number of processes, when the launcher says.
    size: Option<usize>,
    /// This process's rank, when the launcher says.
    rank: Option<usize>,
}

impl MpiLauncher {
    /// The variables of the process count (OpenMPI, then MPICH and Slurm's PMI).
    const SIZES: [&'static str; 2] = ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"];
    /// The variables of the rank (OpenMPI, MPICH's PMI, PMIx).
    const RANKS: [&'static str; 3] = ["OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK"];

    /// The launcher `var` (the environment, by name) tells of, if any.
    pub fn from_env(var: impl Fn(&str) -> Option<String>) -> Option<Self> {
        let first = |names: &[&'static str]| {
            names
                .iter()
                .find_map(|&name| var(name).map(|value| (name, value)))
        };
        let (size, rank) = (first(&Self::SIZES), first(&Self::RANKS));
        let (name, value) = size.clone().or(rank.clone())?;
        Some(MpiLauncher {
            variable: format!("{name}={value}"),
            size: size.and_then(|(_, v)| v.trim().parse().ok()),
            rank: rank.and_then(|(_, v)| v.trim().parse().ok()),
        })
    }

    /// Whether this process is one of several (a size above 1, or a rank above 0).
    pub fn several(&self) -> bool {
        self.size.is_some_and(|n| n > 1) || self.rank.is_some_and(|r| r > 0)
    }

    /// The refusal of a build without the `mpi` feature.
    pub fn without_mpi(&self) -> String {
        let processes = match self.size {
            Some(n) => format!("as one of {n} processes"),
            None => "as one of several processes".to_owned(),
        };
        format!(
            "this program was built without the `mpi` feature, but an MPI launcher started \
             it {processes} ({}); each would train the whole run alone: rebuild with \
             `--features mpi`, or start one process without mpirun",
            self.variable
        )
    }
}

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
    /// When MPI cannot be initialised; in a build without the `mpi` feature, when an MPI
    /// launcher started this process as one of several (each would train the whole run
    /// alone, into the same directory).
    pub fn this_process() -> Result<Self, Box<dyn Error>> {
        let launched = MpiLauncher::from_env(|name| std::env::var(name).ok());
        #[cfg(feature = "mpi")]
        if launched.is_some() {
            return Ok(Self::of(Box::new(symrl::workers::Mpi::init()?)));
        }
        #[cfg(not(feature = "mpi"))]
        if let Some(launcher) = launched.filter(MpiLauncher::several) {
            return Err(launcher.without_mpi().into());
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

#[cfg(test)]
mod tests {
    use super::*;

    fn launcher(vars: &[(&str, &str)]) -> Option<MpiLauncher> {
        MpiLauncher::from_env(|name| {
            vars.iter()
                .find(|(n, _)| *n == name)
                .map(|(_, v)| v.to_string())
        })
    }

    #[test]
    fn the_launchers_variables_say_how_many_processes_there_are() {
        assert_eq!(launcher(&[]), None);
        let two = launcher(&[("OMPI_COMM_WORLD_SIZE", "2"), ("OMPI_COMM_WORLD_RANK", "0")]);
        assert!(two.as_ref().is_some_and(MpiLauncher::several));
        let one = launcher(&[("PMI_SIZE", "1"), ("PMI_RANK", "0")]).unwrap();
        assert!(!one.several());
        // PMIx names the rank alone; a rank above 0 is one of several.
        assert!(launcher(&[("PMIX_RANK", "3")]).unwrap().several());
        let message = two.unwrap().without_mpi();
        assert!(
            message.contains("without the `mpi` feature")
                && message.contains("as one of 2 processes (OMPI_COMM_WORLD_SIZE=2)"),
            "{message}"
        );
    }
}
