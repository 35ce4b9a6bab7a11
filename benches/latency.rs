//! From a press reaching the session to Kaspar's reaction handed to the serial port: the session's work
//! (game, learner, recording to a file) and the gesture's sync write to a simulated Kaspar over a
//! pseudo-terminal, through the real Dynamixel driver; alone, and while the room is recorded in the same
//! process (the test picture at 640x480, 15 frames a second, and the test tone: VP8 and Opus on their own
//! threads).

use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use kaspar_teach::config::Config;
use kaspar_teach::game::{Feedback, FeedbackSource, Input};
use kaspar_teach::robot::body::BodyConfig;
use kaspar_teach::robot::sim::SimKaspar;
use kaspar_teach::robot::{Robot, RobotBody, serial_opener};
use kaspar_teach::session::parts::SilentVoice;
use kaspar_teach::session::{Command, Notice, Session};
use kaspar_teach::timeline::{FORMAT_NAME, FORMAT_VERSION, Header, TimelineWriter};

/// Answers every completion at once until Kaspar waits for a press.
fn until_waiting(session: &mut Session, mut notices: Vec<Notice>) {
    while let Some(n) = notices.pop() {
        if let Notice::After { command, .. } = n
            && matches!(command, Command::Game(Input::ActionDone { .. }))
        {
            notices.extend(session.command(Duration::ZERO, command).unwrap_or_default());
        }
        if session.game().is_awaiting_feedback() {
            return;
        }
    }
}

fn press_to_serial(c: &mut Criterion) {
    bench_press(c, "press to reaction on the serial port (Kaspar 1C, pty)");
}

fn press_to_serial_while_recording(c: &mut Criterion) {
    use kaspar_teach::media::record::{MediaRecorder, RecordOptions, SessionClock};
    let dir = tempfile::tempdir().unwrap();
    let origin = Instant::now();
    let clock: SessionClock = std::sync::Arc::new(move || origin.elapsed());
    let rec = MediaRecorder::start(
        &dir.path().join("room.video.mkv"),
        &RecordOptions::default(),
        &clock,
        &Default::default(),
    )
    .unwrap();
    bench_press(
        c,
        "press to reaction on the serial port while the room is recorded (Kaspar 1C, pty)",
    );
    rec.stop().unwrap();
}

fn bench_press(c: &mut Criterion, name: &str) {
    let body = BodyConfig::kaspar_1c().unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let robot = Robot::connect(sim.body_on_ports(), serial_opener());
    let mut config = Config::default();
    config.protocol.max_trials_per_problem = u32::MAX; // never ends: a red every time
    let dir = tempfile::tempdir().unwrap();
    let header = Header {
        format: FORMAT_NAME.into(),
        version: FORMAT_VERSION,
        session_id: "bench".into(),
        started_wall: String::new(),
        seed: 1,
        software: String::new(),
        meta: Default::default(),
        config: config.clone(),
        study: None,
    };
    let writer = TimelineWriter::create(&dir.path().join("bench.ron"), &header).unwrap();
    let mut session = Session::new(
        config.clone(),
        1,
        None,
        Box::new(writer),
        Box::new(RobotBody::new(robot)),
        Box::new(SilentVoice::new(&config)),
    );
    let notices = session.start(Duration::ZERO).unwrap();
    until_waiting(&mut session, notices);
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let started = Instant::now();
                let notices = session
                    .command(
                        Duration::ZERO,
                        Command::Game(Input::Feedback {
                            value: Feedback::Red,
                            source: FeedbackSource::ButtonBox,
                        }),
                    )
                    .unwrap();
                total += started.elapsed();
                until_waiting(&mut session, notices);
            }
            total
        });
    });
    drop(session);
    sim.shutdown();
}

criterion_group!(benches, press_to_serial, press_to_serial_while_recording);
criterion_main!(benches);
