//! A session ties the game, the learner, the recorder and Kaspar's parts together: the one place where an
//! effect of the game meets the learner or the hardware, and where every input, decision, effect and operator
//! action becomes an event of the timeline. Time comes in as an argument; the session owns no clock.

pub mod parts;

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;

use crate::config::Config;
use crate::game::{Decision, Effect, Feedback, Game, Input, TrialOutcome};
use crate::learner::Learner;
use crate::rng::{SessionRng, Stream, stream};
use crate::stop::{StopCause, StopLatch, StopState};
use crate::timeline::{
    Act, DecisionRecord, EventKind, OperatorAction, ProblemRecord, Recorder, TrialRecord,
};
pub use parts::{Body, PartError, Voice};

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
    /// A gesture's later step, cancelled by any stop since the gesture began (`epoch`).
    GestureStep {
        epoch: u64,
        pose: String,
    },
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
        part: String,
        message: String,
    },
    /// The loudness of Kaspar's voice, 0 to 1.
    SetVolume(f32),
    /// Lip-sync: open the mouth this much (0 to 1), if the sentence `token` is still the one being said.
    Mouth {
        token: u64,
        open: f32,
    },
    /// Fault injection for the tests of the safety paths (debug builds only): the session's thread blocks
    /// or panics.
    #[cfg(debug_assertions)]
    InjectFault(InjectedFault),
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

pub use crate::timeline::Supervision;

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

/// The state to return to when a press is undone.
struct UndoPoint {
    game: Game,
    learner: Learner,
    problem: u32,
    trial: u32,
    last_update: Option<(usize, usize)>,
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
        part: String,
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

/// The recorder failed: the session cannot go on without losing data.
#[derive(Debug, thiserror::Error)]
#[error("recording the session failed: {0}")]
pub struct RecordError(#[from] pub std::io::Error);

/// One session.
pub struct Session {
    config: Config,
    game: Game,
    learner: Learner,
    choice_rng: SessionRng,
    recorder: Box<dyn Recorder + Send>,
    body: Box<dyn Body>,
    voice: Box<dyn Voice>,
    placement: Option<Vec<usize>>,
    pending_override: Option<usize>,
    finished: bool,
    /// A pointing motion that failed because the body was lost: redone when it is back.
    stalled: Option<(u64, usize)>,
    body_lost: bool,
    /// A real monotonic clock for the reaction latency (the session's own time may be virtual).
    /// The real clock that measures the reaction latency, given by the runner (none: not measured).
    stopwatch: Option<Box<dyn Fn() -> Duration + Send>>,
    press_started: Option<Duration>,
    reaction_latency: Option<Duration>,
    supervision: Supervision,
    /// A proposed guess waiting for the researcher's go, and the token of its countdown.
    held: Option<NextGuess>,
    go_token: u64,
    next: Option<NextGuess>,
    undo: Option<UndoPoint>,
    /// The (location, toy) cell of the last update.
    last_update: Option<(usize, usize)>,
    /// The sentence whose envelope the mouth follows; a stop or a new sentence changes it.
    mouth_token: u64,
    /// The stop latch: the gate in front of the servos, shared with the robot and the window's stop path.
    latch: Arc<StopLatch>,
    /// The latch's engagements this session has acted on: one more means a stop to act on.
    stops_seen: u64,
    /// Counts stops: a motion queued before the last stop (a gesture's later step, a resume's take-up) carries
    /// an older number and is cancelled.
    motion_epoch: u64,
    /// The reason the recording's `Ended` will carry when the game finishes (`normal` unless an exit said).
    end_reason: Option<String>,
    /// Lip-sync sends every n-th envelope frame, so that a session run faster than live never floods the bus.
    mouth_every: usize,
}

impl Session {
    /// A session of `config` whose learner draws from the choice stream of `seed`.
    pub fn new(
        config: Config,
        seed: u64,
        trial_limit: Option<u32>,
        recorder: Box<dyn Recorder + Send>,
        body: Box<dyn Body>,
        voice: Box<dyn Voice>,
    ) -> Self {
        let game = Game::new(&config).with_trial_limit(trial_limit);
        let learner = Learner::new(config.learner, config.locations, config.toys.len());
        Self {
            config,
            game,
            learner,
            choice_rng: stream(seed, 0, Stream::Choice),
            recorder,
            body,
            voice,
            placement: None,
            pending_override: None,
            finished: false,
            stalled: None,
            body_lost: false,
            stopwatch: None,
            press_started: None,
            reaction_latency: None,
            supervision: Supervision::Off,
            held: None,
            go_token: 0,
            next: None,
            undo: None,
            last_update: None,
            mouth_token: 0,
            latch: Arc::new(StopLatch::new()),
            stops_seen: 0,
            motion_epoch: 0,
            end_reason: None,
            mouth_every: 1,
        }
    }

    /// The session's time runs `speed` times faster than real time (a paced run sped up): lip-sync then
    /// moves the mouth at most about 33 times a real second.
    pub fn with_pace(mut self, speed: f64) -> Self {
        let k = (speed * 0.75).ceil();
        self.mouth_every = if k.is_finite() && k > 1.0 {
            k.min(1e6) as usize
        } else {
            1
        };
        self
    }

    /// Shares the robot's stop latch (the one its buses are gated by).
    pub fn with_latch(mut self, latch: Arc<StopLatch>) -> Self {
        self.stops_seen = latch.engagements();
        self.latch = latch;
        self
    }

    pub fn latch(&self) -> &Arc<StopLatch> {
        &self.latch
    }

    /// Where the stop stands (running, stopped, released).
    pub fn stop_state(&self) -> StopState {
        self.latch.state()
    }

    /// Ends the session because the program ends (`reason`: one of [`crate::timeline::ended`]): the robot
    /// goes to its stop behaviour, the voice is silenced and the recording gets its `Ended` at once, with no
    /// farewell. After a game that already finished, only the robot is stopped.
    pub fn exit(&mut self, now: Duration, reason: &str, detail: &str) -> Result<(), RecordError> {
        self.latch.engage(StopCause::Exit(reason.to_string()));
        if let Err(e) = self.body.stop() {
            self.warn(now, &e)?;
        }
        if self.finished {
            self.stops_seen = self.latch.engagements();
            return Ok(());
        }
        self.end_reason = Some(reason.to_string());
        let mut notices = Vec::new();
        self.sync_stop(now, &mut notices)?;
        self.feed(
            now,
            Input::End {
                reason: detail.to_string(),
            },
            &mut notices,
        )
    }

    /// Whether sound is heard, and the voice's line for the window.
    pub fn voice_status(&self) -> (bool, String) {
        self.voice.status()
    }

    /// The guess Kaspar is about to make or is making (location, toy, sentence), if any.
    pub fn next_guess(&self) -> Option<&NextGuess> {
        self.held.as_ref().or(self.next.as_ref())
    }

    /// The (location, toy) cell the last press updated.
    pub fn last_update(&self) -> Option<(usize, usize)> {
        self.last_update
    }

    pub fn can_undo(&self) -> bool {
        self.undo.is_some()
    }

    pub fn supervision(&self) -> Supervision {
        self.supervision
    }

    /// The toy the next guess will be forced to, if the researcher chose one.
    pub fn pending_override(&self) -> Option<usize> {
        self.pending_override
    }

    /// The true toys of the current round, when known.
    pub fn placement(&self) -> Option<&[usize]> {
        self.placement.as_deref()
    }

    /// The real clock that measures the reaction latency (the software's own delay from a press to Kaspar's
    /// reaction); without one it is not measured.
    pub fn with_stopwatch(mut self, stopwatch: Box<dyn Fn() -> Duration + Send>) -> Self {
        self.stopwatch = Some(stopwatch);
        self
    }

    /// What the body says of itself (its buses' status).
    pub fn body_status(&self) -> String {
        self.body.describe()
    }

    pub fn is_body_lost(&self) -> bool {
        self.body_lost
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    pub fn game(&self) -> &Game {
        &self.game
    }

    pub fn is_finished(&self) -> bool {
        self.finished
    }

    fn toy(&self, i: usize) -> String {
        self.config.toys.get(i).cloned().unwrap_or_default()
    }

    fn record(&mut self, now: Duration, kind: EventKind) -> Result<(), RecordError> {
        self.recorder.record(now, kind)?;
        Ok(())
    }

    /// Starts the game.
    pub fn start(&mut self, now: Duration) -> Result<Vec<Notice>, RecordError> {
        self.record(now, EventKind::Started)?;
        self.voice_warnings(now)?;
        let mut notices = Vec::new();
        self.feed(now, Input::Start, &mut notices)?;
        Ok(notices)
    }

    /// Acts on a stop engaged since the last look, wherever it came from (this session's Stop command, the
    /// window's own stop path, a servo fault): records it, silences the voice, cancels every queued motion
    /// and stops the game. The servos had the stop behaviour from whoever engaged the latch.
    fn sync_stop(&mut self, now: Duration, notices: &mut Vec<Notice>) -> Result<(), RecordError> {
        let engaged = self.latch.engagements();
        if engaged == self.stops_seen {
            return Ok(());
        }
        self.stops_seen = engaged;
        let cause = self
            .latch
            .cause()
            .map_or_else(|| "stopped".to_string(), |c| c.describe());
        self.record(now, EventKind::Stopped { cause })?;
        self.motion_epoch += 1;
        self.mouth_token += 1;
        self.stalled = None;
        self.press_started = None;
        if self.held.take().is_some() {
            self.go_token += 1; // a countdown's go no longer counts
        }
        // the servos were sent the stop by whoever engaged the latch (this session, the window's stop path,
        // the health check)
        self.voice.silence(now);
        self.record(now, EventKind::Act(Act::Silence))?;
        if !self.finished {
            self.feed(now, Input::Stop, notices)?;
        }
        Ok(())
    }

    fn refuse(&mut self, now: Duration, what: String, reason: &str) -> Result<(), RecordError> {
        self.record(
            now,
            EventKind::Refused {
                what,
                reason: reason.to_string(),
            },
        )
    }

    /// While the robot is stopped (or released but not resumed): what a command may still do. Returns the
    /// command when it goes on as usual; records and drops what would move, speak or count.
    fn while_stopped(
        &mut self,
        now: Duration,
        command: Command,
        notices: &mut Vec<Notice>,
    ) -> Result<Option<Command>, RecordError> {
        const STOPPED: &str = "stopped";
        match command {
            Command::Game(Input::Feedback { value, source }) => {
                self.record_ignored(now, value, source, STOPPED.into())?
            }
            Command::Game(Input::Resume) => {
                self.record(now, EventKind::Operator(OperatorAction::Resume))?;
                if self.latch.state() == StopState::Stopped {
                    self.refuse(now, "resume".into(), "the stop has not been released")?;
                } else {
                    self.resume_after_stop(now, notices)?;
                }
            }
            // a completion of something the stop cut short
            Command::Game(Input::ActionDone { .. }) | Command::Mouth { .. } => {}
            Command::Game(input @ (Input::Start | Input::ToysSwapped | Input::Decided(_))) => {
                self.refuse(now, format!("{input:?}"), STOPPED)?
            }
            Command::Game(Input::PointTaught { location }) => {
                self.refuse(now, format!("pointing taught at {}", location + 1), STOPPED)?
            }
            Command::Say(sentence) => {
                let text: Vec<&str> = sentence.iter().map(|u| u.text.as_str()).collect();
                self.refuse(now, format!("say \"{}\"", text.join(" ")), STOPPED)?
            }
            Command::Sound(key) => self.refuse(now, format!("sound {key}"), STOPPED)?,
            Command::Pose(name) => self.refuse(now, format!("pose {name}"), STOPPED)?,
            Command::Gesture(name) => self.refuse(now, format!("gesture {name}"), STOPPED)?,
            Command::GestureStep { pose, .. } => self.refuse(
                now,
                format!("pose {pose} (a gesture's later step)"),
                "cancelled by the stop",
            )?,
            Command::Undo => self.refuse(now, "undo".into(), STOPPED)?,
            Command::Go { token: None } => self.refuse(now, "go".into(), STOPPED)?,
            Command::Go { .. } | Command::TakeUp { .. } => {}
            other => return Ok(Some(other)),
        }
        Ok(None)
    }

    /// The operator's Resume after a released stop: the pose is read back, torque goes on where Kaspar is,
    /// and it returns to rest gently; the trial under way is taken up when that motion ends.
    fn resume_after_stop(
        &mut self,
        now: Duration,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        match self.body.resume_to_rest() {
            Ok(delay) => {
                // a body without servos has no gate of its own to open
                if !self.latch.is_open() && !self.latch.open() {
                    return self.refuse(now, "resume".into(), "stopped again");
                }
                self.body_warnings(now)?;
                self.record(
                    now,
                    EventKind::Act(Act::Pose {
                        name: "rest".into(),
                    }),
                )?;
                notices.push(Notice::After {
                    delay,
                    command: Command::TakeUp {
                        epoch: self.motion_epoch,
                    },
                });
                Ok(())
            }
            Err(e) if e.refused => self.refuse(now, "resume".into(), &e.message),
            Err(e) => self.body_failed(now, &e, notices),
        }
    }

    /// Applies one command.
    pub fn command(&mut self, now: Duration, command: Command) -> Result<Vec<Notice>, RecordError> {
        let mut notices = Vec::new();
        // the game's own stop input is the robot's stop: never a stopped game with a moving robot
        let command = match command {
            Command::Game(Input::Stop) => Command::Stop,
            c => c,
        };
        if command == Command::Stop {
            self.record(now, EventKind::Operator(OperatorAction::Stop))?;
            if self.latch.is_open() {
                // a stop of this session's own; one engaged already (the window's stop path, a fault, an
                // earlier stop) sent the stop behaviour when it was engaged
                self.latch
                    .engage(StopCause::Operator("the session's Stop command".into()));
                if let Err(e) = self.body.stop() {
                    self.body_failed(now, &e, &mut notices)?;
                }
            }
        }
        self.sync_stop(now, &mut notices)?;
        let command = if self.latch.is_open() {
            command
        } else {
            match self.while_stopped(now, command, &mut notices)? {
                Some(c) => c,
                None => return Ok(notices),
            }
        };
        match command {
            Command::Game(Input::Feedback {
                value: Feedback::Green,
                source,
            }) if self.game.teaching_location().is_some() => {
                self.teach_pointing(now, source, &mut notices)?;
            }
            Command::Game(input) => {
                match &input {
                    Input::Feedback { value, source } if self.game.is_awaiting_feedback() => {
                        self.press_started = self.stopwatch.as_ref().map(|w| w());
                        self.reaction_latency = None;
                        self.undo = Some(UndoPoint {
                            game: self.game.clone(),
                            learner: self.learner.clone(),
                            problem: self.game.problem(),
                            trial: self.game.current_trial(),
                            last_update: self.last_update,
                        });
                        self.record(
                            now,
                            EventKind::Feedback {
                                value: *value,
                                source: *source,
                                accepted: true,
                                reason: String::new(),
                            },
                        )?;
                    }
                    Input::Pause => self.record(now, EventKind::Operator(OperatorAction::Pause))?,
                    Input::Resume => {
                        self.record(now, EventKind::Operator(OperatorAction::Resume))?
                    }
                    Input::ToysSwapped => {
                        self.record(now, EventKind::Operator(OperatorAction::ToysSwapped))?
                    }
                    Input::End { .. } => {
                        self.record(now, EventKind::Operator(OperatorAction::End))?
                    }
                    Input::ActionDone { id } => self.record(now, EventKind::ActDone { id: *id })?,
                    _ => {}
                }
                self.feed(now, input, &mut notices)?;
            }
            Command::Override(toy) => {
                if toy < self.config.toys.len() {
                    let name = self.toy(toy);
                    self.record(
                        now,
                        EventKind::Operator(OperatorAction::Override { toy: name.clone() }),
                    )?;
                    match self.held.as_mut() {
                        // a held guess changes in place; it still waits for the go
                        Some(held) => {
                            held.decision.toy = toy;
                            held.decision.overridden = toy != held.decision.proposed;
                            held.decision.p_guess = held.p.get(toy).copied().unwrap_or(0.0);
                            held.sentence = self
                                .config
                                .speech
                                .guess_sentence(held.decision.entropy_bits, &name);
                        }
                        None => self.pending_override = Some(toy),
                    }
                }
            }
            Command::Say(sentence) => {
                let result = self.voice.say(now, &sentence);
                self.record(now, EventKind::Act(Act::Say { id: 0, sentence }))?;
                self.spoken(now, 0, result, &mut notices)?;
            }
            Command::Sound(key) => {
                let result = self.voice.play(now, &key);
                self.record(now, EventKind::Act(Act::Sound { id: 0, key }))?;
                self.spoken(now, 0, result, &mut notices)?;
            }
            Command::SetVolume(v) => {
                let v = if v.is_finite() {
                    v.clamp(0.0, 1.0)
                } else {
                    1.0
                };
                self.voice.set_volume(v);
                let percent = (v * 100.0).round() as u32;
                self.record(now, EventKind::Operator(OperatorAction::Volume { percent }))?;
            }
            Command::Mouth { token, open } => {
                if token == self.mouth_token
                    && !self.body_lost
                    && let Err(e) = self.body.mouth(open)
                {
                    self.mouth_token += 1; // one message, not one per frame
                    self.warn(now, &e)?;
                }
            }
            Command::Undo => self.undo(now, &mut notices)?,
            Command::PressIgnored {
                value,
                source,
                reason,
            } => self.record_ignored(now, value, source, reason)?,
            Command::PartWarning { part, message } => {
                self.record(now, EventKind::Warning { part, message })?
            }
            Command::Go { token } => {
                if self.held.is_some() && token.is_none_or(|t| t == self.go_token) {
                    if token.is_none() {
                        self.record(now, EventKind::Operator(OperatorAction::Go))?;
                    }
                    if let Some(held) = self.held.take() {
                        self.next = Some(NextGuess {
                            awaiting_go: false,
                            ..held.clone()
                        });
                        self.feed(now, Input::Decided(held.decision), &mut notices)?;
                    }
                }
            }
            Command::Veto => {
                if self.held.is_some() {
                    self.go_token += 1; // the running countdown's go no longer counts
                    self.record(now, EventKind::Operator(OperatorAction::Veto))?;
                }
            }
            Command::SetSupervision(s) => {
                self.supervision = s;
                self.record(now, EventKind::Operator(OperatorAction::Supervision(s)))?;
                if s == Supervision::Off && self.held.is_some() {
                    return self.command(now, Command::Go { token: None });
                }
            }
            Command::SetPlacement(toys) => {
                let names = toys.iter().map(|&t| self.toy(t)).collect();
                self.placement = Some(toys);
                self.record(
                    now,
                    EventKind::Placement {
                        round: self.game.round() + 1,
                        toys: names,
                    },
                )?;
            }
            Command::Note(text) => self.record(now, EventKind::Note { text })?,
            Command::Bookmark(label) => self.record(now, EventKind::Bookmark { label })?,
            // acted on above (sync_stop)
            Command::Stop => {}
            Command::ReleaseStop => {
                if self.latch.release() {
                    self.record(now, EventKind::Operator(OperatorAction::ReleaseStop))?;
                } else {
                    self.refuse(now, "release".into(), "the robot is not stopped")?;
                }
            }
            Command::TakeUp { epoch } => {
                if epoch == self.motion_epoch && self.game.is_stopped() {
                    self.feed(now, Input::Resume, &mut notices)?;
                }
            }
            Command::CheckParts => {
                if !self.body_lost {
                    if let Err(e) = self.body.check() {
                        self.body_failed(now, &e, &mut notices)?;
                    }
                    self.body_warnings(now)?;
                    // a stop engaged by the check (a servo's alarm) is acted on at once
                    self.sync_stop(now, &mut notices)?;
                }
            }
            Command::RetryParts => self.retry_parts(now, &mut notices)?,
            #[cfg(debug_assertions)]
            Command::InjectFault(InjectedFault::Block(d)) => std::thread::sleep(d),
            #[cfg(debug_assertions)]
            Command::InjectFault(InjectedFault::Panic) => {
                panic!("injected fault: the session panics")
            }
            Command::Pose(name) => self.pose(now, name, &mut notices)?,
            Command::GestureStep { epoch, pose } => {
                if epoch == self.motion_epoch {
                    self.pose(now, pose, &mut notices)?;
                } else {
                    self.refuse(
                        now,
                        format!("pose {pose} (a gesture's later step)"),
                        "cancelled by the stop",
                    )?;
                }
            }
            Command::Gesture(name) => self.gesture(now, name, &mut notices)?,
        }
        Ok(notices)
    }

    fn pose(
        &mut self,
        now: Duration,
        name: String,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        let result = self.body.pose(&name);
        self.record(now, EventKind::Act(Act::Pose { name }))?;
        if let Err(e) = result {
            self.body_failed(now, &e, notices)?;
        }
        self.body_warnings(now)
    }

    fn undo(&mut self, now: Duration, notices: &mut Vec<Notice>) -> Result<(), RecordError> {
        let Some(point) = self.undo.take() else {
            return Ok(());
        };
        self.record(now, EventKind::Operator(OperatorAction::Undo))?;
        self.game.restore_from(point.game);
        self.learner = point.learner;
        self.last_update = point.last_update;
        self.held = None;
        self.go_token += 1;
        self.record(
            now,
            EventKind::Undone {
                problem: point.problem,
                trial: point.trial,
            },
        )?;
        self.record(
            now,
            EventKind::Deviation {
                what: format!(
                    "the press of trial {} of problem {} was undone; Kaspar waits for a new press",
                    point.trial, point.problem
                ),
            },
        )?;
        if let Some(d) = self.game.pending_decision() {
            let location = self.game.location();
            self.next = Some(NextGuess {
                location,
                decision: d,
                p: self.learner.policy(location, 0),
                sentence: self
                    .config
                    .speech
                    .guess_sentence(d.entropy_bits, &self.toy(d.toy)),
                awaiting_go: false,
            });
            notices.push(Notice::AwaitingFeedback {
                location,
                guess: d.toy,
            });
        }
        Ok(())
    }

    /// A green press while a pointing pose is being taught stores the arm's present position for the location.
    fn teach_pointing(
        &mut self,
        now: Duration,
        source: crate::game::FeedbackSource,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        let Some(location) = self.game.teaching_location() else {
            return Ok(());
        };
        self.record(
            now,
            EventKind::Feedback {
                value: Feedback::Green,
                source,
                accepted: true,
                reason: "stores the pointing pose".into(),
            },
        )?;
        match self.body.read_pointing_arm() {
            Ok(joints) => {
                self.body.store_pointing_pose(location, &joints);
                self.record(
                    now,
                    EventKind::PoseTaught {
                        location: location as u32 + 1,
                        joints,
                    },
                )?;
                if location + 1 >= self.config.locations
                    && let Err(e) = self.body.release_pointing_arm(false)
                {
                    self.body_failed(now, &e, notices)?;
                }
                self.feed(now, Input::PointTaught { location }, notices)
            }
            Err(e) => self.body_failed(now, &e, notices),
        }
    }

    fn gesture(
        &mut self,
        now: Duration,
        name: String,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        let result = self.body.gesture(&name);
        if let (Some(start), Some(w)) = (self.press_started.take(), &self.stopwatch) {
            self.reaction_latency = Some(w().saturating_sub(start));
        }
        self.record(now, EventKind::Act(Act::Gesture { name }))?;
        match result {
            Ok(steps) => {
                for (delay, pose) in steps {
                    notices.push(Notice::After {
                        delay,
                        command: Command::GestureStep {
                            epoch: self.motion_epoch,
                            pose,
                        },
                    });
                }
            }
            Err(e) => self.body_failed(now, &e, notices)?,
        }
        self.body_warnings(now)
    }

    /// Records the body's warnings (clamped targets and the like).
    fn body_warnings(&mut self, now: Duration) -> Result<(), RecordError> {
        for message in self.body.take_warnings() {
            tracing::warn!("robot: {message}");
            self.record(
                now,
                EventKind::Warning {
                    part: "robot".into(),
                    message,
                },
            )?;
        }
        Ok(())
    }

    /// The body failed: record it once, tell the driver, and wait for it to come back. A motion the stop
    /// refused is recorded as refused: the body is not lost.
    fn body_failed(
        &mut self,
        now: Duration,
        e: &PartError,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        if e.refused {
            return self.refuse(now, e.part.clone(), &e.message);
        }
        tracing::warn!("{e}");
        if !self.body_lost {
            self.body_lost = true;
            self.record(
                now,
                EventKind::PartStatus {
                    part: e.part.clone(),
                    connected: false,
                    detail: e.message.clone(),
                },
            )?;
        }
        notices.push(Notice::PartLost {
            part: e.part.clone(),
            reason: e.message.clone(),
        });
        Ok(())
    }

    fn retry_parts(&mut self, now: Duration, notices: &mut Vec<Notice>) -> Result<(), RecordError> {
        if !self.body_lost {
            return Ok(());
        }
        match self.body.reconnect() {
            Ok(true) => {
                self.body_lost = false;
                self.record(
                    now,
                    EventKind::PartStatus {
                        part: "robot".into(),
                        connected: true,
                        detail: self.body.describe(),
                    },
                )?;
                self.body_warnings(now)?;
                if let Some((id, location)) = self.stalled.take() {
                    self.point(now, id, location, notices)?;
                }
            }
            Ok(false) => notices.push(Notice::PartLost {
                part: "robot".into(),
                reason: self.body.describe(),
            }),
            Err(e) => self.body_failed(now, &e, notices)?,
        }
        Ok(())
    }

    /// Points (or, when the body is lost, keeps the motion until it is back).
    fn point(
        &mut self,
        now: Duration,
        id: u64,
        location: usize,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        self.record(
            now,
            EventKind::Act(Act::Point {
                id,
                location: location as u32 + 1,
            }),
        )?;
        let result = if self.body_lost {
            Err(PartError::new("robot", "lost"))
        } else {
            self.body.point(location)
        };
        self.body_warnings(now)?;
        match result {
            Ok(delay) => notices.push(Notice::After {
                delay,
                command: Command::Game(Input::ActionDone { id }),
            }),
            Err(e) => {
                if !e.refused {
                    self.stalled = Some((id, location));
                }
                self.body_failed(now, &e, notices)?;
            }
        }
        Ok(())
    }

    /// A press that is recorded but never applied, with the reason.
    fn record_ignored(
        &mut self,
        now: Duration,
        value: Feedback,
        source: crate::game::FeedbackSource,
        reason: String,
    ) -> Result<(), RecordError> {
        self.record(
            now,
            EventKind::Feedback {
                value,
                source,
                accepted: false,
                reason,
            },
        )
    }

    /// How long the game waits for a sentence of this length before it goes on.
    fn wait_for(&self, spoken: Duration) -> Duration {
        if self.config.protocol.wait_for_speech {
            spoken
        } else {
            Duration::ZERO
        }
    }

    /// Records a started sentence's clips and the voice's messages, and schedules the mouth's lip-sync steps;
    /// returns how long the sentence lasts (zero when the voice failed).
    fn spoken(
        &mut self,
        now: Duration,
        id: u64,
        result: Result<parts::Spoken, PartError>,
        notices: &mut Vec<Notice>,
    ) -> Result<Duration, RecordError> {
        let spoken = match result {
            Ok(s) => s,
            Err(e) => {
                self.warn(now, &e)?;
                return Ok(Duration::ZERO);
            }
        };
        self.voice_warnings(now)?;
        let us = |d: Duration| (now + d).as_micros() as u64;
        for c in &spoken.clips {
            self.record(
                now,
                EventKind::Clip {
                    id,
                    key: c.key.clone(),
                    file: c.file.clone(),
                    begin_us: us(c.start),
                    end_us: us(c.end),
                },
            )?;
        }
        if self.body.has_mouth() && !spoken.mouth.is_empty() && self.latch.is_open() {
            self.mouth_token += 1;
            let token = self.mouth_token;
            let frame = Duration::from_secs(1) / parts::ENVELOPE_HZ;
            let mut last = f32::NAN;
            for (i, &open) in spoken.mouth.iter().enumerate().step_by(self.mouth_every) {
                // only the changes the servo would show
                if (open - last).abs() >= 0.05 || (open == 0.0 && last != 0.0) {
                    last = open;
                    notices.push(Notice::After {
                        delay: frame * i as u32,
                        command: Command::Mouth { token, open },
                    });
                }
            }
            notices.push(Notice::After {
                delay: spoken.duration,
                command: Command::Mouth { token, open: 0.0 },
            });
        }
        Ok(spoken.duration)
    }

    fn voice_warnings(&mut self, now: Duration) -> Result<(), RecordError> {
        for e in self.voice.take_warnings() {
            self.warn(now, &e)?;
        }
        Ok(())
    }

    fn warn(&mut self, now: Duration, e: &PartError) -> Result<(), RecordError> {
        tracing::warn!("{e}");
        self.record(
            now,
            EventKind::Warning {
                part: e.part.clone(),
                message: e.message.clone(),
            },
        )
    }

    /// Runs an input through the game and carries out every effect, answering decisions at once.
    fn feed(
        &mut self,
        now: Duration,
        input: Input,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        let mut inputs = VecDeque::from([input]);
        while let Some(input) = inputs.pop_front() {
            for effect in self.game.handle(input) {
                if let Some(next) = self.effect(now, effect, notices)? {
                    inputs.push_back(next);
                }
            }
        }
        Ok(())
    }

    fn effect(
        &mut self,
        now: Duration,
        effect: Effect,
        notices: &mut Vec<Notice>,
    ) -> Result<Option<Input>, RecordError> {
        match effect {
            Effect::Decide {
                location,
                trial,
                excluded,
            } => return self.decide(now, location, trial, excluded, notices),
            Effect::Point { id, location } => self.point(now, id, location, notices)?,
            Effect::Gesture { name } => {
                if !self.body_lost {
                    self.gesture(now, name, notices)?;
                }
            }
            Effect::Say { id, sentence } => {
                let result = self.voice.say(now, &sentence);
                self.record(now, EventKind::Act(Act::Say { id, sentence }))?;
                let delay = self.spoken(now, id, result, notices)?;
                notices.push(Notice::After {
                    delay: self.wait_for(delay),
                    command: Command::Game(Input::ActionDone { id }),
                });
            }
            Effect::PlaySound { id, key } => {
                let result = self.voice.play(now, &key);
                self.record(now, EventKind::Act(Act::Sound { id, key }))?;
                let delay = self.spoken(now, id, result, notices)?;
                notices.push(Notice::After {
                    delay: self.wait_for(delay),
                    command: Command::Game(Input::ActionDone { id }),
                });
            }
            Effect::AwaitFeedback { location, guess } => {
                let name = self.toy(guess);
                self.record(
                    now,
                    EventKind::AwaitFeedback {
                        location: location as u32 + 1,
                        guess: name,
                    },
                )?;
                notices.push(Notice::AwaitingFeedback { location, guess });
            }
            Effect::Beep => {
                if let Err(e) = self.voice.beep(now) {
                    self.warn(now, &e)?;
                }
                self.record(now, EventKind::Act(Act::Beep))?;
            }
            Effect::Learn(outcome) => self.learn(now, outcome)?,
            Effect::FeedbackIgnored {
                value,
                source,
                reason,
            } => self.record_ignored(now, value, source, reason)?,
            Effect::ProblemStarted {
                round,
                problem,
                location,
            } => self.record(
                now,
                EventKind::ProblemStarted {
                    round: round + 1,
                    problem,
                    location: location as u32 + 1,
                },
            )?,
            Effect::ProblemEnded {
                round,
                problem,
                location,
                trials,
                solved,
                toy,
            } => {
                let toy = toy.map(|t| self.toy(t));
                self.record(
                    now,
                    EventKind::ProblemEnded(ProblemRecord {
                        round: round + 1,
                        problem,
                        location: location as u32 + 1,
                        trials,
                        solved,
                        toy,
                    }),
                )?
            }
            Effect::RoundStarted { round } => {
                self.record(now, EventKind::RoundStarted { round: round + 1 })?
            }
            Effect::AwaitSwap => {
                // the old placement no longer holds until the new one is entered
                self.placement = None;
                self.record(now, EventKind::AwaitSwap)?;
                notices.push(Notice::AwaitingSwap);
            }
            Effect::AwaitPointTeaching { location } => {
                if location == 0
                    && let Err(e) = self.body.release_pointing_arm(true)
                {
                    self.body_failed(now, &e, notices)?;
                }
                self.record(
                    now,
                    EventKind::AwaitPointTeaching {
                        location: location as u32 + 1,
                    },
                )?;
                notices.push(Notice::AwaitingPointTeaching { location });
            }
            Effect::Paused => self.record(now, EventKind::Paused)?,
            Effect::Resumed => self.record(now, EventKind::Resumed)?,
            // recorded by sync_stop, which sent the game its stop
            Effect::Stopped => {}
            Effect::Finished { reason } => {
                self.finished = true;
                // the session is over: the robot goes to its stop behaviour and stays there
                if self.latch.is_open() {
                    self.latch
                        .engage(StopCause::Exit("the session ended".into()));
                    self.stops_seen = self.latch.engagements();
                    if let Err(e) = self.body.stop() {
                        self.warn(now, &e)?;
                    }
                }
                let end = self
                    .end_reason
                    .take()
                    .unwrap_or_else(|| crate::timeline::ended::NORMAL.to_string());
                self.record(
                    now,
                    EventKind::Ended {
                        reason: end,
                        detail: reason.clone(),
                    },
                )?;
                notices.push(Notice::Finished { reason });
            }
        }
        Ok(None)
    }

    fn decide(
        &mut self,
        now: Duration,
        location: usize,
        trial: u32,
        excluded: u64,
        notices: &mut Vec<Notice>,
    ) -> Result<Option<Input>, RecordError> {
        let allowed = self.learner.all_actions() & !excluded;
        let p = self.learner.policy(location, allowed);
        let choice = self.learner.choose(location, allowed, &mut self.choice_rng);
        let (toy, overridden) = match self.pending_override.take() {
            Some(t) => (t, t != choice.action),
            None => (choice.action, false),
        };
        let decision = Decision {
            toy,
            proposed: choice.action,
            overridden,
            entropy_bits: choice.entropy_bits,
            p_guess: p.get(toy).copied().unwrap_or(0.0),
        };
        let speech = &self.config.speech;
        let phrase_key = if speech.express_uncertainty {
            speech.levels[speech.level_index(choice.entropy_bits)]
                .key
                .clone()
        } else {
            String::new()
        };
        let record = DecisionRecord {
            round: self.game.round() + 1,
            problem: self.game.problem(),
            location: location as u32 + 1,
            trial,
            q: self.learner.q_row(location).to_vec(),
            p,
            entropy_bits: choice.entropy_bits,
            phrase_key,
            proposed: self.toy(choice.action),
            guess: self.toy(toy),
            overridden,
            excluded: (0..self.config.toys.len())
                .filter(|t| excluded & (1 << t) != 0)
                .map(|t| self.toy(t))
                .collect(),
        };
        let sentence = self
            .config
            .speech
            .guess_sentence(decision.entropy_bits, &record.guess);
        let next = NextGuess {
            location,
            decision,
            p: record.p.clone(),
            sentence,
            awaiting_go: self.supervision != Supervision::Off,
        };
        self.record(now, EventKind::Decision(record))?;
        if self.supervision == Supervision::Off {
            self.next = Some(next);
            return Ok(Some(Input::Decided(decision)));
        }
        self.go_token += 1;
        self.held = Some(next);
        notices.push(Notice::AwaitingGo {
            countdown: match self.supervision {
                Supervision::Countdown { seconds } => {
                    Some(Duration::from_secs_f64(seconds.max(0.0)))
                }
                _ => None,
            },
            token: self.go_token,
        });
        Ok(None)
    }

    fn learn(&mut self, now: Duration, o: TrialOutcome) -> Result<(), RecordError> {
        let TrialOutcome {
            round,
            problem,
            location,
            trial,
            decision,
            feedback,
            source,
            phrase_key: _,
            phrase,
            outcome,
            next_location,
        } = o;
        self.learner
            .update(location, decision.toy, feedback.reward(), next_location);
        self.last_update = Some((location, decision.toy));
        let true_toy = self
            .placement
            .as_ref()
            .and_then(|p| p.get(location))
            .map(|&t| self.toy(t));
        let record = TrialRecord {
            round: round + 1,
            problem,
            location: location as u32 + 1,
            trial,
            true_toy,
            guess: self.toy(decision.toy),
            overridden: decision.overridden,
            feedback: feedback.sign(),
            source,
            entropy_bits: decision.entropy_bits,
            p_guess: decision.p_guess,
            phrase,
            q_after: self.learner.q_row(location).to_vec(),
            outcome: format!("{outcome:?}"),
            reaction_latency_us: self.reaction_latency.take().map(|d| d.as_micros() as u64),
        };
        self.press_started = None;
        let flag = record.true_toy.as_ref().and_then(|truth| {
            let right = *truth == record.guess;
            match (right, feedback) {
                (false, Feedback::Green) => Some(format!(
                    "probable incorrect feedback: green for {} at location {}, where the {truth} is",
                    record.guess, record.location
                )),
                (true, Feedback::Red) => Some(format!(
                    "probable incorrect feedback: red for {} at location {}, which is right",
                    record.guess, record.location
                )),
                _ => None,
            }
        });
        self.record(now, EventKind::Trial(record))?;
        if let Some(what) = flag {
            self.record(now, EventKind::Deviation { what })?;
        }
        Ok(())
    }
}

/// The children's answer to a guess, with their configured mistakes: one uniform draw per answer.
#[inline]
pub fn children_answer<R: rand::Rng + ?Sized>(
    guess_is_right: bool,
    false_positive: f64,
    false_negative: f64,
    rng: &mut R,
) -> Feedback {
    let u = crate::rng::uniform_f64(rng);
    match (guess_is_right, u) {
        (true, u) if u < false_negative => Feedback::Red,
        (true, _) => Feedback::Green,
        (false, u) if u < false_positive => Feedback::Green,
        (false, _) => Feedback::Red,
    }
}
