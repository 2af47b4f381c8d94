//! The lockstep simulator and what every run leaves behind: the per-step
//! record, run folders, `summary.json` and the plots.

pub mod decide;
pub mod desk;
pub mod lockstep;
pub mod nearest;
pub mod observe;
pub mod plots;
pub mod record;
pub mod recorded;
pub mod run_folder;
pub mod summary;
