//! The narrow interfaces through which a session moves Kaspar and makes it speak, with the simulated parts
//! that estimate durations from the configuration when no hardware or audio is attached.

use std::time::Duration;

use crate::config::{Config, PacingConfig, Utterance};

/// A part of the session's hardware (or its stand-in): named in its errors, warnings and status.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Part {
    /// Kaspar's body as a whole.
    Robot,
    /// One of the body's buses.
    RobotBus {
        name: String,
        port: String,
    },
    Audio,
    ButtonBox,
    /// The IrisTK broker (`--iristk`).
    Broker,
}

impl Part {
    /// The part's name on the status line.
    pub fn label(&self) -> String {
        match self {
            Part::Broker => "IrisTK broker".into(),
            other => other.to_string(),
        }
    }
}

/// The part's name in the recording (`Warning { part }`, `PartStatus { part }`).
impl std::fmt::Display for Part {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Part::Robot => f.write_str("robot"),
            Part::RobotBus { name, port } => write!(f, "robot bus {name} ({port})"),
            Part::Audio => f.write_str("audio"),
            Part::ButtonBox => f.write_str("button box"),
            Part::Broker => f.write_str("iristk broker"),
        }
    }
}

/// A part that failed or refused: which one, what kind of failure, and why, for the researcher and the
/// timeline.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{part}: {message}")]
pub struct PartError {
    pub part: Part,
    pub message: String,
    pub kind: PartErrorKind,
}

/// What kind of failure a [`PartError`] is: the part failed (lost, broken), or it works and refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartErrorKind {
    /// The part failed: a lost bus, a servo that does not answer, a device error.
    Failed,
    /// Refused: the robot is stopped (or stopped again before a restart).
    Stopped,
    /// Refused: the motion uses a joint that is torque-free so that a child can move it (teaching).
    HeldByHand,
    /// Refused: the body has no gesture or pose of that name (a remote request, a key map's sequence).
    NoSuchMotion,
}

impl PartError {
    pub fn new(part: Part, message: impl Into<String>) -> Self {
        Self {
            part,
            message: message.into(),
            kind: PartErrorKind::Failed,
        }
    }

    /// A motion refused because the robot is stopped.
    pub fn refused(part: Part, message: impl Into<String>) -> Self {
        Self {
            kind: PartErrorKind::Stopped,
            ..Self::new(part, message)
        }
    }

    /// A motion refused because one of its joints is free for a child's hand.
    pub fn held_by_hand(part: Part, message: impl Into<String>) -> Self {
        Self {
            kind: PartErrorKind::HeldByHand,
            ..Self::new(part, message)
        }
    }

    /// A gesture or pose the body does not have.
    pub fn no_such_motion(part: Part, message: impl Into<String>) -> Self {
        Self {
            kind: PartErrorKind::NoSuchMotion,
            ..Self::new(part, message)
        }
    }

    /// Whether the part works and refused (rather than failed): not a lost part.
    pub fn is_refused(&self) -> bool {
        self.kind != PartErrorKind::Failed
    }
}

/// Whether a part works, and its line for the window's status.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PartHealth {
    pub ok: bool,
    pub detail: String,
}

/// The session's ports: where its events go, and Kaspar's body and voice.
pub struct Ports {
    pub recorder: Box<dyn crate::timeline::Recorder + Send>,
    pub body: Box<dyn Body>,
    pub voice: Box<dyn Voice>,
}

/// Kaspar's body. Each call starts a motion and returns how long it will take.
pub trait Body: Send {
    /// Point at a location (0-based).
    fn point(&mut self, location: usize) -> Result<Duration, PartError>;
    /// Starts a gesture; returns its later steps (keyframes) with their delays from now.
    fn gesture(
        &mut self,
        _name: &str,
    ) -> Result<Vec<(Duration, crate::body::GestureStep)>, PartError> {
        Ok(Vec::new())
    }
    /// Moves to a named pose (a gesture's later step, or a pose triggered by hand).
    fn pose(&mut self, _name: &str) -> Result<Duration, PartError> {
        Ok(Duration::ZERO)
    }
    /// Moves to a named pose in `move_s` seconds (a gesture's keyframe), no joint faster than its limit.
    fn pose_in(&mut self, name: &str, _move_s: Option<f64>) -> Result<Duration, PartError> {
        self.pose(name)
    }
    /// The joints, poses and gestures the Body panel edits, when the body has servos.
    fn editor(&mut self) -> Option<&mut dyn BodyEditor> {
        None
    }
    /// The body as the Body panel shows it (with what was installed) and each joint's position last read.
    fn editing_view(&self) -> Option<(std::sync::Arc<crate::body::BodyConfig>, Vec<Option<f64>>)> {
        None
    }
    /// Stop at once (torque off or hold the rest pose, as the body configures).
    fn stop(&mut self) -> Result<(), PartError>;
    /// After a released stop, on the operator's Resume: reads the pose back, switches torque on where it is
    /// and returns to rest at a gentle speed; returns how long that takes. Refused unless released.
    fn resume_to_rest(&mut self) -> Result<Duration, PartError> {
        Ok(Duration::ZERO)
    }
    /// The idle health check: are the buses and servos still there?
    fn check(&mut self) -> Result<(), PartError> {
        Ok(())
    }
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
    /// Brings the body under control where it stands before its first motion (the start of a session):
    /// every servo read back, held there, its torque on.
    fn wake(&mut self) -> Result<(), PartError> {
        Ok(())
    }
    /// The joints free for a child's hand (teaching a pointing pose), by name: no motion may use them.
    fn held_by_hand(&self) -> Vec<String> {
        Vec::new()
    }
    /// The pointing arm's present joint positions (degrees).
    fn read_pointing_arm(&mut self) -> Result<Vec<(String, f64)>, PartError> {
        Ok(Vec::new())
    }
    /// Whether the body has a mouth to move while Kaspar speaks.
    fn has_mouth(&self) -> bool {
        false
    }
    /// Opens the mouth: 0 closed (its rest) to 1 (its widest), within the joint's range.
    fn mouth(&mut self, _open: f32) -> Result<(), PartError> {
        Ok(())
    }
    /// Keeps a taught pointing pose for a location.
    fn store_pointing_pose(&mut self, _location: usize, _pose: &[(String, f64)]) {}
    /// A short description for the status line.
    fn describe(&self) -> String;
    /// Whether one of its buses is lost (the status line's red).
    fn any_bus_lost(&self) -> bool {
        false
    }
}

/// A body whose joints the researcher moves, frees and reads, and whose poses and gestures are made in the
/// Body panel. Every motion goes through the robot's one gate (limits, speed, the stop, held joints).
pub trait BodyEditor {
    /// The body as it is now (with what was installed).
    fn config(&self) -> &crate::body::BodyConfig;
    /// Moves one joint (a slider of the panel), at a quarter of its speed limit.
    fn move_joint(&mut self, joint: &str, deg: f64) -> Result<Duration, PartError>;
    /// Every joint's present position (None: not readable, such as an RC servo).
    fn read_joints(&mut self) -> Result<Vec<Option<f64>>, PartError>;
    /// The Body panel's live readback wanted: where the body can, the positions are read off the caller's
    /// thread and shown by [`Body::editing_view`]; this reads them at once where it cannot.
    fn request_readback(&mut self) -> Result<(), PartError> {
        self.read_joints().map(|_| ())
    }
    /// Torque off for joints (free for the researcher's hand), or back on through the gentle path: read
    /// back, held where they are, torque on.
    fn free_joints(&mut self, joints: &[String], free: bool) -> Result<(), PartError>;
    /// Puts poses and gestures into the body (made or changed in the panel); they replace those of their names.
    fn install(
        &mut self,
        poses: &std::collections::BTreeMap<String, crate::body::Pose>,
        gestures: &std::collections::BTreeMap<String, Vec<crate::body::GestureStep>>,
    ) -> Result<(), PartError>;

    /// Reads every readable joint, each within its limits, into a pose named `pose` and puts it into the
    /// body; returns the joints read.
    fn capture(&mut self, pose: &str) -> Result<Vec<(String, f64)>, PartError> {
        let present = self.read_joints()?;
        let joints: Vec<(String, f64)> = self
            .config()
            .joints
            .iter()
            .zip(present)
            .filter_map(|(j, p)| p.map(|d| (j.name.clone(), d.clamp(j.min_deg, j.max_deg))))
            .collect();
        let poses = std::collections::BTreeMap::from([(
            pose.to_string(),
            joints.iter().cloned().collect(),
        )]);
        self.install(&poses, &std::collections::BTreeMap::new())?;
        Ok(joints)
    }
}

/// One clip of a sentence: its key, the file it came from ("" when there was none and the text's estimate
/// stood in), and when it plays, from the start of the sentence.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipSpan {
    pub key: String,
    pub file: String,
    pub start: Duration,
    pub end: Duration,
}

/// Frames per second of a clip's loudness envelope (one mouth position per frame).
pub const ENVELOPE_HZ: u32 = 25;

/// A sentence or sound that started: how long it lasts, its clips, and the mouth's opening (0 to 1) for each
/// frame of [`ENVELOPE_HZ`] while it plays (empty: the mouth stays still).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Spoken {
    pub duration: Duration,
    pub clips: Vec<ClipSpan>,
    pub mouth: std::sync::Arc<[f32]>,
}

impl Spoken {
    /// A sentence of one piece without audio (timed from the text).
    pub fn timed(key: &str, duration: Duration) -> Self {
        Self {
            duration,
            clips: vec![ClipSpan {
                key: key.to_string(),
                file: String::new(),
                start: Duration::ZERO,
                end: duration,
            }],
            mouth: std::sync::Arc::from(Vec::new()),
        }
    }
}

/// Kaspar's voice. Each call starts playback at session time `now` and says how long it will take.
pub trait Voice: Send {
    fn say(&mut self, now: Duration, sentence: &[Utterance]) -> Result<Spoken, PartError>;
    /// A toy's sound (`sound_cat`).
    fn play(&mut self, now: Duration, key: &str) -> Result<Spoken, PartError>;
    /// The short confirmation beep of an accepted press, at once.
    fn beep(&mut self, now: Duration) -> Result<(), PartError>;
    /// 0 (mute) to 1 (full).
    fn set_volume(&mut self, _volume: f32) {}
    /// Stops whatever is being said (the stop button).
    fn silence(&mut self, _now: Duration) {}
    /// Problems since the last call (missing or broken clips), each reported once.
    fn take_warnings(&mut self) -> Vec<PartError> {
        Vec::new()
    }
    /// Whether sound is heard, and a line for the window.
    fn status(&self) -> PartHealth {
        PartHealth {
            ok: false,
            detail: self.describe(),
        }
    }
    fn describe(&self) -> String;
}

fn secs(s: f64) -> Duration {
    crate::bounds::seconds(s)
}

/// A body that only takes time: each pointing motion lasts `pacing.point_s`.
#[derive(Debug, Clone)]
pub struct TimingOnlyBody {
    pacing: PacingConfig,
    pub stopped: bool,
    pub pointed: Vec<usize>,
}

impl TimingOnlyBody {
    pub fn new(config: &Config) -> Self {
        Self {
            pacing: config.pacing.clone(),
            stopped: false,
            pointed: Vec::new(),
        }
    }
}

impl Body for TimingOnlyBody {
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
    fn say(&mut self, _now: Duration, sentence: &[Utterance]) -> Result<Spoken, PartError> {
        // the whole sentence's estimate, its lead counted in its first piece
        let total = self.config.speech_duration_s(sentence);
        let mut said = 0.0;
        let mut clips = Vec::with_capacity(sentence.len());
        for (i, u) in sentence.iter().enumerate() {
            let start = said;
            said = self.config.speech_duration_s(&sentence[..=i]);
            clips.push(ClipSpan {
                key: u.key.clone(),
                file: String::new(),
                start: secs(start),
                end: secs(said),
            });
        }
        Ok(Spoken {
            duration: secs(total),
            clips,
            mouth: std::sync::Arc::from(Vec::new()),
        })
    }

    fn play(&mut self, _now: Duration, key: &str) -> Result<Spoken, PartError> {
        Ok(Spoken::timed(key, secs(self.config.pacing.sound_s)))
    }

    fn beep(&mut self, _now: Duration) -> Result<(), PartError> {
        Ok(())
    }

    fn describe(&self) -> String {
        "silent (no audio output)".into()
    }
}
