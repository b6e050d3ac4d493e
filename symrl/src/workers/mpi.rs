//! Workers as MPI processes (`mpirun -n K`), through the `mpi` crate.

use super::{WorkerError, Workers};
use ::mpi::collective::SystemOperation;
use ::mpi::datatype::PartitionMut;
use ::mpi::environment::{Threading, Universe};
use ::mpi::topology::SimpleCommunicator;
use ::mpi::traits::{Communicator, CommunicatorCollectives};
use ::mpi::Count;

/// This process as one worker of the MPI world (every process `mpirun` started). Made
/// once per process with [`Mpi::init`]; MPI is finalised when it is dropped.
///
/// MPI's default error handler ends the whole job when a collective fails, and `mpirun`
/// stops every process when one dies, so a worker that is killed stops the run; resume it
/// from its last checkpoint.
pub struct Mpi {
    // Held for its drop, which finalises MPI.
    _universe: Universe,
    rank: usize,
    count: usize,
}

impl std::fmt::Debug for Mpi {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mpi")
            .field("rank", &self.rank)
            .field("count", &self.count)
            .finish()
    }
}

impl Mpi {
    /// Initialises MPI (calls made from one thread at a time).
    ///
    /// # Errors
    /// When MPI was initialised before in this process.
    pub fn init() -> Result<Mpi, WorkerError> {
        let (universe, _) = ::mpi::initialize_with_threading(Threading::Serialized)
            .ok_or_else(|| WorkerError::Disagree("MPI was initialised before".into()))?;
        let world = universe.world();
        Ok(Mpi {
            rank: world.rank() as usize,
            count: world.size() as usize,
            _universe: universe,
        })
    }

    fn world(&self) -> SimpleCommunicator {
        SimpleCommunicator::world()
    }
}

impl Workers for Mpi {
    fn rank(&self) -> usize {
        self.rank
    }

    fn count(&self) -> usize {
        self.count
    }

    fn gather(&mut self, bytes: &[u8]) -> Result<Vec<Vec<u8>>, WorkerError> {
        let world = self.world();
        let mut counts: Vec<Count> = vec![0; self.count];
        world.all_gather_into(&(bytes.len() as Count), &mut counts[..]);
        let displs: Vec<Count> = counts
            .iter()
            .scan(0, |at, &c| {
                let d = *at;
                *at += c;
                Some(d)
            })
            .collect();
        let total = counts.iter().map(|&c| c as usize).sum();
        let mut all = vec![0u8; total];
        {
            let mut parts = PartitionMut::new(&mut all[..], &counts[..], &displs[..]);
            world.all_gather_varcount_into(bytes, &mut parts);
        }
        Ok(counts
            .iter()
            .zip(&displs)
            .map(|(&c, &d)| all[d as usize..(d + c) as usize].to_vec())
            .collect())
    }

    fn sum_f32(&mut self, values: &mut [f32]) -> Result<(), WorkerError> {
        let send = values.to_vec();
        self.world()
            .all_reduce_into(&send[..], values, SystemOperation::sum());
        Ok(())
    }

    fn sum_f64(&mut self, values: &mut [f64]) -> Result<(), WorkerError> {
        let send = values.to_vec();
        self.world()
            .all_reduce_into(&send[..], values, SystemOperation::sum());
        Ok(())
    }
}
