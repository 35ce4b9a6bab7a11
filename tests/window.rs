//! The console in a real window (Xvfb, the software renderer) against a simulated Kaspar in a process of its
//! own, played with real key presses (xdotool): the scenario a new user found. After Esc, G, R and P move
//! nothing; the red banner is on the screen; holding F8 releases the stop and P resumes: Kaspar goes gently
//! to rest and the game goes on.

// a test here is one scenario told from start to end: its length is the story's, not a function's
#![allow(clippy::too_many_lines, clippy::cognitive_complexity)]

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use kaspar_teach::robot::RESUME_SPEED_SCALE;
use kaspar_teach::robot::body::BodyConfig;

/// A child process killed when the test ends, however it ends.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        // asked to end first, so that an X server removes its socket and lock file
        let _ = common::signal(&self.0, common::Signal::SIGTERM);
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline && matches!(self.0.try_wait(), Ok(None)) {
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn tool(name: &str) -> Command {
    let found = Command::new("sh")
        .args(["-c", &format!("command -v {name}")])
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        found,
        "{name} is needed for the real-window test (apt-get install xvfb xdotool imagemagick)"
    );
    Command::new(name)
}

fn until(what: &str, limit: Duration, mut ok: impl FnMut() -> bool) {
    let started = Instant::now();
    while !ok() {
        assert!(started.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn x(display: &str, args: &[&str]) -> String {
    let out = tool("xdotool")
        .env("DISPLAY", display)
        .args(args)
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The fraction of the screen in the stopped banner's red.
fn banner_red(display: &str, dir: &Path, name: &str) -> f64 {
    let shot = dir.join(format!("{name}.png"));
    let ok = tool("import")
        .env("DISPLAY", display)
        .args(["-window", "root"])
        .arg(&shot)
        .status()
        .unwrap();
    assert!(ok.success());
    let out = tool("convert")
        .arg(&shot)
        .args([
            "-fill",
            "black",
            "+opaque",
            "rgb(200,20,20)",
            "-fill",
            "white",
            "-opaque",
            "rgb(200,20,20)",
            "-format",
            "%[fx:mean]",
            "info:",
        ])
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout).trim().parse().unwrap()
}

fn timeline(dir: &Path) -> Option<PathBuf> {
    std::fs::read_dir(dir.join("sessions"))
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|e| e == "ron"))
}

fn text(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_default()
}

/// One line of the simulator's log: a goal's id and speed, or a torque change.
#[derive(Debug, PartialEq)]
enum Line {
    Goal(u8, f64),
    Torque(bool),
    Other,
}

fn servo_log(path: &Path) -> Vec<Line> {
    let num = |l: &str, key: &str| -> Option<f64> {
        let rest = &l[l.find(key)? + key.len()..];
        rest.split([',', ' ', '}']).next()?.parse().ok()
    };
    text(path)
        .lines()
        .map(|l| {
            if l.starts_with("Goal") {
                Line::Goal(
                    num(l, "id: ").unwrap() as u8,
                    num(l, "speed_deg_s: ").unwrap(),
                )
            } else if l.starts_with("Torque") {
                Line::Torque(l.contains("on: true"))
            } else {
                Line::Other
            }
        })
        .collect()
}

#[test]
fn after_esc_the_keys_move_nothing_until_release_and_resume_in_the_real_window() {
    let dir = tempfile::tempdir().unwrap();
    // Xvfb picks a free display itself and says which once it accepts connections (a display number of
    // our own could meet the stale socket of an X server killed earlier, and the window would start before
    // the server did)
    let (_xvfb, display) = x_server();
    let link = dir.path().join("kaspar");
    let log = dir.path().join("servo.log");
    let mut sim = common::bin()
        .args(["sim-robot", "--body"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/robots/kaspar-1c.ron"))
        .arg("--link")
        .arg(&link)
        .arg("--log")
        .arg(&log)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(sim.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.starts_with("serving"), "{first}");
    let _sim = Proc(sim);
    // what the console says goes to a file, for the failure's message (a library it cannot load, for one)
    let said = dir.path().join("gui.stderr");
    let mut gui = Proc(
        common::bin()
            .args(["gui", "--robot", "dynamixel1", "--port"])
            .arg(&link)
            .args(["--speed", "4", "--audio", "none", "--start"])
            .current_dir(dir.path())
            .env("DISPLAY", &display)
            .env("XDG_RUNTIME_DIR", dir.path())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&said).unwrap())
            .spawn()
            .unwrap(),
    );
    let started = Instant::now();
    while !timeline(dir.path()).is_some_and(|t| text(&t).contains("AwaitFeedback")) {
        let ended = gui.0.try_wait().unwrap();
        assert!(
            ended.is_none() && started.elapsed() < Duration::from_mins(1),
            "no first guess in the window ({}; tools/setup-debian.sh installs what it needs); the console said:\n{}",
            ended.map_or("timed out".to_string(), |s| format!("it ended, {s}")),
            text(&said)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let rec = timeline(dir.path()).unwrap();
    let window = x(&display, &["search", "--sync", "--name", "kaspar-teach"]);
    let window = window.lines().next().unwrap().to_string();
    x(&display, &["windowfocus", "--sync", &window]);
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(banner_red(&display, dir.path(), "before"), 0.0);
    let before = servo_log(&log).len();
    x(&display, &["key", "Escape"]);
    until("torque off on every servo", Duration::from_secs(5), || {
        servo_log(&log)[before..]
            .iter()
            .filter(|l| **l == Line::Torque(false))
            .count()
            >= 17
    });
    let stopped_at = servo_log(&log).len();
    for key in ["g", "r", "p"] {
        x(&display, &["key", key]);
        std::thread::sleep(Duration::from_millis(300));
    }
    // time for anything that would move Kaspar (a reaction, a gesture's steps, a health check)
    std::thread::sleep(Duration::from_millis(1500));
    let moved: Vec<Line> = servo_log(&log)
        .split_off(stopped_at)
        .into_iter()
        .filter(|l| matches!(l, Line::Goal(..) | Line::Torque(true)))
        .collect();
    assert!(moved.is_empty(), "after Esc the servos got {moved:?}");
    let t = text(&rec);
    assert!(t.contains("Operator(Stop)"));
    assert_eq!(
        t.matches("accepted:false,reason:\"stopped\"").count(),
        2,
        "G and R recorded as stopped"
    );
    assert!(
        t.contains("Refused(what:\"resume\""),
        "P refused: the stop is not released"
    );
    assert!(
        banner_red(&display, dir.path(), "stopped") > 0.03,
        "the banner is on the screen"
    );
    // the release: F8 held for a second; still nothing moves, the banner turns amber
    x(&display, &["keydown", "F8"]);
    std::thread::sleep(Duration::from_millis(1400));
    x(&display, &["keyup", "F8"]);
    until("the release", Duration::from_secs(5), || {
        text(&rec).contains("Operator(ReleaseStop)")
    });
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(banner_red(&display, dir.path(), "released"), 0.0);
    let released_at = servo_log(&log).len();
    assert!(
        !servo_log(&log)[stopped_at..]
            .iter()
            .any(|l| matches!(l, Line::Goal(..) | Line::Torque(true)))
    );
    // Resume: gently to rest, then the same guess again and the game goes on
    let guesses = text(&rec).matches("AwaitFeedback").count();
    x(&display, &["key", "p"]);
    until("the guess asked again", Duration::from_secs(30), || {
        text(&rec).matches("AwaitFeedback").count() > guesses
    });
    let after: Vec<Line> = servo_log(&log).split_off(released_at);
    let on = after
        .iter()
        .position(|l| *l == Line::Torque(true))
        .expect("torque on");
    let body = BodyConfig::kaspar_1c().unwrap();
    let limit = |id: u8| {
        body.joints
            .iter()
            .find(|j| j.id == id)
            .unwrap()
            .speed_limit_deg_s
    };
    let gentle: Vec<&Line> = after[..on]
        .iter()
        .chain(after[on + 17..].iter().take(17))
        .filter(|l| matches!(l, Line::Goal(..)))
        .collect();
    assert_eq!(gentle.len(), 34, "hold where it is, then rest: {after:?}");
    for l in gentle {
        if let Line::Goal(id, speed) = l {
            assert!(
                *speed <= limit(*id) * RESUME_SPEED_SCALE + 0.7,
                "servo {id} at {speed} deg/s on the way to rest"
            );
        }
    }
    assert_eq!(banner_red(&display, dir.path(), "resumed"), 0.0);
    assert!(text(&rec).contains("Operator(Resume)"));
    drop(gui);
}

/// A virtual X server on a display of its own choosing: the server (ended with the test) and its display.
fn x_server() -> (Proc, String) {
    let mut xvfb = tool("Xvfb")
        .args([
            "-displayfd",
            "1",
            "-screen",
            "0",
            "1400x900x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut number = String::new();
    BufReader::new(xvfb.stdout.take().unwrap())
        .read_line(&mut number)
        .unwrap();
    assert!(number.trim().parse::<u32>().is_ok(), "Xvfb said {number:?}");
    (Proc(xvfb), format!(":{}", number.trim()))
}

/// The console's window destroyed from outside while Kaspar waits for a press (a window manager's kill,
/// `xdotool windowclose`): the windowing library gives up on it, and the program says so in one line
/// instead of a crash's trace, stops the robot, ends the recording as a closed window with the reason, and
/// exits with 1.
#[test]
fn a_window_destroyed_from_outside_ends_the_session_as_closed_with_a_message_not_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let (_xvfb, display) = x_server();
    let said = dir.path().join("gui.stderr");
    let mut gui = Proc(
        common::bin()
            .args(["gui", "--speed", "4", "--audio", "none", "--start"])
            .current_dir(dir.path())
            .env("DISPLAY", &display)
            .env("XDG_RUNTIME_DIR", dir.path())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&said).unwrap())
            .spawn()
            .unwrap(),
    );
    until(
        "a first guess in the window",
        Duration::from_mins(1),
        || {
            assert!(
                gui.0.try_wait().unwrap().is_none(),
                "the console ended: {}",
                text(&said)
            );
            timeline(dir.path()).is_some_and(|t| text(&t).contains("AwaitFeedback"))
        },
    );
    let rec = timeline(dir.path()).unwrap();
    let window = x(&display, &["search", "--sync", "--name", "kaspar-teach"]);
    let window = window.lines().next().unwrap().to_string();
    x(&display, &["windowclose", &window]);
    let mut status = None;
    until("the console to end", Duration::from_secs(20), || {
        status = gui.0.try_wait().unwrap();
        status.is_some()
    });
    let said = text(&said);
    assert_eq!(status.unwrap().code(), Some(1), "{said}");
    assert!(
        said.contains("kaspar-teach: the window was lost (destroyed from outside, or its display went away): the robot was stopped and the recording ended"),
        "{said}"
    );
    assert!(!said.contains("panicked at"), "{said}");
    let last = text(&rec).lines().last().unwrap_or_default().to_string();
    assert!(
        last.contains("Ended(reason:\"window closed\",detail:\"the window was lost"),
        "{last}"
    );
    drop(gui);
}
