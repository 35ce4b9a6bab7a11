//! The one loop that runs a session in time, headless or live: it gives the session its commands (an
//! agent's, another module's or the window's as they come, and its own timed follow-ups from the
//! [`TimedQueue`]), checks the robot's health between them, and tells [`Hooks`] what the live window needs
//! (a view to publish, a close to follow). The clock decides whether waiting is real (paced, live) or a jump
//! (`--fast`).

use std::sync::mpsc::{Receiver, RecvTimeoutError, TryRecvError};
use std::time::{Duration, Instant};

use crate::run::clock::Clock;
use crate::run::driver::Agent;
use crate::run::queue::TimedQueue;
use crate::session::{Command, Notice, RecordError, Session};

/// What a runner does around the session beyond giving it commands. The defaults are a headless run's.
pub trait Hooks {
    /// The session changed: show it (with the time a held guess's countdown ends, and its token).
    fn publish(&mut self, _session: &Session, _now: Duration, _countdown: Option<(Duration, u64)>) {
    }
    /// Whether the run is to end now (the window let the session go).
    fn closing(&self) -> bool {
        false
    }
    /// Whether the run goes on after the game finished (the window shows it until it is closed); it then
    /// ends when its inputs are gone.
    fn outlives_game(&self) -> bool {
        false
    }
    /// Whether a held guess without a countdown waits for a person's go; nobody supervises a headless run,
    /// where a held guess goes at once.
    fn supervised(&self) -> bool {
        false
    }
    /// The recording failed: a headless run ends with the error; the window shows it and goes on.
    fn failed(&mut self, e: RecordError) -> Result<(), RecordError> {
        Err(e)
    }
    /// A command the hook carries out itself instead of the session (true: the session never sees it).
    fn intercept(&mut self, _command: &Command) -> bool {
        false
    }
}

/// A run without a window.
pub struct Headless;

impl Hooks for Headless {}

/// A session's run: its clock, who answers it, where outside commands come from, and its hooks.
pub struct Runner<'a> {
    clock: &'a mut dyn Clock,
    agent: &'a mut dyn Agent,
    inputs: Option<&'a Receiver<Command>>,
    hooks: &'a mut dyn Hooks,
    queue: TimedQueue,
    notices: Vec<Notice>,
    /// When a held guess's countdown ends, and its token (for the window).
    countdown: Option<(Duration, u64)>,
    /// Something the window shows changed since it was last published.
    changed: bool,
    /// When the robot's health is checked next.
    next_check: Option<Duration>,
}

impl<'a> Runner<'a> {
    pub fn new(
        clock: &'a mut dyn Clock,
        agent: &'a mut dyn Agent,
        inputs: Option<&'a Receiver<Command>>,
        hooks: &'a mut dyn Hooks,
    ) -> Self {
        Self {
            clock,
            agent,
            inputs,
            hooks,
            queue: TimedQueue::default(),
            notices: Vec::new(),
            countdown: None,
            changed: true,
            next_check: None,
        }
    }

    /// Runs the session until it finishes (or, when it outlives the game, until it is closed or its inputs
    /// are gone), or until nothing is left to do.
    pub fn run(mut self, session: &mut Session) -> Result<(), RecordError> {
        // what the agent knows before the game starts (the placement, a first override) comes first
        for cmd in self.agent.begin() {
            self.apply(session, cmd)?;
        }
        match session.start(self.clock.now()) {
            Ok(n) => self.notices.extend(n),
            Err(e) => self.hooks.failed(e)?,
        }
        self.next_check = self
            .clock
            .health_every()
            .map(|e| self.clock.now().saturating_add(e));
        loop {
            self.take_notices(session);
            if session.is_finished() && !self.hooks.outlives_game() {
                return Ok(());
            }
            if std::mem::take(&mut self.changed) {
                self.hooks
                    .publish(session, self.clock.now(), self.countdown);
            }
            if self.hooks.closing() {
                return Ok(());
            }
            let going = match self.inputs {
                None => self.next_queued(session)?,
                Some(rx) => self.next_input(session, rx)?,
            };
            if !going {
                return Ok(());
            }
        }
    }

    /// Gives the session a command and keeps what it answers.
    fn apply(&mut self, session: &mut Session, cmd: Command) -> Result<(), RecordError> {
        if self.hooks.intercept(&cmd) {
            return Ok(());
        }
        if cmd == Command::Veto {
            self.countdown = None;
        }
        let quiet = cmd.is_quiet();
        let stops = session.latch().engagements();
        match session.command(self.clock.now(), cmd) {
            Ok(n) => {
                self.changed |= !quiet || !n.is_empty() || session.latch().engagements() != stops;
                self.notices.extend(n);
                Ok(())
            }
            Err(e) => {
                self.changed = true;
                self.hooks.failed(e)
            }
        }
    }

    /// Queues what the notices ask to be given back, and what the agent answers to each.
    fn take_notices(&mut self, session: &Session) {
        let now = self.clock.now();
        for notice in std::mem::take(&mut self.notices) {
            if !self.queue.take_notice(now, &notice)
                && let Notice::AwaitingGo { countdown, token } = &notice
            {
                self.countdown = None;
                let go = Command::Go {
                    token: Some(*token),
                };
                match countdown {
                    Some(d) => {
                        let at = now.saturating_add(*d);
                        self.countdown = Some((at, *token));
                        self.queue.push(at, go);
                    }
                    None if !self.hooks.supervised() => self.queue.push(now, go),
                    None => {}
                }
            }
            for (delay, cmd) in self.agent.on_notice(&notice) {
                self.queue.push(now.saturating_add(delay), cmd);
            }
        }
        if session.next_guess().is_none_or(|n| !n.awaiting_go) {
            self.countdown = None;
        }
    }

    /// Without outside inputs: the next queued command at its time, the health check between them. False
    /// when nothing is left.
    fn next_queued(&mut self, session: &mut Session) -> Result<bool, RecordError> {
        if let (Some(check), Some(every), Some(at)) = (
            self.next_check,
            self.clock.health_every(),
            self.queue.next_at(),
        ) && check < at
        {
            self.clock.wait_until(check);
            self.next_check = Some(check.saturating_add(every));
            self.apply(session, Command::CheckParts)?;
            return Ok(true);
        }
        let Some((at, cmd)) = self.queue.pop_next() else {
            return Ok(false);
        };
        self.wait_for(at, &cmd);
        self.apply(session, cmd)?;
        Ok(true)
    }

    fn wait_for(&mut self, at: Duration, cmd: &Command) {
        if *cmd == Command::RetryParts {
            self.clock.wait_retry(at);
        } else {
            self.clock.wait_until(at);
        }
    }

    /// With outside inputs: a command from outside comes before the next queued one (or the health check)
    /// if it is there first; while nothing is due the run waits for one in real time. False when the inputs
    /// are gone and nothing is left to do.
    fn next_input(
        &mut self,
        session: &mut Session,
        rx: &Receiver<Command>,
    ) -> Result<bool, RecordError> {
        let due = match (self.queue.next_at(), self.next_check) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let mut wait = due.map_or(Duration::from_secs(1), |at| self.clock.real_wait(at));
        if self.countdown.is_some() && self.hooks.supervised() {
            // the window's countdown ticks
            wait = wait.min(Duration::from_millis(100));
        }
        let before = Instant::now();
        let Some(got) = self.receive(rx, wait) else {
            return Ok(false);
        };
        if self.queue.is_empty() || got.is_some() {
            self.clock.waited(before.elapsed());
        }
        if let Some(cmd) = got {
            self.apply(session, cmd)?;
            return Ok(true);
        }
        let every = self.clock.health_every();
        match (self.next_check, every) {
            (Some(check), Some(e)) if self.clock.real_wait(check).is_zero() => {
                self.next_check = Some(self.clock.now().max(check).saturating_add(e));
                return self.apply(session, Command::CheckParts).map(|()| true);
            }
            // a clock without a health period: nothing queued and nothing came, the check, then wait again
            (None, _) | (_, None) if self.queue.is_empty() => {
                return self.apply(session, Command::CheckParts).map(|()| true);
            }
            _ => {}
        }
        match self.queue.next_at() {
            Some(at) if self.clock.real_wait(at).is_zero() => {
                if let Some((at, cmd)) = self.queue.pop_next() {
                    self.wait_for(at, &cmd);
                    self.apply(session, cmd)?;
                }
            }
            // woken for the window's countdown
            _ => self.changed |= self.countdown.is_some(),
        }
        Ok(true)
    }

    /// Waits at most `wait` for an outside command: `Some(None)` when none came, `None` when the inputs are
    /// gone and the run is over.
    fn receive(&mut self, rx: &Receiver<Command>, wait: Duration) -> Option<Option<Command>> {
        let gone =
            |queue: &TimedQueue, hooks: &dyn Hooks| queue.is_empty() || hooks.outlives_game();
        match rx.try_recv() {
            Ok(c) => Some(Some(c)),
            Err(TryRecvError::Disconnected) if gone(&self.queue, &*self.hooks) => None,
            Err(_) if wait.is_zero() && !self.queue.is_empty() => Some(None),
            Err(_) => match rx.recv_timeout(wait.max(Duration::from_millis(1))) {
                Ok(c) => Some(Some(c)),
                Err(RecvTimeoutError::Timeout) => Some(None),
                Err(RecvTimeoutError::Disconnected) if gone(&self.queue, &*self.hooks) => None,
                Err(RecvTimeoutError::Disconnected) => Some(None),
            },
        }
    }
}
