//! A session ties the game, the learner, the recorder and Kaspar's parts together: the one place where an
//! effect of the game meets the learner or the hardware, and where every input, decision, effect and operator
//! action becomes an event of the timeline. Time comes in as an argument; the session owns no clock.

mod command;
mod dispatch;
mod editing;
mod effects;
mod guard;
mod latency;
mod learning;
mod lipsync;
mod motion;
pub mod parts;
mod speech;
mod stopped;
mod supervisor;
mod undo;

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;

use crate::config::Config;
use crate::game::{Decision, Effect, Feedback, Game, Input, TrialOutcome};
use crate::learner::Learner;
use crate::rng::{SessionRng, Stream, stream};
use crate::stop::{StopCause, StopLatch, StopState};
use crate::timeline::{
    Act, DecisionRecord, EndReason, EventKind, OperatorAction, ProblemRecord, Recorder,
    Supervision, TrialRecord,
};
use guard::MotionGuard;
use latency::Latency;
use lipsync::LipSync;
pub use parts::{Body, BodyEditor, Part, PartError, PartErrorKind, Ports, Voice};
use supervisor::Supervisor;
use undo::UndoHistory;

pub use command::*;

/// Why the game finished, for the recording's `Ended`.
#[derive(Default)]
struct Ending {
    finished: bool,
    /// The reason the recording's `Ended` will carry (`normal` unless an exit said).
    reason: Option<EndReason>,
}

/// One session: the game and the learner, and the parts that own the rest of its state.
pub struct Session {
    config: Config,
    game: Game,
    learner: Learner,
    choice_rng: SessionRng,
    /// The recorder, the body and the voice.
    ports: Ports,
    /// The true toys of the current round, when known.
    placement: Option<Vec<usize>>,
    supervisor: Supervisor,
    undo: UndoHistory,
    lips: LipSync,
    guard: MotionGuard,
    latency: Latency,
    ending: Ending,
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
            ports: Ports {
                recorder,
                body,
                voice,
            },
            placement: None,
            supervisor: Supervisor::default(),
            undo: UndoHistory::default(),
            lips: LipSync::default(),
            guard: MotionGuard::default(),
            latency: Latency::default(),
            ending: Ending::default(),
        }
    }

    /// The session's time runs `speed` times faster than real time (a paced run sped up): lip-sync then
    /// moves the mouth at most about 33 times a real second.
    pub fn with_pace(mut self, speed: f64) -> Self {
        self.lips = LipSync::paced(speed);
        self
    }

    /// Shares the robot's stop latch (the one its buses are gated by).
    pub fn with_latch(mut self, latch: Arc<StopLatch>) -> Self {
        self.guard = MotionGuard::new(latch);
        self
    }

    pub fn latch(&self) -> &Arc<StopLatch> {
        self.guard.latch()
    }

    /// Where the stop stands (running, stopped, released).
    pub fn stop_state(&self) -> StopState {
        self.guard.latch().state()
    }

    /// Ends the session because the program ends (`reason`: one of [`crate::timeline::ended`]): the robot
    /// goes to its stop behaviour, the voice is silenced and the recording gets its `Ended` at once, with no
    /// farewell. After a game that already finished, only the robot is stopped.
    pub fn exit(
        &mut self,
        now: Duration,
        reason: EndReason,
        detail: &str,
    ) -> Result<(), RecordError> {
        self.guard
            .latch()
            .engage(StopCause::Exit(reason.as_str().to_string()));
        if let Err(e) = self.ports.body.stop() {
            self.warn(now, &e)?;
        }
        if self.ending.finished {
            self.guard.all_seen();
            return Ok(());
        }
        self.ending.reason = Some(reason);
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
    pub fn voice_status(&self) -> parts::PartHealth {
        self.ports.voice.status()
    }

    /// The guess Kaspar is about to make or is making (location, toy, sentence), if any.
    pub fn next_guess(&self) -> Option<&NextGuess> {
        self.supervisor.next_guess()
    }

    /// The (location, toy) cell the last press updated.
    pub fn last_update(&self) -> Option<(usize, usize)> {
        self.undo.last_update()
    }

    pub fn can_undo(&self) -> bool {
        self.undo.can_undo()
    }

    pub fn supervision(&self) -> Supervision {
        self.supervisor.mode()
    }

    /// The toy the next guess will be forced to, if the researcher chose one.
    pub fn pending_override(&self) -> Option<usize> {
        self.supervisor.pending_override()
    }

    /// The true toys of the current round, when known.
    pub fn placement(&self) -> Option<&[usize]> {
        self.placement.as_deref()
    }

    /// The real clock that measures the reaction latency (the software's own delay from a press to Kaspar's
    /// reaction); without one it is not measured.
    pub fn with_stopwatch(mut self, stopwatch: Box<dyn Fn() -> Duration + Send>) -> Self {
        self.latency = Latency::with_stopwatch(stopwatch);
        self
    }

    /// What the body says of itself (its buses' status).
    pub fn body_status(&self) -> String {
        self.ports.body.describe()
    }

    /// The joints free for a child's hand (teaching a pointing pose), by name.
    pub fn held_by_hand(&self) -> Vec<String> {
        self.ports.body.held_by_hand()
    }

    /// Whether one of the body's buses is lost.
    pub fn any_bus_lost(&self) -> bool {
        self.ports.body.any_bus_lost()
    }

    pub fn is_body_lost(&self) -> bool {
        self.guard.is_lost()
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
        self.ending.finished
    }

    fn toy(&self, i: usize) -> String {
        self.config.toys.get(i).cloned().unwrap_or_default()
    }

    fn record(&mut self, now: Duration, kind: EventKind) -> Result<(), RecordError> {
        self.ports.recorder.record(now, kind)?;
        Ok(())
    }

    /// Starts the game.
    pub fn start(&mut self, now: Duration) -> Result<Vec<Notice>, RecordError> {
        self.record(now, EventKind::Started)?;
        self.voice_warnings(now)?;
        let mut notices = Vec::new();
        // the servos read back and held where they stand before the first motion
        if let Err(e) = self.ports.body.wake() {
            self.body_failed(now, &e, &mut notices)?;
        }
        self.body_warnings(now)?;
        self.feed(now, Input::Start, &mut notices)?;
        Ok(notices)
    }
}
