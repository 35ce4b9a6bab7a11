//! A session ties the game, the learner, the recorder and Kaspar's parts together: the one place where an
//! effect of the game meets the learner or the hardware, and where every input, decision, effect and operator
//! action becomes an event of the timeline. Time comes in as an argument; the session owns no clock.

mod command;
mod effects;
mod learning;
mod motion;
pub mod parts;
mod speech;
mod stopped;

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;

use crate::config::Config;
use crate::game::{Decision, Effect, Feedback, Game, Input, TrialOutcome};
use crate::learner::Learner;
use crate::rng::{SessionRng, Stream, stream};
use crate::stop::{StopCause, StopLatch, StopState};
use crate::timeline::{
    Act, DecisionRecord, EventKind, OperatorAction, ProblemRecord, Recorder, Supervision,
    TrialRecord,
};
pub use parts::{Body, PartError, Voice};

pub use command::*;

/// The state to return to when a press is undone.
struct UndoPoint {
    game: Game,
    learner: Learner,
    problem: u32,
    trial: u32,
    last_update: Option<(usize, usize)>,
}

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

    /// Whether one of the body's buses is lost.
    pub fn any_bus_lost(&self) -> bool {
        self.body.any_bus_lost()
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
        // stopped, released, or resumed with Kaspar still on its way back to rest: the trial is not yet taken up
        let command = if self.latch.is_open() && !self.game.is_stopped() {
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
}
