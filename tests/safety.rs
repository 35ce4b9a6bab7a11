//! The stop, seen from the servos' side: random interleavings of everything an operator, the children, the
//! parts and the clock can do, against the simulated Kaspar on pseudo-terminals through the real drivers. What
//! is checked is what the simulated servos received, not what the session believes it sent.

// a test here is one scenario told from start to end: its length is the story's, not a function's
#![allow(clippy::too_many_lines, clippy::cognitive_complexity)]

use std::sync::Arc;
use std::time::Duration;

use kaspar_teach::audio::{ClipVoice, RecordingOutput};
use kaspar_teach::config::{Config, Utterance};
use kaspar_teach::game::{Feedback, FeedbackSource, Input};
use kaspar_teach::robot::body::BodyConfig;
use kaspar_teach::robot::sim::{ServoEvent, SimKaspar};
use kaspar_teach::robot::{RESUME_SPEED_SCALE, Robot, RobotBody, StopHandle, serial_opener};
use kaspar_teach::session::{Command, Notice, Session};
use kaspar_teach::stop::{StopCause, StopLatch, StopState};
use kaspar_teach::timeline::{EventKind, SharedRecorder, Supervision};
use proptest::prelude::*;

#[derive(Debug, Clone)]
enum Op {
    Press(bool, u8),
    Gesture(u8),
    Pose(u8),
    Say,
    Sound(u8),
    Pause,
    Resume,
    /// The session's own Stop command (Esc once the window has sent its stop, a script).
    Stop,
    /// The window's stop path, from the test's thread while the session is idle.
    StopDirect,
    /// The window's stop path from another thread while the session is busy with due commands.
    StopWhileBusy(u8),
    Release,
    /// The servos' supply off, then the health check that notices.
    Lose,
    /// The supply back, then the retry.
    Restore,
    /// A limp joint moved by hand (or gravity) while the supply is off: joint, and where in its range (0-255).
    MoveLimp(u8, u8),
    Undo,
    Override(u8),
    Supervise(u8),
    Go,
    Veto,
    /// Time passes: every due command (completions, gesture steps, lip-sync) runs.
    Advance(u16),
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        6 => (any::<bool>(), 0u8..5).prop_map(|(g, s)| Op::Press(g, s)),
        2 => (0u8..4).prop_map(Op::Gesture),
        1 => (0u8..4).prop_map(Op::Pose),
        1 => Just(Op::Say),
        1 => (0u8..6).prop_map(Op::Sound),
        1 => Just(Op::Pause),
        4 => Just(Op::Resume),
        2 => Just(Op::Stop),
        2 => Just(Op::StopDirect),
        2 => (0u8..8).prop_map(Op::StopWhileBusy),
        4 => Just(Op::Release),
        1 => Just(Op::Lose),
        2 => Just(Op::Restore),
        2 => (any::<u8>(), any::<u8>()).prop_map(|(j, at)| Op::MoveLimp(j, at)),
        1 => Just(Op::Undo),
        1 => (0u8..6).prop_map(Op::Override),
        1 => (0u8..3).prop_map(Op::Supervise),
        1 => Just(Op::Go),
        1 => Just(Op::Veto),
        12 => (1u16..3000).prop_map(Op::Advance),
    ]
}

const SOURCES: [FeedbackSource; 5] = [
    FeedbackSource::ButtonBox,
    FeedbackSource::Keyboard,
    FeedbackSource::Window,
    FeedbackSource::Simulated,
    FeedbackSource::Script,
];

/// A session on the simulated Kaspar 1C, with the commands it asked to be given back later.
struct Rig {
    sim: SimKaspar,
    body: BodyConfig,
    session: Session,
    stop: StopHandle,
    recorder: SharedRecorder,
    now: Duration,
    due: Vec<(Duration, u64, Command)>,
    seq: u64,
    powered: bool,
}

impl Rig {
    fn new(seed: u64) -> Self {
        Self::with_body(seed, BodyConfig::kaspar_1c().unwrap())
    }

    fn with_body(seed: u64, body: BodyConfig) -> Self {
        let sim = SimKaspar::start(&body, None).unwrap();
        let latch = Arc::new(StopLatch::new());
        let robot = Robot::connect_gated(sim.body_on_ports(), serial_opener(), latch.clone());
        let stop = robot.stop_handle();
        let config = Config::default();
        let recorder = SharedRecorder::default();
        let voice = ClipVoice::load(&config, None, Box::new(RecordingOutput::new()));
        let session = Session::new(
            config,
            seed,
            None,
            Box::new(recorder.clone()),
            Box::new(RobotBody::new(robot)),
            Box::new(voice),
        )
        .with_latch(latch);
        let mut rig = Self {
            sim,
            body,
            session,
            stop,
            recorder,
            now: Duration::ZERO,
            due: Vec::new(),
            seq: 0,
            powered: true,
        };
        let n = rig.session.start(Duration::ZERO).unwrap();
        rig.take(n);
        rig
    }

    fn take(&mut self, notices: Vec<Notice>) {
        for n in notices {
            if let Notice::After { delay, command } = n {
                self.due.push((self.now + delay, self.seq, command));
                self.seq += 1;
            }
        }
    }

    fn send(&mut self, c: Command) {
        let n = self.session.command(self.now, c).unwrap();
        self.take(n);
    }

    fn advance(&mut self, ms: u16) {
        let until = self.now + Duration::from_millis(ms as u64);
        loop {
            self.due.sort_by_key(|(at, seq, _)| (*at, *seq));
            match self.due.first() {
                Some((at, _, _)) if *at <= until => {
                    let (at, _, c) = self.due.remove(0);
                    self.now = self.now.max(at);
                    self.send(c);
                }
                _ => break,
            }
        }
        self.now = until;
    }

    /// Waits until the servos have taken every byte written so far: a health check's pings are answered only
    /// after what came before them. Returns how many events the servos have logged.
    fn settle(&mut self) -> usize {
        if self.powered {
            self.send(Command::CheckParts);
        }
        self.sim.log().events.len()
    }

    fn gesture_name(&self, i: u8) -> String {
        let names: Vec<&String> = self.body.gestures.keys().collect();
        names[i as usize % names.len()].clone()
    }

    fn pose_name(&self, i: u8) -> String {
        let names: Vec<&String> = self.body.poses.keys().collect();
        names[i as usize % names.len()].clone()
    }

    /// Carries one operation out.
    fn apply(&mut self, op: &Op) {
        match op.clone() {
            Op::Press(green, s) => self.send(Command::Game(Input::Feedback {
                value: if green {
                    Feedback::Green
                } else {
                    Feedback::Red
                },
                source: SOURCES[s as usize % SOURCES.len()],
            })),
            Op::Gesture(i) => {
                let g = self.gesture_name(i);
                self.send(Command::Gesture(g));
            }
            Op::Pose(i) => {
                let p = self.pose_name(i);
                self.send(Command::Pose(p));
            }
            Op::Say => self.send(Command::Say(vec![Utterance::new(
                "greeting",
                "Hello! I am Kaspar.",
            )])),
            Op::Sound(t) => {
                let toy = Config::default().toys[t as usize % 6].clone();
                self.send(Command::Sound(format!("sound_{toy}")));
            }
            Op::Pause => self.send(Command::Game(Input::Pause)),
            Op::Resume => self.send(Command::Game(Input::Resume)),
            Op::Stop => self.send(Command::Stop),
            Op::StopDirect => {
                let _ = self.stop.stop(StopCause::Operator("test".into()));
            }
            Op::StopWhileBusy(delay_ms) => {
                let stop = self.stop.clone();
                let t = std::thread::spawn(move || {
                    std::thread::sleep(Duration::from_micros(delay_ms as u64 * 300));
                    let _ = stop.stop(StopCause::Operator("test, from another thread".into()));
                });
                self.advance(2500);
                t.join().unwrap();
            }
            Op::Release => self.send(Command::ReleaseStop),
            Op::Lose => {
                self.sim.set_powered(false);
                self.powered = false;
                self.send(Command::CheckParts);
            }
            Op::Restore => {
                self.sim.set_powered(true);
                self.powered = true;
                self.send(Command::RetryParts);
            }
            Op::MoveLimp(j, at) => {
                if !self.powered {
                    let joint = &self.body.joints[j as usize % self.body.joints.len()];
                    let deg =
                        joint.min_deg + (joint.max_deg - joint.min_deg) * f64::from(at) / 255.0;
                    self.sim.move_by_hand(&joint.name, deg);
                    // the simulator's bus thread takes it before the supply comes back
                    std::thread::sleep(Duration::from_millis(120));
                }
            }
            Op::Undo => self.send(Command::Undo),
            Op::Override(t) => self.send(Command::Override(t as usize)),
            Op::Supervise(c) => self.send(Command::SetSupervision(match c {
                0 => Supervision::Off,
                1 => Supervision::WaitForGo,
                _ => Supervision::Countdown { seconds: 1.0 },
            })),
            Op::Go => self.send(Command::Go { token: None }),
            Op::Veto => self.send(Command::Veto),
            Op::Advance(ms) => self.advance(ms),
        }
    }
}

/// The bus a servo event came on.
fn bus_of(e: &ServoEvent) -> usize {
    match e {
        ServoEvent::Goal { bus, .. }
        | ServoEvent::Torque { bus, .. }
        | ServoEvent::Ping { bus, .. } => *bus,
    }
}

/// `bus`'s events after the first unbroken run of torque-offs on all of its `servos`, if one came. Each bus
/// is its own line, so only its own events are in order: the simulated buses log side by side, and a bus
/// may still be taking packets written before the stop while another already took its torque-off.
fn after_torque_off_on(
    events: &[ServoEvent],
    bus: usize,
    servos: usize,
) -> Option<Vec<&ServoEvent>> {
    let on_bus: Vec<&ServoEvent> = events.iter().filter(|e| bus_of(e) == bus).collect();
    let mut run = 0;
    for (i, e) in on_bus.iter().enumerate() {
        match e {
            ServoEvent::Torque { on: false, .. } => {
                run += 1;
                if run == servos {
                    return Some(on_bus[i + 1..].to_vec());
                }
            }
            _ => run = 0,
        }
    }
    None
}

/// The stops a sequence of operations made from a running robot, as the servos saw them.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
struct Stops {
    /// With the supply on: every bus's torque-off came, and nothing moved after it.
    checked: usize,
    /// With the supply off: the servos hear nothing, so there is no torque-off to see (and nothing moved).
    unpowered: usize,
}

fn moves(e: &ServoEvent) -> bool {
    matches!(
        e,
        ServoEvent::Goal { .. } | ServoEvent::Torque { on: true, .. }
    )
}

/// Plays `ops` and checks, from the servos' side, that after every stop nothing moved them until a release
/// followed by a resume, and that the resume's motion went at the gentle speed. A stop from a running robot
/// with the supply on must show its torque-off on every servo of every bus (a stop that cannot be checked
/// fails); one with the supply off is counted apart.
fn play(seed: u64, body: BodyConfig, ops: &[Op]) -> Result<Stops, TestCaseError> {
    let mut rig = Rig::with_body(seed, body);
    let body = rig.body.clone();
    let on_bus = |bus: usize| body.joints.iter().filter(|j| body.bus_of(j) == bus).count();
    let mut stops = Stops::default();
    let limit = |bus: usize, id: u8| {
        body.joints
            .iter()
            .find(|j| j.id == id && body.bus_of(j) == bus)
            .map_or(0.0, |j| j.speed_limit_deg_s)
    };
    // one raw AX-12 speed unit (0.666 deg/s) of rounding above a limit is the servo's own resolution
    let slack = 0.7;
    let mut before = rig.settle();
    for (k, op) in ops.iter().enumerate() {
        let was = rig.session.stop_state();
        rig.apply(op);
        let after = rig.settle();
        let now = rig.session.stop_state();
        let log = rig.sim.log();
        let new = &log.events[before..after];
        let what = || format!("op {k} {op:?} ({was:?} -> {now:?}) of {ops:?}");
        let resumed = was == StopState::Released && now == StopState::Running;
        if was != StopState::Running && !resumed {
            // stopped all along: nothing may move a servo
            prop_assert!(
                !new.iter().any(moves),
                "a servo was moved while stopped: {:?}, {}",
                new.iter().find(|e| moves(e)),
                what()
            );
        }
        if was == StopState::Running && now != StopState::Running {
            // the stop of this op: once its torque-off went out on a bus, nothing more moves there
            if rig.powered {
                for bus in 0..body.buses.len() {
                    let rest = after_torque_off_on(new, bus, on_bus(bus));
                    prop_assert!(
                        rest.is_some(),
                        "the stop's torque-off did not reach every servo of bus {bus}: {:?}, {}",
                        new.iter().filter(|e| bus_of(e) == bus).collect::<Vec<_>>(),
                        what()
                    );
                    let rest = rest.unwrap_or_default();
                    prop_assert!(
                        !rest.iter().any(|e| moves(e)),
                        "a servo of bus {bus} was moved after the stop's torque-off: {:?}, {}",
                        rest.iter().find(|e| moves(e)),
                        what()
                    );
                }
                stops.checked += 1;
            } else {
                prop_assert!(
                    !new.iter().any(moves),
                    "a servo without supply was moved: {:?}, {}",
                    new.iter().find(|e| moves(e)),
                    what()
                );
                stops.unpowered += 1;
            }
        }
        // every goal within its joint's limit, the resume's within the gentle share of it
        let share = if resumed { RESUME_SPEED_SCALE } else { 1.0 };
        for e in new {
            if let ServoEvent::Goal {
                bus,
                id,
                speed_deg_s,
                ..
            } = e
            {
                prop_assert!(
                    *speed_deg_s <= limit(*bus, *id) * share + slack,
                    "servo {id} at {speed_deg_s} deg/s (resumed: {resumed}), {}",
                    what()
                );
            }
        }
        prop_assert!(log.out_of_range.is_empty(), "{:?}", log.out_of_range);
        drop(log);
        before = after;
    }
    // every press while stopped was recorded and ignored as "stopped", never applied
    let events = rig.recorder.events();
    let mut stopped = false;
    for e in &events {
        match &e.kind {
            EventKind::Stopped { .. } => stopped = true,
            EventKind::Resumed => stopped = false,
            EventKind::Feedback { accepted, .. } if stopped => {
                prop_assert!(!accepted, "a press was applied while stopped at {}", e.t_us);
            }
            _ => {}
        }
    }
    Ok(stops)
}

/// Random sequences of at most `max_ops` operations on `body`, 40 of them (and the failures kept in
/// safety.proptest-regressions first). Every stop from a running robot with the supply on is checked or
/// fails its case; the stops checked are counted over all the cases, so that the property cannot pass by
/// checking nothing: at least 20 in 40 cases (40 cases check 40 to 55 stops, and see 0 to 11 more made with
/// the supply off).
fn stops_hold(body: fn() -> BodyConfig, max_ops: usize) -> Stops {
    let config = ProptestConfig {
        cases: 40,
        max_shrink_iters: 200,
        source_file: Some(file!()),
        ..ProptestConfig::default()
    };
    let mut runner = proptest::test_runner::TestRunner::new(config);
    let total = std::cell::Cell::new(Stops::default());
    let strategy = (0u64..1000, proptest::collection::vec(op(), 1..max_ops));
    let result = runner.run(&strategy, |(seed, ops)| {
        let stops = play(seed, body(), &ops)?;
        let t = total.get();
        total.set(Stops {
            checked: t.checked + stops.checked,
            unpowered: t.unpowered + stops.unpowered,
        });
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}\n{runner}");
    }
    let total = total.get();
    assert!(total.checked >= 20, "only {total:?} stops in 40 cases");
    total
}

#[test]
fn after_a_stop_no_servo_moves_until_a_release_and_a_resume() {
    stops_hold(|| BodyConfig::kaspar_1c().unwrap(), 60);
}

/// The same on Kaspar 3: HerkuleX servos (moved by play time) and RC servos on a Maestro (no position
/// feedback), on two buses.
#[test]
fn after_a_stop_no_servo_of_kaspar_3_moves_until_a_release_and_a_resume() {
    stops_hold(|| BodyConfig::kaspar_3().unwrap(), 40);
}

/// Found by the proptest above: an undo after Resume but before Kaspar was back at rest restored the game as it
/// was before the stop, without the stop, so the next press was applied before the trial was taken up (no
/// `Resumed` recorded). The undo is refused ("resuming") until the trial is taken up.
#[test]
fn an_undo_between_resume_and_the_take_up_is_refused() {
    use Op::*;
    let ops = [
        Advance(2357),
        Advance(2818),
        Advance(2350),
        Press(false, 0),
        Stop,
        Release,
        Resume,
        Undo,
        Press(false, 0),
    ];
    play(0, BodyConfig::kaspar_1c().unwrap(), &ops).unwrap();
    play(0, BodyConfig::kaspar_3().unwrap(), &ops).unwrap();
}

/// The scenario a new user found: Esc while Kaspar waits for the first press, then G. Before the latch the
/// press was accepted and a fake AX-12 bus saw 71 goal and torque-on writes after the torque off.
#[test]
fn a_press_after_the_stop_moves_nothing_and_is_recorded_as_stopped() {
    let mut rig = Rig::new(3);
    for _ in 0..200 {
        if rig.session.game().is_awaiting_feedback() {
            break;
        }
        rig.advance(500);
    }
    assert!(rig.session.game().is_awaiting_feedback());
    let guess = rig.session.game().pending_decision();
    let before = rig.settle();
    let _ = rig.stop.stop(StopCause::Operator("Esc".into()));
    rig.send(Command::Stop);
    for _ in 0..3 {
        rig.send(Command::Game(Input::Feedback {
            value: Feedback::Green,
            source: FeedbackSource::Keyboard,
        }));
        rig.send(Command::Game(Input::Feedback {
            value: Feedback::Red,
            source: FeedbackSource::ButtonBox,
        }));
        rig.send(Command::Game(Input::Resume)); // P: refused, the stop is not released
        rig.advance(3000);
    }
    let after = rig.settle();
    let log = rig.sim.log();
    let new = &log.events[before..after];
    let offs = new
        .iter()
        .filter(|e| matches!(e, ServoEvent::Torque { on: false, .. }))
        .count();
    assert!(offs >= 17, "every servo got torque off");
    assert!(
        !new.iter().any(moves),
        "{:?}",
        new.iter().find(|e| moves(e))
    );
    let events = rig.recorder.events();
    let ignored = events
        .iter()
        .filter(|e| {
            matches!(&e.kind, EventKind::Feedback { accepted: false, reason, .. } if reason == "stopped")
        })
        .count();
    assert_eq!(ignored, 6);
    assert!(!events.iter().any(|e| matches!(e.kind, EventKind::Trial(_))));
    assert!(
        events
            .iter()
            .any(|e| matches!(&e.kind, EventKind::Refused { what, .. } if what == "resume"))
    );
    drop(log);
    // release, then resume: Kaspar goes to rest gently, and the same guess is asked again
    rig.send(Command::ReleaseStop);
    assert_eq!(rig.session.stop_state(), StopState::Released);
    let before = rig.settle();
    rig.send(Command::Game(Input::Resume));
    assert_eq!(rig.session.stop_state(), StopState::Running);
    rig.advance(20_000);
    let after = rig.settle();
    let log = rig.sim.log();
    let new = &log.events[before..after];
    assert!(
        new.iter()
            .any(|e| matches!(e, ServoEvent::Torque { on: true, .. }))
    );
    assert!(new.iter().any(|e| matches!(e, ServoEvent::Goal { .. })));
    assert!(rig.session.game().is_awaiting_feedback());
    assert_eq!(rig.session.game().pending_decision(), guess);
}

/// The gate itself, below the session: with the latch engaged, whatever the robot is asked (goals, poses,
/// gestures, the mouth, torque on, a reconnect after the supply came back) nothing that moves reaches a servo,
/// and each refusal says so; the stop's own torque-off still goes out.
#[test]
fn the_latch_refuses_every_motion_at_the_bus_even_without_a_session() {
    use kaspar_teach::session::Body;

    let body = BodyConfig::kaspar_1c().unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let latch = Arc::new(StopLatch::new());
    let robot = Robot::connect_gated(sim.body_on_ports(), serial_opener(), latch.clone());
    let stop = robot.stop_handle();
    let mut kaspar = RobotBody::new(robot);
    kaspar.pose("look_at_children").unwrap();
    stop.stop(StopCause::Operator("test".into())).unwrap();
    let settle = |k: &mut RobotBody| {
        k.check().unwrap();
        sim.log().events.len()
    };
    let before = settle(&mut kaspar);
    assert!(kaspar.pose("happy").unwrap_err().is_refused());
    assert!(kaspar.point(1).unwrap_err().is_refused());
    assert!(kaspar.gesture("wave").unwrap_err().is_refused());
    assert!(kaspar.mouth(1.0).unwrap_err().is_refused());
    assert!(kaspar.release_pointing_arm(false).unwrap_err().is_refused());
    assert!(kaspar.robot().rest().unwrap_err().is_refused());
    assert!(
        kaspar
            .robot()
            .command(&[(3, 10.0)], 1.0)
            .unwrap_err()
            .is_refused()
    );
    assert!(
        kaspar
            .robot()
            .set_torque(&[0, 1, 2], true)
            .unwrap_err()
            .is_refused()
    );
    // the supply goes and comes back: the bus is lost and reopened with its torque off
    sim.set_powered(false);
    assert!(kaspar.check().is_err());
    sim.set_powered(true);
    assert!(kaspar.reconnect().unwrap());
    let after = settle(&mut kaspar);
    let log = sim.log();
    let new = &log.events[before..after];
    assert!(
        !new.iter().any(moves),
        "{:?}",
        new.iter().find(|e| moves(e))
    );
    assert!(
        new.iter()
            .filter(|e| matches!(e, ServoEvent::Torque { on: false, .. }))
            .count()
            >= 17,
        "the reconnect turned torque off"
    );
    drop(log);
    // a release alone still moves nothing; the resume does, gently
    assert!(latch.release());
    assert!(kaspar.pose("happy").unwrap_err().is_refused());
    let before = settle(&mut kaspar);
    kaspar.resume_to_rest().unwrap();
    let after = settle(&mut kaspar);
    let log = sim.log();
    let speeds: Vec<f64> = log.events[before..after]
        .iter()
        .filter_map(|e| match e {
            ServoEvent::Goal {
                id, speed_deg_s, ..
            } => {
                let j = body.joints.iter().find(|j| j.id == *id).unwrap();
                Some(speed_deg_s / j.speed_limit_deg_s)
            }
            _ => None,
        })
        .collect();
    assert!(!speeds.is_empty());
    assert!(
        speeds.iter().all(|r| *r <= RESUME_SPEED_SCALE + 0.02),
        "{speeds:?}"
    );
    drop(log);
    assert!(latch.is_open());
    kaspar.pose("happy").unwrap();
}
