//! The code the example programs share, as a library of the workspace's root package
//! (`symrl_examples`): the classic-control programs' command line, runs and studies
//! (`cartpole`, `pendulum`), and what `uav_cpp` shares with them: rliable's figures, the
//! sharding of studies into job-array tasks, a study's directories and options
//! (`study_dir`), the checks of what a report reads from a run (`run_check`), budgets in
//! whole rollouts (`budget`), a run's place among MPI processes (`launch`), the memory a
//! run may use (`memory`) and which program wrote a run (`programs`). It serves the
//! examples only and is not published.

pub mod budget;
pub mod classic_cli;
pub mod classic_run;
pub mod classic_study;
pub mod classic_train;
pub mod launch;
pub mod memory;
pub mod programs;
pub mod rliable_plots;
pub mod run_check;
pub mod shard;
pub mod study_dir;
