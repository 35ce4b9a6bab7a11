//! The console window, driven the way a researcher drives it: widgets found by their labels, clicked, and the
//! effect checked on the screen, in the recorded timeline and on the simulated Kaspar's servos.

// a test here is one scenario told from start to end: its length is the story's, not a function's
#![allow(clippy::too_many_lines, clippy::cognitive_complexity)]

mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use kaspar_teach::config::Config;
use kaspar_teach::game::Phase;
use kaspar_teach::robot::BodyConfig;
use kaspar_teach::robot::sim::SimKaspar;
use kaspar_teach::run::headless::{RobotChoice, RobotOptions};
use kaspar_teach::run::live::LiveOptions;
use kaspar_teach::timeline::{Act, EventKind, read_timeline};
use kaspar_teach::ui::ConsoleApp;
use kaspar_teach::view::Part;
use kaspar_teach::view::Snapshot;

fn options(dir: &std::path::Path, robot: RobotOptions) -> LiveOptions {
    LiveOptions {
        out: Some(dir.join("console.ron")),
        ..common::live_options(dir, robot)
    }
}

fn harness(app: ConsoleApp) -> Harness<'static, ConsoleApp> {
    Harness::builder()
        .with_size(egui::vec2(1400.0, 900.0))
        .build_ui_state(|ui, app: &mut ConsoleApp| app.draw(ui), app)
}

/// Steps the window until the session's snapshot satisfies `pred`.
fn wait(
    h: &mut Harness<'_, ConsoleApp>,
    what: &str,
    pred: impl Fn(&Snapshot) -> bool,
) -> Arc<Snapshot> {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        h.step();
        let s = h.state().live().expect("a session runs").snapshot();
        if pred(&s) {
            // draw once more, so the window shows what the snapshot says
            h.step();
            return s;
        }
        assert!(
            Instant::now() < deadline,
            "timed out waiting for {what}: state {}",
            s.state
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn awaiting(s: &Snapshot) -> bool {
    s.state == Phase::AwaitingFeedback
}

fn start(h: &mut Harness<'_, ConsoleApp>) {
    h.get_by_label("Start session").click();
    h.step();
    wait(h, "the first guess", awaiting);
}

#[test]
fn a_whole_problem_played_with_the_window_buttons() {
    let dir = tempfile::tempdir().unwrap();
    let mut app = ConsoleApp::new(options(dir.path(), RobotOptions::default()));
    let truth = [2usize, 4, 0]; // cat, pig, monkey
    app.form.true_toys = truth.iter().map(|t| Some(*t)).collect();
    app.form.group_id = "G01".into();
    app.form.condition = "TD".into();
    let mut h = harness(app);
    start(&mut h);
    for _ in 0..40 {
        let s = wait(&mut h, "a guess", |s| awaiting(s) || s.problem >= 2);
        if s.problem >= 2 {
            break;
        }
        let next = s.next.clone().expect("the guess is shown");
        assert_eq!(next.location, 0);
        assert!(
            next.sentence
                .contains(&format!("Is that the {}?", s.toys[next.toy]))
        );
        let answer = if next.toy == truth[0] { "Green" } else { "Red" };
        let before = s.total_trials;
        h.get_by_label(answer).click();
        h.step();
        wait(&mut h, "the press to count", |s| s.total_trials > before);
    }
    let s = wait(&mut h, "problem 2", |s| s.problem >= 2);
    // the Q-table shown holds the learned toy
    assert!(h.query_by_label("Q loc 1 cat: +0.84").is_some());
    assert!(s.presses.iter().all(|p| p.accepted));
    let timeline = h.state().live().unwrap().timeline().to_path_buf();
    drop(h);
    let rec = read_timeline(&timeline).unwrap();
    assert_eq!(rec.header.meta.group_id, "G01");
    assert_eq!(rec.header.meta.condition, "TD");
    let solved = rec.events.iter().any(|e| {
        matches!(&e.kind, EventKind::ProblemEnded(p) if p.problem == 1 && p.solved && p.toy.as_deref() == Some("cat"))
    });
    assert!(solved);
    assert!(
        rec.trials()
            .all(|t| t.source == kaspar_teach::game::FeedbackSource::Window)
    );
    assert!(rec.trials().all(|t| t.true_toy.is_some()));
}

#[test]
fn pause_stops_decisions_until_resume() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(ConsoleApp::new(options(
        dir.path(),
        RobotOptions::default(),
    )));
    start(&mut h);
    h.get_by_label("Pause").click();
    h.step();
    wait(&mut h, "paused", |s| s.paused);
    h.get_by_label("Red").click(); // the waiting guess still takes its press
    h.step();
    let s = wait(&mut h, "Kaspar to wait", |s| s.state == Phase::Paused);
    let trial = s.trial;
    // at 40 times live pace a whole trial takes well under a second: nothing moves while paused
    for _ in 0..50 {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let s = h.state().live().unwrap().snapshot();
    assert_eq!(s.state, Phase::Paused);
    assert_eq!(s.trial, trial);
    let decisions = |h: &Harness<'_, ConsoleApp>| {
        let path = h.state().live().unwrap().timeline().to_path_buf();
        read_timeline(&path)
            .unwrap()
            .events
            .iter()
            .filter(|e| matches!(e.kind, EventKind::Decision(_)))
            .count()
    };
    assert_eq!(decisions(&h), 1);
    h.get_by_label("Resume").click();
    h.step();
    wait(&mut h, "the next guess", awaiting);
    assert_eq!(decisions(&h), 2);
}

#[test]
fn override_changes_the_guess_that_is_said() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(ConsoleApp::new(options(
        dir.path(),
        RobotOptions::default(),
    )));
    start(&mut h);
    let first = h.state().live().unwrap().snapshot().next.clone().unwrap();
    // a toy the learner would not name next (it was just named)
    let forced = if first.toy == 1 { 3 } else { 1 };
    let name = Config::default().toys[forced].clone();
    h.get_by_label(&format!("Next: {name}")).click();
    h.step();
    wait(&mut h, "the override to register", |s| {
        s.pending_override == Some(forced)
    });
    h.get_by_label("Red").click();
    h.step();
    let s = wait(&mut h, "the overridden guess", |s| {
        awaiting(s) && s.total_trials == 1
    });
    let next = s.next.clone().unwrap();
    assert_eq!(next.toy, forced);
    assert!(next.overridden || next.proposed == forced);
    assert!(next.sentence.ends_with(&format!("Is that the {name}?")));
    h.step();
    // the phrase Kaspar says next, and the gauge's "will say" beside it
    let shown: Vec<String> = h
        .query_all_by_label_contains(&format!("Is that the {name}?"))
        .filter_map(|n| n.accesskit_node().value())
        .collect();
    assert!(
        shown.iter().any(|v| v.starts_with('\u{201c}')),
        "the next phrase: {shown:?}"
    );
    assert!(
        shown.iter().any(|v| v.starts_with("will say: ")),
        "the gauge: {shown:?}"
    );
    let path = h.state().live().unwrap().timeline().to_path_buf();
    let rec = read_timeline(&path).unwrap();
    let said = rec.events.iter().any(|e| {
        matches!(&e.kind, EventKind::Act(Act::Say { sentence, .. }) if sentence.iter().any(|u| u.text == format!("Is that the {name}?")))
    });
    assert!(said);
}

#[test]
fn undo_restores_the_q_table_shown() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(ConsoleApp::new(options(
        dir.path(),
        RobotOptions::default(),
    )));
    start(&mut h);
    let s = h.state().live().unwrap().snapshot();
    let toy = s.toys[s.next.as_ref().unwrap().toy].clone();
    let before = s.q.clone();
    assert!(h.query_by_label(&format!("Q loc 1 {toy}: +0.00")).is_some());
    h.get_by_label("Red").click();
    h.step();
    wait(&mut h, "the update", |s| s.q != before);
    h.step();
    assert!(h.query_by_label(&format!("Q loc 1 {toy}: -0.60")).is_some());
    h.get_by_label("Undo last feedback").click();
    h.step();
    let s = wait(&mut h, "the undo", |s| s.q == before && awaiting(s));
    assert_eq!(s.total_trials, 0);
    assert_eq!(
        s.next.as_ref().map(|n| s.toys[n.toy].clone()),
        Some(toy.clone())
    );
    h.step();
    assert!(h.query_by_label(&format!("Q loc 1 {toy}: +0.00")).is_some());
    // the press and its undo stay in the timeline; the trial no longer counts
    let path = h.state().live().unwrap().timeline().to_path_buf();
    let rec = read_timeline(&path).unwrap();
    assert!(rec.events.iter().any(|e| matches!(
        e.kind,
        EventKind::Undone {
            problem: 1,
            trial: 1
        }
    )));
    assert!(
        rec.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::Trial(_)))
    );
    assert_eq!(rec.trials().count(), 0);
    // and a new press is taken for the same trial
    h.get_by_label("Green").click();
    h.step();
    let s = wait(&mut h, "the new press", |s| s.total_trials == 1);
    assert!(s.q[0].iter().any(|v| (*v - 0.6).abs() < 1e-9));
}

#[test]
fn stop_reaches_the_simulated_kaspar_from_any_state() {
    let dir = tempfile::tempdir().unwrap();
    let body = BodyConfig::kaspar_1c().unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let robot = RobotOptions {
        choice: RobotChoice::Dynamixel1,
        body: None,
        port: Some(sim.ports[0].to_string_lossy().into_owned()),
        baud: None,
    };
    let torque_offs = || {
        std::thread::sleep(Duration::from_millis(60));
        sim.log().torque.iter().filter(|(_, _, on)| !on).count()
    };
    let mut h = harness(ConsoleApp::new(options(dir.path(), robot)));
    h.get_by_label("Start session").click();
    h.step();
    // at once, while Kaspar greets the children
    wait(&mut h, "the session", |s| !s.parts.is_empty());
    h.get_by_label("STOP ROBOT").click();
    h.step();
    assert_eq!(torque_offs(), 17);
    let s = wait(&mut h, "the stop", |s| s.stopped.is_some());
    assert!(!s.finished && s.paused);
    h.get_by_label("STOPPED — torque off");
    // stopped, and again with the Esc key
    h.key_press(egui::Key::Escape);
    h.step();
    assert_eq!(torque_offs(), 34);
    release_and_resume(&mut h);
    // while waiting for a press
    wait(&mut h, "a guess", awaiting);
    h.get_by_label("STOP ROBOT").click();
    h.step();
    assert_eq!(torque_offs(), 51);
    wait(&mut h, "the stop", |s| s.stopped.is_some());
    // while Kaspar reacts to a press
    release_and_resume(&mut h);
    wait(&mut h, "the resume", |s| !s.paused && awaiting(s));
    h.step();
    h.get_by_label("Red").click();
    h.get_by_label("STOP ROBOT").click();
    h.step();
    assert_eq!(torque_offs(), 68);
    drop(h);
    sim.shutdown();
}

/// The stop's release takes two clicks, and the Resume after it is its own action.
fn release_and_resume(h: &mut Harness<'_, ConsoleApp>) {
    h.get_by_label("Release stop").click();
    h.step();
    // the confirming button shows on a frame after the click (a loaded machine may take a few)
    let deadline = Instant::now() + Duration::from_secs(10);
    while h
        .query_by_label("Click again to release the stop")
        .is_none()
    {
        assert!(Instant::now() < deadline, "the release's confirming button");
        h.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    h.get_by_label("Click again to release the stop").click();
    h.step();
    wait(h, "the release", |s| {
        s.stopped.as_ref().is_some_and(|s| s.released)
    });
    h.get_by_label_contains("STOP RELEASED");
    h.get_by_label("Resume").click();
    h.step();
    wait(h, "the resume", |s| s.stopped.is_none());
}

#[test]
fn the_window_opens_and_names_what_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let robot = RobotOptions {
        choice: RobotChoice::Dynamixel1,
        body: None,
        port: Some("/dev/no-such-adapter".into()),
        baud: None,
    };
    let mut h = harness(ConsoleApp::new(options(dir.path(), robot)));
    h.step();
    h.get_by_label("Start session").click();
    h.step();
    let s = wait(&mut h, "the status", |s| !s.parts.is_empty());
    h.step();
    assert!(h.query_by_label("robot: LOST").is_some());
    assert!(h.query_by_label("audio: missing").is_some());
    assert!(h.query_by_label("button box: missing").is_some());
    let robot = s.parts.iter().find(|p| p.part == Part::Robot).unwrap();
    assert!(
        robot.detail.contains("/dev/no-such-adapter"),
        "{}",
        robot.detail
    );
    // the game waits for the robot; the window still takes notes and bookmarks, and they are recorded
    let field = h.get_by_role_and_label(egui::accesskit::Role::TextInput, "Notes");
    field.focus();
    field.type_text("the adapter is unplugged");
    h.step();
    h.get_by_label("Add note").click();
    h.step();
    h.get_by_label("Bookmark").click();
    h.step();
    let path = dir.path().join("console.ron");
    let deadline = Instant::now() + Duration::from_secs(10);
    let taken = loop {
        let taken: Vec<EventKind> = read_timeline(&path)
            .unwrap()
            .events
            .into_iter()
            .map(|e| e.kind)
            .filter(|k| matches!(k, EventKind::Note { .. } | EventKind::Bookmark { .. }))
            .collect();
        if taken.len() >= 2 || Instant::now() > deadline {
            break taken;
        }
        h.step();
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(
        taken,
        [
            EventKind::Note {
                text: "the adapter is unplugged".into()
            },
            EventKind::Bookmark {
                label: "bookmark".into()
            }
        ]
    );
    // the field was emptied: a second click adds no empty note
    h.get_by_label("Add note").click();
    h.step();
    std::thread::sleep(Duration::from_millis(200));
    let notes = read_timeline(&path)
        .unwrap()
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Note { .. }))
        .count();
    assert_eq!(notes, 1);
}

#[test]
fn supervised_guesses_wait_for_go_or_their_countdown() {
    let dir = tempfile::tempdir().unwrap();
    let mut app = ConsoleApp::new(options(dir.path(), RobotOptions::default()));
    app.form.supervision = kaspar_teach::ui::SupervisionChoice::WaitForGo;
    // 20 s at 40 times live pace: half a second to veto, even in an unoptimised build
    app.form.countdown_s = 20.0;
    let mut h = harness(app);
    h.get_by_label("Start session").click();
    h.step();
    let s = wait(&mut h, "the held guess", |s| {
        s.next.as_ref().is_some_and(|n| n.awaiting_go)
    });
    let held = s.next.clone().unwrap();
    // nothing happens without the go
    for _ in 0..30 {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let s = h.state().live().unwrap().snapshot();
    assert!(s.next.as_ref().unwrap().awaiting_go);
    assert_ne!(s.state, Phase::AwaitingFeedback);
    h.step();
    assert!(h.query_by_label_contains("waits for Go").is_some());
    // an override changes the held guess in place
    let other = (held.toy + 1) % 6;
    let name = Config::default().toys[other].clone();
    h.get_by_label(&format!("Next: {name}")).click();
    h.step();
    wait(&mut h, "the changed guess", |s| {
        s.next.as_ref().is_some_and(|n| n.toy == other)
    });
    h.get_by_label("Go").click();
    h.step();
    let s = wait(&mut h, "the guess to be asked", awaiting);
    assert_eq!(s.next.as_ref().unwrap().toy, other);

    // a countdown lets the next guess go by itself; a veto holds it
    h.get_by_label("countdown").click();
    h.step();
    wait(&mut h, "countdown mode", |s| {
        matches!(
            s.supervision,
            kaspar_teach::timeline::Supervision::Countdown { .. }
        )
    });
    h.get_by_label("Red").click();
    h.step();
    wait(&mut h, "the countdown", |s| s.countdown_s.is_some());
    h.get_by_label("Veto").click();
    h.step();
    wait(&mut h, "the veto", |s| s.countdown_s.is_none());
    // well past the countdown, the vetoed guess still waits
    let vetoed = Instant::now();
    while vetoed.elapsed() < Duration::from_millis(900) {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let s = h.state().live().unwrap().snapshot();
    assert!(s.next.as_ref().unwrap().awaiting_go, "vetoed guesses wait");
    h.get_by_label("Go").click();
    h.step();
    let s = wait(&mut h, "the vetoed guess to go on Go", awaiting);
    let total = s.total_trials;
    // without a veto the next guess goes by itself when its countdown ends
    h.get_by_label("Red").click();
    h.step();
    wait(&mut h, "the next countdown", |s| s.countdown_s.is_some());
    wait(&mut h, "the guess to go by itself", |s| {
        awaiting(s) && s.total_trials == total + 1
    });
    h.get_by_label("off").click();
    h.step();
}

#[test]
fn a_press_that_contradicts_the_true_toys_is_flagged() {
    let dir = tempfile::tempdir().unwrap();
    let mut app = ConsoleApp::new(options(dir.path(), RobotOptions::default()));
    app.form.true_toys = vec![Some(0), Some(1), Some(2)];
    let mut h = harness(app);
    start(&mut h);
    let s = h.state().live().unwrap().snapshot();
    let guess = s.next.as_ref().unwrap().toy;
    // the wrong button for this guess
    let wrong = if guess == 0 { "Red" } else { "Green" };
    h.get_by_label(wrong).click();
    h.step();
    let s = wait(&mut h, "the flag", |s| {
        s.presses
            .last()
            .is_some_and(|p| p.note.starts_with("probable incorrect feedback"))
    });
    // the learner still got what was pressed
    let q = s.q[0][guess];
    if wrong == "Green" {
        assert!(q > 0.0);
    } else {
        assert!(q < 0.0);
    }
    h.step();
    assert!(
        h.query_by_label_contains("probable incorrect feedback")
            .is_some()
    );
}

#[test]
fn key_maps_and_keyboard_boxes_work_in_the_window() {
    use kaspar_teach::buttons::BoxMapping;
    use kaspar_teach::buttons::keymap::KeyMap;
    use kaspar_teach::run::live::ButtonBoxOptions;

    let dir = tempfile::tempdir().unwrap();
    let mut opts = options(dir.path(), RobotOptions::default());
    // a box that types 1 for green and 3 for red
    opts.button_box = Some(ButtonBoxOptions {
        vendor_id: 0x1234,
        product_id: 0x0001,
        mapping: BoxMapping::Keyboard {
            green: "1".into(),
            red: "3".into(),
        },
        debounce: Duration::from_millis(30),
    });
    let mut app = ConsoleApp::new(opts);
    app.wizard.keymap = Some(KeyMap::parse("Happy,8\nwell done,ENTER\n").0);
    let mut h = harness(app);
    start(&mut h);
    h.key_press(egui::Key::Num8);
    h.step();
    h.key_press(egui::Key::Num3);
    h.step();
    let s = wait(&mut h, "the box's press", |s| s.total_trials == 1);
    assert_eq!(
        s.presses.last().unwrap().source,
        kaspar_teach::game::FeedbackSource::ButtonBox
    );
    assert!(s.parts.iter().any(|p| p.part == Part::ButtonBox && p.ok));
    let path = h.state().live().unwrap().timeline().to_path_buf();
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let rec = read_timeline(&path).unwrap();
        if rec
            .events
            .iter()
            .any(|e| matches!(&e.kind, EventKind::Act(Act::Gesture { name }) if name == "happy"))
        {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the key map's gesture was not played"
        );
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn the_window_shows_a_silent_voice_a_broken_clip_and_sets_the_volume() {
    let dir = tempfile::tempdir().unwrap();
    let voice = dir.path().join("voice");
    std::fs::create_dir(&voice).unwrap();
    std::fs::write(voice.join("greeting.ogg"), b"not audio").unwrap();
    let mut opts = options(dir.path(), RobotOptions::default());
    opts.audio = kaspar_teach::audio::AudioOptions {
        output: kaspar_teach::audio::AudioChoice::None,
        voice: Some(voice.clone()),
        ..Default::default()
    };
    let mut h = harness(ConsoleApp::new(opts));
    h.step();
    h.get_by_label("Start session").click();
    h.step();
    let s = wait(&mut h, "the broken clip's message", |s| {
        s.warnings.iter().any(|w| w.contains("greeting.ogg"))
    });
    assert!(h.query_by_label("audio: missing").is_some());
    assert!(
        h.query_by_label_contains("Audio: silent: sound is off")
            .is_some()
    );
    let warning = s
        .warnings
        .iter()
        .find(|w| w.contains("greeting.ogg"))
        .unwrap();
    assert!(warning.contains("Hello, I am Kaspar."), "{warning}");
    assert!(
        h.query_by_label_contains("greeting.ogg").is_some(),
        "the message is on screen"
    );
    // the game went on without the greeting's clip: the first guess comes
    wait(&mut h, "the first guess", awaiting);
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "Volume")
        .set_value_accesskit(0.4);
    h.step();
    h.step();
    let timeline = h.state().live().unwrap().timeline().to_path_buf();
    drop(h);
    let rec = read_timeline(&timeline).unwrap();
    assert!(rec.events.iter().any(|e| matches!(
        e.kind,
        EventKind::Operator(kaspar_teach::timeline::OperatorAction::Volume { percent: 40 })
    )));
}

#[test]
fn file_open_reviews_a_recorded_session_in_the_console_window() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(ConsoleApp::new(options(
        dir.path(),
        RobotOptions::default(),
    )));
    h.step();
    h.get_by_label("File").click();
    h.run();
    h.get_by_label("Open for review...").click();
    h.step();
    let fixture = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/report-sessions/TD-1.ron");
    let field = h.get_by_label("Session or folder");
    field.set_text_value_accesskit(fixture.to_str().unwrap());
    h.step();
    h.get_by_label("Open").click();
    h.step();
    h.step();
    assert!(h.state().open.reviewing.is_some(), "the session opened");
    h.get_by_label("Next trial").click();
    h.step();
    h.step();
    assert!(h.query_by_label("Q loc 1 cat: +0.60").is_some());
    h.get_by_label("Back to the console").click();
    h.step();
    h.step();
    assert!(h.query_by_label("Start session").is_some());
}

fn on_the_simulator(sim: &SimKaspar) -> RobotOptions {
    RobotOptions {
        choice: RobotChoice::Dynamixel1,
        body: None,
        port: Some(sim.ports[0].to_string_lossy().into_owned()),
        baud: None,
    }
}

/// The console driving a simulated Kaspar 1C over its real Dynamixel driver, with a scratch folder.
fn console_on_a_simulator() -> (tempfile::TempDir, SimKaspar, Harness<'static, ConsoleApp>) {
    let dir = tempfile::tempdir().unwrap();
    let sim = SimKaspar::start(&BodyConfig::kaspar_1c().unwrap(), None).unwrap();
    let h = harness(ConsoleApp::new(options(dir.path(), on_the_simulator(&sim))));
    (dir, sim, h)
}

/// Steps the window until `pred` holds of what the servos received, at most `limit`.
fn wait_servos(
    h: &mut Harness<'_, ConsoleApp>,
    sim: &SimKaspar,
    what: &str,
    limit: Duration,
    pred: impl Fn(&kaspar_teach::robot::sim::SimLog) -> bool,
) -> Duration {
    let started = Instant::now();
    loop {
        if pred(&sim.log()) {
            return started.elapsed();
        }
        assert!(started.elapsed() < limit, "timed out waiting for {what}");
        h.step();
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The stop does not depend on the session thread: Esc reaches the servos while the thread is blocked, and
/// after it died (a panic) the window says so in red, the robot was stopped, STOP still works and the
/// recording is readable, ending as crashed.
#[test]
fn stop_reaches_the_servos_while_the_session_thread_is_blocked_or_dead() {
    use kaspar_teach::session::{Command, InjectedFault};

    let (dir, sim, mut h) = console_on_a_simulator();
    start(&mut h);
    let offs =
        |log: &kaspar_teach::robot::sim::SimLog| log.torque.iter().filter(|(_, _, on)| !on).count();
    let before = offs(&sim.log());
    h.state()
        .live()
        .unwrap()
        .send(Command::InjectFault(InjectedFault::Block(
            Duration::from_secs(3),
        )));
    std::thread::sleep(Duration::from_millis(200));
    h.key_press(egui::Key::Escape);
    h.step();
    let took = wait_servos(&mut h, &sim, "torque off", Duration::from_secs(2), |l| {
        offs(l) >= before + 17
    });
    assert!(
        took < Duration::from_secs(1),
        "{took:?} while the session thread was blocked"
    );
    h.step();
    h.get_by_label("STOPPED — torque off");
    // the session takes up the stop when it is free again
    wait(&mut h, "the session's stop", |s| s.stopped.is_some());
    release_and_resume(&mut h);
    wait(&mut h, "a guess", awaiting);
    let before = offs(&sim.log());
    h.state()
        .live()
        .unwrap()
        .send(Command::InjectFault(InjectedFault::Panic));
    let deadline = Instant::now() + Duration::from_secs(10);
    while h.state().live().unwrap().died().is_none() {
        assert!(Instant::now() < deadline, "the death was not noticed");
        h.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    h.step();
    h.step();
    h.get_by_label_contains("THE SESSION DIED");
    wait_servos(
        &mut h,
        &sim,
        "the stop after the crash",
        Duration::from_secs(2),
        |l| offs(l) >= before + 17,
    );
    // STOP still reaches the servos with no session thread at all
    h.get_by_label("STOP ROBOT").click();
    h.step();
    wait_servos(
        &mut h,
        &sim,
        "the stop of a dead session",
        Duration::from_secs(2),
        |l| offs(l) >= before + 34,
    );
    let rec = read_timeline(&dir.path().join("console.ron")).unwrap();
    match &rec.events.last().unwrap().kind {
        EventKind::Ended { reason, detail } => {
            assert_eq!(reason, "crashed");
            assert!(detail.contains("injected fault"), "{detail}");
        }
        other => panic!("the recording ends with {other:?}"),
    }
    assert!(
        rec.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::Trial(_))
                || matches!(e.kind, EventKind::Decision(_)))
    );
    drop(h);
    sim.shutdown();
}

/// An unplugged adapter or a switched-off servo supply shows while Kaspar is idle, within about a second.
#[test]
fn a_dead_bus_shows_as_lost_within_a_second_and_a_half_while_idle() {
    let (_dir, sim, mut h) = console_on_a_simulator();
    start(&mut h);
    h.get_by_label("robot: ok");
    sim.set_powered(false);
    let started = Instant::now();
    loop {
        h.step();
        if h.query_by_label("robot: LOST").is_some() {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_millis(1500),
            "the status line did not say LOST within 1.5 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let took = started.elapsed();
    h.step();
    h.get_by_label_contains("none of its 17 servos answers");
    eprintln!("LOST shown after {took:?}");
    // the supply back: the bus comes back by itself, still waiting for nothing
    sim.set_powered(true);
    wait(&mut h, "the bus back", |s| {
        s.parts.iter().any(|p| p.part == Part::Robot && p.ok)
    });
    drop(h);
    sim.shutdown();
}

/// A servo that reports overheating stops the robot, latched, with the reason on the banner and in the
/// recording.
#[test]
fn an_overheating_servo_stops_the_robot_with_the_reason_shown() {
    use kaspar_teach::robot::bus::Alarm;

    let (dir, sim, mut h) = console_on_a_simulator();
    start(&mut h);
    let before = sim.log().torque.iter().filter(|(_, _, on)| !on).count();
    sim.set_alarms("HEAD_ROT", &[Alarm::Overheating]);
    let s = wait(&mut h, "the fault's stop", |s| s.stopped.is_some());
    let cause = s.stopped.clone().unwrap().cause;
    assert!(
        cause.contains("servo 8 (HEAD_ROT) reports overheating"),
        "{cause}"
    );
    h.step();
    h.get_by_label("STOPPED — torque off");
    // the banner names the cause
    h.get_by_label(&cause);
    let offs = sim.log().torque.iter().filter(|(_, _, on)| !on).count();
    assert!(offs >= before + 17);
    let rec = read_timeline(&dir.path().join("console.ron")).unwrap();
    assert!(rec.events.iter().any(|e| matches!(
        &e.kind,
        EventKind::Stopped { cause } if cause.contains("overheating")
    )));
    drop(h);
    sim.shutdown();
}

/// Closing the window mid-game: the robot goes to its stop behaviour and the recording ends as "window
/// closed", with nothing lost before it.
#[test]
fn closing_the_window_stops_the_robot_and_ends_the_recording() {
    let (dir, sim, mut h) = console_on_a_simulator();
    start(&mut h);
    h.get_by_label("Green").click();
    h.step();
    wait(&mut h, "the next guess", |s| {
        s.total_trials == 1 && awaiting(s)
    });
    eframe::App::on_exit(h.state_mut());
    assert!(h.state().live().is_none());
    std::thread::sleep(Duration::from_millis(100));
    let off = common::torque_off_after_last_motion(&sim.log());
    assert_eq!(off.len(), 17, "torque off after the last motion: {off:?}");
    let rec = read_timeline(&dir.path().join("console.ron")).unwrap();
    assert!(matches!(
        &rec.events.last().unwrap().kind,
        EventKind::Ended { reason, .. } if reason == "window closed"
    ));
    assert_eq!(
        rec.events
            .iter()
            .filter(|e| matches!(e.kind, EventKind::Trial(_)))
            .count(),
        1
    );
    drop(h);
    sim.shutdown();
}

/// A physical stop: the learned stop key of a keyboard-like device stops Kaspar like Esc, and a stop
/// switch's press (through the sink its reader uses) reaches the servos while the session thread is blocked.
#[test]
fn a_physical_stop_stops_like_esc_even_with_the_session_thread_blocked() {
    use kaspar_teach::buttons::BoxMapping;
    use kaspar_teach::session::{Command, InjectedFault};

    let dir = tempfile::tempdir().unwrap();
    let body = BodyConfig::kaspar_1c().unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let mut opts = options(dir.path(), on_the_simulator(&sim));
    opts.stop_switch = Some(kaspar_teach::run::live::ButtonBoxOptions {
        vendor_id: 0x0c45,
        product_id: 0x7403,
        mapping: BoxMapping::StopKey { key: "F12".into() },
        debounce: Duration::from_millis(30),
    });
    let mut h = harness(ConsoleApp::new(opts));
    start(&mut h);
    let offs =
        |log: &kaspar_teach::robot::sim::SimLog| log.torque.iter().filter(|(_, _, on)| !on).count();
    let before = offs(&sim.log());
    h.key_press(egui::Key::F12);
    h.step();
    wait_servos(
        &mut h,
        &sim,
        "the stop key's torque off",
        Duration::from_secs(2),
        |l| offs(l) >= before + 17,
    );
    let s = wait(&mut h, "the stop", |s| s.stopped.is_some());
    assert!(
        s.stopped.as_ref().unwrap().cause.contains("the stop key"),
        "{:?}",
        s.stopped
    );
    release_and_resume(&mut h);
    wait(&mut h, "a guess", awaiting);
    let live = h.state().live().unwrap();
    live.send(Command::InjectFault(InjectedFault::Block(
        Duration::from_secs(2),
    )));
    std::thread::sleep(Duration::from_millis(100));
    let before = offs(&sim.log());
    // what the stop switch's reader thread does with a press
    (live.part_sink())(Command::Stop);
    wait_servos(
        &mut h,
        &sim,
        "the switch's torque off",
        Duration::from_secs(1),
        |l| offs(l) >= before + 17,
    );
    wait(&mut h, "the session's stop", |s| s.stopped.is_some());
    drop(h);
    sim.shutdown();
}

/// With --iristk the status line names the broker: ok while it is there, missing (with why) when it goes; a
/// press from another module of the system lands on the guess shown, from the source "iristk".
#[test]
fn the_status_line_shows_the_iristk_broker_and_its_presses_count() {
    use kaspar_teach::iristk::broker::{Broker, Module};
    let dir = tempfile::tempdir().unwrap();
    let broker = Broker::start("127.0.0.1:0").unwrap();
    let address = broker.address.to_string();
    let mut children = Module::connect(&address, "kaspar", "children", "**").unwrap();
    let mut opts = options(dir.path(), RobotOptions::default());
    opts.iristk = Some(kaspar_teach::iristk::IristkOptions::new(&address, "kaspar"));
    let mut h = harness(ConsoleApp::new(opts));
    start(&mut h);
    let broker_ok = |s: &Snapshot| {
        s.parts
            .iter()
            .find(|p| p.part == Part::Broker)
            .map(|p| p.ok)
    };
    wait(&mut h, "the broker connected", |s| {
        broker_ok(s) == Some(true)
    });
    h.get_by_label("IrisTK broker: ok");
    children
        .send(
            "sense.button",
            kaspar_teach::iristk::params_of(serde_json::json!({ "button": "red" })),
        )
        .unwrap();
    let s = wait(&mut h, "the broker's press", |s| {
        s.presses.iter().any(|p| p.accepted)
    });
    assert!(
        s.presses
            .iter()
            .any(|p| p.source == kaspar_teach::game::FeedbackSource::Broker),
        "{:?}",
        s.presses
    );
    drop(children);
    drop(broker);
    wait(&mut h, "the broker lost", |s| broker_ok(s) == Some(false));
    h.get_by_label("IrisTK broker: missing");
}

/// The Questionnaire panel before and after a session, for three children: answers entered by tapping the
/// faces and the options and by the keys (0 for a child who did not answer), kept beside the recording, and
/// their numbers in the review opened from the same window.
#[test]
fn questionnaires_entered_by_faces_and_keys_before_and_after_come_back_in_review() {
    use kaspar_teach::questionnaire::Phase as Asked;
    use kaspar_teach::timeline::answers::Answers;
    let dir = tempfile::tempdir().unwrap();
    let mut opts = options(dir.path(), RobotOptions::default());
    // one trial a problem: three presses end the session
    opts.config.protocol.max_trials_per_problem = 1;
    opts.config.protocol.confirmation_trial = false;
    let mut h = harness(ConsoleApp::new(opts));
    h.step();
    h.get_by_label("Questionnaire before playing").click();
    h.step();
    h.get_by_label("Children's codes").click();
    h.step();
    h.get_by_label("Children's codes").type_text("C1 C2 Anna");
    h.step();
    assert!(
        h.query_by_label_contains("\"Anna\" is not a code")
            .is_some(),
        "a name is refused"
    );
    let field = h.get_by_label("Children's codes");
    field.set_text_value_accesskit("C1 C2 C3");
    h.step();
    h.step();
    // C1 by tapping: a little, not at all, friend
    for label in ["face 2: a little", "face 1: not at all", "friend"] {
        h.get_by_label(label).click();
        h.step();
        h.step();
    }
    // C2 and C3 by keys: 3, 2, toy; no answer, 4, friend
    for key in [
        egui::Key::Num3,
        egui::Key::Num2,
        egui::Key::Num2,
        egui::Key::Num0,
        egui::Key::Num4,
        egui::Key::Num1,
    ] {
        h.key_press(key);
        h.step();
        h.step();
    }
    for shown in [
        "C1 recognise: 2 a little",
        "C1 friend_or_toy: friend",
        "C2 recognise: 3 maybe",
        "C2 friend_or_toy: toy",
        "C3 recognise: no answer",
        "C3 copy_sounds: 4 quite",
    ] {
        assert!(h.query_by_label(shown).is_some(), "{shown} is on screen");
    }
    let waiting = dir.path().join("unstarted.answers.ron");
    assert_eq!(Answers::load(&waiting).unwrap().answers.len(), 9);
    // the session starts: the answers move beside its recording
    start(&mut h);
    assert!(!waiting.exists());
    let kept = Answers::path_for(&dir.path().join("console.ron"));
    assert_eq!(Answers::load(&kept).unwrap().answers.len(), 9);
    for _ in 0..3 {
        let s = wait(&mut h, "a guess or the end", |s| awaiting(s) || s.finished);
        if s.finished {
            break;
        }
        let before = s.total_trials;
        h.get_by_label("Red").click();
        h.step();
        wait(&mut h, "the press to count", |s| {
            s.total_trials > before || s.finished
        });
    }
    wait(&mut h, "the end of the session", |s| s.finished);
    h.get_by_label("Questionnaire after playing").click();
    h.step();
    h.step();
    // the codes are kept; C1 taps, C2 and C3 type
    for label in [
        "face 4: quite",
        "face 3: maybe",
        "face 5: very fun",
        "friend",
    ] {
        h.get_by_label(label).click();
        h.step();
        h.step();
    }
    use egui::Key::{Num0, Num1, Num2, Num3, Num4, Num5};
    for key in [Num5, Num4, Num4, Num1, Num3, Num0, Num2, Num2] {
        h.key_press(key);
        h.step();
        h.step();
    }
    assert!(h.query_by_label("C3 copy_sounds: no answer").is_some());
    let answers = Answers::load(&kept).unwrap();
    assert_eq!(answers.answers.len(), 21);
    let post_fun: Vec<Option<u8>> = answers
        .answers
        .iter()
        .filter(|a| a.item == "fun" && a.phase == Asked::Post)
        .map(|a| a.value)
        .collect();
    assert_eq!(post_fun, [Some(5), Some(4), Some(2)]);
    assert!(
        answers
            .answers
            .iter()
            .all(|a| a.phase == Asked::Pre || a.item != "fun" || a.value.is_some())
    );
    h.get_by_label("Close questionnaire").click();
    h.step();
    h.get_by_label("New session").click();
    h.step();
    h.step();
    // reopened in review: the answers and their numbers
    h.get_by_label("File").click();
    h.run();
    h.get_by_label("Open for review...").click();
    h.step();
    h.get_by_label("Session or folder")
        .set_text_value_accesskit(dir.path().join("console.ron").to_str().unwrap());
    h.step();
    h.get_by_label("Open").click();
    h.step();
    h.step();
    // recognise: before 2, 3 and missing; after 4, 5, 3
    assert!(h.query_by_label("recognise before mean 2.50").is_some());
    assert!(h.query_by_label("recognise after mean 4.00").is_some());
    assert!(h.query_by_label("fun after mean 3.67").is_some());
    // recognise and copy_sounds: the two children with both answers rose by 2 each, so W+ = 3 of the tied
    // ranks 1.5 + 1.5, the tie-corrected variance 1.25 - 6/48 = 1.125 and z = 1.5 / 1.061 = 1.41 (p = 0.157)
    assert_eq!(
        h.query_all_by_label("signed-rank: 2 pairs, z = 1.41, p = 0.157")
            .count(),
        2,
        "the paired tests are shown"
    );
    // friend or toy: C2 toy to friend, C3 friend to toy
    assert!(
        h.query_by_label("McNemar: b = 1, c = 1, p = 1.000")
            .is_some()
    );
}

/// An answer that cannot be written (here the side file's name is taken by a folder) is said on the panel in
/// red, and the panel stays on the question, so that nothing is taken as saved that is not.
#[test]
fn an_answer_that_cannot_be_saved_is_shown_and_not_skipped() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("unstarted.answers.ron")).unwrap();
    let mut h = harness(ConsoleApp::new(options(
        dir.path(),
        RobotOptions::default(),
    )));
    h.step();
    h.get_by_label("Questionnaire before playing").click();
    h.step();
    h.get_by_label("Children's codes")
        .set_text_value_accesskit("C1 C2");
    h.step();
    h.get_by_label("face 3: maybe").click();
    h.step();
    h.step();
    assert!(
        h.query_by_label_contains("the answer was NOT saved")
            .is_some()
    );
    assert!(h.query_by_label("C1, question 1 of 3").is_some());
    assert!(h.query_by_label("C1 recognise: ·").is_some());
}

/// Answers kept before a crash come back when the panel opens again, with the children's codes, and the
/// panel goes on at the first question not answered.
#[test]
fn the_panel_goes_on_where_the_answers_kept_stop() {
    use kaspar_teach::questionnaire::{Answer, Phase as Asked};
    use kaspar_teach::timeline::answers::Answers;
    let dir = tempfile::tempdir().unwrap();
    let waiting = dir.path().join("unstarted.answers.ron");
    let mut kept = Answers::default();
    for (child, item) in [
        ("C1", "recognise"),
        ("C1", "copy_sounds"),
        ("C1", "friend_or_toy"),
        ("C2", "recognise"),
    ] {
        kept.add(&waiting, Answer::new(child, item, Asked::Pre, Some(1)))
            .unwrap();
    }
    let mut h = harness(ConsoleApp::new(options(
        dir.path(),
        RobotOptions::default(),
    )));
    h.step();
    h.get_by_label("Questionnaire before playing").click();
    h.step();
    h.step();
    assert_eq!(h.state().questions.children, "C1 C2");
    assert!(h.query_by_label("C2, question 2 of 3").is_some());
    // value 1 of a choice is its second option
    assert!(h.query_by_label("C1 friend_or_toy: toy").is_some());
}

/// While the children move the pointing arm (teaching), the Wizard-of-Oz gestures that would move it are
/// disabled in the window with the reason shown, and those that do not stay enabled.
#[test]
fn while_the_arm_is_taught_the_gestures_that_move_it_are_disabled_with_the_reason() {
    use egui_kittest::kittest::NodeT;

    let dir = tempfile::tempdir().unwrap();
    let body = BodyConfig::kaspar_1c().unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let robot = RobotOptions {
        choice: RobotChoice::Dynamixel1,
        body: None,
        port: Some(sim.ports[0].to_string_lossy().into_owned()),
        baud: None,
    };
    let mut opts = options(dir.path(), robot);
    opts.config.protocol.teach_pointing = true;
    let mut h = harness(ConsoleApp::new(opts));
    h.get_by_label("Start session").click();
    h.step();
    let s = wait(&mut h, "teaching", |s| s.state == Phase::TeachingPointing);
    assert!(
        s.held_by_hand.contains(&"ARM_R_1".to_string()),
        "{:?}",
        s.held_by_hand
    );
    h.step();
    // happy raises the right arm; nod moves only the head
    assert!(
        h.get_by_label("gesture: happy")
            .accesskit_node()
            .is_disabled()
    );
    assert!(
        !h.get_by_label("gesture: nod")
            .accesskit_node()
            .is_disabled()
    );
    h.get_by_label_contains("are off while the children move the arm");
    drop(h);
    sim.shutdown();
}

/// The console records the room with the test camera: the status line says `camera: ok` and the small live
/// preview shows; the camera pulled out mid-session (the test picture stopped with an error) shows
/// `camera: LOST` with a line under the status bar, the loss is recorded when it happened, the session goes on
/// (a press after it counts), and the video plays up to the loss: its frames show the session's clock that
/// the recorded mapping gives, the last of them no later than the loss.
#[test]
fn the_console_records_the_room_shows_its_preview_and_a_lost_camera_without_stopping() {
    use kaspar_teach::media::clock_picture;
    use kaspar_teach::media::frames::FrameReader;
    use kaspar_teach::media::record::{RecordOptions, Source};
    use kaspar_teach::timeline::media::VideoMap;
    let dir = tempfile::tempdir().unwrap();
    let speed = 10.0;
    let media = RecordOptions {
        camera: Source::Test,
        microphone: Some(Source::Test),
        ..RecordOptions::default()
    };
    let fps = media.fps;
    let mut app = ConsoleApp::new(LiveOptions {
        speed,
        media: Some(media),
        ..options(dir.path(), RobotOptions::default())
    });
    app.form.true_toys = vec![Some(2), Some(4), Some(0)];
    let mut h = harness(app);
    start(&mut h);
    let deadline = Instant::now() + Duration::from_secs(20);
    while h.query_by_label_contains("The room, live").is_none() {
        assert!(Instant::now() < deadline, "no preview of the room");
        h.step();
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(h.query_by_label("camera: ok").is_some());
    let watch = h.state().live().unwrap().camera().unwrap().clone();
    let before = watch.preview().expect("a preview picture").at;
    assert_eq!(watch.preview().unwrap().frame.width, 192);
    // a second of the room recorded, then the camera is pulled out
    std::thread::sleep(Duration::from_secs(1));
    watch.unplug_test_camera();
    let deadline = Instant::now() + Duration::from_secs(10);
    while h.query_by_label("camera: LOST").is_none() {
        assert!(Instant::now() < deadline, "the lost camera is not shown");
        h.step();
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(h.query_by_label_contains("Camera lost:").is_some());
    assert!(
        h.query_by_label_contains("The room's last picture")
            .is_some()
    );
    // the session goes on: a press after the loss counts
    let s = wait(&mut h, "a guess after the loss", awaiting);
    h.get_by_label("Green").click();
    h.step();
    wait(&mut h, "the press after the loss", |n| {
        n.total_trials > s.total_trials
    });
    let timeline = h.state().live().unwrap().timeline().to_path_buf();
    drop(h);
    let rec = read_timeline(&timeline).unwrap();
    let lost = rec
        .events
        .iter()
        .find(
            |e| matches!(&e.kind, EventKind::MediaWarning { message } if message.contains("lost")),
        )
        .expect("the loss is recorded");
    assert!(
        u128::from(lost.t_us) > before.as_micros(),
        "recorded at {} us, before {before:?}",
        lost.t_us
    );
    let last_trial = rec
        .events
        .iter()
        .rfind(|e| matches!(e.kind, EventKind::Trial(_)))
        .unwrap();
    assert!(
        lost.t_us < last_trial.t_us,
        "the press after the loss is recorded after it"
    );
    assert!(
        rec.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::MediaEnded { .. }))
    );
    let map = VideoMap::of(&timeline, &rec.events)
        .unwrap()
        .expect("the video's mapping");
    let reader = FrameReader::open(&map.path, 640, 480).unwrap();
    let period_us = 1e6 / f64::from(fps) * speed;
    let lost_us = lost.t_us as f64;
    let mut latest = 0.0f64;
    for back_s in [8.0, 4.0, 1.5] {
        let at = (lost_us - back_s * 1e6).max(map.session_us_at_media_zero + 1e5);
        let media_at = map.media_at(at as u64).unwrap();
        let frame = reader.frame_at(media_at).unwrap();
        let drawn = clock_picture::read(&frame.rgb, frame.width, frame.height)
            .unwrap_or_else(|| panic!("no clock in the frame {back_s} s before the loss"));
        let mapped = map.session_at(frame.pts).unwrap() as f64;
        // the picture shown at a time began up to a period before it (and up to the lateness of the
        // picture's thread after it: a tenth of a period is allowed), its clock drawn in whole milliseconds
        assert!(
            (drawn as f64 * 1000.0 - mapped).abs() <= period_us * 1.1 + 1000.0,
            "{back_s} s before the loss: drawn {drawn} ms, mapped {mapped} us"
        );
        latest = latest.max(drawn as f64 * 1000.0);
    }
    // the picture stops at the loss: asked for a time well after it, the last frame is no later than it
    match reader.frame_at(map.media_at(lost_us as u64 + 3_000_000).unwrap()) {
        Err(kaspar_teach::media::MediaError::NoPicture(_)) => {}
        Ok(frame) => {
            let drawn = clock_picture::read(&frame.rgb, frame.width, frame.height).unwrap();
            assert!(
                drawn as f64 * 1000.0 <= lost_us + period_us,
                "a frame drawn at {drawn} ms after the loss at {lost_us} us"
            );
        }
        Err(e) => panic!("the video after the loss: {e}"),
    }
    assert!(latest > 0.0);
}

#[test]
fn the_help_menu_opens_the_guide_and_the_start_form_says_where_recordings_go() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(ConsoleApp::new(options(
        dir.path(),
        RobotOptions::default(),
    )));
    h.step();
    let said = format!("Recordings go into {}", dir.path().display());
    assert!(h.query_by_label(&said).is_some(), "the start form: {said}");
    h.get_by_label("Help").click();
    h.run();
    assert_eq!(h.query_all_by_label(&said).count(), 2, "the Help menu too");
    assert!(
        h.query_by_label_contains(concat!("kaspar-teach ", env!("CARGO_PKG_VERSION"), " ("))
            .is_some()
    );
    // run from this source tree, the guide is the book `mdbook build docs/guide` makes (CI builds it first)
    let book = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/guide/book/index.html");
    let item = h.get_by_label("User guide");
    if !book.is_file() {
        assert!(
            item.accesskit_node().is_disabled(),
            "no guide built, yet the item is enabled"
        );
        return;
    }
    item.click();
    let mut opened = Vec::new();
    for _ in 0..3 {
        h.step();
        opened.extend(
            h.output()
                .platform_output
                .commands
                .iter()
                .filter_map(|c| match c {
                    egui::OutputCommand::OpenUrl(u) => Some(u.url.clone()),
                    _ => None,
                }),
        );
    }
    // the address of this checkout's book (its folder's name percent-encoded where it needs to be)
    assert_eq!(opened.len(), 1, "{opened:?}");
    assert!(
        opened[0].starts_with("file:///") && opened[0].ends_with("/docs/guide/book/index.html"),
        "{opened:?}"
    );
}
