//! The button box from recorded bytes to the learner, and key maps driving Kaspar's behaviours.

use std::time::Duration;

use kaspar_teach::buttons::keymap::{KeyMap, behaviour};
use kaspar_teach::buttons::{BoxMapping, ReportBit, ReportProcessor, learn_mapping};
use kaspar_teach::config::Config;
use kaspar_teach::game::{Feedback, FeedbackSource, Input};
use kaspar_teach::robot::BodyConfig;
use kaspar_teach::robot::sim::SimKaspar;
use kaspar_teach::robot::{Robot, RobotBody, serial_opener};
use kaspar_teach::session::parts::{SilentVoice, TimingOnlyBody};
use kaspar_teach::session::{Command, Notice, Session};
use kaspar_teach::timeline::{Act, EventKind, SharedRecorder};

fn data(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn recorded_reports() -> Vec<(Duration, Vec<u8>)> {
    std::fs::read_to_string(data("box-reports.txt"))
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| {
            let mut parts = l.split_whitespace();
            let ms: u64 = parts.next().unwrap().parse().unwrap();
            let bytes = parts.map(|b| u8::from_str_radix(b, 16).unwrap()).collect();
            (Duration::from_millis(ms), bytes)
        })
        .collect()
}

fn the_box() -> BoxMapping {
    BoxMapping::Report {
        report_id: Some(1),
        min_len: 3,
        green: ReportBit {
            byte: 1,
            mask: 1,
            pressed_when_set: true,
        },
        red: ReportBit {
            byte: 1,
            mask: 2,
            pressed_when_set: true,
        },
    }
}

/// What a command is, in short.
fn kind(c: &Command) -> String {
    match c {
        Command::Game(Input::Feedback { value, .. }) => format!("{value:?}"),
        Command::PressIgnored { value, .. } => format!("{value:?} bounce"),
        Command::PartWarning { .. } => "warning".into(),
        other => format!("{other:?}"),
    }
}

#[test]
fn recorded_reports_become_presses() {
    // the mapping is learned from the recording itself: idle, green down, red down
    let reports = recorded_reports();
    let learned = learn_mapping(Some(&reports[0].1), &reports[1].1, &reports[3].1).unwrap();
    assert_eq!(learned, the_box());
    let mut p = ReportProcessor::new(learned, Duration::from_millis(30));
    let out: Vec<String> = reports
        .iter()
        .flat_map(|(t, r)| p.on_report(*t, r))
        .map(|c| kind(&c))
        .collect();
    assert_eq!(
        out,
        [
            "Green",      // the press; its release makes nothing
            "Red",        // the press ...
            "Red bounce", // ... and its bounce 5 ms later
            "Green",
            "Red",     // both at once: two presses, the game takes the first
            "warning", // the short report (the wrong report id is warned about only once)
            "Green",
        ]
    );
}

fn session_waiting_for_a_press(recorder: SharedRecorder) -> Session {
    let config = Config::default();
    let mut session = Session::new(
        config.clone(),
        1,
        None,
        Box::new(recorder),
        Box::new(TimingOnlyBody::new(&config)),
        Box::new(SilentVoice::new(&config)),
    );
    let mut notices = session.start(Duration::ZERO).unwrap();
    while let Some(n) = notices.pop() {
        if let Notice::After { command, .. } = n {
            notices.extend(session.command(Duration::ZERO, command).unwrap());
        }
        if session.game().is_awaiting_feedback() {
            break;
        }
    }
    assert!(session.game().is_awaiting_feedback());
    session
}

#[test]
fn ten_presses_in_200_ms_give_one_feedback() {
    let recorder = SharedRecorder::default();
    let mut session = session_waiting_for_a_press(recorder.clone());
    let mut p = ReportProcessor::new(the_box(), Duration::from_millis(30));
    // an excited child: ten presses of green in 200 ms (down 10 ms, up 10 ms), with an injected clock
    for i in 0..10u64 {
        let down = Duration::from_millis(i * 20);
        for (t, report) in [
            (down, [1u8, 1, 0]),
            (down + Duration::from_millis(10), [1, 0, 0]),
        ] {
            for cmd in p.on_report(t, &report) {
                session.command(t, cmd).unwrap();
            }
        }
    }
    assert_eq!(
        session.game().total_trials(),
        1,
        "the learner got one feedback"
    );
    let events = recorder.events();
    let presses: Vec<(bool, &str)> = events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Feedback {
                accepted,
                reason,
                source: FeedbackSource::ButtonBox,
                value: Feedback::Green,
            } => Some((*accepted, reason.as_str())),
            _ => None,
        })
        .collect();
    assert_eq!(presses.len(), 10, "every press is recorded");
    assert_eq!(presses.iter().filter(|(a, _)| *a).count(), 1);
    assert_eq!(presses.iter().filter(|(a, _)| !*a).count(), 9);
    assert!(presses[1..].iter().all(|(_, r)| r.contains("debounce")));
    let trials = events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Trial(_)))
        .count();
    assert_eq!(trials, 1);
}

#[test]
fn presses_outside_the_debounce_window_meet_the_lockout() {
    let recorder = SharedRecorder::default();
    let mut session = session_waiting_for_a_press(recorder.clone());
    let mut p = ReportProcessor::new(the_box(), Duration::from_millis(30));
    // green, then red and green again while Kaspar reacts: only the first counts
    for (i, report) in [[1u8, 1, 0], [1, 2, 0], [1, 1, 0]].iter().enumerate() {
        let t = Duration::from_millis(i as u64 * 100);
        for cmd in p
            .on_report(t, report)
            .into_iter()
            .chain(p.on_report(t + Duration::from_millis(50), &[1, 0, 0]))
        {
            session.command(t, cmd).unwrap();
        }
    }
    assert_eq!(session.game().total_trials(), 1);
    let ignored: Vec<String> = recorder
        .events()
        .into_iter()
        .filter_map(|e| match e.kind {
            EventKind::Feedback {
                accepted: false,
                reason,
                ..
            } => Some(reason),
            _ => None,
        })
        .collect();
    assert_eq!(ignored.len(), 2);
    assert!(
        ignored.iter().all(|r| r.contains("no guess is waiting")),
        "{ignored:?}"
    );
}

#[test]
fn an_imported_key_map_drives_the_named_behaviours() {
    let (map, warnings) = KeyMap::load(&data("Default.skm")).unwrap();
    assert!(warnings.is_empty());
    let body = BodyConfig::kaspar_1c().unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let robot = Robot::connect(sim.body_on_ports(), serial_opener());
    let config = Config::default();
    let recorder = SharedRecorder::default();
    let mut session = Session::new(
        config.clone(),
        1,
        None,
        Box::new(recorder.clone()),
        Box::new(RobotBody::new(robot)),
        Box::new(SilentVoice::new(&config)),
    );
    session.start(Duration::ZERO).unwrap();
    // the researcher presses 8, ENTER, 3, 2 and 0 on the keypad
    for key in ["8", "ENTER", "3", "2", "0"] {
        let seq = map.sequence_for(key).expect("bound");
        session
            .command(
                Duration::ZERO,
                behaviour(seq, &config, body.gestures.keys().map(String::as_str)),
            )
            .unwrap();
    }
    std::thread::sleep(Duration::from_millis(60));
    let acts: Vec<Act> = recorder
        .events()
        .into_iter()
        .filter_map(|e| match e.kind {
            EventKind::Act(
                a @ (Act::Gesture { .. } | Act::Sound { id: 0, .. } | Act::Say { id: 0, .. }),
            ) => Some(a),
            _ => None,
        })
        .collect();
    assert!(matches!(&acts[0], Act::Gesture { name } if name == "happy"));
    assert!(matches!(&acts[1], Act::Say { sentence, .. } if sentence[0].text == "well done"));
    assert!(matches!(&acts[2], Act::Sound { key, .. } if key == "sound_cat"));
    assert!(matches!(&acts[3], Act::Gesture { name } if name == "sad"));
    assert!(matches!(&acts[4], Act::Say { sentence, .. } if sentence[0].key == "farewell"));
    // the gestures reached the servos
    let log = sim.log();
    let poses: Vec<String> = log
        .batches
        .iter()
        .filter_map(|(_, bus, b)| sim.pose_of(*bus, b))
        .collect();
    assert!(poses.contains(&"happy".to_string()));
    assert!(poses.contains(&"sad".to_string()));
}
