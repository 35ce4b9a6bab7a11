//! The narrow interfaces through which a session moves Kaspar and makes it speak, with the simulated parts
//! that estimate durations from the configuration when no hardware or audio is attached.

use std::time::Duration;

use crate::config::{Config, PacingConfig, Utterance};

/// A part that failed: which one and why, for the researcher and the timeline.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{part}: {message}")]
pub struct PartError {
    pub part: String,
    pub message: String,
}

impl PartError {
    pub fn new(part: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            part: part.into(),
            message: message.into(),
        }
    }
}

/// Kaspar's body. Each call starts a motion and returns how long it will take.
pub trait Body: Send {
    /// Point at a location (0-based).
    fn point(&mut self, location: usize) -> Result<Duration, PartError>;
    /// Starts a gesture; returns its later steps (poses) with their delays from now.
    fn gesture(&mut self, _name: &str) -> Result<Vec<(Duration, String)>, PartError> {
        Ok(Vec::new())
    }
    /// Moves to a named pose (a gesture's later step, or a pose triggered by hand).
    fn pose(&mut self, _name: &str) -> Result<Duration, PartError> {
        Ok(Duration::ZERO)
    }
    /// Stop at once (torque off or hold the rest pose, as the body configures).
    fn stop(&mut self) -> Result<(), PartError>;
    /// Tries to bring lost buses back; true when everything is connected.
    fn reconnect(&mut self) -> Result<bool, PartError> {
        Ok(true)
    }
    /// Warnings since the last call (clamped targets, silent servos).
    fn take_warnings(&mut self) -> Vec<String> {
        Vec::new()
    }
    /// Torque off (release) or on for the arm the children move in the pointing-teaching step.
    fn release_pointing_arm(&mut self, _release: bool) -> Result<(), PartError> {
        Ok(())
    }
    /// The pointing arm's present joint positions (degrees).
    fn read_pointing_arm(&mut self) -> Result<Vec<(String, f64)>, PartError> {
        Ok(Vec::new())
    }
    /// Keeps a taught pointing pose for a location.
    fn store_pointing_pose(&mut self, _location: usize, _pose: &[(String, f64)]) {}
    /// A short description for the status line.
    fn describe(&self) -> String;
}

/// Kaspar's voice. Each call starts playback and returns how long it will take.
pub trait Voice: Send {
    fn say(&mut self, sentence: &[Utterance]) -> Result<Duration, PartError>;
    fn play(&mut self, key: &str) -> Result<Duration, PartError>;
    /// The short confirmation beep of an accepted press.
    fn beep(&mut self) -> Result<(), PartError>;
    fn describe(&self) -> String;
}

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(s.max(0.0))
}

/// A body that only takes time: each pointing motion lasts `pacing.point_s`.
#[derive(Debug, Clone)]
pub struct TimedBody {
    pacing: PacingConfig,
    pub stopped: bool,
    pub pointed: Vec<usize>,
}

impl TimedBody {
    pub fn new(config: &Config) -> Self {
        Self {
            pacing: config.pacing.clone(),
            stopped: false,
            pointed: Vec::new(),
        }
    }
}

impl Body for TimedBody {
    fn point(&mut self, location: usize) -> Result<Duration, PartError> {
        self.pointed.push(location);
        Ok(secs(self.pacing.point_s))
    }

    fn stop(&mut self) -> Result<(), PartError> {
        self.stopped = true;
        Ok(())
    }

    fn describe(&self) -> String {
        "timed body (no servos)".into()
    }
}

/// A voice that plays nothing: a sentence lasts as long as the pacing estimate for its text.
#[derive(Debug, Clone)]
pub struct SilentVoice {
    config: Config,
}

impl SilentVoice {
    pub fn new(config: &Config) -> Self {
        Self {
            config: config.clone(),
        }
    }
}

impl Voice for SilentVoice {
    fn say(&mut self, sentence: &[Utterance]) -> Result<Duration, PartError> {
        Ok(secs(self.config.speech_duration_s(sentence)))
    }

    fn play(&mut self, _key: &str) -> Result<Duration, PartError> {
        Ok(secs(self.config.pacing.sound_s))
    }

    fn beep(&mut self) -> Result<(), PartError> {
        Ok(())
    }

    fn describe(&self) -> String {
        "silent (no audio output)".into()
    }
}
