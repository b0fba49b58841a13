//! Studies: many runs, not one. [`sweep`] (parameter sweeps on all cores,
//! sharded across machines), [`cohort`] (the paper's human experiment as a
//! virtual cohort with paired t-tests), [`report`] (every quantitative claim
//! of the paper next to the testbed's figure).

pub mod cohort;
pub mod param;
pub mod plots;
pub mod report;
pub mod stats;
pub mod sweep;

pub use cohort::CohortSpec;
pub use param::Param;
