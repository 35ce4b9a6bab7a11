//! Running sessions in time: the clocks (real, sped up, simulated), the driver loop that feeds a session its
//! commands and timed follow-ups, and the scripted or simulated children (`driver.rs`); the one queue of timed
//! commands (`queue.rs`); a whole session without a window (`headless.rs`) and the console's session thread
//! (`live.rs`).

pub mod driver;
pub mod headless;
pub mod live;
pub mod queue;
