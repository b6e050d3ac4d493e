//! The code the example programs share, as a library of the workspace's root package
//! (`symrl_examples`): the classic-control programs' command line, runs and studies
//! (`cartpole`, `pendulum`), rliable's figures and the sharding of studies into job-array
//! tasks (also used by `uav_cpp`), and a run's place among MPI
//! processes (`launch`), and which program wrote a run (`programs`). It serves the examples only and is not published.

pub mod classic_run;
pub mod classic_study;
pub mod classic_train;
pub mod launch;
pub mod memory;
pub mod programs;
pub mod rliable_plots;
pub mod shard;
