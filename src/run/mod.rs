//! Running sessions in time: the clocks (real, sped up, simulated), the driver loop that feeds a session its
//! commands and timed follow-ups, and the scripted or simulated children.

pub mod driver;
pub mod queue;
