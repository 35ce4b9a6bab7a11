//! Kaspar's body against the simulated Kaspar over pseudo-terminals: what the servos received, the safety
//! clamp, the lost bus, and a simulator in another process.

// a test here is one scenario told from start to end: its length is the story's, not a function's
#![allow(clippy::too_many_lines, clippy::cognitive_complexity)]

mod common;

use std::path::Path;
use std::time::Duration;

use common::*;
use kaspar_teach::config::Config;
use kaspar_teach::robot::body::BodyConfig;
use kaspar_teach::robot::sim::SimKaspar;
use kaspar_teach::robot::{Robot, RobotBody, serial_opener};
use kaspar_teach::run::driver::{self, SimulatedChildren, VirtualClock};
use kaspar_teach::session::Session;
use kaspar_teach::session::parts::SilentVoice;
use kaspar_teach::timeline::{Act, EventKind, SharedRecorder, read_timeline};

/// Runs a whole session on `body` against an in-process simulated Kaspar and checks the servos' side.
fn whole_session_against_the_simulator(body: &BodyConfig, seed: u64) {
    let sim = SimKaspar::start(body, None).unwrap();
    let robot = Robot::connect(sim.body_on_ports(), serial_opener());
    assert!(robot.is_connected(), "{:?}", robot.status());
    let config = Config::default();
    let recorder = SharedRecorder::default();
    let mut session = Session::new(
        config.clone(),
        seed,
        None,
        Box::new(recorder.clone()),
        Box::new(RobotBody::new(robot)),
        Box::new(SilentVoice::new(&config)),
    )
    .with_stopwatch(driver::real_stopwatch());
    let mut children = SimulatedChildren::new(&config, seed, 0);
    driver::run(&mut session, &mut VirtualClock::default(), &mut children).unwrap();
    assert!(session.is_finished());
    let events = recorder.events();

    // the session's side: every guess came after its pointing motion
    let mut trial_locations = Vec::new();
    let mut last_point = None;
    for e in &events {
        match &e.kind {
            EventKind::Act(Act::Point { location, .. }) => last_point = Some(*location),
            EventKind::Act(Act::Say { sentence, .. })
                if sentence.iter().any(|u| u.key.starts_with("question_")) =>
            {
                trial_locations.push(last_point.take().expect("pointed before the guess"));
            }
            EventKind::Warning { part, message } => panic!("warning from {part}: {message}"),
            _ => {}
        }
    }
    let trials = events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Trial(_)))
        .count();
    assert_eq!(trial_locations.len(), trials);

    // the servos' side: the same pointing poses, in the same order, and never a goal outside a range
    std::thread::sleep(Duration::from_millis(50));
    let log = sim.log();
    assert!(log.out_of_range.is_empty(), "{:?}", log.out_of_range);
    assert_eq!(log.bad_packets, 0);
    let points: Vec<u32> = log
        .batches
        .iter()
        .filter(|(_, bus, _)| *bus == 0)
        .filter_map(|(_, bus, batch)| sim.pose_of(*bus, batch))
        .filter_map(|name| name.strip_prefix("point_").and_then(|n| n.parse().ok()))
        .collect();
    assert_eq!(points, trial_locations);
    // reactions (gestures) reached the servos too, and their latency was recorded
    let gestures = log
        .batches
        .iter()
        .filter_map(|(_, bus, batch)| sim.pose_of(*bus, batch))
        .filter(|n| n == "happy" || n == "sad")
        .count();
    assert_eq!(gestures, trials);
    let with_latency = events
        .iter()
        .filter(|e| matches!(&e.kind, EventKind::Trial(t) if t.reaction_latency_us.is_some()))
        .count();
    assert_eq!(with_latency, trials);
    sim.shutdown();
}

#[test]
fn kaspar_1c_dynamixel_session_points_before_every_guess() {
    for seed in [1, 2] {
        whole_session_against_the_simulator(&BodyConfig::kaspar_1c().unwrap(), seed);
    }
}

#[test]
fn kaspar_3_herkulex_and_maestro_session() {
    whole_session_against_the_simulator(&BodyConfig::kaspar_3().unwrap(), 3);
}

#[test]
fn dynamixel_2_body_session() {
    let mut body = BodyConfig::kaspar_1c().unwrap();
    body.buses[0].protocol = kaspar_teach::robot::Protocol::Dynamixel2;
    for j in &mut body.joints {
        j.model = kaspar_teach::robot::body::ServoModel::Xm430;
    }
    whole_session_against_the_simulator(&body, 4);
}

#[test]
fn reading_positions_and_stop_reach_the_servos() {
    for body in [
        BodyConfig::kaspar_1c().unwrap(),
        BodyConfig::kaspar_3().unwrap(),
    ] {
        let sim = SimKaspar::start(&body, None).unwrap();
        let mut robot = Robot::connect(sim.body_on_ports(), serial_opener());
        assert!(robot.is_connected());
        let joints: Vec<usize> = (0..body.joints.len()).collect();
        let rest = robot.read_degrees(&joints).unwrap();
        for (j, deg) in rest.iter().enumerate() {
            let model = body.joints[j].model;
            // an RC servo's channel is off until its first target, and reads 0: nothing is known of it
            let expected = if model == kaspar_teach::robot::body::ServoModel::Rc {
                model.raw_to_degrees(0)
            } else {
                body.joints[j].rest_deg
            };
            let tol = 1.0 / model.steps_per_degree() + 1e-9;
            assert!((deg - expected).abs() <= tol, "{}", body.joints[j].name);
        }
        robot.stop().unwrap();
        std::thread::sleep(Duration::from_millis(50));
        let log = sim.log();
        let off: Vec<_> = log.torque.iter().filter(|(_, _, on)| !on).collect();
        assert_eq!(off.len(), body.joints.len(), "torque off on every servo");
    }
}

/// Random targets (including absurd ones) through the public API never reach the bus outside a joint's range,
/// and every move respects the speed limit.
#[test]
fn random_targets_never_leave_the_safe_ranges() {
    use proptest::prelude::*;
    use proptest::test_runner::{Config as PtConfig, TestRunner};

    for body in [
        BodyConfig::kaspar_1c().unwrap(),
        BodyConfig::kaspar_3().unwrap(),
    ] {
        let sim = SimKaspar::start(&body, None).unwrap();
        let robot = std::cell::RefCell::new(Robot::connect(sim.body_on_ports(), serial_opener()));
        let n = body.joints.len();
        let target = prop_oneof![
            -1000.0f64..1000.0,
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(1e300),
        ];
        let moves = proptest::collection::vec((0..n, target), 1..12);
        let mut runner = TestRunner::new(PtConfig {
            cases: 200,
            failure_persistence: None,
            ..PtConfig::default()
        });
        runner
            .run(&(moves, 0.0f64..2.0), |(targets, scale)| {
                let mut r = robot.borrow_mut();
                let duration = r.command(&targets, scale).unwrap();
                prop_assert!(duration.as_secs_f64().is_finite());
                Ok(())
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(50));
        let log = sim.log();
        assert!(log.out_of_range.is_empty(), "{:?}", log.out_of_range);
        assert!(log.batches.len() >= 100, "{} batches", log.batches.len());
        // and each raw goal maps back inside its joint's range
        for (_, bus, batch) in &log.batches {
            for (id, raw) in batch {
                let j = body
                    .joints
                    .iter()
                    .find(|j| j.id == *id && body.bus_of(j) == *bus)
                    .unwrap();
                let deg = j.model.raw_to_degrees(*raw);
                let tol = 1.0 / j.model.steps_per_degree();
                assert!(
                    deg >= j.min_deg - tol && deg <= j.max_deg + tol,
                    "{} {deg}",
                    j.name
                );
            }
        }
        // the clamped targets were reported
        assert!(!robot.borrow_mut().take_warnings().is_empty());
    }
}

/// The paper's step 2: with the arm's torque off, a child moves it to a location and another presses green;
/// Kaspar stores the pose and points there afterwards.
#[test]
fn children_teach_where_to_point() {
    use kaspar_teach::game::{Feedback, FeedbackSource, Input};
    use kaspar_teach::session::{Command, Notice};

    let body = BodyConfig::kaspar_1c().unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let robot = Robot::connect(sim.body_on_ports(), serial_opener());
    let mut config = Config::default();
    config.protocol.teach_pointing = true;
    let recorder = SharedRecorder::default();
    let mut session = Session::new(
        config.clone(),
        1,
        Some(1),
        Box::new(recorder.clone()),
        Box::new(RobotBody::new(robot)),
        Box::new(SilentVoice::new(&config)),
    );
    let mut notices = session.start(Duration::ZERO).unwrap();
    let taught = [(-30.0, 20.0), (0.0, 40.0), (30.0, 60.0)];
    let mut location = 0;
    for _ in 0..200 {
        let Some(n) = notices.pop() else { break };
        match n {
            Notice::After { command, .. } if matches!(command, Command::Game(_)) => {
                notices.extend(session.command(Duration::ZERO, command).unwrap());
            }
            Notice::AwaitingPointTeaching { location: l } => {
                assert_eq!(l, location);
                let (a, b) = taught[l];
                // a child moves the arm once it has gone limp: the servos' side has taken the torque off (the
                // sync write may still be on its way, and a servo with torque on does not give way to a hand)
                let arm_id = body.joints[body.joint_index("ARM_R_1").unwrap()].id;
                let deadline = std::time::Instant::now() + Duration::from_secs(5);
                while !sim
                    .log()
                    .torque
                    .iter()
                    .any(|&(_, id, on)| id == arm_id && !on)
                {
                    assert!(
                        std::time::Instant::now() < deadline,
                        "the arm was not released"
                    );
                    std::thread::sleep(Duration::from_millis(5));
                }
                sim.move_by_hand("ARM_R_1", a);
                sim.move_by_hand("ARM_R_2", b);
                std::thread::sleep(Duration::from_millis(400)); // the simulator's bus thread takes it, even on a loaded machine
                let press = Command::Game(Input::Feedback {
                    value: Feedback::Green,
                    source: FeedbackSource::ButtonBox,
                });
                notices.extend(session.command(Duration::ZERO, press).unwrap());
                location += 1;
            }
            Notice::AwaitingFeedback { .. } => break,
            _ => {}
        }
    }
    assert_eq!(location, 3, "every location was taught");
    let events = recorder.events();
    let poses: Vec<&Vec<(String, f64)>> = events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::PoseTaught { joints, .. } => Some(joints),
            _ => None,
        })
        .collect();
    assert_eq!(poses.len(), 3);
    for (pose, (a, b)) in poses.iter().zip(taught) {
        let get = |n: &str| pose.iter().find(|(j, _)| j == n).unwrap().1;
        assert!((get("ARM_R_1") - a).abs() < 0.5, "{pose:?}");
        assert!((get("ARM_R_2") - b).abs() < 0.5, "{pose:?}");
    }
    // the arm was released for teaching and held again afterwards, and the first guess points where taught
    std::thread::sleep(Duration::from_millis(50));
    let log = sim.log();
    let arm = body.joint_index("ARM_R_1").unwrap();
    let arm_id = body.joints[arm].id;
    let torque: Vec<bool> = log
        .torque
        .iter()
        .filter(|(_, id, _)| *id == arm_id)
        .map(|(_, _, on)| *on)
        .collect();
    assert_eq!(torque, [true, false, true]);
    let (_, _, last) = log.batches.last().unwrap();
    let raw = last.iter().find(|(id, _)| *id == arm_id).unwrap().1;
    assert!((body.joints[arm].model.raw_to_degrees(raw) - taught[0].0).abs() < 0.5);
}

/// The stop reaches every servo from the middle of a trial, and Kaspar makes no further guess.
#[test]
fn stop_turns_torque_off_from_any_state() {
    use kaspar_teach::session::{Command, Notice};

    let body = BodyConfig::kaspar_1c().unwrap();
    for steps_before_stop in [0usize, 1, 2, 3, 5, 8] {
        let sim = SimKaspar::start(&body, None).unwrap();
        let robot = Robot::connect(sim.body_on_ports(), serial_opener());
        let config = Config::default();
        let mut session = Session::new(
            config.clone(),
            2,
            None,
            Box::new(SharedRecorder::default()),
            Box::new(RobotBody::new(robot)),
            Box::new(SilentVoice::new(&config)),
        );
        let mut notices = session.start(Duration::ZERO).unwrap();
        for _ in 0..steps_before_stop {
            if let Some(Notice::After { command, .. }) = notices.pop() {
                notices.extend(session.command(Duration::ZERO, command).unwrap());
            }
        }
        let state = session.game().phase();
        session.command(Duration::ZERO, Command::Stop).unwrap();
        std::thread::sleep(Duration::from_millis(50));
        let log = sim.log();
        let off = log.torque.iter().filter(|(_, _, on)| !on).count();
        assert_eq!(off, body.joints.len(), "stop while {state}");
        assert!(session.game().is_paused());
        sim.shutdown();
    }
}

#[test]
fn taught_poses_are_saved_back_into_a_body_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("teach.ron"),
        "(protocol: (teach_pointing: true))",
    )
    .unwrap();
    run(
        &[
            "headless",
            "--config",
            "teach.ron",
            "--fast",
            "--seed",
            "1",
            "--out",
            "t.ron",
        ],
        dir.path(),
    );
    let rec = read_timeline(&dir.path().join("t.ron")).unwrap();
    assert!(rec.is_complete());
    let taught = rec
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::PoseTaught { .. }))
        .count();
    assert_eq!(taught, 3);
    let body = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/robots/kaspar-1c.ron");
    let out = run(
        &[
            "save-poses",
            "t.ron",
            "--body",
            body.to_str().unwrap(),
            "-o",
            "taught.ron",
        ],
        dir.path(),
    );
    assert!(stdout(&out).contains("3 pointing poses"));
    let saved = BodyConfig::load(&dir.path().join("taught.ron")).unwrap();
    // nobody moved the simulated arm: the taught poses hold the arm at rest
    for l in 1..=3 {
        let pose = &saved.poses[&format!("point_{l}")];
        assert!(pose["ARM_R_1"].abs() < 0.5, "{pose:?}");
        assert_eq!(
            pose["HEAD_ROT"],
            BodyConfig::kaspar_1c().unwrap().poses[&format!("point_{l}")]["HEAD_ROT"]
        );
    }
}

/// The simulated AX-12 as other tools see it (they are pointed at the simulator too): its control table's
/// defaults (joint mode: CW/CCW limits 0 and 1023, not the 0/0 of wheel mode), speed 0 as "as fast as it
/// goes" (it used to creep at 2 steps a second), and a new speed written during a move taking effect at once.
#[test]
fn the_simulated_ax12_answers_as_its_manual_says() {
    use kaspar_teach::robot::dynamixel::{decode_v1, encode_v1, inst};
    use std::io::{Read, Write};

    let body = BodyConfig::kaspar_1c().unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let mut port = serialport::new(sim.ports[0].to_string_lossy(), 115200)
        .timeout(Duration::from_millis(200))
        .open()
        .unwrap();
    let mut ask = |inst_: u8, params: &[u8]| -> Vec<u8> {
        // a read answers with its data, a write with an empty status
        port.write_all(&encode_v1(9, inst_, params)).unwrap();
        let mut buf = Vec::new();
        let mut chunk = [0u8; 64];
        loop {
            if let Ok((p, _)) = decode_v1(&buf) {
                return p.params;
            }
            let n = port.read(&mut chunk).expect("the servo answers");
            buf.extend_from_slice(&chunk[..n]);
        }
    };
    let word = |b: &[u8]| b[0] as u32 | (b[1] as u32) << 8;
    assert_eq!(word(&ask(inst::READ, &[6, 4])[..2]), 0, "CW angle limit");
    assert_eq!(word(&ask(inst::READ, &[8, 2])), 1023, "CCW angle limit");
    assert_eq!(
        ask(inst::READ, &[4, 1]),
        [16],
        "baud rate register of 115200"
    );
    assert_eq!(ask(inst::READ, &[16, 1]), [2], "status return level");
    let present = |ask: &mut dyn FnMut(u8, &[u8]) -> Vec<u8>| word(&ask(inst::READ, &[36, 2]));
    // goal 712 (from 512) with moving speed 0: no speed control, there within a fraction of a second
    ask(inst::WRITE, &[30, 200, 2, 0, 0]);
    std::thread::sleep(Duration::from_millis(300));
    let p = present(&mut ask);
    assert!(
        (700..=712).contains(&p),
        "at speed 0 the servo is at {p} after 0.3 s"
    );
    // back to 512 slowly (speed 10, 6.7 deg/s: 30 s for the way), then at full speed mid-way
    ask(inst::WRITE, &[30, 0, 2, 10, 0]);
    std::thread::sleep(Duration::from_millis(200));
    let slow = present(&mut ask);
    assert!(slow > 690, "slow: {slow}");
    ask(inst::WRITE, &[32, 0, 3]);
    std::thread::sleep(Duration::from_millis(400));
    let p = present(&mut ask);
    assert!(p <= 520, "after the new speed the servo is at {p}");
    sim.shutdown();
}

/// A teaching session on the simulated Kaspar 1C, up to the point where the children are to show location
/// `until` (0-based), the locations before it taught by moving the arm to `taught`.
struct Teaching {
    sim: SimKaspar,
    body: BodyConfig,
    session: Session,
    recorder: SharedRecorder,
    notices: Vec<kaspar_teach::session::Notice>,
}

const TAUGHT: [(f64, f64); 3] = [(-30.0, 20.0), (0.0, 40.0), (30.0, 60.0)];

impl Teaching {
    fn new() -> Self {
        let body = BodyConfig::kaspar_1c().unwrap();
        let sim = SimKaspar::start(&body, None).unwrap();
        let latch = std::sync::Arc::new(kaspar_teach::stop::StopLatch::new());
        let robot = Robot::connect_gated(sim.body_on_ports(), serial_opener(), latch.clone());
        let mut config = Config::default();
        config.protocol.teach_pointing = true;
        let recorder = SharedRecorder::default();
        let mut session = Session::new(
            config.clone(),
            1,
            Some(1),
            Box::new(recorder.clone()),
            Box::new(RobotBody::new(robot)),
            Box::new(SilentVoice::new(&config)),
        )
        .with_latch(latch);
        let notices = session.start(Duration::ZERO).unwrap();
        Self {
            sim,
            body,
            session,
            recorder,
            notices,
        }
    }

    fn arm_ids(&self) -> Vec<u8> {
        self.body
            .pointing_arm
            .iter()
            .map(|n| self.body.joints[self.body.joint_index(n).unwrap()].id)
            .collect()
    }

    /// Runs the session's own commands until it waits for the children to show `location`; returns false if
    /// it waits for something else.
    fn until_teaching(&mut self, location: usize) -> bool {
        use kaspar_teach::session::{Command, Notice};
        for _ in 0..400 {
            let Some(n) = self.notices.pop() else {
                return false;
            };
            match n {
                Notice::After { command, .. }
                    if matches!(command, Command::Game(_) | Command::TakeUp { .. }) =>
                {
                    let more = self.session.command(Duration::ZERO, command).unwrap();
                    self.notices.extend(more);
                }
                Notice::AwaitingPointTeaching { location: l } if l == location => return true,
                Notice::AwaitingPointTeaching { .. } | Notice::AwaitingFeedback { .. } => {
                    return false;
                }
                _ => {}
            }
        }
        false
    }

    /// The children move the arm (once its torque is off at the servos) and press green.
    fn teach(&mut self, location: usize) {
        use kaspar_teach::game::{Feedback, FeedbackSource, Input};
        use kaspar_teach::session::Command;
        let ids = self.arm_ids();
        let deadline = std::time::Instant::now() + Duration::from_secs(5);
        loop {
            let log = self.sim.log();
            let free = ids.iter().all(|id| {
                log.torque
                    .iter()
                    .rev()
                    .find(|(_, i, _)| i == id)
                    .is_some_and(|(_, _, on)| !on)
            });
            if free {
                break;
            }
            assert!(std::time::Instant::now() < deadline, "the arm is not free");
            std::thread::sleep(Duration::from_millis(5));
        }
        let (a, b) = TAUGHT[location];
        self.sim.move_by_hand("ARM_R_1", a);
        self.sim.move_by_hand("ARM_R_2", b);
        std::thread::sleep(Duration::from_millis(400));
        let press = Command::Game(Input::Feedback {
            value: Feedback::Green,
            source: FeedbackSource::ButtonBox,
        });
        let more = self.session.command(Duration::ZERO, press).unwrap();
        self.notices.extend(more);
    }

    /// What the servos of the arm were told since event `from` of the servos' log: goals and torque-on.
    fn arm_driven_since(&self, from: usize) -> Vec<kaspar_teach::robot::sim::ServoEvent> {
        use kaspar_teach::robot::sim::ServoEvent;
        let ids = self.arm_ids();
        self.sim.log().events[from..]
            .iter()
            .filter(|e| match e {
                ServoEvent::Goal { id, .. } | ServoEvent::Torque { id, on: true, .. } => {
                    ids.contains(id)
                }
                _ => false,
            })
            .copied()
            .collect()
    }
}

/// While the pointing arm is free for a child's hand, nothing energises or moves it: a Wizard-of-Oz gesture
/// and pose, a key-map gesture and an IrisTK module's request that use its joints are refused and recorded,
/// and the arm's servos receive no goal and no torque-on.
#[test]
fn while_the_arm_is_taught_gestures_poses_keys_and_remote_requests_that_move_it_are_refused() {
    use kaspar_teach::buttons::keymap::{KeyMap, behaviour};
    use kaspar_teach::session::Command;

    let mut t = Teaching::new();
    assert!(t.until_teaching(0), "the session teaches location 1 first");
    t.teach(0);
    assert!(t.until_teaching(1));
    std::thread::sleep(Duration::from_millis(100));
    let from = t.sim.log().events.len();
    let (keys, _) = KeyMap::parse("Happy,8\n");
    let key = behaviour(
        keys.sequence_for("8").unwrap(),
        t.session.config(),
        t.body.gestures.keys().map(String::as_str),
    );
    assert_eq!(key, Command::Gesture("happy".into()));
    for command in [
        Command::Gesture("happy".into()),
        Command::Pose("point_3".into()),
        key,
        Command::Remote {
            source: "IrisTK module games".into(),
            command: Box::new(Command::Gesture("happy".into())),
        },
    ] {
        let more = t.session.command(Duration::ZERO, command).unwrap();
        t.notices.extend(more);
    }
    std::thread::sleep(Duration::from_millis(200));
    t.session
        .command(Duration::ZERO, Command::CheckParts)
        .unwrap();
    let driven = t.arm_driven_since(from);
    assert!(
        driven.is_empty(),
        "the arm in a child's hand was driven: {driven:?}"
    );
    let refused: Vec<String> = t
        .recorder
        .events()
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Refused { what, reason } if reason.contains("child's hand") => {
                Some(what.clone())
            }
            _ => None,
        })
        .collect();
    assert_eq!(
        refused,
        [
            "gesture happy",
            "pose point_3",
            "gesture happy",
            "gesture happy"
        ],
        "each refused and recorded"
    );
    // a motion that does not use the arm still goes
    let from = t.sim.log().events.len();
    let more = t
        .session
        .command(Duration::ZERO, Command::Pose("look_at_children".into()))
        .unwrap();
    t.notices.extend(more);
    std::thread::sleep(Duration::from_millis(100));
    t.session
        .command(Duration::ZERO, Command::CheckParts)
        .unwrap();
    assert!(
        t.sim.log().events[from..]
            .iter()
            .any(|e| matches!(e, kaspar_teach::robot::sim::ServoEvent::Goal { .. })),
        "the head still moves"
    );
}

/// A stop, its release and the operator's resume while location 2 is being taught: the arm stays free (no
/// torque-on reaches it), and the pose the children then show is the one stored for location 2, not the rest
/// pose.
#[test]
fn after_a_stop_and_resume_while_teaching_location_2_the_arm_is_free_and_the_moved_pose_is_taught()
{
    use kaspar_teach::game::Input;
    use kaspar_teach::session::Command;

    let mut t = Teaching::new();
    assert!(t.until_teaching(0));
    t.teach(0);
    assert!(t.until_teaching(1));
    for c in [
        Command::Stop,
        Command::ReleaseStop,
        Command::Game(Input::Resume),
    ] {
        let more = t.session.command(Duration::ZERO, c).unwrap();
        t.notices.extend(more);
    }
    let from = t.sim.log().events.len();
    assert!(
        t.until_teaching(1),
        "after the resume the children show location 2 again"
    );
    t.teach(1);
    std::thread::sleep(Duration::from_millis(100));
    let torque_on: Vec<_> = t
        .arm_driven_since(from)
        .into_iter()
        .filter(|e| matches!(e, kaspar_teach::robot::sim::ServoEvent::Torque { .. }))
        .collect();
    assert!(torque_on.is_empty(), "the arm was energised: {torque_on:?}");
    let taught: Vec<(u32, Vec<(String, f64)>)> = t
        .recorder
        .events()
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::PoseTaught { location, joints } => Some((*location, joints.clone())),
            _ => None,
        })
        .collect();
    let (location, pose) = taught.last().unwrap();
    assert_eq!(*location, 2);
    let get = |n: &str| pose.iter().find(|(j, _)| j == n).unwrap().1;
    assert!((get("ARM_R_1") - TAUGHT[1].0).abs() < 0.5, "{pose:?}");
    assert!((get("ARM_R_2") - TAUGHT[1].1).abs() < 0.5, "{pose:?}");
}

/// The simulated Kaspar 3 (HerkuleX body, Maestro eyes) is killed in the middle of a paced session and a new
/// one is started whose servos stand elsewhere (a new supply, limp joints moved by gravity or a hand). From the
/// new simulator's log: no HerkuleX goal after the reconnect implies a speed above its joint's limit (the
/// play times are planned from the positions read back, not from the last goals sent), and each RC channel's
/// first pulse is on the way of the moves it was sent before (where its pulses stopped), every later one
/// within its joint's limit.
#[test]
fn after_kaspar_3_is_killed_and_restarted_elsewhere_no_goal_is_faster_than_its_limit() {
    use kaspar_teach::robot::sim::ServoEvent;
    use std::collections::BTreeMap;

    let dir = tempfile::tempdir().unwrap();
    let body = BodyConfig::kaspar_3().unwrap();
    let body_file = dir.path().join("kaspar-3.ron");
    std::fs::write(&body_file, body.to_ron().unwrap()).unwrap();
    let link = dir.path().join("kaspar");
    let out = dir.path().join("s.ron");
    let old = SimKaspar::start(&body, Some(&link)).unwrap();
    let mut child = bin()
        .args(["headless", "--robot", "herkulex", "--body"])
        .arg(&body_file)
        .arg("--port")
        .arg(&link)
        .args(["--seed", "3", "--speed", "6", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + Duration::from_mins(1);
    // the eyes have moved too (their bus is the second)
    while old.log().batches.len() < 12 || !old.log().batches.iter().any(|(_, bus, _)| *bus == 1) {
        assert!(std::time::Instant::now() < deadline, "Kaspar does not move");
        std::thread::sleep(Duration::from_millis(10));
    }
    let before = old.shutdown_with_log(); // killed in the middle of a motion
    std::thread::sleep(Duration::from_millis(400));
    // the new Kaspar's joints stand far from where they were sent
    let stand: Vec<(String, f64)> = body
        .joints
        .iter()
        .enumerate()
        .map(|(k, j)| {
            let far = if k % 2 == 0 { j.max_deg } else { j.min_deg };
            (j.name.clone(), j.rest_deg + 0.8 * (far - j.rest_deg))
        })
        .collect();
    let new = SimKaspar::start_standing(&body, Some(&link), &stand).unwrap();
    let status = child.wait().unwrap();
    assert!(status.success());
    let rec = read_timeline(&out).unwrap();
    assert!(rec.is_complete(), "{:?}", rec.warnings);
    assert!(
        rec.events.iter().any(|e| matches!(
            e.kind,
            EventKind::PartStatus {
                connected: true,
                ..
            }
        )),
        "the bus came back"
    );
    let limit = |bus: usize, id: u8| {
        body.joints
            .iter()
            .find(|j| j.id == id && body.bus_of(j) == bus)
            .map(|j| j.speed_limit_deg_s)
            .unwrap()
    };
    let mut sent_before: BTreeMap<u8, Vec<i32>> = BTreeMap::new();
    for e in &before.events {
        if let ServoEvent::Goal {
            bus: 1, id, raw, ..
        } = e
        {
            sent_before.entry(*id).or_default().push(*raw);
        }
    }
    let log = new.log();
    let mut goals = 0;
    let mut first_pulse_seen: Vec<u8> = Vec::new();
    for e in &log.events {
        let ServoEvent::Goal {
            bus,
            id,
            raw,
            speed_deg_s,
        } = *e
        else {
            continue;
        };
        goals += 1;
        if bus == 1 && !first_pulse_seen.contains(&id) {
            first_pulse_seen.push(id);
            let j = body
                .joints
                .iter()
                .find(|j| j.id == id && body.bus_of(j) == 1)
                .unwrap();
            // where the program last sent it: what the old simulator took, or a goal of a pose (or the rest)
            // written to its terminal as it went, which it never read
            let mut known = sent_before.get(&id).cloned().unwrap_or_default();
            known.push(j.model.degrees_to_raw(j.rest_deg));
            known.extend(
                body.poses
                    .values()
                    .filter_map(|p| p.get(&j.name))
                    .map(|d| j.model.degrees_to_raw(*d)),
            );
            // a position sent, or one on the way between two sent one after the other
            let on_the_way = known.contains(&raw)
                || known
                    .windows(2)
                    .any(|w| (w[0].min(w[1])..=w[0].max(w[1])).contains(&raw));
            assert!(
                on_the_way,
                "{}: first pulse {raw}, sent before {known:?}",
                j.name
            );
            continue;
        }
        assert!(
            speed_deg_s <= limit(bus, id) + 1.0,
            "bus {bus} servo {id} at {speed_deg_s:.1} deg/s, limit {}",
            limit(bus, id)
        );
    }
    assert!(goals > 50, "{goals} goals after the reconnect");
    assert!(log.out_of_range.is_empty(), "{:?}", log.out_of_range);
}

/// An RC servo stopped in the middle of a slow move stands where its pulses stopped, and the Maestro applies
/// a channel's first pulse at once: after the stop is released, the eyes' first pulse goes where they stood
/// when the stop came (what the Maestro reported just before it), not to the goal they were on their way to.
#[test]
fn after_a_stop_mid_move_an_rc_servos_first_pulse_is_where_it_stood_not_its_old_goal() {
    use kaspar_teach::robot::sim::ServoEvent;

    let body = BodyConfig::kaspar_3().unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let mut robot = Robot::connect(sim.body_on_ports(), serial_opener());
    assert!(robot.is_connected(), "{:?}", robot.status());
    let j = body.joint_index("EYES_LR").unwrap();
    let joint = &body.joints[j];
    let (bus, id) = (body.bus_of(joint), joint.id);
    robot.command(&[(j, joint.min_deg)], 1.0).unwrap();
    std::thread::sleep(Duration::from_millis(600));
    // a slow look to the other side: 50 degrees at 7.5 deg/s
    robot.command(&[(j, joint.max_deg)], 0.05).unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let stood = robot.read_degrees(&[j]).unwrap()[0];
    robot.stop().unwrap();
    assert!(
        stood > joint.min_deg + 5.0 && stood < joint.max_deg - 20.0,
        "the eyes were on their way when stopped: {stood:.1}"
    );
    let from = sim.log().events.len();
    assert!(robot.latch().release());
    robot.resume_to_rest().unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let first = sim.log().events[from..]
        .iter()
        .find_map(|e| match *e {
            ServoEvent::Goal {
                bus: b, id: i, raw, ..
            } if b == bus && i == id => Some(joint.model.raw_to_degrees(raw)),
            _ => None,
        })
        .expect("the eyes were driven again");
    assert!(
        (first - stood).abs() < 2.0,
        "first pulse at {first:.1} deg, the eyes stood at {stood:.1} (their old goal {})",
        joint.max_deg
    );
}

/// A fault on the Maestro's line (a byte that is no command, as a loose wire or another program on the port
/// sends) is seen by the health check: the Maestro's error register is read and the fault reported once,
/// then cleared.
#[test]
fn the_health_check_reads_the_maestros_errors_and_reports_a_fault() {
    let body = BodyConfig::kaspar_3().unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let mut robot = Robot::connect(sim.body_on_ports(), serial_opener());
    assert!(robot.is_connected(), "{:?}", robot.status());
    robot.check().unwrap();
    assert!(robot.take_warnings().is_empty());
    // a data byte without a command on the eyes' line
    sim.line_noise(1, &[0x12]);
    robot.check().unwrap();
    let warnings = robot.take_warnings();
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("controller errors: serial protocol error")),
        "{warnings:?}"
    );
    robot.check().unwrap();
    assert!(
        robot.take_warnings().is_empty(),
        "read and cleared: reported once"
    );
}

/// A port that echoes every byte it is sent (a looped-back cable, a half-duplex adapter with nothing behind
/// it) hands each request back: that is no servo answering, on every protocol, and `headless` on it is
/// refused at once, naming the port, with no recording made.
#[test]
fn a_port_that_echoes_every_byte_is_no_servo_answering() {
    use std::io::{Read, Write};
    use std::os::fd::AsFd;

    let pty = nix::pty::openpty(None, None).unwrap();
    let mut t = nix::sys::termios::tcgetattr(&pty.slave).unwrap();
    nix::sys::termios::cfmakeraw(&mut t);
    nix::sys::termios::tcsetattr(&pty.slave, nix::sys::termios::SetArg::TCSANOW, &t).unwrap();
    let path = nix::unistd::ttyname(pty.slave.as_fd()).unwrap();
    let mut master = std::fs::File::from(pty.master);
    let _slave = pty.slave;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let echoing = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; 256];
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let ready = {
                    let mut fds = [nix::poll::PollFd::new(
                        master.as_fd(),
                        nix::poll::PollFlags::POLLIN,
                    )];
                    nix::poll::poll(&mut fds, nix::poll::PollTimeout::from(20u16)).unwrap_or(0)
                };
                if ready > 0 {
                    match master.read(&mut buf) {
                        Ok(n) if n > 0 => {
                            let _ = master.write_all(&buf[..n]);
                        }
                        _ => std::thread::sleep(Duration::from_millis(5)),
                    }
                }
            }
        })
    };
    let port = path.to_string_lossy().into_owned();
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args([
            "headless",
            "--fast",
            "--robot",
            "dynamixel1",
            "--port",
            &port,
        ])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("servos answers"), "{stderr}");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "a recording was made"
    );
    for body in [
        BodyConfig::kaspar_1c().unwrap(),
        BodyConfig::kaspar_3().unwrap(),
    ] {
        for bus in 0..body.buses.len() {
            let mut one = body.clone();
            one.buses[bus].port = port.clone();
            for (i, b) in one.buses.iter_mut().enumerate() {
                if i != bus {
                    b.port = "/dev/no-such-port".into();
                }
            }
            let robot = Robot::connect(one, serial_opener());
            let status = robot.status();
            let why = status[bus].lost.clone().unwrap_or_default();
            assert!(
                why.contains("none of its") && why.contains("servos answers"),
                "{} bus {}: {status:?}",
                body.name,
                body.buses[bus].name
            );
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    echoing.join().unwrap();
}

/// A gesture's later keyframes are timed as the Body panel's editor shows them: each after the previous
/// one's move (at most as fast as its joints' limits, a keyframe asking more slowed to them) and hold, not
/// after the hold alone.
#[test]
fn a_gestures_keyframes_wait_for_the_previous_move_and_its_hold() {
    use kaspar_teach::robot::body::GestureStep;
    use kaspar_teach::session::Body;
    let mut body = BodyConfig::kaspar_1c().unwrap();
    let step = |pose: &str, move_s: Option<f64>, hold_s: f64| GestureStep {
        pose: pose.into(),
        move_s,
        hold_s,
    };
    // nod_down -20, nod_up +5 (25 degrees, asked in 0.02 s: slowed to 60 deg/s), then look_at_children
    body.gestures.insert(
        "bow".into(),
        vec![
            step("nod_down", Some(1.0), 0.3),
            step("nod_up", Some(0.02), 0.3),
            step("look_at_children", None, 0.0),
        ],
    );
    let sim = SimKaspar::start(&body, None).unwrap();
    let mut rb = RobotBody::new(Robot::connect(sim.body_on_ports(), serial_opener()));
    rb.wake().unwrap();
    let later = rb.gesture("bow").unwrap();
    assert_eq!(later.len(), 2);
    let limit = body.joints[body.joint_index("HEAD_VERT").unwrap()].speed_limit_deg_s;
    // the second after the first's 1 s move and 0.3 s hold; the third after the second's slowed move
    // (25 degrees at the limit) and its hold
    let second = later[0].0.as_secs_f64();
    let third = later[1].0.as_secs_f64();
    assert!(
        (second - 1.3).abs() < 0.05,
        "the second keyframe at {second} s"
    );
    let slowed = 25.0 / limit;
    assert!(
        (third - (second + slowed + 0.3)).abs() < 0.05,
        "the third keyframe at {third} s, the second at {second} s"
    );
    drop(rb);
    sim.shutdown();
}
