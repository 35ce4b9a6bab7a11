//! Kaspar's body without a session, for the Body panel: the robot connected on a thread of its own, which
//! takes the panel's requests (a joint, the readback, a limb freed and taken back, a pose captured, poses and
//! gestures installed, applied and played) through the robot's one gate, and publishes a snapshot the panel
//! reads as it reads a session's. The stop is the robot's own latch: the console's stop reaches the servos
//! from the window's thread first; a person releases it, and only Resume (back to rest at a quarter of each
//! limit) takes the robot up again. Nothing is recorded: there is no session. The program's exit paths
//! (signals, a panic) stop it as they stop a session's robot.

use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use parking_lot::Mutex;

use crate::body::GestureStep;
use crate::config::Config;
use crate::robot::StopHandle;
use crate::run::setup::{RobotOptions, build_body};
use crate::session::{Body, BodyRequest, Command};
use crate::stop::{StopCause, StopState};
use crate::view::{BodyView, Snapshot, StopView};

/// How often the body's health is checked (as a session's idle check does).
const HEALTH: Duration = Duration::from_millis(500);
/// How often the thread looks at its queue of a gesture's later steps.
const TICK: Duration = Duration::from_millis(20);

/// A connected body without a session.
pub struct Bench {
    tx: Sender<Command>,
    snapshot: Arc<Mutex<Arc<Snapshot>>>,
    stop: StopHandle,
    thread: Option<JoinHandle<()>>,
    _registration: crate::exit::Registration,
}

/// Records nothing: a bench has no session to record (the exit paths need a recorder to end).
struct Nowhere;

impl crate::timeline::Recorder for Nowhere {
    fn record(&mut self, _t: Duration, _kind: crate::timeline::EventKind) -> std::io::Result<()> {
        Ok(())
    }
}

impl Bench {
    /// Connects the body `robot` names; `repaint` is called after each change. A robot of no servos
    /// (`--robot none`) has nothing to drive and is refused.
    pub fn start(
        config: &Config,
        robot: &RobotOptions,
        repaint: Box<dyn Fn() + Send>,
    ) -> Result<Self, crate::run::RunError> {
        let setup = build_body(config, robot)?;
        let stop = setup.stop.clone();
        let registration = crate::exit::register(
            stop.clone(),
            crate::timeline::GuardedRecorder::new(Box::new(Nowhere)),
        );
        let mut body = setup.body;
        if body.editor().is_none() {
            return Err(crate::run::RunError::Unreachable(
                "the console runs without a robot (--robot none): there are no joints to move"
                    .into(),
            ));
        }
        let sim = setup.sim;
        let snapshot = Arc::new(Mutex::new(Arc::new(Snapshot::default())));
        let (tx, rx) = mpsc::channel();
        let (shared, handle) = (snapshot.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("bench".into())
            .spawn(move || {
                let _sim = sim;
                let mut t = Thread {
                    body,
                    stop: handle,
                    later: Vec::new(),
                    warnings: Vec::new(),
                };
                t.publish(&shared);
                repaint();
                t.run(&rx, &shared, &*repaint);
            })
            .map_err(crate::run::RunError::Thread)?;
        Ok(Self {
            tx,
            snapshot,
            stop,
            thread: Some(thread),
            _registration: registration,
        })
    }

    /// What the panel shows: the body, the joints' positions, the joints free, the stop.
    pub fn snapshot(&self) -> Arc<Snapshot> {
        self.snapshot.lock().clone()
    }

    pub fn send(&self, command: Command) {
        let _ = self.tx.send(command);
    }

    /// The stop, from the caller's thread: the latch, then the stop behaviour on every bus.
    pub fn stop(&self, by: &str) {
        if let Err(e) = self.stop.stop(StopCause::Operator(by.to_string())) {
            tracing::warn!("stopping the robot: {e}");
        }
        let _ = self.tx.send(Command::CheckParts);
    }

    pub fn stop_state(&self) -> StopState {
        self.stop.latch().state()
    }

    /// Why a session must not take the robot over now: it is stopped (a session would energise it without
    /// the person's release), or joints are free for a hand (a session would take them back).
    pub fn holds_back(&self) -> Option<String> {
        if self.stop_state() != StopState::Running {
            return Some(
                "Kaspar is stopped (in the Body panel): release the stop and resume there first, or \
                 Disconnect Kaspar"
                    .into(),
            );
        }
        let free = self.snapshot().held_by_hand.clone();
        (!free.is_empty()).then(|| {
            format!(
                "torque is off for {} (in the Body panel): take it back gently there first",
                free.join(", ")
            )
        })
    }
}

impl Drop for Bench {
    fn drop(&mut self) {
        let (tx, _) = mpsc::channel();
        // the thread ends when its channel closes; the robot goes to its stop behaviour as it drops
        drop(std::mem::replace(&mut self.tx, tx));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The bench's thread.
struct Thread {
    body: Box<dyn Body>,
    stop: StopHandle,
    /// A gesture's later steps: when, which keyframe, and the stop's count when the gesture began.
    later: Vec<(Instant, GestureStep, u64)>,
    warnings: Vec<String>,
}

impl Thread {
    fn run(&mut self, rx: &Receiver<Command>, shared: &Mutex<Arc<Snapshot>>, repaint: &dyn Fn()) {
        let mut checked = Instant::now();
        loop {
            // the idle health check a session makes: a servo's alarm stops the robot, a lost bus is
            // said and tried again
            if checked.elapsed() >= HEALTH {
                checked = Instant::now();
                let lost = self.body.any_bus_lost();
                let r = if lost {
                    self.body.reconnect().map(|_| ())
                } else {
                    self.body.check()
                };
                if let Err(e) = r
                    && !lost
                {
                    self.warnings.push(e.to_string());
                }
            }
            let wait = self
                .later
                .iter()
                .map(|(at, _, _)| at.saturating_duration_since(Instant::now()))
                .min()
                .unwrap_or(TICK * 10)
                .min(TICK * 10);
            match rx.recv_timeout(wait) {
                Ok(c) => self.apply(c),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return,
            }
            self.steps();
            self.warnings.extend(self.body.take_warnings());
            self.publish(shared);
            repaint();
        }
    }

    /// A gesture's later steps that are due, unless a stop came since the gesture began.
    fn steps(&mut self) {
        let now = Instant::now();
        let stops = self.stop.latch().engagements();
        let (due, rest): (Vec<_>, Vec<_>) = std::mem::take(&mut self.later)
            .into_iter()
            .partition(|(at, _, _)| *at <= now);
        self.later = rest;
        for (_, step, epoch) in due {
            if epoch == stops {
                let r = self.body.pose_in(&step.pose, step.move_s).map(|_| ());
                self.said(r);
            }
        }
    }

    fn said(&mut self, r: Result<(), crate::session::PartError>) {
        if let Err(e) = r {
            self.warnings.push(e.to_string());
        }
    }

    fn apply(&mut self, command: Command) {
        match command {
            Command::Body(request) => self.request(request),
            Command::Pose(name) => {
                let r = self.body.pose(&name).map(|_| ());
                self.said(r);
            }
            Command::Gesture(name) => match self.body.gesture(&name) {
                Ok(later) => {
                    let now = Instant::now();
                    let epoch = self.stop.latch().engagements();
                    self.later
                        .extend(later.into_iter().map(|(d, s)| (now + d, s, epoch)));
                }
                Err(e) => self.warnings.push(e.to_string()),
            },
            Command::Stop => {
                if let Err(e) = self.stop.stop(StopCause::Operator("the Body panel".into())) {
                    self.warnings.push(e.to_string());
                }
            }
            Command::ReleaseStop if !self.stop.latch().release() => {
                self.warnings
                    .push("release: the robot is not stopped".into());
            }
            Command::Game(crate::game::Input::Resume) => {
                let r = self.body.resume_to_rest().map(|_| ());
                self.said(r);
            }
            _ => {}
        }
    }

    fn request(&mut self, request: BodyRequest) {
        let Some(e) = self.body.editor() else {
            return;
        };
        let r = match request {
            // refused by the robot's gate while it is stopped, as a session's is
            BodyRequest::MoveJoint { joint, deg } => e.move_joint(&joint, deg).map(|_| ()),
            BodyRequest::ReadJoints => e.read_joints().map(|_| ()),
            BodyRequest::Free { joints, free } => e.free_joints(&joints, free),
            BodyRequest::Capture { pose } => e.capture(&pose).map(|_| ()),
            BodyRequest::Install { poses, gestures } => e.install(&poses, &gestures),
            BodyRequest::Previewed { .. } | BodyRequest::Saved { .. } => Ok(()),
        };
        self.said(r);
    }

    fn publish(&self, shared: &Mutex<Arc<Snapshot>>) {
        let mut body = BodyView::default();
        if let Some((config, present)) = self.body.editing_view() {
            body = BodyView {
                config: Some(config.clone()),
                present,
                ..BodyView::of(&config)
            };
        }
        let latch = self.stop.latch();
        let snap = Snapshot {
            body,
            held_by_hand: self.body.held_by_hand(),
            stopped: match latch.state() {
                StopState::Running => None,
                state => Some(StopView {
                    cause: latch
                        .cause()
                        .map_or_else(|| "stopped".to_string(), |c| c.describe()),
                    released: state == StopState::Released,
                }),
            },
            warnings: self.warnings.iter().rev().take(20).rev().cloned().collect(),
            ..Snapshot::default()
        };
        *shared.lock() = Arc::new(snap);
    }
}
