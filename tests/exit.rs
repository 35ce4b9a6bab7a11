//! A safe robot when the program is not running normally: for each way a run ends (the game's end, Ctrl-C,
//! SIGTERM, a panic) the real binary drives a simulated Kaspar of this test's own over a pseudo-terminal, and
//! the test checks what the servos received last and how the recording ends.

mod common;

use common::Signal;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use kaspar_teach::robot::body::BodyConfig;
use kaspar_teach::robot::sim::SimKaspar;
use kaspar_teach::timeline::{EventKind, read_timeline};

fn start(sim_link: &Path, out: &Path, extra: &[&str]) -> Child {
    common::bin()
        .args(["headless", "--robot", "dynamixel1", "--port"])
        .arg(sim_link)
        .arg("--out")
        .arg(out)
        .args(["--seed", "4"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start kaspar-teach")
}

/// Waits until the recording holds `what`.
fn wait_for(out: &Path, what: &str) {
    let deadline = Instant::now() + Duration::from_mins(1);
    loop {
        if std::fs::read_to_string(out).is_ok_and(|t| t.contains(what)) {
            return;
        }
        assert!(Instant::now() < deadline, "no {what} in {}", out.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The servos' last word: after the last goal or torque-on, every servo got torque off.
fn ends_with_torque_off(sim: &SimKaspar, servos: usize) {
    std::thread::sleep(Duration::from_millis(100));
    let off = common::torque_off_after_last_motion(&sim.log());
    assert_eq!(
        off.len(),
        servos,
        "torque off after the last motion: {off:?}"
    );
}

fn ended(out: &Path) -> (String, String) {
    let rec = read_timeline(out).unwrap();
    let ends: Vec<_> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Ended { reason, detail } => Some((reason.clone(), detail.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(ends.len(), 1, "one Ended: {ends:?}");
    assert!(
        matches!(rec.events.last().unwrap().kind, EventKind::Ended { .. }),
        "the recording ends with its Ended"
    );
    ends[0].clone()
}

fn rig() -> (tempfile::TempDir, SimKaspar, usize) {
    let dir = tempfile::tempdir().unwrap();
    let body = BodyConfig::kaspar_1c().unwrap();
    let sim = SimKaspar::start(&body, Some(&dir.path().join("kaspar"))).unwrap();
    (dir, sim, body.joints.len())
}

#[test]
fn a_normal_end_leaves_the_robot_in_its_stop_behaviour() {
    let (dir, sim, servos) = rig();
    let out = dir.path().join("normal.ron");
    let child = start(&dir.path().join("kaspar"), &out, &["--fast"]);
    let done = child.wait_with_output().unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    ends_with_torque_off(&sim, servos);
    let (reason, detail) = ended(&out);
    assert_eq!(reason, "normal");
    assert_eq!(detail, "every toy has been named");
}

fn signalled(signal: Signal, code: i32, name: &str, reason: &str) {
    let (dir, sim, servos) = rig();
    let out = dir.path().join("signal.ron");
    let child = start(&dir.path().join("kaspar"), &out, &["--speed", "4"]);
    // in the middle of the game: a guess has been made, and Kaspar moves
    wait_for(&out, "AwaitFeedback");
    common::signal(&child, signal).unwrap();
    let done = child.wait_with_output().unwrap();
    assert_eq!(
        done.status.code(),
        Some(code),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    ends_with_torque_off(&sim, servos);
    let (got, detail) = ended(&out);
    assert_eq!(got, reason);
    assert_eq!(detail, name);
}

#[test]
fn sigterm_stops_the_robot_and_ends_the_recording_as_terminated() {
    signalled(Signal::SIGTERM, 143, "SIGTERM", "terminated");
}

#[test]
fn ctrl_c_stops_the_robot_and_ends_the_recording_as_interrupted() {
    signalled(Signal::SIGINT, 130, "SIGINT", "interrupted");
}

/// The terminal closed or an SSH session dropped.
#[test]
fn sighup_stops_the_robot_and_ends_the_recording_as_hangup() {
    signalled(Signal::SIGHUP, 129, "SIGHUP", "hangup");
}

#[test]
fn sigquit_stops_the_robot_and_ends_the_recording_as_quit() {
    signalled(Signal::SIGQUIT, 131, "SIGQUIT", "quit");
}

/// A closed pipe on standard error (the narrator's reader went away) ends nothing: the session runs to its
/// normal end with the robot stopped.
#[test]
fn a_closed_standard_error_does_not_kill_the_session() {
    let (dir, sim, servos) = rig();
    let out = dir.path().join("pipe.ron");
    let mut child = common::bin()
        .args(["headless", "--robot", "dynamixel1", "--port"])
        .arg(dir.path().join("kaspar"))
        .arg("--out")
        .arg(&out)
        .args(["--seed", "4", "--fast", "--narrate"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stderr.take()); // the reader goes at once
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    ends_with_torque_off(&sim, servos);
    assert_eq!(ended(&out).0, "normal");
}

/// A start that fails after the robot was connected (the recording cannot be created) leaves every servo
/// without torque: nothing energised Kaspar before the exit paths were in place, and the robot's driver stops
/// it as it goes.
#[test]
fn a_start_that_fails_after_connecting_leaves_torque_off() {
    let (dir, sim, _servos) = rig();
    // a recording that exists already is never written over: the start fails after the body is built
    let out = dir.path().join("taken.ron");
    std::fs::write(&out, "not yours").unwrap();
    let done = start(&dir.path().join("kaspar"), &out, &["--fast"])
        .wait_with_output()
        .unwrap();
    assert!(!done.status.success());
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "not yours");
    std::thread::sleep(Duration::from_millis(100));
    let log = sim.log();
    assert!(
        !log.events.iter().any(|e| matches!(
            e,
            kaspar_teach::robot::sim::ServoEvent::Goal { .. }
                | kaspar_teach::robot::sim::ServoEvent::Torque { on: true, .. }
        )),
        "a failed start energised Kaspar: {:?}",
        log.events
    );
}

#[test]
fn a_panic_stops_the_robot_and_ends_the_recording_as_crashed() {
    let (dir, sim, servos) = rig();
    let out = dir.path().join("panic.ron");
    let child = start(
        &dir.path().join("kaspar"),
        &out,
        &["--fast", "--inject-panic-after-trials", "1"],
    );
    let done = child.wait_with_output().unwrap();
    assert!(!done.status.success());
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert!(stderr.contains("injected fault"), "{stderr}");
    ends_with_torque_off(&sim, servos);
    let (reason, detail) = ended(&out);
    assert_eq!(reason, "crashed");
    assert!(detail.contains("injected fault"), "{detail}");
    // what came before the crash is all there
    let rec = read_timeline(&out).unwrap();
    assert_eq!(
        rec.events
            .iter()
            .filter(|e| matches!(e.kind, EventKind::Trial(_)))
            .count(),
        1
    );
}

/// Every other signal whose default would end the program or suspend it with Kaspar energised (SIGUSR1, a
/// CPU-time limit's SIGXCPU, Ctrl-Z's SIGTSTP, a real-time signal) takes the same path: the stop first, one
/// `Ended` as `signalled` naming the signal, 128 + its number.
#[test]
fn any_other_ending_signal_stops_the_robot_and_ends_the_recording_as_signalled() {
    signalled(Signal::SIGUSR1, 138, "SIGUSR1", "signalled");
    signalled(Signal::SIGXCPU, 152, "SIGXCPU", "signalled");
    signalled(Signal::SIGTSTP, 148, "SIGTSTP", "signalled");
    // a real-time signal, which nix has no name for
    let (dir, sim, servos) = rig();
    let out = dir.path().join("rt.ron");
    let child = start(&dir.path().join("kaspar"), &out, &["--speed", "4"]);
    wait_for(&out, "AwaitFeedback");
    let rt = nix::libc::SIGRTMIN() + 3;
    assert_eq!(unsafe { nix::libc::kill(child.id() as i32, rt) }, 0);
    let done = child.wait_with_output().unwrap();
    assert_eq!(done.status.code(), Some(128 + rt));
    ends_with_torque_off(&sim, servos);
    assert_eq!(ended(&out), ("signalled".to_string(), format!("SIGRT{rt}")));
}

/// A paced session ended by a signal while it waits is stamped when the signal came, not at its last event.
#[test]
fn a_signals_end_is_stamped_when_it_came() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("wait.ron");
    // nobody presses (no broker answers there): Kaspar waits for ever
    let unused = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = unused.local_addr().unwrap().to_string();
    drop(unused);
    let child = common::bin()
        .args([
            "headless",
            "--robot",
            "none",
            "--children",
            "none",
            "--iristk",
        ])
        .arg(&address)
        .arg("--out")
        .arg(&out)
        .args(["--seed", "4", "--speed", "4"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for(&out, "AwaitFeedback");
    std::thread::sleep(Duration::from_millis(1500));
    common::signal(&child, Signal::SIGTERM).unwrap();
    child.wait_with_output().unwrap();
    let rec = read_timeline(&out).unwrap();
    let n = rec.events.len();
    let (last, before) = (&rec.events[n - 1], &rec.events[n - 2]);
    assert!(matches!(last.kind, EventKind::Ended { .. }));
    // 1.5 s of waiting at four times live pace: about 6 s of session time after the last event
    assert!(
        last.t_us >= before.t_us + 4_000_000,
        "Ended at {} us, the event before at {} us",
        last.t_us,
        before.t_us
    );
}
