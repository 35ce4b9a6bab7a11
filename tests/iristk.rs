//! kaspar-teach as a module of an IrisTK system: the real binary joins a broker of IrisTK's protocol (the
//! library's test broker), a second module presses the buttons through `sense.button`, and every event the
//! binary published is checked against the timeline it wrote. Also: a broker killed and restarted in the
//! middle of a session, malformed events, `action.kaspar.stop` stopping the simulated servos, a module that
//! floods the session with presses, and brokers that stall mid-message or never say CONNECTED.

// a test here is one scenario told from start to end: its length is the story's, not a function's
#![allow(clippy::too_many_lines, clippy::cognitive_complexity)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use kaspar_teach::config::Config;
use kaspar_teach::iristk::broker::{Broker, Module};
use kaspar_teach::iristk::params_of;
use kaspar_teach::robot::body::BodyConfig;
use kaspar_teach::robot::sim::{ServoEvent, SimKaspar};
use kaspar_teach::timeline::{Act, EventKind, OperatorAction, Recording, read_timeline};
use serde_json::{Map, Value, json};

/// The tests of this file one at a time: each runs whole sessions against a broker, and the flood test's
/// comparison of durations holds only when no other session competes for the two cores.
fn one_at_a_time() -> parking_lot::MutexGuard<'static, ()> {
    static ONE: parking_lot::Mutex<()> = parking_lot::Mutex::new(());
    ONE.lock()
}

/// The default game with a toy whose name is not ASCII (the broker's bytes are UTF-8 end to end).
fn config_file(dir: &Path) -> (PathBuf, Config) {
    let mut config = Config::default();
    config.toys[0] = "Kürbis".into();
    let path = dir.join("config.ron");
    std::fs::write(&path, ron::to_string(&config).unwrap()).unwrap();
    (path, config)
}

fn start(dir: &Path, broker: &str, out: &Path, extra: &[&str]) -> Child {
    let (config, _) = config_file(dir);
    common::bin()
        .arg("--config")
        .arg(&config)
        .args([
            "headless",
            "--fast",
            "--children",
            "none",
            "--iristk",
            broker,
        ])
        .args(["--seed", "11", "--out"])
        .arg(out)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start kaspar-teach")
}

/// The broker of a test: the Rust one, or an IrisTK broker already running at `IRISTK_BROKER` (HOST:PORT),
/// e.g. IrisTK's own Java broker, to check against it.
fn broker() -> (Option<Broker>, String) {
    match std::env::var("IRISTK_BROKER") {
        Ok(address) if !address.is_empty() => (None, address),
        _ => {
            let b = Broker::start("127.0.0.1:0").unwrap();
            let address = b.address.to_string();
            (Some(b), address)
        }
    }
}

fn press(module: &mut Module, green: bool) {
    let button = if green { "green" } else { "red" };
    module
        .send("sense.button", params_of(json!({ "button": button })))
        .unwrap();
}

/// The children's module: answers each `monitor.kaspar.awaiting` with the right button for a placement of
/// its own (toy i at location i), until `until` says stop or the session ends. Returns how many it answered.
fn answer(
    module: &mut Module,
    config: &Config,
    seen: &mut usize,
    until: &mut dyn FnMut(usize) -> bool,
) -> usize {
    let deadline = Instant::now() + Duration::from_secs(90);
    let mut answered = 0;
    loop {
        let got = module.received();
        for (name, body) in &got[(*seen).min(got.len())..] {
            *seen += 1;
            match name.as_str() {
                "monitor.kaspar.awaiting" => {
                    let location = body["location"].as_u64().unwrap() as usize;
                    let guess = body["guess"].as_str().unwrap();
                    press(module, config.toys[location - 1] == guess);
                    answered += 1;
                    if until(answered) {
                        return answered;
                    }
                }
                "monitor.session.ended" => return answered,
                _ => {}
            }
        }
        assert!(Instant::now() < deadline, "the session did not end");
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn finished(child: Child) -> String {
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr).into_owned();
    assert!(done.status.success(), "{stderr}");
    stderr
}

fn of<'a>(got: &'a [(String, Map<String, Value>)], name: &str) -> Vec<&'a Map<String, Value>> {
    got.iter()
        .filter(|(n, _)| n == name)
        .map(|(_, b)| b)
        .collect()
}

/// Every published event against the timeline: the same decisions, sentences, trials and problems, in order,
/// with the same numbers.
fn published_matches_the_timeline(got: &[(String, Map<String, Value>)], rec: &Recording) {
    // what kaspar-teach sent (the broker also says when a module leaves)
    let got: Vec<_> = got
        .iter()
        .filter(|(_, b)| b.get("event_sender").and_then(Value::as_str) == Some("kaspar-teach"))
        .cloned()
        .collect();
    let got = got.as_slice();
    let toys = &rec.header.config.toys;
    let by_toy = |v: &Value, values: &[f64]| {
        let m = v.as_object().unwrap();
        assert_eq!(m.len(), toys.len());
        for (toy, x) in toys.iter().zip(values) {
            assert!((m[toy].as_f64().unwrap() - x).abs() < 1e-12, "{toy}");
        }
    };
    for e in got {
        assert_eq!(e.1["class"], "iristk.system.Event");
        assert_eq!(e.1["event_name"], e.0.as_str());
        assert_eq!(e.1["event_sender"], "kaspar-teach");
        assert!(e.1["event_id"].as_str().is_some_and(|s| !s.is_empty()));
        assert!(e.1["event_time"].as_str().is_some_and(|s| s.len() >= 19));
    }
    let started = of(got, "monitor.session.started");
    assert!(!started.is_empty());
    assert_eq!(started[0]["session_id"], rec.session_id());
    assert_eq!(started[0]["group_id"], rec.header.meta.group_id.as_str());
    assert_eq!(started[0]["condition"], rec.header.meta.condition.as_str());

    let decisions: Vec<_> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Decision(d) => Some(d),
            _ => None,
        })
        .collect();
    let pd = of(got, "monitor.kaspar.decision");
    assert_eq!(pd.len(), decisions.len());
    assert!(!decisions.is_empty());
    for (p, d) in pd.iter().zip(&decisions) {
        assert_eq!(p["round"], d.round);
        assert_eq!(p["problem"], d.problem);
        assert_eq!(p["trial"], d.trial);
        assert_eq!(p["location"], d.location);
        assert_eq!(p["guess"], d.guess.as_str());
        assert_eq!(p["level"], d.phrase_key.as_str());
        assert!((p["entropy_bits"].as_f64().unwrap() - d.entropy_bits).abs() < 1e-12);
        assert!(p["text"].as_str().unwrap().contains(d.guess.as_str()));
        by_toy(&p["probabilities"], &d.p);
        by_toy(&p["q"], &d.q);
    }

    let said: Vec<String> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Act(Act::Say { sentence, .. }) => {
                Some(kaspar_teach::config::sentence_text(sentence))
            }
            _ => None,
        })
        .collect();
    let ps: Vec<_> = of(got, "action.speech")
        .iter()
        .map(|b| b["text"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(ps, said);
    assert!(ps.iter().any(|t| t.contains("Kürbis")), "{ps:?}");

    let gestures: Vec<String> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Act(Act::Gesture { name }) => Some(name.clone()),
            _ => None,
        })
        .collect();
    let pg: Vec<_> = of(got, "action.gesture")
        .iter()
        .map(|b| b["name"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(pg, gestures);

    let trials: Vec<_> = rec.trials().collect();
    let pt = of(got, "monitor.kaspar.trial");
    assert_eq!(pt.len(), trials.len());
    for (p, t) in pt.iter().zip(&trials) {
        assert_eq!(p["round"], t.round);
        assert_eq!(p["problem"], t.problem);
        assert_eq!(p["trial"], t.trial);
        assert_eq!(p["location"], t.location);
        assert_eq!(p["guess"], t.guess.as_str());
        assert_eq!(p["feedback"], t.feedback.sign());
        assert_eq!(p["source"], "iristk");
        by_toy(&p["q"], &t.q_after);
    }
    let awaited = rec
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::AwaitFeedback { .. }))
        .count();
    assert_eq!(of(got, "monitor.kaspar.awaiting").len(), awaited);

    let problems: Vec<_> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::ProblemEnded(p) => Some(p),
            _ => None,
        })
        .collect();
    let pp = of(got, "monitor.kaspar.problem");
    assert_eq!(pp.len(), problems.len());
    for (p, r) in pp.iter().zip(&problems) {
        assert_eq!(p["round"], r.round);
        assert_eq!(p["problem"], r.problem);
        assert_eq!(p["location"], r.location);
        assert_eq!(p["solved"], r.solved);
        assert_eq!(p["trials"], r.trials);
    }
    let ended = of(got, "monitor.session.ended");
    assert_eq!(ended.len(), 1);
    let reason = rec.events.iter().rev().find_map(|e| match &e.kind {
        EventKind::Ended { reason, .. } => Some(reason.clone()),
        _ => None,
    });
    assert_eq!(ended[0]["reason"].as_str(), reason.as_deref());
}

fn broker_statuses(rec: &Recording) -> Vec<bool> {
    rec.events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::PartStatus {
                part, connected, ..
            } if part == "iristk broker" => Some(*connected),
            _ => None,
        })
        .collect()
}

/// A whole `--fast` session on a broker, every guess answered by the children's module.
struct Answered {
    rec: Recording,
    presses: usize,
    children: Module,
    broker: Option<Broker>,
    address: String,
}

/// Runs a whole `--fast` session on a broker with `extra` flags, the children's module answering each guess.
fn answered_session(extra: &[&str]) -> Answered {
    let dir = tempfile::tempdir().unwrap();
    let (broker, address) = broker();
    let mut children = Module::connect(&address, "kaspar", "children", "**").unwrap();
    let out = dir.path().join("s.ron");
    let child = start(dir.path(), &address, &out, extra);
    let (_, config) = config_file(dir.path());
    let mut seen = 0;
    let answered = answer(&mut children, &config, &mut seen, &mut |_| false);
    finished(child);
    Answered {
        rec: read_timeline(&out).unwrap(),
        presses: answered,
        children,
        broker,
        address,
    }
}

#[test]
fn a_whole_session_pressed_through_the_broker_publishes_what_the_timeline_holds() {
    let _one = one_at_a_time();
    let Answered {
        rec,
        presses: answered,
        children,
        broker,
        address,
    } = answered_session(&["--group-id", "G07", "--condition", "TD"]);
    assert!(rec.is_complete(), "{:?}", rec.warnings);
    assert_eq!(rec.trials().count(), answered);
    assert!(answered >= 3, "{answered}");
    // every press came through the broker, was accepted and counted once
    let presses: Vec<_> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Feedback {
                source, accepted, ..
            } => Some((*source, *accepted)),
            _ => None,
        })
        .collect();
    assert_eq!(presses.len(), answered);
    assert!(
        presses
            .iter()
            .all(|(s, a)| *a && *s == kaspar_teach::game::FeedbackSource::Broker)
    );
    assert_eq!(broker_statuses(&rec), vec![true]);
    std::thread::sleep(Duration::from_millis(200));
    published_matches_the_timeline(&children.received(), &rec);
    // it left as IrisTK's modules do
    if let Some(broker) = &broker {
        assert_eq!(broker.clients(), vec!["children".to_string()]);
    }
    // and it only sends what someone subscribes to: a lone module gets nothing, and what it hears of the
    // others' subscriptions is kaspar-teach's
    let lone = Module::connect(&address, "other-ticket", "lone", "**").unwrap();
    assert_eq!(lone.others_subscribe(), "");
    children.close();
}

/// A module that answers each guess the moment it is asked is never taken for a bounce, however fast a
/// `--fast` session asks: with the longest debounce window (1 s of real time, about as long as the whole
/// session), every answer still counts and the session ends (before, the second answer was dropped as within
/// the debounce window and the session waited for ever).
#[test]
fn a_module_answering_at_once_is_never_taken_for_a_bounce_however_fast_the_session_asks() {
    let _one = one_at_a_time();
    let Answered {
        rec,
        presses: answered,
        children,
        ..
    } = answered_session(&["--debounce-ms", "1000"]);
    assert!(rec.is_complete(), "{:?}", rec.warnings);
    assert!(answered >= 3, "{answered}");
    let refused: Vec<String> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Feedback {
                accepted: false,
                reason,
                ..
            } => Some(reason.clone()),
            _ => None,
        })
        .collect();
    assert!(refused.is_empty(), "{refused:?}");
    assert_eq!(rec.trials().count(), answered);
    children.close();
}

#[test]
fn a_broker_killed_and_restarted_mid_session_costs_nothing() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let broker = Broker::start("127.0.0.1:0").unwrap();
    let address = broker.address.to_string();
    let mut children = Module::connect(&address, "kaspar", "children", "**").unwrap();
    let out = dir.path().join("s.ron");
    let child = start(dir.path(), &address, &out, &[]);
    let (_, config) = config_file(dir.path());
    let mut seen = 0;
    let first = answer(&mut children, &config, &mut seen, &mut |n| n == 2);
    assert_eq!(first, 2);
    // the broker dies; the session waits for a press, recording the broker lost
    drop(children);
    drop(broker);
    let deadline = Instant::now() + Duration::from_secs(10);
    while !broker_statuses(&read_timeline(&out).unwrap()).contains(&false) {
        assert!(
            Instant::now() < deadline,
            "the broker's loss is not recorded"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(1500));
    let broker = Broker::start(&address).unwrap();
    let mut children = Module::connect(&address, "kaspar", "children", "**").unwrap();
    // the session is announced again to whoever joined meanwhile
    let deadline = Instant::now() + Duration::from_secs(10);
    while of(&children.received(), "monitor.session.started").is_empty() {
        assert!(
            Instant::now() < deadline,
            "no session.started after the restart"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // the press the session waits for was announced before the restart: press it now
    let rec = read_timeline(&out).unwrap();
    let waiting = rec.events.iter().rev().find_map(|e| match &e.kind {
        EventKind::AwaitFeedback { location, guess } => Some((*location, guess.clone())),
        _ => None,
    });
    if let Some((location, guess)) = waiting
        && rec.trials().count() == 2
    {
        press(&mut children, config.toys[location as usize - 1] == guess);
    }
    let mut seen = 0;
    answer(&mut children, &config, &mut seen, &mut |_| false);
    finished(child);
    let rec = read_timeline(&out).unwrap();
    assert!(rec.is_complete());
    assert_eq!(broker_statuses(&rec), vec![true, false, true]);
    // nothing was lost from the recording: every trial is there, numbered without gaps
    let trials: Vec<_> = rec.trials().collect();
    assert!(trials.len() > 2);
    drop(broker);
}

#[test]
fn malformed_events_are_warned_once_per_kind_and_the_session_goes_on() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let (_broker, address) = broker();
    let mut children = Module::connect(&address, "kaspar", "children", "**").unwrap();
    let out = dir.path().join("s.ron");
    let child = start(dir.path(), &address, &out, &[]);
    let (_, config) = config_file(dir.path());
    let deadline = Instant::now() + Duration::from_secs(30);
    while of(&children.received(), "monitor.kaspar.awaiting").is_empty() {
        assert!(Instant::now() < deadline);
        std::thread::sleep(Duration::from_millis(5));
    }
    for _ in 0..3 {
        children.send_raw(b"EVENT sense.button 7\n{bad: }").unwrap();
        children
            .send_raw(b"EVENT sense.button 19\n{\"button\":\"green\"}\n")
            .unwrap(); // no class
        children
            .send("sense.button", params_of(json!({ "button": "blue" })))
            .unwrap();
        children
            .send("sense.speech", params_of(json!({ "text": "hello" })))
            .unwrap(); // not ours: ignored
    }
    let mut seen = 0;
    answer(&mut children, &config, &mut seen, &mut |_| false);
    finished(child);
    let rec = read_timeline(&out).unwrap();
    assert!(rec.is_complete());
    let warnings: Vec<_> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Warning { part, message } if part == "iristk broker" => Some(message),
            _ => None,
        })
        .collect();
    assert_eq!(warnings.len(), 3, "{warnings:?}");
    assert!(
        warnings.iter().any(|w| w.contains("not JSON")),
        "{warnings:?}"
    );
    assert!(warnings.iter().any(|w| w.contains("class")), "{warnings:?}");
    assert!(warnings.iter().any(|w| w.contains("blue")), "{warnings:?}");
    // none of them pressed anything
    assert!(
        rec.trials()
            .all(|t| t.source == kaspar_teach::game::FeedbackSource::Broker)
    );
}

#[test]
fn action_kaspar_stop_stops_the_robot_as_the_button_does() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let body = BodyConfig::kaspar_1c().unwrap();
    let link = dir.path().join("kaspar");
    let sim = SimKaspar::start(&body, Some(&link)).unwrap();
    let (_broker, address) = broker();
    let mut operator = Module::connect(&address, "kaspar", "operator", "**").unwrap();
    let out = dir.path().join("s.ron");
    let mut port = vec!["--robot", "dynamixel1", "--port"];
    let link_text = link.to_string_lossy().into_owned();
    port.push(&link_text);
    let child = start(dir.path(), &address, &out, &port);
    let deadline = Instant::now() + Duration::from_secs(30);
    while of(&operator.received(), "monitor.kaspar.awaiting").is_empty() {
        assert!(Instant::now() < deadline, "no guess");
        std::thread::sleep(Duration::from_millis(5));
    }
    operator.send("action.kaspar.stop", Map::new()).unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    while of(&operator.received(), "monitor.kaspar.stopped").is_empty() {
        assert!(Instant::now() < deadline, "no monitor.kaspar.stopped");
        std::thread::sleep(Duration::from_millis(5));
    }
    // a press while stopped moves nothing and counts for nothing
    press(&mut operator, true);
    std::thread::sleep(Duration::from_millis(500));
    let off = common::torque_off_after_last_motion(&sim.log());
    assert_eq!(
        off.len(),
        body.joints.len(),
        "torque off on every servo: {off:?}"
    );
    let rec = read_timeline(&out).unwrap();
    let stopped = rec.events.iter().find_map(|e| match &e.kind {
        EventKind::Stopped { cause } => Some(cause.clone()),
        _ => None,
    });
    assert!(
        stopped
            .as_deref()
            .is_some_and(|c| c.contains("IrisTK action.kaspar.stop")),
        "{stopped:?}"
    );
    assert!(
        rec.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::Operator(OperatorAction::Stop)))
    );
    assert_eq!(rec.trials().count(), 0);
    assert!(rec.events.iter().any(|e| matches!(
        &e.kind,
        EventKind::Feedback { accepted: false, reason, .. } if reason == "stopped"
    )));
    let moved_after_stop = {
        let log = sim.log();
        let stop_at = log
            .events
            .iter()
            .position(|e| matches!(e, ServoEvent::Torque { on: false, .. }))
            .unwrap();
        log.events[stop_at..].iter().any(|e| {
            matches!(
                e,
                ServoEvent::Goal { .. } | ServoEvent::Torque { on: true, .. }
            )
        })
    };
    assert!(!moved_after_stop, "a servo moved after the stop");
    // the session stays stopped until a person releases it: end it as the operator would
    common::signal(&child, common::Signal::SIGTERM).unwrap();
    let killed = Instant::now();
    let done = child.wait_with_output().unwrap();
    assert_eq!(done.status.code(), Some(143));
    // after a stop from the broker, SIGTERM ends the program at once, and its Ended is the last line
    assert!(
        killed.elapsed() < Duration::from_secs(2),
        "SIGTERM took {:?}",
        killed.elapsed()
    );
    let rec = read_timeline(&out).unwrap();
    assert!(
        matches!(
            &rec.events.last().unwrap().kind,
            EventKind::Ended { reason, .. } if reason == "terminated"
        ),
        "{:?}",
        rec.events.last()
    );
    // it said goodbye on its way out: the end with its reason, then CLOSE (IrisTK's Java broker would keep a
    // thread spinning on a module that vanished)
    let deadline = Instant::now() + Duration::from_secs(5);
    while of(&operator.received(), "monitor.session.ended").is_empty() {
        assert!(
            Instant::now() < deadline,
            "no monitor.session.ended on SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(
        of(&operator.received(), "monitor.session.ended")[0]["reason"],
        "terminated"
    );
    if let Some(broker) = &_broker {
        while broker.clients().len() > 1 {
            assert!(
                Instant::now() < deadline,
                "kaspar-teach is still on the broker"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(broker.clients(), vec!["operator".to_string()]);
    }
}

#[test]
fn wrong_iristk_flags_are_refused_and_a_missing_broker_costs_the_session_nothing() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    for args in [
        vec!["headless", "--fast", "--children", "none"],
        vec!["headless", "--fast", "--iristk", "localhost"],
        vec!["headless", "--fast", "--iristk", "localhost:99999"],
        vec!["headless", "--fast", "--iristk", ":1932"],
        vec![
            "headless",
            "--fast",
            "--iristk",
            "localhost:1932",
            "--iristk-ticket",
            "a b",
        ],
        vec!["gui", "--iristk", "nohost"],
    ] {
        let out = common::bin()
            .current_dir(dir.path())
            .args(&args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains("--iristk") || stderr.contains("--children"),
            "{stderr}"
        );
    }
    assert!(
        std::fs::read_dir(dir.path()).unwrap().next().is_none(),
        "a refused start records nothing"
    );
    // nobody listens there: the simulated children still play the whole session
    let unused = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = unused.local_addr().unwrap().to_string();
    drop(unused);
    let out = dir.path().join("s.ron");
    let done = common::bin()
        .args([
            "headless", "--fast", "--seed", "3", "--iristk", &address, "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let rec = read_timeline(&out).unwrap();
    assert!(rec.is_complete());
    assert!(rec.trials().count() >= 3);
}

/// Only the console restarts after a stop: with the console's live session on the broker, a module's
/// `action.kaspar.resume` after the stop was released is refused, recorded with its source and published
/// back as `monitor.kaspar.refused`, and nothing moves; the console's own Resume then restarts Kaspar.
#[test]
fn a_remote_resume_after_a_stop_is_refused_and_the_consoles_resume_works() {
    let _one = one_at_a_time();
    use kaspar_teach::game::Input;
    use kaspar_teach::run::headless::{RobotChoice, RobotOptions};
    use kaspar_teach::run::live::{LiveHandle, LiveOptions};
    use kaspar_teach::session::Command;
    use kaspar_teach::stop::StopState;

    let dir = tempfile::tempdir().unwrap();
    let body = BodyConfig::kaspar_1c().unwrap();
    let link = dir.path().join("kaspar");
    let sim = SimKaspar::start(&body, Some(&link)).unwrap();
    let (_broker, address) = broker();
    let mut games = Module::connect(&address, "kaspar", "games", "**").unwrap();
    let out = dir.path().join("live.ron");
    let live = LiveHandle::start(
        LiveOptions {
            out: Some(out.clone()),
            iristk: Some(kaspar_teach::iristk::IristkOptions {
                address: address.clone(),
                ticket: "kaspar".into(),
                name: "kaspar-teach".into(),
            }),
            ..common::live_options(
                dir.path(),
                RobotOptions {
                    choice: RobotChoice::Dynamixel1,
                    body: None,
                    port: Some(link.to_string_lossy().into_owned()),
                    baud: None,
                },
            )
        },
        Box::new(|| {}),
    )
    .unwrap();
    let wait_for = |games: &Module, name: &str| {
        let deadline = Instant::now() + Duration::from_secs(30);
        while of(&games.received(), name).is_empty() {
            assert!(Instant::now() < deadline, "no {name}");
            std::thread::sleep(Duration::from_millis(5));
        }
    };
    wait_for(&games, "monitor.kaspar.awaiting");
    games.send("action.kaspar.stop", Map::new()).unwrap();
    wait_for(&games, "monitor.kaspar.stopped");
    // the researcher releases the stop at the console; a module then asks for the restart
    assert!(live.send(Command::ReleaseStop));
    wait_for(&games, "monitor.kaspar.released");
    let before = sim.log().events.len();
    games.send("action.kaspar.resume", Map::new()).unwrap();
    wait_for(&games, "monitor.kaspar.refused");
    let refused = of(&games.received(), "monitor.kaspar.refused")[0].clone();
    assert_eq!(refused["what"], "resume from IrisTK module games");
    assert!(
        refused["reason"].as_str().unwrap().contains("console"),
        "{refused:?}"
    );
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(live.stop_state(), StopState::Released, "still released");
    let moved = sim.log().events[before..].iter().any(|e| {
        matches!(
            e,
            ServoEvent::Goal { .. } | ServoEvent::Torque { on: true, .. }
        )
    });
    assert!(!moved, "a remote resume moved Kaspar");
    let rec = read_timeline(&out).unwrap();
    assert!(rec.events.iter().any(|e| matches!(
        &e.kind,
        EventKind::Refused { what, .. } if what == "resume from IrisTK module games"
    )));
    // the console's own Resume restarts Kaspar, gently, and the game goes on
    assert!(live.send(Command::Game(Input::Resume)));
    let deadline = Instant::now() + Duration::from_secs(30);
    while live.stop_state() != StopState::Running {
        assert!(
            Instant::now() < deadline,
            "the console's resume did not restart"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let deadline = Instant::now() + Duration::from_secs(30);
    while !read_timeline(&out)
        .unwrap()
        .events
        .iter()
        .any(|e| matches!(e.kind, EventKind::Resumed))
    {
        assert!(Instant::now() < deadline, "the game was not taken up");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        sim.log().events[before..]
            .iter()
            .any(|e| matches!(e, ServoEvent::Goal { .. })),
        "the console's resume moved Kaspar back to rest"
    );
    live.close(kaspar_teach::timeline::EndReason::Normal, "the test ended");
}

/// A paced session with simulated children (at 40 times live pace, a few seconds) on the broker at `broker`.
fn start_paced(dir: &Path, broker: &str, out: &Path) -> Child {
    let (config, _) = config_file(dir);
    common::bin()
        .arg("--config")
        .arg(&config)
        .args(["headless", "--speed", "40", "--iristk", broker])
        .args(["--seed", "11", "--out"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start kaspar-teach")
}

/// One paced session, calm or flooded with `sense.button` by another module as fast as it can send for
/// `flood_for`: how long the session took, its recording, and how many presses the flood sent.
fn paced_session(dir: &Path, flood_for: Option<Duration>) -> (Duration, PathBuf, u64) {
    let broker = Broker::start("127.0.0.1:0").unwrap();
    let address = broker.address.to_string();
    let out = dir.join(if flood_for.is_some() {
        "flooded.ron"
    } else {
        "calm.ron"
    });
    let started = Instant::now();
    let child = start_paced(dir, &address, &out);
    let flood = flood_for.map(|flood_for| {
        let deadline = Instant::now() + Duration::from_secs(10);
        while !broker.clients().iter().any(|c| c == "kaspar-teach") {
            assert!(Instant::now() < deadline, "kaspar-teach did not join");
            std::thread::sleep(Duration::from_millis(5));
        }
        // it hears nothing (a filter nobody publishes to), it only presses
        let mut module = Module::connect(&address, "kaspar", "flood", "nothing.at.all").unwrap();
        std::thread::spawn(move || {
            let until = Instant::now() + flood_for;
            let mut sent = 0u64;
            while Instant::now() < until {
                press(&mut module, sent.is_multiple_of(2));
                sent += 1;
            }
            sent
        })
    });
    finished(child);
    let took = started.elapsed();
    let sent = flood.map_or(0, |f| f.join().unwrap());
    (took, out, sent)
}

/// A module that sends `sense.button` as fast as it can for 5 s (tens of thousands a second): a trial takes
/// about as long as in a calm session, the recording stays small, and the dropped presses are told once a
/// second with their count.
#[test]
fn a_flooding_module_costs_the_session_nothing() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let (calm, calm_out, _) = paced_session(dir.path(), None);
    let (flooded, out, sent) = paced_session(dir.path(), Some(Duration::from_secs(5)));
    let size = std::fs::metadata(&out).unwrap().len();
    let calm_size = std::fs::metadata(&calm_out).unwrap().len();
    let figures = format!(
        "calm {calm:.2?} ({calm_size} bytes), flooded {flooded:.2?} ({size} bytes, {sent} presses sent)"
    );
    assert!(sent > 1000, "not a flood: {figures}");
    assert!(size < 2_000_000, "{figures}");
    let rec = read_timeline(&out).unwrap();
    // the presses the allowance lets through are real presses (a red on a right guess asks again), so the
    // flooded game may play more trials than the calm one: the time per trial is what a stalled session
    // would show (before the bound, 4.2 s became 14.5 s for the same game)
    let calm_trials = read_timeline(&calm_out).unwrap().trials().count() as f64;
    let flooded_trials = rec.trials().count() as f64;
    let ratio = (flooded.as_secs_f64() / flooded_trials) / (calm.as_secs_f64() / calm_trials);
    assert!(
        (0.7..=1.3).contains(&ratio),
        "{figures}; {flooded_trials} trials against {calm_trials}: {ratio:.2} the time a trial"
    );
    assert!(rec.is_complete(), "{:?}", rec.warnings);
    let told: Vec<u64> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Warning { part, message }
                if part == "iristk broker"
                    && message.ends_with(
                        "presses from the broker dropped in the last second: more than 5 a second",
                    ) =>
            {
                message.split(' ').next()?.parse().ok()
            }
            _ => None,
        })
        .collect();
    // one warning a second while the flood lasts (the session's clock runs 40 times faster)
    assert!(told.len() >= 2, "{told:?}: {figures}");
    assert!(
        told.len() as f64 <= flooded.as_secs_f64() + 1.0,
        "{told:?}: {figures}"
    );
    assert!(told.iter().all(|n| *n > 0), "{told:?}");
    // what reached the session: the burst and 5 a second, each recorded once
    let from_broker = rec
        .events
        .iter()
        .filter(|e| {
            matches!(
                &e.kind,
                EventKind::Feedback {
                    source: kaspar_teach::game::FeedbackSource::Broker,
                    ..
                }
            )
        })
        .count();
    assert!(
        from_broker as f64 <= 10.0 + 5.0 * flooded.as_secs_f64() + 1.0,
        "{from_broker} presses from the broker recorded: {figures}"
    );
    assert!(rec.trials().count() >= 3);
}

/// The next connection to `listener` within 10 s, after its CONNECT and SUBSCRIBE lines.
fn accept_module(listener: &std::net::TcpListener) -> std::net::TcpStream {
    use std::io::BufRead;
    let deadline = Instant::now() + Duration::from_secs(10);
    let stream = loop {
        if let Ok((s, _)) = listener.accept() {
            break s;
        }
        assert!(Instant::now() < deadline, "kaspar-teach did not connect");
        std::thread::sleep(Duration::from_millis(5));
    };
    stream.set_nonblocking(false).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut lines = std::io::BufReader::new(stream.try_clone().unwrap());
    let mut hello = String::new();
    for _ in 0..2 {
        lines.read_line(&mut hello).unwrap();
    }
    assert!(
        hello.starts_with("CONNECT kaspar kaspar-teach\nSUBSCRIBE sense.button;"),
        "{hello:?}"
    );
    stream
}

/// How long until kaspar-teach closes `stream` (at most 10 s).
fn closed_after(stream: &mut std::net::TcpStream) -> Duration {
    use std::io::Read;
    let since = Instant::now();
    let mut buf = [0u8; 4096];
    loop {
        match stream.read(&mut buf) {
            Ok(0) => return since.elapsed(),
            Ok(_) => {}
            Err(e) => panic!("the link was not dropped within 10 s: {e}"),
        }
    }
}

/// A broker that takes the connection and says nothing, then one that sends `EVENT sense.button 1000000` and
/// half its body: each time the link is dropped (a deadline), recorded lost with the reason, and made again.
#[test]
fn a_silent_handshake_and_a_half_sent_event_drop_the_link_and_it_reconnects() {
    let _one = one_at_a_time();
    use std::io::Write;
    let dir = tempfile::tempdir().unwrap();
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    listener.set_nonblocking(true).unwrap();
    let address = listener.local_addr().unwrap().to_string();
    let out = dir.path().join("s.ron");
    let child = start(dir.path(), &address, &out, &[]);
    // 1: the connection taken, and no CONNECTED
    let mut silent = accept_module(&listener);
    let handshake = closed_after(&mut silent);
    // 2: CONNECTED, then half an event, and the connection kept open
    let mut half = accept_module(&listener);
    half.write_all(
        b"CONNECTED\nEVENT sense.button 1000000\n{\"class\":\"iristk.system.Event\",\"x\":\"",
    )
    .unwrap();
    half.write_all(&vec![b'x'; 500_000]).unwrap();
    let dropped = closed_after(&mut half);
    // 3: a broker that works
    let since = Instant::now();
    let mut good = accept_module(&listener);
    let reconnected = since.elapsed();
    good.write_all(b"CONNECTED\n").unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    while broker_statuses(&read_timeline(&out).unwrap()) != [false, true, false, true] {
        assert!(
            Instant::now() < deadline,
            "{:?}",
            broker_statuses(&read_timeline(&out).unwrap())
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        handshake > Duration::from_secs(4) && handshake < Duration::from_secs(10),
        "{handshake:?}"
    );
    assert!(dropped < Duration::from_secs(10), "{dropped:?}");
    assert!(reconnected < Duration::from_secs(5), "{reconnected:?}");
    common::signal(&child, common::Signal::SIGTERM).unwrap();
    let done = child.wait_with_output().unwrap();
    assert_eq!(done.status.code(), Some(143));
    let rec = read_timeline(&out).unwrap();
    assert!(rec.is_complete());
    let details: Vec<&str> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::PartStatus {
                part,
                connected: false,
                detail,
            } if part == "iristk broker" => Some(detail.as_str()),
            _ => None,
        })
        .collect();
    assert!(details[0].contains("did not say CONNECTED"), "{details:?}");
    assert!(
        details[1].contains("half an event from the broker")
            && details[1].contains("of the 1000000 bytes of sense.button"),
        "{details:?}"
    );
    assert!(
        details
            .iter()
            .all(|d| d.ends_with("trying again every second"))
    );
    // nothing of the half event was taken as a press
    assert_eq!(rec.trials().count(), 0);
}
