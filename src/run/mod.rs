//! Running sessions in time: the clocks (real, sped up, simulated: `clock.rs`), the driver loop that feeds a
//! session its commands and timed follow-ups, and the scripted or simulated children (`driver.rs`); the one
//! queue of timed commands (`queue.rs`); the robot's set-up (`setup.rs`); a whole session without a window
//! (`headless.rs`) and the console's session thread (`live/`).

pub mod bench;
pub mod camera;
pub mod claim;
pub mod clock;
pub mod devices;
pub mod driver;
pub mod headless;
pub mod live;
pub mod preview;
pub mod queue;
pub mod runner;
pub mod setup;

use std::path::PathBuf;

/// Why a session could not start, or how its recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error(transparent)]
    Body(#[from] crate::robot::body::BodyError),
    #[error(transparent)]
    Simulator(#[from] crate::robot::sim::SimError),
    #[error(transparent)]
    Script(#[from] driver::ScriptError),
    /// The `--wav` file cannot be written (refused by the output guard, or its folder is missing).
    #[error("--wav")]
    Wav(#[source] crate::files::OutputError),
    #[error(transparent)]
    WavWrite(#[from] crate::audio::WavError),
    /// The recording's path is refused by the output guard (an existing file, a side file's name, a link).
    #[error("the recording")]
    Out(#[source] crate::files::OutputError),
    /// No bus of a real robot answered, and nobody is there to plug the adapter in.
    #[error("the robot cannot be reached: {0}")]
    Unreachable(String),
    #[error("creating the timeline {}", path.display())]
    CreateTimeline {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Writing the recording failed part way.
    #[error("recording to {}", path.display())]
    Recording {
        path: PathBuf,
        #[source]
        source: crate::session::RecordError,
    },
    #[error("starting the session thread")]
    Thread(#[source] std::io::Error),
    /// A study's group could not be claimed for this session (another session runs it).
    #[error("starting a session of the study")]
    Claim(#[from] crate::run::claim::ClaimError),
}
