//! A study split into the tasks of a job array: `--shard I/N` trains and evaluates only the
//! runs of shard `I` of `N`, and `--report-only` writes the report of whatever has
//! finished.
//!
//! The partition is fixed: the study's runs in the order it trains them (seed by seed, in
//! each seed the agents or arms in their order) are numbered from 0, and run `k` belongs
//! to shard `k mod N`. Every shard of a study must be given the same study arguments (a
//! shard given others is refused: [`crate::study_dir::pin_options`]); the shards then share
//! no run, so they need no lock between them.

use std::fmt;
use std::str::FromStr;

/// The study options of a job array: which shard this process trains, or none but the
/// report.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct Sharding {
    /// Train and evaluate only shard I of N of the study's runs, as one task of a job
    /// array (Slurm: `--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`): run k of the
    /// study's order (seed by seed, the agents in order) belongs to shard k mod N. The
    /// shard that finds every run finished writes the report.
    #[arg(long, value_name = "I/N", conflicts_with = "report_only")]
    pub shard: Option<Shard>,
    /// Train nothing: write the report of the runs that have finished, naming the runs
    /// that are missing (the report job after a job array's shards).
    #[arg(long)]
    pub report_only: bool,
}

impl Sharding {
    /// Whether this process trains run `k` of the study's order.
    pub fn trains(&self, k: usize) -> bool {
        !self.report_only && self.shard.is_none_or(|s| s.holds(k))
    }
}

/// Shard `index` of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    index: usize,
    count: usize,
}

impl Shard {
    /// Whether run `k` of the study's order belongs to this shard.
    pub fn holds(self, k: usize) -> bool {
        k % self.count == self.index
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let form = || format!("`{s}` is not I/N (shard I of N, 0 <= I < N, such as 0/4)");
        let (index, count) = s.split_once('/').ok_or_else(form)?;
        let (Ok(index), Ok(count)) = (index.parse::<usize>(), count.parse::<usize>()) else {
            return Err(form());
        };
        if count == 0 {
            return Err(format!("`{s}`: the number of shards N must be at least 1"));
        }
        if index >= count {
            return Err(format!(
                "`{s}`: shards are numbered 0 to {} (I < N)",
                count - 1
            ));
        }
        Ok(Shard { index, count })
    }
}
