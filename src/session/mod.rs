//! A session ties the game, the learner, the recorder and Kaspar's parts together: the one place where an
//! effect of the game meets the learner or the hardware, and where every input, decision, effect and operator
//! action becomes an event of the timeline. Time comes in as an argument; the session owns no clock.

mod command;
mod dispatch;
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
pub use parts::{Body, PartError, PartErrorKind, Voice};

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

    /// The joints free for a child's hand (teaching a pointing pose), by name.
    pub fn held_by_hand(&self) -> Vec<String> {
        self.body.held_by_hand()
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
        // the servos read back and held where they stand before the first motion
        if let Err(e) = self.body.wake() {
            self.body_failed(now, &e, &mut notices)?;
        }
        self.body_warnings(now)?;
        self.feed(now, Input::Start, &mut notices)?;
        Ok(notices)
    }
}
