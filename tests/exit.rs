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

/// The default configuration made long: ten swaps, up to 1000 trials a problem, children who press at random.
fn long_config(dir: &Path) -> std::path::PathBuf {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/config.ron"))
            .unwrap();
    let long = text
        .replace(
            "max_trials_per_problem: 30,",
            "max_trials_per_problem: 1000,",
        )
        .replace("swap_rounds: 0,", "swap_rounds: 10,")
        .replace("false_positive: 0.03,", "false_positive: 0.5,");
    let long = regex_free_replace(&long, "false_negative:", "0.5,");
    assert_ne!(long, text);
    let path = dir.join("long.ron");
    std::fs::write(&path, long).unwrap();
    path
}

/// Replaces the value after `key` on its line with `value`.
fn regex_free_replace(text: &str, key: &str, value: &str) -> String {
    text.lines()
        .map(|l| match l.find(key) {
            Some(at) => format!("{}{key} {value}", &l[..at]),
            None => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// What a signalled `--fast` run left: its exit code, its stderr and its recording's events.
fn signal_at(
    dir: &Path,
    robot: &[&str],
    config: &Path,
    n: usize,
    signal: Signal,
    after: Duration,
) -> (Option<i32>, String, Vec<EventKind>) {
    let out = dir.join(format!("race{n}.ron"));
    let child = common::bin()
        .args(["headless", "--fast", "--config"])
        .arg(config)
        .args(robot)
        .arg("--out")
        .arg(&out)
        .args(["--seed", &(n % 5 + 1).to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(&out, "Started");
    std::thread::sleep(after);
    let _ = common::signal(&child, signal);
    let done = child.wait_with_output().unwrap();
    let rec = read_timeline(&out).unwrap();
    (
        done.status.code(),
        String::from_utf8_lossy(&done.stderr).into_owned(),
        rec.events.into_iter().map(|e| e.kind).collect(),
    )
}

/// One of the two ends won, whole: the signal's (its exit code, one `Ended` with its reason, no normal end
/// begun, and its stop the last when the session recorded it) or, for a run that had ended before the
/// signal, the normal one; and the stop reached every bus.
fn one_end_won(code: Option<i32>, stderr: &str, events: &[EventKind], signal: Signal, case: &str) {
    let (name, reason, exit) = match signal {
        Signal::SIGINT => ("SIGINT", "interrupted", 130),
        _ => ("SIGTERM", "terminated", 143),
    };
    assert!(
        !stderr.contains("stopping the robot failed") && !stderr.contains("did NOT reach"),
        "{case}: {stderr}"
    );
    let ends: Vec<&str> = events
        .iter()
        .filter_map(|k| match k {
            EventKind::Ended { reason, .. } => Some(reason.as_str()),
            _ => None,
        })
        .collect();
    assert_eq!(ends.len(), 1, "{case}: one Ended: {ends:?}");
    assert!(
        matches!(events.last(), Some(EventKind::Ended { .. })),
        "{case}"
    );
    let stops: Vec<&str> = events
        .iter()
        .filter_map(|k| match k {
            EventKind::Stopped { cause } => Some(cause.as_str()),
            _ => None,
        })
        .collect();
    if ends[0] == reason {
        assert_eq!(code, Some(exit), "{case}: {stderr}");
        assert!(
            stops.iter().all(|c| !c.contains("(normal")),
            "{case}: the run's own end never began after the signal: {stops:?}"
        );
        // the session may not have recorded the signal's stop before the end (the recording's end is the
        // exit path's); when it did, nothing stopped the robot again after it
        if let Some(by_signal) = stops.iter().position(|c| c.contains(name)) {
            assert_eq!(
                by_signal,
                stops.len() - 1,
                "{case}: nothing stops the robot again after the signal: {stops:?}"
            );
        }
    } else {
        assert_eq!(ends[0], "normal", "{case}");
        assert!(
            stops.iter().all(|c| !c.contains(name)),
            "{case}: a run that ended normally records no stop by {name}: {stops:?}"
        );
        assert!(matches!(code, Some(0 | 130 | 143)), "{case}: {code:?}");
    }
}

/// A signal and the session's own end, at many moments of long `--fast` runs on the built-in simulated Kaspar:
/// one of the two ends wins whole, the stop reaches the bus before anything closes it, and a signal that came
/// before the end gives the end its reason (it used to record `Stopped(SIGINT)`, then `Stopped(normal)` and
/// `Ended(normal)`, and to say that the stop did not reach the bus, which the normal end had closed).
#[test]
fn a_signal_that_races_the_sessions_own_end_wins_whole_and_its_stop_reaches_the_bus() {
    let dir = tempfile::tempdir().unwrap();
    let config = long_config(dir.path());
    let mut by_signal = 0;
    for n in 0..24 {
        let signal = if n % 2 == 0 {
            Signal::SIGINT
        } else {
            Signal::SIGTERM
        };
        let after = Duration::from_millis(10 + (n as u64 * 37) % 400);
        let (code, stderr, events) = signal_at(dir.path(), &[], &config, n, signal, after);
        let case = format!("run {n}, {signal} after {after:?}");
        one_end_won(code, &stderr, &events, signal, &case);
        by_signal += usize::from(code != Some(0));
    }
    assert!(
        by_signal >= 12,
        "most runs are ended by the signal: {by_signal} of 24"
    );
}

/// The same race on a simulated Kaspar of the test's own: the servos' last word is the stop (torque off on
/// every servo after the last goal), whichever end won.
#[test]
fn a_signal_that_races_the_sessions_own_end_leaves_torque_off_on_the_servos() {
    let dir = tempfile::tempdir().unwrap();
    let config = long_config(dir.path());
    for n in 0..6 {
        let (rig_dir, sim, servos) = rig();
        let link = rig_dir.path().join("kaspar");
        let link = link.to_str().unwrap();
        let signal = if n % 2 == 0 {
            Signal::SIGINT
        } else {
            Signal::SIGTERM
        };
        let after = Duration::from_millis(50 + n as u64 * 90);
        let (code, stderr, events) = signal_at(
            dir.path(),
            &["--robot", "dynamixel1", "--port", link],
            &config,
            n,
            signal,
            after,
        );
        let case = format!("run {n} on the test's Kaspar, {signal} after {after:?}");
        one_end_won(code, &stderr, &events, signal, &case);
        ends_with_torque_off(&sim, servos);
    }
}

/// `--wav` is written when a signal ends the run: what Kaspar said up to the signal, as long as the session
/// ran (it used to be left unwritten without a word).
#[test]
fn a_signal_writes_the_wav_up_to_the_signal() {
    for (signal, code) in [(Signal::SIGINT, 130), (Signal::SIGTERM, 143)] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("s.ron");
        let wav = dir.path().join("kaspar.wav");
        let child = common::bin()
            .args(["headless", "--speed", "4", "--seed", "4", "--out"])
            .arg(&out)
            .arg("--wav")
            .arg(&wav)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        wait_for(&out, "AwaitFeedback");
        common::signal(&child, signal).unwrap();
        let done = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&done.stderr);
        assert_eq!(done.status.code(), Some(code), "{err}");
        assert!(err.contains("written up to the signal"), "{err}");
        let bytes = std::fs::read(&wav).unwrap_or_else(|e| panic!("{signal}: no WAV ({e}): {err}"));
        assert_eq!(&bytes[..4], b"RIFF");
        assert_eq!(&bytes[8..12], b"WAVE");
        // 32-bit float mono: the samples cover the session up to its end, and some are not silent
        let data = bytes
            .windows(4)
            .position(|w| w == b"data")
            .expect("a data chunk");
        let samples: Vec<f32> = bytes[data + 8..]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let rec = read_timeline(&out).unwrap();
        let session_s = rec.events.last().unwrap().t_us as f64 / 1e6;
        let rate = u32::from_le_bytes([bytes[24], bytes[25], bytes[26], bytes[27]]) as f64;
        let wav_s = samples.len() as f64 / rate;
        assert!(
            (wav_s - session_s).abs() < 0.5,
            "{signal}: {wav_s} s of sound for {session_s} s of session"
        );
        assert!(
            samples.iter().any(|s| s.abs() > 0.01),
            "{signal}: Kaspar said something"
        );
    }
}
