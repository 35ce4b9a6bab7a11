//! Where sound goes: the output trait, and the output that goes nowhere.

use super::*;

/// One piece of a sentence handed to an output: a clip, or the silence that stands for a missing one.
#[derive(Debug, Clone)]
pub struct Segment {
    pub key: String,
    pub samples: Arc<[f32]>,
    /// True for the silence of a phrase without a clip.
    pub silent: bool,
}

/// What an output says of itself, for the window.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputStatus {
    pub ok: bool,
    pub detail: String,
}

/// Where sound goes.
pub trait AudioOutput: Send {
    /// Starts a sentence (its segments one after the other) at session time `now`.
    fn play(&mut self, now: Duration, segments: &[Segment]);
    /// Starts the feedback beep at once, over whatever is playing.
    fn beep(&mut self, now: Duration);
    /// 0 (mute) to 1 (full).
    fn set_volume(&mut self, volume: f32);
    /// Stops every sentence still playing.
    fn silence(&mut self, now: Duration);
    fn status(&self) -> OutputStatus;
}

/// No sound card: nothing is heard, the session keeps the clips' timing.
#[derive(Debug, Clone)]
pub struct NullOutput {
    pub reason: String,
}

impl AudioOutput for NullOutput {
    fn play(&mut self, _now: Duration, _segments: &[Segment]) {}
    fn beep(&mut self, _now: Duration) {}
    fn set_volume(&mut self, _volume: f32) {}
    fn silence(&mut self, _now: Duration) {}
    fn status(&self) -> OutputStatus {
        OutputStatus {
            ok: false,
            detail: format!("silent: {}", self.reason),
        }
    }
}
