//! The recorded session format, version 3: a header line, then one event per line, all RON.
//!
//! Version 3 adds the header's `study` (the study, arm and settings a session was run under, and the
//! operator's deviations from them); older files read with `study: None`.
//!
//! Numbers a researcher reads (round, problem, location, trial) are 1-based here; toys are named. Version 2
//! writes a trial's feedback and outcome as their enums (`feedback: Green`, `outcome: Solved`); version 1
//! wrote `feedback: 1` (or -1) and `outcome: "Solved"`, and is still read.

use serde::{Deserialize, Serialize};

use crate::config::{Config, Utterance};
use crate::game::{Feedback, FeedbackSource};

pub const FORMAT_NAME: &str = "kaspar-teach timeline";
pub const FORMAT_VERSION: u32 = 3;

/// Who played and under which condition. Pseudonymous: there is deliberately no field for a child's name.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SessionMeta {
    /// The group's pseudonymous id (e.g. "G07").
    pub group_id: String,
    /// The condition, e.g. "TD" or "ASD".
    pub condition: String,
    /// Free notes by the researcher.
    pub notes: String,
    /// How the session ran: "live", "headless" or "script".
    pub mode: String,
}

fn one() -> f64 {
    1.0
}

/// The first line of a timeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub format: String,
    pub version: u32,
    pub session_id: String,
    /// Wall-clock start, RFC 3339 UTC. Event times are monotonic offsets from this start.
    pub started_wall: String,
    pub seed: u64,
    pub software: String,
    pub meta: SessionMeta,
    pub config: Config,
    /// The study this session belongs to, when it was run as one of its groups (version 3).
    #[serde(default)]
    pub study: Option<StudyInfo>,
}

/// The study a session was run under: the study's name, the group's arm and its settings, and every setting
/// the operator changed away from the arm's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyInfo {
    pub name: String,
    pub arm: String,
    pub settings: crate::config::Settings,
    #[serde(default)]
    pub deviations: Vec<crate::config::Deviation>,
}

/// One event: its monotonic time since the session started, and what happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub t_us: u64,
    pub kind: EventKind,
}

impl Event {
    /// The event `kind` at `t` since the session started (every recorder builds its events here).
    pub fn at(t: std::time::Duration, kind: EventKind) -> Self {
        Self {
            t_us: u64::try_from(t.as_micros()).unwrap_or(u64::MAX),
            kind,
        }
    }
}

/// A decision before a guess: the learner's state that led to it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecisionRecord {
    pub round: u32,
    pub problem: u32,
    pub location: u32,
    pub trial: u32,
    /// The location's Q values before the guess, in the configured toy order.
    pub q: Vec<f64>,
    /// The choice probabilities before the guess.
    pub p: Vec<f64>,
    pub entropy_bits: f64,
    /// The uncertainty level that will be said (its key), empty when not expressed.
    pub phrase_key: String,
    pub proposed: String,
    pub guess: String,
    pub overridden: bool,
    /// Toys the deduction option excluded.
    pub excluded: Vec<String>,
}

/// A completed trial: guess, feedback and the learner's update.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    pub round: u32,
    pub problem: u32,
    pub location: u32,
    pub trial: u32,
    /// The toy really at the location, when known (simulated children, a script or the researcher's entry).
    pub true_toy: Option<String>,
    pub guess: String,
    pub overridden: bool,
    /// Green or red (version 1 wrote +1 or -1).
    #[serde(deserialize_with = "feedback_of_any_version")]
    pub feedback: Feedback,
    pub source: FeedbackSource,
    pub entropy_bits: f64,
    pub p_guess: f64,
    /// The uncertainty sentence said before the guess (empty when not expressed).
    pub phrase: String,
    /// The location's Q values after the update.
    pub q_after: Vec<f64>,
    /// What the trial meant for its problem (version 1 wrote the name as a string).
    #[serde(deserialize_with = "outcome_of_any_version")]
    pub outcome: crate::game::Outcome,
    /// From the press reaching the session to the last byte of Kaspar's reaction handed to the serial port
    /// (microseconds), when the body reacted.
    #[serde(default)]
    pub reaction_latency_us: Option<u64>,
}

/// A trial's feedback as either version wrote it: `Green` / `Red`, or version 1's +1 / -1. What is neither
/// is refused in the researcher's words.
fn feedback_of_any_version<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Feedback, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum OnDisk {
        Named(Feedback),
        Sign(i64),
        Other(serde::de::IgnoredAny),
    }
    match OnDisk::deserialize(d)? {
        OnDisk::Named(f) => Ok(f),
        OnDisk::Sign(s) => i8::try_from(s)
            .ok()
            .and_then(Feedback::from_sign)
            .ok_or_else(|| {
                serde::de::Error::custom(format!(
                    "the press {s} is neither +1 (green) nor -1 (red)"
                ))
            }),
        OnDisk::Other(_) => Err(serde::de::Error::custom(
            "the press is none of Green, Red (or, in version 1, +1 or -1)",
        )),
    }
}

/// A trial's outcome as either version wrote it: `Solved`, or version 1's `"Solved"`.
fn outcome_of_any_version<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<crate::game::Outcome, D::Error> {
    use crate::game::Outcome;
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum OnDisk {
        Named(Outcome),
        Text(String),
        Other(serde::de::IgnoredAny),
    }
    let words = "none of Continue, Solved or GaveUp";
    match OnDisk::deserialize(d)? {
        OnDisk::Named(o) => Ok(o),
        OnDisk::Text(t) => match t.as_str() {
            "Continue" => Ok(Outcome::Continue),
            "Solved" => Ok(Outcome::Solved),
            "GaveUp" => Ok(Outcome::GaveUp),
            _ => Err(serde::de::Error::custom(format!(
                "the outcome {:?} is {words}",
                crate::files::excerpt(&t, 40)
            ))),
        },
        OnDisk::Other(_) => Err(serde::de::Error::custom(format!("the outcome is {words}"))),
    }
}

/// The end of a problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProblemRecord {
    pub round: u32,
    pub problem: u32,
    pub location: u32,
    pub trials: u32,
    pub solved: bool,
    pub toy: Option<String>,
}

/// Something sent to Kaspar's body or voice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Act {
    Point {
        id: u64,
        location: u32,
    },
    Say {
        id: u64,
        sentence: Vec<Utterance>,
    },
    Sound {
        id: u64,
        key: String,
    },
    Beep,
    /// The voice stopped at once (the stop button): clips recorded as still playing were cut here.
    Silence,
    Gesture {
        name: String,
    },
    Pose {
        name: String,
    },
    /// One joint moved from the Body panel (degrees asked; the gate clamps it, with a warning).
    Joint {
        joint: String,
        deg: f64,
    },
    /// Torque off (`free`: for the researcher's hand, to capture a pose) or back on, gently, for joints.
    Limp {
        joints: Vec<String>,
        free: bool,
    },
}

/// What the researcher did to Kaspar's poses and gestures in the Body panel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum BodyEdit {
    /// Every readable joint read into a pose (degrees).
    Captured {
        pose: String,
        joints: Vec<(String, f64)>,
    },
    /// A gesture played on the simulated Kaspar first.
    Previewed { gesture: String },
    /// Poses and gestures made or changed in the panel, put into the body the session plays.
    Installed {
        poses: Vec<String>,
        gestures: Vec<String>,
    },
    /// The body written to its file.
    Saved {
        file: String,
        poses: Vec<String>,
        gestures: Vec<String>,
    },
}

/// Something the researcher did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum OperatorAction {
    Pause,
    Resume,
    /// The next guess will be this toy.
    Override {
        toy: String,
    },
    Undo,
    /// The stop (window, Esc, a physical stop button): latched until released.
    Stop,
    /// A person released the stop: nothing restarts until Resume.
    ReleaseStop,
    End,
    ToysSwapped,
    /// Supervised mode: the researcher let a held guess go, or vetoed its countdown.
    Go,
    Veto,
    Supervision(Supervision),
    /// The loudness of Kaspar's voice, 0 to 100.
    Volume {
        percent: u32,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum EventKind {
    Started,
    /// The true toys at the locations of a round (1-based round), when known.
    Placement {
        round: u32,
        toys: Vec<String>,
    },
    RoundStarted {
        round: u32,
    },
    ProblemStarted {
        round: u32,
        problem: u32,
        location: u32,
    },
    Decision(DecisionRecord),
    Act(Act),
    ActDone {
        id: u64,
    },
    /// One clip of a sentence or sound (of the act `id`): its key, its file ("" when none was found and the
    /// text was timed instead), and when it plays, in session time.
    Clip {
        id: u64,
        key: String,
        file: String,
        begin_us: u64,
        end_us: u64,
    },
    AwaitFeedback {
        location: u32,
        guess: String,
    },
    /// A press: accepted (applied to the waiting trial) or ignored, with the reason.
    Feedback {
        value: Feedback,
        source: FeedbackSource,
        accepted: bool,
        reason: String,
    },
    Trial(TrialRecord),
    ProblemEnded(ProblemRecord),
    Operator(OperatorAction),
    /// The press of this trial was undone: the trial does not count.
    Undone {
        problem: u32,
        trial: u32,
    },
    /// A departure from the normal course (an undone press, a correction).
    Deviation {
        what: String,
    },
    Paused,
    Resumed,
    AwaitSwap,
    AwaitPointTeaching {
        location: u32,
    },
    Note {
        text: String,
    },
    Bookmark {
        label: String,
    },
    /// A part (robot, audio, buttons, recorder) reported a problem.
    Warning {
        part: String,
        message: String,
    },
    /// A part was lost or came back. While the robot is lost, Kaspar waits.
    PartStatus {
        part: String,
        connected: bool,
        detail: String,
    },
    /// Kaspar's poses and gestures edited in the Body panel.
    Body(BodyEdit),
    /// A pointing pose taught by the children (step 2): joint name and degrees.
    PoseTaught {
        location: u32,
        joints: Vec<(String, f64)>,
    },
    /// The robot's stop engaged (by the operator, a servo fault, the program ending), with its cause.
    Stopped {
        cause: String,
    },
    /// Something refused or cancelled: a motion, speech or press while the robot is stopped, a gesture step
    /// queued before a stop.
    Refused {
        what: String,
        reason: String,
    },
    /// The room's recording began (`file`, beside the recording): session time = `session_us_at_media_zero`
    /// + `speed` x media time, exactly (the session's clock and the media's read together at its first frame).
    MediaStarted {
        file: String,
        session_us_at_media_zero: u64,
        #[serde(default = "one")]
        speed: f64,
    },
    /// The room's recording ended and its file was finished.
    MediaEnded {
        file: String,
    },
    /// The room's recording failed or lost its camera or microphone; the session goes on.
    MediaWarning {
        message: String,
    },
    /// The end of the recording. `reason`: `normal` (the game finished, or the operator ended it),
    /// `window closed`, `interrupted` (Ctrl-C), `terminated` (SIGTERM), `hangup` (SIGHUP), `quit` (SIGQUIT),
    /// `crashed`; older files carry the game's reason here.
    Ended {
        reason: String,
        /// What lies behind the reason (the game's reason, the signal, the panic message).
        #[serde(default)]
        detail: String,
    },
}

/// Why a recording ends: the `reason` of its `Ended` (written as the words of [`EndReason::as_str`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndReason {
    /// The game finished, or the operator ended it.
    Normal,
    WindowClosed,
    /// SIGINT (Ctrl-C).
    Interrupted,
    /// SIGTERM.
    Terminated,
    /// SIGHUP: the terminal closed, an SSH session dropped.
    Hangup,
    /// SIGQUIT (Ctrl-\\).
    Quit,
    /// Any other signal that would end the program (SIGUSR1, SIGALRM, SIGXCPU, a real-time signal, ...): the
    /// detail names it.
    Signalled,
    Crashed,
}

impl EndReason {
    pub const ALL: [EndReason; 8] = [
        EndReason::Normal,
        EndReason::WindowClosed,
        EndReason::Interrupted,
        EndReason::Terminated,
        EndReason::Hangup,
        EndReason::Quit,
        EndReason::Signalled,
        EndReason::Crashed,
    ];

    /// The words in the recording.
    pub const fn as_str(self) -> &'static str {
        match self {
            EndReason::Normal => "normal",
            EndReason::WindowClosed => "window closed",
            EndReason::Interrupted => "interrupted",
            EndReason::Terminated => "terminated",
            EndReason::Hangup => "hangup",
            EndReason::Quit => "quit",
            EndReason::Signalled => "signalled",
            EndReason::Crashed => "crashed",
        }
    }

    /// The reason a recording's words name (none: an older file's game reason).
    pub fn parse(words: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.as_str() == words)
    }
}

impl std::fmt::Display for EndReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How a proposed guess reaches Kaspar.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, Default)]
pub enum Supervision {
    /// The learner's guess goes at once.
    #[default]
    Off,
    /// Each proposed guess waits for the researcher's go.
    WaitForGo,
    /// Each proposed guess goes by itself after this many seconds unless vetoed.
    Countdown { seconds: f64 },
}
