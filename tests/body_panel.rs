//! The Body panel on the simulated Kaspar, driven as a researcher drives it: sliders moved, a limb freed and
//! moved by hand, a pose captured, a gesture of keyframes made, saved, previewed, played by the Wizard-of-Oz
//! button and by a key, and the stop during a preview and a play; checked on the simulated servos (every
//! goal and its speed), in the body file and in the recorded timeline.

// a test here is one scenario told from start to end: its length is the story's, not a function's
#![allow(clippy::too_many_lines, clippy::cognitive_complexity)]

mod common;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use eframe::egui;
use egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use kaspar_teach::config::Config;
use kaspar_teach::game::Phase;
use kaspar_teach::robot::BodyConfig;
use kaspar_teach::robot::sim::{ServoEvent, SimKaspar, SimLog};
use kaspar_teach::run::headless::{RobotChoice, RobotOptions};
use kaspar_teach::run::live::LiveOptions;
use kaspar_teach::timeline::{Act, BodyEdit, EventKind, read_timeline};
use kaspar_teach::ui::ConsoleApp;

/// A console on a simulated Kaspar 1C whose body is a copy of the shipped file in a scratch folder.
fn console(
    teach: bool,
) -> (
    tempfile::TempDir,
    PathBuf,
    SimKaspar,
    Harness<'static, ConsoleApp>,
) {
    let dir = tempfile::tempdir().unwrap();
    let body_path = dir.path().join("kaspar.ron");
    std::fs::write(&body_path, kaspar_teach::robot::body::KASPAR_1C_RON).unwrap();
    let body = BodyConfig::load(&body_path).unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let mut config = Config::default();
    config.protocol.teach_pointing = teach;
    let robot = RobotOptions {
        choice: RobotChoice::Dynamixel1,
        body: Some(body_path.clone()),
        port: Some(sim.ports[0].to_string_lossy().into_owned()),
        baud: None,
    };
    let opts = LiveOptions {
        config,
        ..common::live_options(dir.path(), robot)
    };
    let mut app = ConsoleApp::new(opts);
    app.wizard.keymap = Some(kaspar_teach::buttons::keymap::KeyMap::parse("bow,9\n").0);
    let h = Harness::builder()
        .with_size(egui::vec2(1500.0, 2600.0))
        .build_ui_state(|ui, app: &mut ConsoleApp| app.draw(ui), app);
    (dir, body_path, sim, h)
}

fn step_until(
    h: &mut Harness<'_, ConsoleApp>,
    what: &str,
    mut pred: impl FnMut(&mut Harness<'_, ConsoleApp>) -> bool,
) {
    let deadline = Instant::now() + Duration::from_secs(20);
    while !pred(h) {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        h.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    h.step();
}

/// Starts the session and opens the Body panel once the first guess waits for its press.
fn start_and_open(h: &mut Harness<'_, ConsoleApp>) {
    h.get_by_label("Start session").click();
    h.step();
    step_until(h, "the first guess", |h| {
        h.state().live().unwrap().snapshot().state == Phase::AwaitingFeedback
    });
    h.get_by_label("Body panel").click();
    h.step();
    step_until(h, "the joints read back", |h| {
        h.state()
            .live()
            .unwrap()
            .snapshot()
            .body
            .present
            .iter()
            .any(Option::is_some)
    });
}

/// The goals the servos received for servo `id` from event `from` on: (raw goal, speed in deg/s).
fn goals(log: &SimLog, from: usize, id: u8) -> Vec<(i32, f64)> {
    log.events[from..]
        .iter()
        .filter_map(|e| match *e {
            ServoEvent::Goal {
                id: i,
                raw,
                speed_deg_s,
                ..
            } if i == id => Some((raw, speed_deg_s)),
            _ => None,
        })
        .collect()
}

/// The goals and torque-ons the servos received from event `from` on.
fn motions_since(log: &SimLog, from: usize) -> Vec<ServoEvent> {
    log.events[from..]
        .iter()
        .filter(|e| {
            matches!(
                e,
                ServoEvent::Goal { .. } | ServoEvent::Torque { on: true, .. }
            )
        })
        .copied()
        .collect()
}

fn type_into(h: &mut Harness<'_, ConsoleApp>, label: &str, text: &str) {
    let field = h.get_by_role_and_label(Role::TextInput, label);
    field.focus();
    h.step();
    h.get_by_role_and_label(Role::TextInput, label)
        .type_text(text);
    h.step();
}

#[test]
fn a_slider_moves_its_joint_within_its_limits_and_speed_and_nothing_moves_while_stopped() {
    let (_dir, _path, sim, mut h) = console(false);
    start_and_open(&mut h);
    let body = sim.body().clone();
    let joint = body.joints[body.joint_index("HEAD_ROT").unwrap()].clone();
    let quarter = joint.speed_limit_deg_s * kaspar_teach::robot::RESUME_SPEED_SCALE;
    // the panel left alone for a while beside the game's pointing sends nothing
    for _ in 0..200 {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }

    let from = sim.log().events.len();
    h.get_by_role_and_label(Role::Slider, "HEAD_ROT")
        .set_value_accesskit(20.0);
    h.step();
    let want = joint.model.degrees_to_raw(20.0);
    step_until(&mut h, "the slider's goal", |_| {
        goals(&sim.log(), from, joint.id)
            .iter()
            .any(|g| g.0 == want)
    });
    for (raw, speed) in goals(&sim.log(), from, joint.id) {
        assert!(
            speed > 0.0 && speed <= quarter + 1e-9,
            "{raw} at {speed} deg/s"
        );
    }

    // dragged past the limit: the slider stops at it and the limit is what the servo gets
    let from = sim.log().events.len();
    h.get_by_role_and_label(Role::Slider, "HEAD_ROT")
        .set_value_accesskit(joint.max_deg + 50.0);
    h.step();
    let limit = joint.model.degrees_to_raw(joint.max_deg);
    step_until(&mut h, "the limit's goal", |_| {
        goals(&sim.log(), from, joint.id)
            .iter()
            .any(|g| g.0 == limit)
    });
    assert!(
        goals(&sim.log(), from, joint.id)
            .iter()
            .all(|g| g.0 == limit),
        "{:?}",
        goals(&sim.log(), from, joint.id)
    );
    assert!(
        sim.log().out_of_range.is_empty(),
        "{:?}",
        sim.log().out_of_range
    );
    // left at its limit, where the joint reads a hair past it, the slider sends nothing more; and a
    // game key pressed under the panel presses nothing
    h.key_press(egui::Key::R);
    // (at a quarter of 60 deg/s, 20 to 60 degrees takes 2.7 s: then it stands at its limit)
    for _ in 0..450 {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }

    // stopped: the sliders are disabled and a value set anyway sends nothing
    h.key_press(egui::Key::Escape);
    h.step();
    step_until(&mut h, "the stop", |_| {
        !common::torque_off_after_last_motion(&sim.log()).is_empty()
    });
    assert!(
        h.get_by_role_and_label(Role::Slider, "HEAD_ROT")
            .accesskit_node()
            .is_disabled()
    );
    let from = sim.log().events.len();
    h.get_by_role_and_label(Role::Slider, "HEAD_ROT")
        .set_value_accesskit(-20.0);
    for _ in 0..40 {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let after = motions_since(&sim.log(), from);
    assert!(after.is_empty(), "sent while stopped: {after:?}");
    let path = h.state().live().unwrap().timeline().to_path_buf();
    drop(h);
    let rec = read_timeline(&path).unwrap();
    assert!(rec.events.iter().any(|e| matches!(
        &e.kind,
        EventKind::Act(Act::Joint { joint, deg }) if joint == "HEAD_ROT" && *deg == 20.0
    )));
    // the two moves the test made, and none of the sliders' own (they follow joints at odd angles)
    let joints: Vec<_> = rec
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Act(Act::Joint { .. })))
        .collect();
    assert_eq!(joints.len(), 2, "{joints:?}");
    assert!(
        !rec.events.iter().any(|e| matches!(
            e.kind,
            EventKind::Feedback {
                source: kaspar_teach::game::FeedbackSource::Keyboard,
                ..
            }
        )),
        "R under the Body panel pressed red"
    );
    sim.shutdown();
}

#[test]
fn capture_by_hand_gives_the_moved_arm_s_angles_and_torque_comes_back_gently() {
    let (_dir, _path, sim, mut h) = console(false);
    start_and_open(&mut h);
    let body = sim.body().clone();
    let arm = ["ARM_R_1", "ARM_R_2", "ARM_R_3", "ARM_R_4"];
    let ids: Vec<u8> = arm
        .iter()
        .map(|n| body.joints[body.joint_index(n).unwrap()].id)
        .collect();

    h.get_by_label("right arm").click();
    h.step();
    h.get_by_label("Torque off").click();
    h.step();
    step_until(&mut h, "the right arm limp", |_| {
        let log = sim.log();
        ids.iter()
            .all(|id| log.torque.iter().any(|t| t.1 == *id && !t.2))
    });
    let by_hand = [30.0, 20.0, -15.0, -40.0];
    for (n, deg) in arm.iter().zip(by_hand) {
        sim.move_by_hand(n, deg);
    }
    step_until(&mut h, "the arm read where the hand put it", |h| {
        let s = h.state().live().unwrap().snapshot();
        arm.iter().zip(by_hand).all(|(n, deg)| {
            let j = body.joint_index(n).unwrap();
            s.body.present[j].is_some_and(|p| (p - deg).abs() < 1.0)
        })
    });
    // a pose that is there is replaced only by a second Capture
    type_into(&mut h, "Capture as", "rest");
    h.get_by_label("Capture").click();
    h.step();
    h.step();
    h.get_by_label_contains("there is a pose rest (the game moves to it): press Capture again");
    assert_eq!(
        h.state().body_panel().poses()["rest"],
        body.poses["rest"],
        "rest untouched"
    );
    let field = h.get_by_role_and_label(Role::TextInput, "Capture as");
    field.focus();
    h.step();
    for _ in 0..4 {
        h.key_press(egui::Key::Backspace);
        h.step();
    }
    type_into(&mut h, "Capture as", "reaching");
    h.get_by_label("Capture").click();
    h.step();
    step_until(&mut h, "the captured pose", |h| {
        h.state().body_panel().poses().contains_key("reaching")
    });
    let pose = h.state().body_panel().poses()["reaching"].clone();
    for (n, deg) in arm.iter().zip(by_hand) {
        let j = &body.joints[body.joint_index(n).unwrap()];
        let step = 1.0 / j.model.steps_per_degree();
        assert!(
            (pose[*n] - deg).abs() <= step,
            "{n}: {} for {deg}",
            pose[*n]
        );
    }
    assert_eq!(pose.len(), body.joints.len(), "every joint is in the pose");

    // torque back: read back, held where it is, at no more than a quarter of each limit
    let from = sim.log().events.len();
    h.get_by_label("Torque back on (gently)").click();
    h.step();
    step_until(&mut h, "the arm's torque back on", |_| {
        let log = sim.log();
        ids.iter().all(|id| {
            log.events[from..]
                .iter()
                .any(|e| matches!(e, ServoEvent::Torque { id: i, on: true, .. } if i == id))
        })
    });
    for (n, id) in arm.iter().zip(&ids) {
        let j = &body.joints[body.joint_index(n).unwrap()];
        let at = j.model.degrees_to_raw(pose[*n]);
        for (raw, speed) in goals(&sim.log(), from, *id) {
            assert!(
                speed <= j.speed_limit_deg_s * 0.25 + 1e-9,
                "{n}: a goal at {speed} deg/s"
            );
            assert!(
                (raw - at).abs() <= 1,
                "{n}: held at {raw}, not where it stood ({at})"
            );
        }
    }
    assert!(h.state().live().unwrap().snapshot().held_by_hand.is_empty());
    let path = h.state().live().unwrap().timeline().to_path_buf();
    drop(h);
    let rec = read_timeline(&path).unwrap();
    assert!(rec.events.iter().any(|e| matches!(
        &e.kind,
        EventKind::Body(BodyEdit::Captured { pose, .. }) if pose == "reaching"
    )));
    sim.shutdown();
}

/// Selects a pose in the panel and adds it as the gesture's next keyframe.
fn add_keyframe(h: &mut Harness<'_, ConsoleApp>, pose: &str) {
    h.get_by_label(&format!("pose {pose}")).click();
    h.step();
    h.get_by_label("Add the selected pose as a keyframe")
        .click();
    h.step();
}

/// The order in which the servos were sent the keyframes' goals of joint `id`.
fn reached(log: &SimLog, from: usize, id: u8, raws: &[i32]) -> Vec<usize> {
    let mut order = Vec::new();
    for (raw, _) in goals(log, from, id) {
        if let Some(k) = raws.iter().position(|r| *r == raw)
            && order.last() != Some(&k)
        {
            order.push(k);
        }
    }
    order
}

#[test]
fn a_gesture_of_three_keyframes_is_made_saved_reloaded_and_played_in_order_within_the_limits() {
    let (dir, path, sim, mut h) = console(false);
    start_and_open(&mut h);
    let body = sim.body().clone();
    // what the game itself plays keeps its name and stays
    h.get_by_label("gesture happy").click();
    h.step();
    h.get_by_label("Delete gesture").click();
    h.step();
    h.step();
    h.get_by_label_contains("the game plays gesture happy after a press");
    assert!(h.state().body_panel().gestures().contains_key("happy"));
    h.get_by_label("pose point_1").click();
    h.step();
    h.get_by_label("Delete pose").click();
    h.step();
    h.step();
    h.get_by_label_contains("the game uses pose point_1");
    type_into(&mut h, "Name", "bow");
    h.get_by_label("New gesture").click();
    h.step();
    add_keyframe(&mut h, "nod_down");
    add_keyframe(&mut h, "nod_up");
    add_keyframe(&mut h, "look_at_children");
    // the second keyframe asks for far more than the head's limit
    h.get_by_role_and_label(Role::Slider, "move 2 (s)")
        .set_value_accesskit(0.02);
    h.step();
    h.step();
    h.get_by_label_contains("keyframe 2 slowed down: HEAD_VERT would need");
    assert!(h.query_by_label_contains("keyframe 1 slowed").is_none());

    // saved into the body file, with the old one kept, and read back from it
    h.get_by_label("Save (changed)").click();
    h.step();
    let saved = BodyConfig::load(&path).unwrap();
    let steps = &saved.gestures["bow"];
    assert_eq!(
        steps.iter().map(|s| s.pose.as_str()).collect::<Vec<_>>(),
        ["nod_down", "nod_up", "look_at_children"]
    );
    assert_eq!(steps[1].move_s, Some(0.02));
    assert_eq!(
        std::fs::read_to_string(dir.path().join("kaspar.ron.bak")).unwrap(),
        kaspar_teach::robot::body::KASPAR_1C_RON
    );

    // played by the Wizard-of-Oz button, as soon as it is saved
    let head = body.joint_index("HEAD_VERT").unwrap();
    let hv = &body.joints[head];
    let raws: Vec<i32> = ["nod_down", "nod_up", "look_at_children"]
        .iter()
        .map(|p| hv.model.degrees_to_raw(saved.poses[*p]["HEAD_VERT"]))
        .collect();
    for how in ["button", "key"] {
        let from = sim.log().events.len();
        if how == "button" {
            step_until(&mut h, "the gesture's button", |h| {
                h.query_by_label("gesture: bow").is_some()
            });
            h.get_by_label("gesture: bow").click();
        } else {
            // the game's keys are off under the Body panel
            h.get_by_label("Close the Body panel").click();
            h.step();
            h.key_press(egui::Key::Num9);
        }
        h.step();
        step_until(&mut h, "the three keyframes", |_| {
            reached(&sim.log(), from, hv.id, &raws) == [0, 1, 2]
        });
        for (raw, speed) in goals(&sim.log(), from, hv.id) {
            assert!(
                speed <= hv.speed_limit_deg_s + 1e-9,
                "{how}: {raw} at {speed} deg/s, above the limit"
            );
        }
        // the slowed keyframe went at the limit itself
        let fastest = goals(&sim.log(), from, hv.id)
            .iter()
            .map(|g| g.1)
            .fold(0.0, f64::max);
        assert!(
            fastest >= hv.speed_limit_deg_s * 0.9,
            "{how}: the slowed keyframe at {fastest} deg/s"
        );
        // wait for the gesture's end before the next way of playing it
        std::thread::sleep(Duration::from_millis(300));
        h.step();
    }
    assert!(sim.log().out_of_range.is_empty());
    let timeline = h.state().live().unwrap().timeline().to_path_buf();
    drop(h);
    let rec = read_timeline(&timeline).unwrap();
    let played = rec
        .events
        .iter()
        .filter(|e| matches!(&e.kind, EventKind::Act(Act::Gesture { name }) if name == "bow"))
        .count();
    assert_eq!(played, 2);
    assert!(rec.events.iter().any(|e| matches!(
        &e.kind,
        EventKind::Body(BodyEdit::Saved { gestures, .. }) if gestures.iter().any(|g| g == "bow")
    )));
    assert!(rec
        .events
        .iter()
        .any(|e| matches!(&e.kind, EventKind::Warning { message, .. } if message.contains("moved at its limit"))));
    sim.shutdown();
}

/// The index of the first torque-off after `from`, and whether any goal or torque-on came after it.
fn moved_after_the_stop(log: &SimLog, from: usize) -> (Option<usize>, Vec<ServoEvent>) {
    let off = log.events[from..]
        .iter()
        .position(|e| matches!(e, ServoEvent::Torque { on: false, .. }))
        .map(|i| i + from);
    let after = off.map_or_else(Vec::new, |i| motions_since(log, i));
    (off, after)
}

#[test]
fn the_stop_ends_a_preview_and_a_play_on_kaspar_with_no_goal_after_it() {
    let (_dir, _path, sim, mut h) = console(false);
    start_and_open(&mut h);
    // a slow wave: each keyframe takes a second to reach
    h.get_by_label("gesture wave").click();
    h.step();
    for k in 1..=5 {
        h.get_by_role_and_label(Role::Slider, &format!("move {k} (s)"))
            .set_value_accesskit(1.0);
        h.step();
    }
    assert!(
        h.get_by_label("Play on Kaspar")
            .accesskit_node()
            .is_disabled(),
        "playing on Kaspar waits for a preview of the gesture as it is"
    );
    h.get_by_label("Preview on the simulated Kaspar").click();
    h.step();
    step_until(&mut h, "the preview under way", |h| {
        h.state()
            .body_panel()
            .preview()
            .is_some_and(|p| p.state().samples.values().any(|s| s.len() > 5))
    });
    h.key_press(egui::Key::Escape);
    h.step();
    step_until(&mut h, "the preview's end", |h| {
        h.state()
            .body_panel()
            .preview()
            .is_some_and(|p| !p.is_running())
    });
    let preview = h.state().body_panel().preview().unwrap().state();
    assert!(preview.stopped, "{preview:?}");
    assert!(
        h.get_by_label("Play on Kaspar")
            .accesskit_node()
            .is_disabled(),
        "a preview the stop cut short previews nothing"
    );
    let log = preview.log.expect("the preview's servo log");
    let (off, after) = moved_after_the_stop(&log, 0);
    assert!(off.is_some(), "the preview's servos got the stop");
    assert!(
        after.is_empty(),
        "the preview moved after the stop: {after:?}"
    );
    h.get_by_label_contains("preview of wave stopped");

    // the session's robot was stopped by the same Esc: release and resume, preview again, then play
    h.get_by_label_contains("Release").click();
    h.step();
    h.get_by_label_contains("Release").click();
    h.step();
    step_until(&mut h, "released", |h| h.query_by_label("Resume").is_some());
    h.get_by_label("Resume").click();
    h.step();
    step_until(&mut h, "resumed", |h| {
        h.state().live().unwrap().snapshot().stopped.is_none()
    });
    h.get_by_label("Preview on the simulated Kaspar").click();
    h.step();
    step_until(&mut h, "the second preview's end", |h| {
        h.state()
            .body_panel()
            .preview()
            .is_some_and(|p| !p.is_running())
    });
    assert!(!h.state().body_panel().preview().unwrap().state().stopped);
    let from = sim.log().events.len();
    h.get_by_label("Play on Kaspar").click();
    h.step();
    h.step();
    assert!(
        h.get_by_label("Play on Kaspar")
            .accesskit_node()
            .is_disabled(),
        "a second click while it plays would start it again"
    );
    let body = sim.body().clone();
    let arm = body.joints[body.joint_index("ARM_L_1").unwrap()].id;
    step_until(&mut h, "the wave under way on Kaspar", |_| {
        !goals(&sim.log(), from, arm).is_empty()
    });
    std::thread::sleep(Duration::from_millis(200));
    h.key_press(egui::Key::Escape);
    h.step();
    step_until(&mut h, "the stop on Kaspar", |_| {
        moved_after_the_stop(&sim.log(), from).0.is_some()
    });
    // the rest of the wave (four more keyframes over seconds) never comes
    for _ in 0..150 {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let (_, after) = moved_after_the_stop(&sim.log(), from);
    assert!(after.is_empty(), "Kaspar moved after the stop: {after:?}");
    drop(h);
    sim.shutdown();
}

/// Without a session the panel connects Kaspar itself: a slider moves a joint through the gate, Esc stops it
/// (nothing moves after, the sliders are off), the stop is released only once the researcher says nobody is
/// within reach, Resume goes back to rest at a quarter of each limit; a session started then takes the robot.
#[test]
fn without_a_session_the_panel_connects_kaspar_and_the_stop_and_its_release_hold() {
    let (_dir, _path, sim, mut h) = console(false);
    h.get_by_label("Body panel").click();
    h.step();
    h.get_by_label("Connect Kaspar").click();
    h.step();
    step_until(&mut h, "the joints read back without a session", |h| {
        h.query_by_label_contains("Kaspar is connected for the Body panel")
            .is_some()
            && !h
                .get_by_role_and_label(Role::Slider, "HEAD_ROT")
                .accesskit_node()
                .is_disabled()
    });
    let body = sim.body().clone();
    let joint = body.joints[body.joint_index("HEAD_ROT").unwrap()].clone();
    let from = sim.log().events.len();
    h.get_by_role_and_label(Role::Slider, "HEAD_ROT")
        .set_value_accesskit(-30.0);
    h.step();
    let want = joint.model.degrees_to_raw(-30.0);
    step_until(&mut h, "the slider's goal", |_| {
        goals(&sim.log(), from, joint.id)
            .iter()
            .any(|g| g.0 == want)
    });
    let quarter = joint.speed_limit_deg_s * 0.25;
    assert!(
        goals(&sim.log(), from, joint.id)
            .iter()
            .all(|g| g.1 <= quarter + 1e-9)
    );

    // the console's stop reaches it
    h.key_press(egui::Key::Escape);
    h.step();
    step_until(&mut h, "the stop", |_| {
        !common::torque_off_after_last_motion(&sim.log()).is_empty()
    });
    let stopped_at = sim.log().events.len();
    step_until(&mut h, "the stop shown", |h| {
        h.query_by_label_contains("STOPPED: nothing moves")
            .is_some()
    });
    assert!(
        h.get_by_role_and_label(Role::Slider, "HEAD_ROT")
            .accesskit_node()
            .is_disabled()
    );
    h.get_by_role_and_label(Role::Slider, "HEAD_ROT")
        .set_value_accesskit(10.0);
    assert!(
        h.get_by_label("Release the stop")
            .accesskit_node()
            .is_disabled(),
        "released only once nobody is within reach"
    );
    // a session does not start over the stop
    h.get_by_label("Start session").click();
    h.step();
    h.step();
    h.get_by_label_contains("Kaspar is stopped (in the Body panel)");
    assert!(h.state().live().is_none());
    for _ in 0..30 {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let after = motions_since(&sim.log(), stopped_at);
    assert!(after.is_empty(), "moved while stopped: {after:?}");

    // released by a person, then resumed: back to rest gently
    h.get_by_label("Nobody is within Kaspar's reach").click();
    h.step();
    h.get_by_label("Release the stop").click();
    h.step();
    step_until(&mut h, "released", |h| {
        h.query_by_label("Resume: back to rest gently").is_some()
    });
    let resumed = sim.log().events.len();
    h.get_by_label("Resume: back to rest gently").click();
    h.step();
    let rest = joint.model.degrees_to_raw(joint.rest_deg);
    step_until(&mut h, "back to rest", |_| {
        goals(&sim.log(), resumed, joint.id)
            .iter()
            .any(|g| g.0 == rest)
    });
    for j in &body.joints {
        for (raw, speed) in goals(&sim.log(), resumed, j.id) {
            assert!(
                speed <= j.speed_limit_deg_s * 0.25 + 1e-9,
                "{}: {raw} at {speed} deg/s on the way back to rest",
                j.name
            );
        }
    }

    // a session takes the robot over
    h.get_by_label("Start session").click();
    h.step();
    step_until(&mut h, "the session's first guess", |h| {
        h.state()
            .live()
            .is_some_and(|l| l.snapshot().state == Phase::AwaitingFeedback)
    });
    assert!(
        h.query_by_label_contains("Kaspar is connected for the Body panel")
            .is_none()
    );
    drop(h);
    sim.shutdown();
}

/// A joint's value typed into its number box goes to the servo once it is entered, not at each keystroke
/// (typing 45 used to send 4 first, and the joint started towards it).
#[test]
fn a_typed_joint_value_is_sent_when_entered_not_at_each_keystroke() {
    let (_dir, _path, sim, mut h) = console(false);
    start_and_open(&mut h);
    let body = sim.body().clone();
    let j = body.joint_index("HEAD_ROT").unwrap();
    let joint = body.joints[j].clone();
    // the number boxes: the volume's first (the status line), then one a joint, in the body's order
    let boxes = h.get_all_by_role(Role::SpinButton).count();
    assert!(boxes > body.joints.len(), "{boxes} number boxes");
    let from = sim.log().events.len();
    h.get_all_by_role(Role::SpinButton)
        .nth(1 + j)
        .unwrap()
        .focus();
    h.step();
    h.step();
    // the whole number selected, to be typed over
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::A);
    h.step();
    for digit in ["4", "5"] {
        h.get_all_by_role(Role::SpinButton)
            .nth(1 + j)
            .unwrap()
            .type_text(digit);
        h.step();
        h.step();
    }
    for _ in 0..30 {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let typed = goals(&sim.log(), from, joint.id);
    assert!(typed.is_empty(), "sent while typing: {typed:?}");
    h.key_press(egui::Key::Enter);
    h.step();
    let want = joint.model.degrees_to_raw(45.0);
    step_until(&mut h, "the entered value's goal", |_| {
        goals(&sim.log(), from, joint.id)
            .iter()
            .any(|g| g.0 == want)
    });
    let sent: Vec<i32> = goals(&sim.log(), from, joint.id)
        .iter()
        .map(|g| g.0)
        .collect();
    assert!(sent.iter().all(|r| *r == want), "{sent:?}");
    drop(h);
    sim.shutdown();
}
