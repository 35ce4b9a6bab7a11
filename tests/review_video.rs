//! The session's video in the review window (kittest, widgets by label): a paced session recorded with the
//! test camera, whose every frame shows the session's clock, so what the window shows is checked from the
//! picture itself: the picture at the cursor shows the cursor's time (within one frame period of the
//! session's pace), it follows "Next press", a frame step, playback and a typed time; a session without a
//! video, or whose video is gone, opens with a one-line note.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use kaspar_teach::media::clock_picture;
use kaspar_teach::ui::review::{ReviewApp, open};

/// The session's pace: one media frame (15 a second) is `SPEED` x 66.7 ms of the session.
const SPEED: f64 = 20.0;
const FRAME_US: u64 = (SPEED * 1e6 / 15.0) as u64;
/// A frame's drawn clock and its time stamp are read a moment apart (a few ms of real time, times the pace).
const SLACK_US: u64 = (SPEED * 10_000.0) as u64;

fn run(args: &[&str], dir: &Path) {
    let out = Command::new(env!("CARGO_BIN_EXE_kaspar-teach"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn harness(app: ReviewApp) -> Harness<'static, ReviewApp> {
    Harness::builder()
        .with_size(egui::vec2(1500.0, 900.0))
        .build_ui_state(|ui, app: &mut ReviewApp| app.draw(ui), app)
}

fn cursor(h: &mut Harness<'_, ReviewApp>) -> u64 {
    h.state_mut().session().unwrap().cursor_us
}

/// Paints until the picture asked for has come (at most 20 s: a hung reader fails here, it is no timing),
/// and returns the session time (µs) its drawn clock shows.
fn shown_clock_us(h: &mut Harness<'_, ReviewApp>) -> u64 {
    for _ in 0..800 {
        h.run();
        let pane = &h.state_mut().session().unwrap().video;
        if !pane.waiting()
            && let Some(f) = &pane.last_frame
        {
            let ms = clock_picture::read(&f.rgb, f.width, f.height)
                .expect("the shown picture carries the session's clock");
            return ms * 1000;
        }
        std::thread::sleep(Duration::from_millis(25));
    }
    panic!("no picture came")
}

fn assert_shows(h: &mut Harness<'_, ReviewApp>, what: &str) -> u64 {
    let shown = shown_clock_us(h);
    let at = cursor(h);
    // the frame shown is the one whose time is at or just before the cursor
    assert!(
        shown <= at + SLACK_US && at - shown.min(at) <= FRAME_US + SLACK_US,
        "{what}: the picture shows {shown} µs at the cursor {at} µs"
    );
    assert!(
        h.query_by_label_contains("Video at").is_some(),
        "{what}: no picture"
    );
    shown
}

#[test]
fn the_review_shows_the_picture_at_the_cursor_and_it_follows_presses_frames_and_playback() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run(
        &[
            "headless", "--speed", "20", "--seed", "3", "--camera", "test", "--out", "s.ron",
        ],
        d,
    );
    let path = d.join("s.ron");
    let mut h = harness(ReviewApp::new(open(&path).unwrap()));
    h.run();
    assert!(h.query_by_label("Video").is_some());
    assert!(
        h.query_by_label_contains("s.video.mkv (recorded)")
            .is_some()
    );

    // a typed time: the picture of that moment
    let field = h.get_by_label("Go to (s)");
    field.focus();
    field.type_text("40");
    h.run();
    h.key_press(egui::Key::Enter);
    assert_shows(&mut h, "at 40 s");

    // the next press, with the picture following
    h.get_by_label("Next press").click();
    h.run();
    let press = cursor(&mut h);
    assert!(press > 40_000_000);
    let at_press = assert_shows(&mut h, "at the next press");

    // a frame on: the cursor moves one frame of the session's pace and the next picture shows
    h.get_by_label("Next frame").click();
    let next = assert_shows(&mut h, "a frame on");
    let step = next - at_press;
    assert!(
        step.abs_diff(FRAME_US) <= SLACK_US,
        "a frame step moved the picture {step} µs, one frame is {FRAME_US} µs"
    );
    h.get_by_label("Previous frame").click();
    let back = assert_shows(&mut h, "a frame back");
    assert!(
        back.abs_diff(at_press) <= SLACK_US,
        "{back} after {at_press}"
    );

    // playing moves the cursor and the picture along; paused, it shows where the cursor stopped
    h.get_by_label("Play 4x").click();
    for _ in 0..10 {
        h.step();
        std::thread::sleep(Duration::from_millis(30));
    }
    h.get_by_label("Pause").click();
    h.run();
    assert!(cursor(&mut h) > press);
    let played = assert_shows(&mut h, "after playing");
    assert!(played > back);
    drop(h);

    // the video cut off at a third (a kill): past its end the window says it ends there, without the last
    // picture shown as if it were the cursor's, nor a message that it has no picture at all
    let video = d.join("s.video.mkv");
    let bytes = std::fs::read(&video).unwrap();
    std::fs::write(&video, &bytes[..bytes.len() / 3]).unwrap();
    let end_s = kaspar_teach::timeline::read_timeline(&path)
        .unwrap()
        .events
        .last()
        .unwrap()
        .t_us
        / 1_000_000;
    let mut h = harness(ReviewApp::new(open(&path).unwrap()));
    h.run();
    let field = h.get_by_label("Go to (s)");
    field.focus();
    field.type_text(&format!("{}", end_s.saturating_sub(5)));
    h.run();
    h.key_press(egui::Key::Enter);
    let mut said = false;
    for _ in 0..800 {
        h.run();
        if h.query_by_label_contains("it ends before here").is_some() {
            said = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(25));
    }
    assert!(said, "the cut video's end is said");
    assert!(h.query_by_label_contains("cannot be shown").is_none());
    assert!(h.query_by_label_contains("Video at").is_none());
}

#[test]
fn a_session_without_its_video_opens_with_a_one_line_note() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run(
        &["headless", "--fast", "--seed", "3", "--out", "plain.ron"],
        d,
    );
    let mut h = harness(ReviewApp::new(open(&d.join("plain.ron")).unwrap()));
    h.run();
    assert!(
        h.query_by_label_contains("No video: none was recorded")
            .is_some()
    );
    assert!(h.query_by_label("Next trial").is_some());

    // a video aligned by hand that is no longer there
    std::fs::write(
        d.join("plain.media.ron"),
        r#"(file: "camcorder.mp4", offset_s: 2.5, confidence: 1.0, method: "manual")"#,
    )
    .unwrap();
    let mut h = harness(ReviewApp::new(open(&d.join("plain.ron")).unwrap()));
    h.run();
    assert!(
        h.query_by_label_contains("camcorder.mp4 is missing: the review goes on without it")
            .is_some()
    );
    // a file that is no video: said in the video's place, the review goes on
    std::fs::write(d.join("camcorder.mp4"), b"not a video at all").unwrap();
    let mut h = harness(ReviewApp::new(open(&d.join("plain.ron")).unwrap()));
    for _ in 0..400 {
        h.run();
        if h.query_by_label_contains("The video cannot be shown")
            .is_some()
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(25));
    }
    assert!(
        h.query_by_label_contains("The video cannot be shown")
            .is_some()
    );
    h.get_by_label("Next trial").click();
    h.run();
    assert!(cursor(&mut h) > 0);
}
