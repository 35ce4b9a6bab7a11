//! The Study panel, driven as a researcher drives it: File > Open study, a group selected from the roster,
//! the arm's settings locked in the start form, a change confirmed and recorded as a deviation, the whole
//! game played with the window's buttons, and the panel going on to the next group.

// a test here is one scenario told from start to end: its length is the story's, not a function's
#![allow(clippy::too_many_lines, clippy::cognitive_complexity)]

use std::sync::Arc;
use std::time::{Duration, Instant};

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use kaspar_teach::config::Settings;
mod common;

use kaspar_teach::game::Phase;
use kaspar_teach::run::live::LiveOptions;
use kaspar_teach::study::{Allocation, Arm, GroupState, Study, allocate};
use kaspar_teach::timeline::read_timeline;
use kaspar_teach::ui::ConsoleApp;
use kaspar_teach::view::Snapshot;

fn options(sessions: &std::path::Path) -> LiveOptions {
    LiveOptions {
        seed: Some(11),
        out: None,
        ..common::live_options(sessions, Default::default())
    }
}

/// A study of four groups, the arms in turn: G01 TD spoken, G02 TD silent, G03 ASD spoken, G04 ASD silent.
fn study(dir: &std::path::Path) {
    let arm = |name: &str, say: bool| Arm {
        name: name.into(),
        settings: Settings {
            say_uncertainty: Some(say),
            ..Settings::default()
        },
    };
    let arms = vec![arm("spoken", true), arm("silent", false)];
    let groups = allocate(
        &[("TD".into(), 2), ("ASD".into(), 2)],
        &arms,
        Allocation::Alternate,
        1,
    )
    .unwrap();
    Study {
        name: "window-study".into(),
        seed: 1,
        allocation: Allocation::Alternate,
        arms,
        groups,
        excluded: Vec::new(),
        questionnaire: None,
    }
    .save(dir, false)
    .unwrap();
}

fn wait(
    h: &mut Harness<'_, ConsoleApp>,
    what: &str,
    pred: impl Fn(&Snapshot) -> bool,
) -> Arc<Snapshot> {
    let deadline = Instant::now() + Duration::from_secs(45);
    loop {
        h.step();
        let s = h.state().live().expect("a session runs").snapshot();
        if pred(&s) {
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

/// Plays the game to its end with the window's buttons, against the true toys.
fn play(h: &mut Harness<'_, ConsoleApp>, truth: &[usize]) {
    for _ in 0..200 {
        let s = wait(h, "a guess or the end", |s| {
            s.finished || s.state == Phase::AwaitingFeedback
        });
        if s.finished {
            break;
        }
        let next = s.next.clone().expect("the guess is shown");
        let answer = if next.toy == truth[next.location] {
            "Green"
        } else {
            "Red"
        };
        let before = s.total_trials;
        h.get_by_label(answer).click();
        h.step();
        wait(h, "the press to count", |s| {
            s.total_trials > before || s.finished
        });
    }
}

#[test]
fn a_group_selected_in_the_study_panel_runs_its_arm_records_a_confirmed_change_and_the_panel_goes_on()
 {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("study");
    study(&dir);
    let bad = root.path().join("bad");
    std::fs::create_dir(&bad).unwrap();
    std::fs::write(bad.join("study.ron"), "(name: \"cut off\", seed: ").unwrap();
    let elsewhere = root.path().join("elsewhere");
    let app = ConsoleApp::new(options(&elsewhere));
    let mut h = Harness::builder()
        .with_size(egui::vec2(1400.0, 900.0))
        .build_ui_state(|ui, app: &mut ConsoleApp| app.draw(ui), app);
    h.run_steps(2);

    // a damaged study is refused in the window, naming its file, and nothing is opened
    h.get_by_label("File").click();
    h.run_steps(2);
    h.get_by_label("Open study...").click();
    h.run_steps(2);
    h.get_by_label("Study folder")
        .set_text_value_accesskit(&bad.display().to_string());
    h.run_steps(2);
    h.get_by_label("Open study").click();
    h.run_steps(2);
    assert!(!h.state().study.is_open());
    h.get_by_label_contains("bad/study.ron");
    assert!(!bad.join("sessions").exists());

    h.get_by_label("Study folder")
        .set_text_value_accesskit(&dir.display().to_string());
    h.run_steps(2);
    h.get_by_label("Open study").click();
    h.run_steps(2);
    assert!(h.state().study.is_open());
    h.get_by_label("Study window-study");

    // selecting a group fills the form with its id, condition and arm, locked
    h.get_by_label("G03").click();
    h.run_steps(2);
    assert_eq!(h.state().form.group_id, "G03");
    assert_eq!(h.state().form.condition, "ASD");
    assert!(h.state().form.express_uncertainty);
    h.get_by_label_contains("group G03 (ASD), arm spoken");
    h.get_by_label("Locked to arm spoken");
    let say = h.get_by_label("say the uncertainty");
    assert!(say.accesskit_node().is_disabled());

    // a change needs a confirmation; then it is possible, and recorded as a deviation
    h.get_by_label("Change a setting...").click();
    h.run_steps(2);
    h.get_by_label_contains("Each change is recorded as a deviation");
    assert!(
        h.get_by_label("say the uncertainty")
            .accesskit_node()
            .is_disabled()
    );
    h.get_by_label("Change settings").click();
    h.run_steps(2);
    assert!(
        !h.get_by_label("say the uncertainty")
            .accesskit_node()
            .is_disabled()
    );
    h.get_by_label("say the uncertainty").click();
    h.run_steps(2);
    assert!(!h.state().form.express_uncertainty);

    // the whole game, played with the window's buttons against the true toys
    let truth = [2usize, 4, 0];
    h.state_mut().form.true_toys = truth.iter().map(|t| Some(*t)).collect();
    h.get_by_label("Start session").click();
    h.run_steps(2);
    let timeline = h.state().live().unwrap().timeline().to_path_buf();
    assert_eq!(timeline.parent().unwrap(), dir.join("sessions"));
    play(&mut h, &truth);
    wait(&mut h, "the end of the game", |s| s.finished);
    h.run_steps(2);

    // what the recording holds: the group, the arm, its settings and the confirmed change
    let rec = read_timeline(&timeline).unwrap();
    assert_eq!(rec.header.meta.group_id, "G03");
    assert_eq!(rec.header.meta.condition, "ASD");
    let info = rec.header.study.clone().expect("a study session");
    assert_eq!(info.name, "window-study");
    assert_eq!(info.arm, "spoken");
    assert_eq!(info.settings.say_uncertainty, Some(true));
    assert_eq!(info.deviations.len(), 1, "{:?}", info.deviations);
    assert_eq!(info.deviations[0].setting, "say_uncertainty");
    assert_eq!(info.deviations[0].arm, "true");
    assert_eq!(info.deviations[0].used, "false");
    assert!(!rec.header.config.speech.express_uncertainty);
    assert!(rec.trials().count() >= 3);
    assert!(rec.trials().all(|t| t.phrase.is_empty()));

    // after the session the panel offers the next group: G01 (G03 is done)
    h.get_by_label("Next group: G01").click();
    h.run_steps(2);
    assert!(h.state().live().is_none());
    assert_eq!(h.state().study.state_of("G03"), Some(GroupState::Done));
    assert_eq!(h.state().form.group_id, "G01");
    assert_eq!(h.state().form.condition, "TD");
    h.get_by_label_contains("group G01 (TD), arm spoken");
    h.get_by_label("done");
    drop(h);
    assert!(!elsewhere.exists(), "nothing is recorded outside the study");
}

/// A name typed as the group's id is refused at the start: a group is known by a pseudonym.
#[test]
fn a_name_as_the_group_id_is_refused_and_no_session_starts() {
    let root = tempfile::tempdir().unwrap();
    let mut app = ConsoleApp::new(options(root.path()));
    app.form.group_id = "Anna".into();
    let mut h = Harness::builder()
        .with_size(egui::vec2(1400.0, 900.0))
        .build_ui_state(|ui, app: &mut ConsoleApp| app.draw(ui), app);
    h.run_steps(2);
    h.get_by_label("Start session").click();
    h.run_steps(2);
    assert!(h.state().live().is_none());
    // said beside the form and in the central panel
    assert!(h.query_all_by_label_contains("never a name").count() >= 1);
    assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 0);
}

/// A group of an arm where Kaspar says no uncertainty (here the first group, G01): the gauge shows the
/// question alone and says the arm is silent; at the end, the button names the group it goes to (G02, not
/// the group just run), and clicking it goes there.
#[test]
fn a_silent_arms_gauge_shows_the_question_alone_and_the_end_names_the_group_it_goes_to() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("study");
    let arm = |name: &str, say: bool| Arm {
        name: name.into(),
        settings: Settings {
            say_uncertainty: Some(say),
            ..Settings::default()
        },
    };
    let arms = vec![arm("silent", false), arm("spoken", true)];
    let groups = allocate(&[("TD".into(), 2)], &arms, Allocation::Alternate, 1).unwrap();
    assert_eq!(groups[0].arm, "silent");
    Study {
        name: "silent-first".into(),
        seed: 1,
        allocation: Allocation::Alternate,
        arms,
        groups,
        excluded: Vec::new(),
        questionnaire: None,
    }
    .save(&dir, false)
    .unwrap();
    let app = ConsoleApp::new(options(&root.path().join("elsewhere")));
    let mut h = Harness::builder()
        .with_size(egui::vec2(1400.0, 900.0))
        .build_ui_state(|ui, app: &mut ConsoleApp| app.draw(ui), app);
    h.run_steps(2);
    h.get_by_label("File").click();
    h.run_steps(2);
    h.get_by_label("Open study...").click();
    h.run_steps(2);
    h.get_by_label("Study folder")
        .set_text_value_accesskit(&dir.display().to_string());
    h.run_steps(2);
    h.get_by_label("Open study").click();
    h.run_steps(2);
    h.get_by_label("G01").click();
    h.run_steps(2);
    assert!(!h.state().form.express_uncertainty);
    let truth = [2usize, 4, 0];
    h.state_mut().form.true_toys = truth.iter().map(|t| Some(*t)).collect();
    h.get_by_label("Start session").click();
    h.run_steps(2);
    let s = wait(&mut h, "the first guess", |s| s.next.is_some());
    let toy = s.toys[s.next.as_ref().unwrap().toy].clone();
    h.run_steps(2);
    h.get_by_label(&format!("will say: \u{201c}Is that the {toy}?\u{201d}"));
    h.get_by_label("this arm says no uncertainty: the question alone");
    assert_eq!(
        h.query_all_by_label_contains("I have no idea").count(),
        0,
        "no uncertainty phrase is shown in a silent arm"
    );
    play(&mut h, &truth);
    wait(&mut h, "the end of the game", |s| s.finished);
    h.run_steps(2);
    assert!(h.query_by_label("Next group: G01").is_none());
    h.get_by_label("Next group: G02").click();
    h.run_steps(2);
    assert!(h.state().live().is_none());
    assert_eq!(h.state().study.state_of("G01"), Some(GroupState::Done));
    assert_eq!(h.state().form.group_id, "G02");
}
