//! What a session is asked and what it answers: the commands (from the window, the button box, a driver or
//! a script), the notices that tell the runner what to do next, and the one error a session returns.

use std::time::Duration;

use crate::game::{Decision, Feedback, Input};
use crate::timeline::Supervision;

/// What a driver, a simulated child or the window asks of a session.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// An input for the game (feedback, completions, pause, ...).
    Game(Input),
    /// The next guess will be this toy instead of the learner's choice.
    Override(usize),
    /// The true toys at the locations (for the current round), when known.
    SetPlacement(Vec<usize>),
    Note(String),
    Bookmark(String),
    /// Stop the robot at once and latch: nothing moves, speaks or counts until [`Command::ReleaseStop`] and then
    /// a Resume (`Command::Game(Input::Resume)`), which brings Kaspar to rest gently and takes up the trial.
    Stop,
    /// A person lets go of the stop: the robot stays still and the game paused until Resume.
    ReleaseStop,
    /// After the rest motion of a resume: the game takes up what the stop interrupted, unless another stop came
    /// meanwhile (its `epoch` then no longer counts).
    TakeUp {
        epoch: u64,
    },
    /// The idle health check of the robot's buses.
    CheckParts,
    /// Try to bring lost parts back (the driver repeats it while one is lost).
    RetryParts,
    /// Move to a named pose by hand.
    Pose(String),
    /// A gesture's later step (a keyframe: its pose and the time to reach it), cancelled by any stop since
    /// the gesture began (`epoch`).
    GestureStep {
        epoch: u64,
        pose: String,
        move_s: Option<f64>,
    },
    /// The Body panel: a joint moved, the joints read, a limb freed or taken back, a pose captured, poses and
    /// gestures put into the body, a preview or a save to record.
    Body(BodyRequest),
    /// Play a gesture by hand.
    Gesture(String),
    /// Say a sentence by hand (Wizard-of-Oz); the game does not wait for it.
    Say(Vec<crate::config::Utterance>),
    /// Play a sound clip by hand.
    Sound(String),
    /// Undo the last accepted press: the learner and the game return to their state before it.
    Undo,
    /// Supervised mode: let the proposed guess go (a countdown's go carries its token).
    Go {
        token: Option<u64>,
    },
    /// Supervised mode: stop the countdown; the guess waits for a go (or an override).
    Veto,
    SetSupervision(Supervision),
    /// A press that a part already knows must not count (a bounce): recorded as ignored, never applied.
    PressIgnored {
        value: Feedback,
        source: crate::game::FeedbackSource,
        reason: String,
    },
    /// A part's message for the timeline (a box connected, a malformed report).
    PartWarning {
        part: super::Part,
        message: String,
    },
    /// A part connected or lost, for the timeline (the IrisTK broker's client reports it so).
    PartStatus {
        part: super::Part,
        connected: bool,
        detail: String,
    },
    /// The loudness of Kaspar's voice, 0 to 1.
    SetVolume(f32),
    /// Lip-sync: open the mouth this much (0 to 1), if the sentence `token` is still the one being said.
    Mouth {
        token: u64,
        open: f32,
    },
    /// A command from a remote peer (an IrisTK module, any later network path), named by `source`. It may
    /// stop, pause, resume a pause, press and ask for gestures and poses, but never restart after a stop:
    /// that is the console's alone, and a remote Resume then is refused, recorded with its source.
    Remote {
        source: String,
        command: Box<Command>,
    },
    /// Fault injection for the tests of the safety paths (debug builds only): the runner's thread
    /// blocks or panics as if the session did (the session itself never sees it).
    #[cfg(debug_assertions)]
    InjectFault(InjectedFault),
}

/// What the Body panel asks of the session's body.
#[derive(Debug, Clone, PartialEq)]
pub enum BodyRequest {
    /// One joint to `deg` (clamped to its range by the gate, at a quarter of its speed limit).
    MoveJoint { joint: String, deg: f64 },
    /// Every joint's present position read back (the panel's live readback; not recorded).
    ReadJoints,
    /// Torque off for these joints (for the researcher's hand), or back on through the gentle path.
    Free { joints: Vec<String>, free: bool },
    /// Every readable joint read into a pose of this name (put into the body and recorded).
    Capture { pose: String },
    /// Poses and gestures made or changed in the panel, put into the body the session plays.
    Install {
        poses: std::collections::BTreeMap<String, crate::body::Pose>,
        gestures: std::collections::BTreeMap<String, Vec<crate::body::GestureStep>>,
    },
    /// A gesture was previewed on the simulated Kaspar (recorded).
    Previewed { gesture: String },
    /// The body was saved to its file (recorded).
    Saved {
        file: String,
        poses: Vec<String>,
        gestures: Vec<String>,
    },
}

/// A fault a test injects into the session's thread.
#[cfg(debug_assertions)]
#[derive(Debug, Clone, PartialEq)]
pub enum InjectedFault {
    Block(Duration),
    Panic,
}

impl Command {
    /// True for the commands that change nothing a window shows (the mouth's lip-sync steps).
    pub fn is_quiet(&self) -> bool {
        matches!(self, Command::Mouth { .. } | Command::CheckParts)
    }
}

/// What the window shows as "next".
#[derive(Debug, Clone, PartialEq)]
pub struct NextGuess {
    pub location: usize,
    pub decision: Decision,
    /// The probabilities it was drawn from.
    pub p: Vec<f64>,
    /// The exact sentence Kaspar will say.
    pub sentence: Vec<crate::config::Utterance>,
    /// Waiting for the researcher's go (supervised mode).
    pub awaiting_go: bool,
}

/// What a session tells its driver after each command.
#[derive(Debug, Clone, PartialEq)]
pub enum Notice {
    /// Give this command back after this delay (an action's completion, a gesture's next step).
    After {
        delay: Duration,
        command: Command,
    },
    /// A part is lost: Kaspar waits; the driver should send [`Command::RetryParts`] from time to time.
    PartLost {
        part: super::Part,
        reason: String,
    },
    /// Supervised mode: a proposed guess waits; with a countdown, send `Go { token }` after it.
    AwaitingGo {
        countdown: Option<Duration>,
        token: u64,
    },
    /// Kaspar waits for the children's press on this guess.
    AwaitingFeedback {
        location: usize,
        guess: usize,
    },
    AwaitingSwap,
    AwaitingPointTeaching {
        location: usize,
    },
    Finished {
        reason: String,
    },
}

/// The recorder failed: the session cannot go on without losing data. Its message says the cause once, in
/// words a researcher can act on (a full disk, a file-size limit), so it is not also given as a source.
#[derive(Debug, thiserror::Error)]
#[error("recording the session failed: {}", crate::files::io_reason(.0))]
pub struct RecordError(pub std::io::Error);

impl From<std::io::Error> for RecordError {
    fn from(e: std::io::Error) -> Self {
        RecordError(e)
    }
}
