//! The paper's statistics, with no recording in sight: the accumulators the Monte Carlo and the reading of
//! recorded sessions share (`summary.rs`), the comparison of two groups (`mann_whitney.rs`), paired answers
//! before and after (`paired.rs`) and the tail probabilities they all use (`distributions.rs`). Reading
//! them from recordings is `timeline::stats`.

pub mod anova;
pub mod distributions;
mod mann_whitney;
pub mod paired;
pub mod questionnaire;
mod row_cache;
mod summary;

pub use anova::{TwoWay, two_way_type2};
pub use mann_whitney::{GroupComparison, MannWhitney, compare_groups, mann_whitney};
pub use paired::{McNemar, SignedRank, signed_rank};
pub use summary::*;
