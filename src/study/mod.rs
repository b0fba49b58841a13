//! Studies: many runs, not one. [`sweep`] (parameter sweeps on all cores,
//! sharded across machines), [`cohort`] (the paper's human experiment as a
//! virtual cohort with paired t-tests), [`report`] (every quantitative claim
//! of the paper next to the testbed's figure).

pub mod cohort;
pub mod param;
pub mod plots;
pub mod report;
pub mod sensitivity;
pub mod stats;
pub mod sweep;

pub use param::Param;

/// A thread pool of `jobs` threads (0: one per core) for a study's runs.
pub fn pool(jobs: usize) -> Result<rayon::ThreadPool, crate::error::Error> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| crate::error::Error::Usage(format!("--jobs {jobs}: {e}")))
}
