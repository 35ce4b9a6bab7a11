//! The simulated Kaspar in another process: `headless` drives it through the real driver, and survives it being
//! killed. These tests live in their own binary, apart from the in-process simulators: a killed simulator
//! leaves its link pointing at a pseudo-terminal number that the system may hand to the next simulator opened
//! in parallel.

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::*;

/// One test at a time in this binary: see the module comment.
static ONE_AT_A_TIME: parking_lot::Mutex<()> = parking_lot::Mutex::new(());

fn serial() -> parking_lot::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock()
}
use kaspar_teach::robot::body::BodyConfig;
use kaspar_teach::timeline::{EventKind, read_timeline};

fn wait_for_line(child: &mut Child, prefix: &str) -> String {
    let out = child.stdout.take().unwrap();
    let mut line = String::new();
    BufReader::new(out).read_line(&mut line).unwrap();
    assert!(line.starts_with(prefix), "first line {line:?}");
    line
}

/// A `sim-robot` process, killed when the test lets it go, also when the test fails midway (a process left
/// behind would hold the test run's files and locks).
struct Sim(Child);

impl std::ops::Deref for Sim {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Sim {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn sim_robot(link: &Path) -> Sim {
    sim_robot_of(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/robots/kaspar-1c.ron"),
        link,
    )
}

fn sim_robot_of(body: &Path, link: &Path) -> Sim {
    let mut child = bin()
        .args(["sim-robot", "--body"])
        .arg(body)
        .arg("--link")
        .arg(link)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let line = wait_for_line(&mut child, "serving ");
    let sim = Sim(child);
    assert_eq!(line.trim(), format!("serving {}", link.display()));
    sim
}

#[test]
fn headless_drives_a_simulator_in_another_process() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("kaspar");
    let mut sim = sim_robot(&link);
    let out = run(
        &[
            "headless",
            "--robot",
            "dynamixel1",
            "--port",
            link.to_str().unwrap(),
            "--fast",
            "--seed",
            "3",
            "--out",
            "x.ron",
        ],
        dir.path(),
    );
    assert!(
        String::from_utf8_lossy(&out.stderr).is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rec = read_timeline(&dir.path().join("x.ron")).unwrap();
    assert!(rec.is_complete());
    assert_eq!(rec.trials().count(), 15);
    assert!(
        !rec.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::PartStatus { .. }))
    );
    sim.kill().unwrap();
    sim.wait().unwrap();
}

#[test]
fn a_lost_bus_pauses_the_session_until_the_robot_is_back() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("kaspar");
    let timeline = dir.path().join("fault.ron");
    let mut sim = sim_robot(&link);
    let mut headless = Command::new(env!("CARGO_BIN_EXE_kaspar-teach"))
        .args(["headless", "--robot", "dynamixel1", "--port"])
        .arg(&link)
        .args(["--seed", "5", "--speed", "20", "--out"])
        .arg(&timeline)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let text = || std::fs::read_to_string(&timeline).unwrap_or_default();
    let wait = |what: &str, pred: &dyn Fn(&str) -> bool| {
        let deadline = Instant::now() + Duration::from_mins(1);
        while !pred(&text()) {
            assert!(Instant::now() < deadline, "timed out waiting for {what}");
            std::thread::sleep(Duration::from_millis(10));
        }
    };
    wait("two trials", &|t| t.matches("kind:Trial(").count() >= 2);
    sim.kill().unwrap(); // the adapter is pulled out
    sim.wait().unwrap();
    wait("the lost bus", &|t| {
        t.contains("PartStatus(part:\"robot bus body")
    });
    let trials_while_lost = text().matches("kind:Trial(").count();
    std::thread::sleep(Duration::from_millis(600));
    let t = text();
    assert!(!t.contains("connected:true"), "no robot, no recovery");
    assert!(
        t.matches("kind:Trial(").count() <= trials_while_lost + 1,
        "Kaspar waits while the bus is lost"
    );
    let mut sim = sim_robot(&link); // plugged back in
    let status = headless.wait().unwrap();
    assert!(status.success());
    let rec = read_timeline(&timeline).unwrap();
    assert!(rec.is_complete(), "{:?}", rec.warnings);
    let statuses: Vec<bool> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::PartStatus { connected, .. } => Some(*connected),
            _ => None,
        })
        .collect();
    assert_eq!(statuses, [false, true]);
    // nothing missing: every problem ended, every guess got its trial, trial numbers run on
    let problems = rec
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::ProblemEnded(_)))
        .count();
    assert_eq!(problems, 3);
    let decisions = rec
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Decision(_)))
        .count();
    assert_eq!(decisions, rec.trials().count());
    let mut expected = 1;
    let mut problem = 1;
    for t in rec.trials() {
        if t.problem != problem {
            problem = t.problem;
            expected = 1;
        }
        assert_eq!(t.trial, expected);
        expected += 1;
    }
    sim.kill().unwrap();
    sim.wait().unwrap();
}

/// `sim-robot --link` takes only what is a dead simulator's link: a file there is refused and kept, a second
/// simulator cannot take a live one's link, a stale link is replaced, and SIGTERM leaves no dangling link.
#[test]
fn sim_robot_takes_only_a_dead_simulators_link_and_removes_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let start = |link: &Path| {
        bin()
            .args(["sim-robot", "--body"])
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/robots/kaspar-1c.ron"))
            .arg("--link")
            .arg(link)
            .output()
            .unwrap()
    };
    let file = dir.path().join("notes.txt");
    std::fs::write(&file, "precious").unwrap();
    let out = start(&file);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("is not a simulator's link"));
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "precious");
    let link = dir.path().join("kaspar");
    let mut first = sim_robot(&link);
    let target = std::fs::read_link(&link).unwrap();
    let out = start(&link);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("may still be running"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read_link(&link).unwrap(),
        target,
        "the first keeps its link"
    );
    signal(&first, Signal::SIGTERM).unwrap();
    first.wait().unwrap();
    assert!(
        std::fs::symlink_metadata(&link).is_err(),
        "SIGTERM left the link behind"
    );
    // a link a killed simulator left (its terminal is gone) is taken over
    std::os::unix::fs::symlink("/dev/pts/99999", &link).unwrap();
    let mut again = sim_robot(&link);
    assert_ne!(
        std::fs::read_link(&link).unwrap(),
        Path::new("/dev/pts/99999")
    );
    again.kill().unwrap();
    again.wait().unwrap();
}

/// Runs tests/data/dxl_sdk_check.py with ROBOTIS's SDK against a simulator's port.
fn robotis_sdk(port: &Path, protocol: &str) -> serde_json::Value {
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv-sdk/bin/python");
    assert!(
        python.exists(),
        "ROBOTIS's SDK is not installed: run bash tools/setup-debian.sh"
    );
    let out = Command::new(&python)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dxl_sdk_check.py"))
        .arg(port)
        .arg(protocol)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// ROBOTIS's own Dynamixel SDK (Python, installed in .venv-sdk by tools/setup-debian.sh) against `sim-robot`:
/// every servo answers its ping with the AX-12's model number, the angle limits are those of joint mode, a
/// goal at speed 0 is reached at once and one at a set speed at that speed, as the manual describes.
#[test]
fn robotis_sdk_drives_the_simulated_kaspar_as_a_real_ax12() {
    let _one = serial();
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv-sdk/bin/python");
    assert!(
        python.exists(),
        "ROBOTIS's SDK is not installed: run bash tools/setup-debian.sh"
    );
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("kaspar");
    let mut sim = sim_robot(&link);
    let v = robotis_sdk(&link, "1.0");
    sim.kill().unwrap();
    sim.wait().unwrap();
    for id in 1..=17 {
        assert_eq!(v["pings"][id.to_string()], 12, "servo {id}: {v}");
    }
    assert_eq!(v["cw"], 0);
    assert_eq!(v["ccw"], 1023);
    let fast = v["after_speed_0"].as_i64().unwrap();
    assert!((700..=712).contains(&fast), "speed 0: {fast}");
    // 20 units = 13.3 deg/s = 45 steps/s: about 45 steps along after a second, and still moving
    let slow = v["after_speed_20"].as_i64().unwrap();
    assert!((640..=690).contains(&slow), "speed 20: {slow}");
    assert_eq!(v["moving"], 1, "{v}");
}

/// The same SDK on Protocol 2.0, against a body of XM430s: each answers its ping with the XM430-W350's model
/// number, its id, position mode and limits are the manual's, a goal with torque off does not move it, profile
/// velocity 0 moves it at its velocity limit and a set profile velocity at that speed.
#[test]
fn robotis_sdk_drives_simulated_xm430s_on_protocol_2() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let mut body = BodyConfig::kaspar_1c().unwrap();
    body.buses[0].protocol = kaspar_teach::robot::Protocol::Dynamixel2;
    for j in &mut body.joints {
        j.model = kaspar_teach::robot::body::ServoModel::Xm430;
    }
    let body_file = dir.path().join("xm430.ron");
    std::fs::write(&body_file, body.to_ron().unwrap()).unwrap();
    let link = dir.path().join("kaspar");
    let mut sim = sim_robot_of(&body_file, &link);
    let v = robotis_sdk(&link, "2.0");
    sim.kill().unwrap();
    sim.wait().unwrap();
    for id in 1..=17 {
        assert_eq!(v["pings"][id.to_string()], 1020, "servo {id}: {v}");
    }
    assert_eq!(v["id"], 9);
    assert_eq!(v["operating_mode"], 3, "position control");
    assert_eq!(v["velocity_limit"], 200);
    assert_eq!(
        (v["min_position"].clone(), v["max_position"].clone()),
        (0.into(), 4095.into())
    );
    let start = v["start"].as_i64().unwrap();
    assert_eq!(
        v["torque_off_after_goal"], start,
        "no torque, no motion: {v}"
    );
    let fast = v["after_velocity_0"].as_i64().unwrap();
    assert!(
        (start + 490..=start + 500).contains(&fast),
        "velocity 0: {fast} {v}"
    );
    // 20 units = 4.58 rpm = 313 steps/s: about 313 steps back after a second, still moving
    let slow = v["after_velocity_20"].as_i64().unwrap();
    assert!(
        (start + 500 - 360..=start + 500 - 270).contains(&slow),
        "velocity 20: {slow} {v}"
    );
    assert_eq!(v["moving"], 1, "{v}");
}

/// A simulator killed with SIGKILL (no time to remove its link) leaves a link that names its own process's
/// terminal: it dangles at once, and never names the terminal another simulator later gets with the same
/// number. A new simulator takes the dead one's link over.
#[test]
fn a_killed_simulators_link_never_points_at_another_simulator() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("kaspar");
    let mut first = sim_robot(&link);
    let target = std::fs::read_link(&link).unwrap();
    assert!(
        target.starts_with(format!("/proc/{}/fd", first.id())),
        "{}",
        target.display()
    );
    first.kill().unwrap(); // SIGKILL
    first.wait().unwrap();
    assert!(std::fs::symlink_metadata(&link).is_ok(), "the link is left");
    // other simulators take terminals now, the lowest free numbers first (the dead one's among them)
    let others: Vec<_> = (0..3)
        .map(|_| {
            kaspar_teach::robot::sim::SimKaspar::start(&BodyConfig::kaspar_1c().unwrap(), None)
                .unwrap()
        })
        .collect();
    assert!(
        std::fs::metadata(&link).is_err(),
        "the dead simulator's link leads to a live terminal"
    );
    assert!(
        serialport::new(link.to_string_lossy(), 115_200)
            .open()
            .is_err(),
        "the dead simulator's link opens"
    );
    // a new simulator takes it over
    let mut again = sim_robot(&link);
    assert!(std::fs::metadata(&link).is_ok());
    again.kill().unwrap();
    again.wait().unwrap();
    drop(others);
}
