//! The command line's names for the library's choices: clap's `ValueEnum` lives here, in the binary, and
//! each choice converts to the library's own type (whose match then names every case).

use kaspar_teach::audio::AudioChoice;
use kaspar_teach::config::Preset;
use kaspar_teach::run::headless::Children;
use kaspar_teach::run::setup::RobotChoice;

/// Which body `headless` (and the window) drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum RobotArg {
    /// A simulated Kaspar started in-process on pseudo-terminals, driven through the real serial driver.
    #[default]
    Sim,
    /// A Dynamixel Protocol 1.0 bus on --port.
    Dynamixel1,
    /// A Dynamixel Protocol 2.0 bus on --port.
    Dynamixel2,
    /// A HerkuleX bus on --port.
    Herkulex,
    /// No servos at all: motions only take time.
    None,
}

impl From<RobotArg> for RobotChoice {
    fn from(a: RobotArg) -> Self {
        match a {
            RobotArg::Sim => RobotChoice::Sim,
            RobotArg::Dynamixel1 => RobotChoice::Dynamixel1,
            RobotArg::Dynamixel2 => RobotChoice::Dynamixel2,
            RobotArg::Herkulex => RobotChoice::Herkulex,
            RobotArg::None => RobotChoice::None,
        }
    }
}

/// Who presses the buttons in a headless run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ChildrenArg {
    /// Simulated children who answer every guess.
    #[default]
    Sim,
    /// Nobody simulated: the session waits for presses from the IrisTK broker.
    None,
}

impl From<ChildrenArg> for Children {
    fn from(a: ChildrenArg) -> Self {
        match a {
            ChildrenArg::Sim => Children::Sim,
            ChildrenArg::None => Children::None,
        }
    }
}

/// Where a session's sound goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AudioArg {
    /// The sound card (a machine without one runs silently and says so).
    Device,
    /// Nothing is played; sentences keep the clips' lengths.
    None,
    /// No clips at all: sentences are timed from their text.
    Text,
}

impl From<AudioArg> for AudioChoice {
    fn from(a: AudioArg) -> Self {
        match a {
            AudioArg::Device => AudioChoice::Device,
            AudioArg::None => AudioChoice::None,
            AudioArg::Text => AudioChoice::Text,
        }
    }
}

/// Learner presets: the study's parameters and the fast and slow learners the paper names as future work.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PresetArg {
    Study,
    Fast,
    Slow,
}

impl From<PresetArg> for Preset {
    fn from(a: PresetArg) -> Self {
        match a {
            PresetArg::Study => Preset::Study,
            PresetArg::Fast => Preset::Fast,
            PresetArg::Slow => Preset::Slow,
        }
    }
}
