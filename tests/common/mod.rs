//! A tiny harness for the command-line tests: the built binary, a scratch folder, and JSON output.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};

pub use nix::sys::signal::Signal;

/// Sends `signal` to a child process (a system call: a minimal system has no `kill` program).
pub fn signal(child: &Child, signal: Signal) -> nix::Result<()> {
    let pid = i32::try_from(child.id()).expect("a process id fits an i32");
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), signal)
}

pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kaspar-teach"))
}

pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Runs the binary and fails the test with its stderr when it fails.
pub fn run(args: &[&str], dir: &Path) -> Output {
    let out = bin()
        .args(args)
        .current_dir(dir)
        .output()
        .expect("start kaspar-teach");
    assert!(
        out.status.success(),
        "kaspar-teach {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs the binary and fails the test unless it fails with a message containing `says`; returns how long
/// it took.
pub fn refused(args: &[&str], dir: &Path, says: &str) -> std::time::Duration {
    let started = std::time::Instant::now();
    let out = bin()
        .args(args)
        .current_dir(dir)
        .output()
        .expect("start kaspar-teach");
    assert!(!out.status.success(), "{args:?} succeeded");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(says), "{args:?}: {err}");
    started.elapsed()
}

pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

pub fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

/// Parses a CSV into its header and rows.
pub fn csv_rows(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header = r
        .headers()
        .expect("header")
        .iter()
        .map(String::from)
        .collect();
    let rows = r
        .records()
        .map(|rec| rec.expect("row").iter().map(String::from).collect())
        .collect();
    (header, rows)
}

/// The servos that got torque off after the last goal or torque-on the simulated Kaspar received: every one
/// of them when the robot was left in its stop behaviour.
pub fn torque_off_after_last_motion(log: &kaspar_teach::robot::sim::SimLog) -> Vec<u8> {
    use kaspar_teach::robot::sim::ServoEvent;
    let last_move = log
        .events
        .iter()
        .rposition(|e| {
            matches!(
                e,
                ServoEvent::Goal { .. } | ServoEvent::Torque { on: true, .. }
            )
        })
        .unwrap_or(0);
    let mut off: Vec<u8> = log.events[last_move..]
        .iter()
        .filter_map(|e| match e {
            ServoEvent::Torque { id, on: false, .. } => Some(*id),
            _ => None,
        })
        .collect();
    off.sort_unstable();
    off.dedup();
    off
}

/// A live session's options for a window or live-handle test: seed 7, 40 times live pace, recording to
/// `dir/session.ron`, no box, no camera; a test changes what it needs with `..live_options(..)`.
pub fn live_options(
    dir: &Path,
    robot: kaspar_teach::run::headless::RobotOptions,
) -> kaspar_teach::run::live::LiveOptions {
    kaspar_teach::run::live::LiveOptions {
        config: Default::default(),
        seed: Some(7),
        meta: Default::default(),
        robot,
        out: Some(dir.join("session.ron")),
        sessions_dir: dir.to_path_buf(),
        speed: 40.0,
        placement: None,
        supervision: Default::default(),
        button_box: None,
        audio: Default::default(),
        stop_switch: None,
        iristk: None,
        study: None,
        media: None,
    }
}
