//! The paper's statistics, with no recording in sight: the accumulators the Monte Carlo and the reading of
//! recorded sessions share (`summary.rs`), and the comparison of two groups (`mann_whitney.rs`). Reading
//! them from recordings is `timeline::stats`.

mod mann_whitney;
mod summary;

pub use mann_whitney::{MannWhitney, compare_groups, mann_whitney};
pub use summary::*;
