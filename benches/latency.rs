//! From a press reaching the session to Kaspar's reaction handed to the serial port: the session's work
//! (game, learner, recording to a file) and the gesture's sync write to a simulated Kaspar over a
//! pseudo-terminal, through the real Dynamixel driver; alone, and while the room is recorded in the same
//! process (the test picture at 640x480, 15 frames a second, and the test tone: VP8 and Opus on their own
//! threads).
//!
//! Two shapes. Back to back, criterion's loop keeps the session's thread busy without a pause, so it competes
//! with the encoders as an equal: that measures the session's work, not what a child's press meets. Paced, as
//! in the console: the session's thread sleeps on its channel, a press wakes it a few milliseconds after the
//! last one, and the latency counts from the press being sent to the reaction handed to the port (the wake-up
//! included). The paced measurement alternates blocks with and without the recording in the same run, so the
//! two are compared on the same machine in the same minute.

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

/// The simulated Kaspar 1C on a pty and a session on it waiting for a press.
fn bench_session() -> (SimKaspar, Session, tempfile::TempDir) {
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
    (sim, session, dir)
}

fn bench_press(c: &mut Criterion, name: &str) {
    let (sim, mut session, _dir) = bench_session();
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

/// One block of paced presses: the session on its own thread, woken by each press as the console's is.
fn paced_block(session: &mut Session, presses: usize, seed: &mut u64) -> Vec<Duration> {
    let (tx, rx) = std::sync::mpsc::channel::<Instant>();
    let (done_tx, done_rx) = std::sync::mpsc::channel::<Duration>();
    std::thread::scope(|scope| {
        scope.spawn(move || {
            while let Ok(sent) = rx.recv() {
                let notices = session
                    .command(
                        Duration::ZERO,
                        Command::Game(Input::Feedback {
                            value: Feedback::Red,
                            source: FeedbackSource::ButtonBox,
                        }),
                    )
                    .unwrap();
                let latency = sent.elapsed();
                until_waiting(session, notices);
                if done_tx.send(latency).is_err() {
                    return;
                }
            }
        });
        let mut all = Vec::with_capacity(presses);
        for _ in 0..presses {
            // 2 to 6 ms between presses (children press a few times a second at most)
            *seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let pause = 2_000 + (*seed >> 33) % 4_000;
            std::thread::sleep(Duration::from_micros(pause));
            tx.send(Instant::now()).unwrap();
            all.push(done_rx.recv().unwrap());
        }
        drop(tx);
        all
    })
}

fn paced_press_with_and_without_recording(_: &mut Criterion) {
    use kaspar_teach::media::record::{MediaRecorder, RecordOptions, SessionClock};
    const BLOCKS: usize = 6;
    const PRESSES: usize = 400;
    let (sim, mut session, _dir) = bench_session();
    let media_dir = tempfile::tempdir().unwrap();
    let origin = Instant::now();
    let clock: SessionClock = std::sync::Arc::new(move || origin.elapsed());
    let mut seed = 7u64;
    let (mut alone, mut recorded) = (Vec::new(), Vec::new());
    // warm the caches and the pty
    paced_block(&mut session, 100, &mut seed);
    for block in 0..BLOCKS * 2 {
        if block % 2 == 0 {
            alone.extend(paced_block(&mut session, PRESSES, &mut seed));
        } else {
            let rec = MediaRecorder::start(
                &media_dir.path().join(format!("room{block}.video.mkv")),
                &RecordOptions::default(),
                &clock,
                &Default::default(),
            )
            .unwrap();
            // the pipeline running at its frame rate before the first press
            std::thread::sleep(Duration::from_secs(1));
            recorded.extend(paced_block(&mut session, PRESSES, &mut seed));
            rec.stop().unwrap();
        }
    }
    let summary = |name: &str, all: &mut Vec<Duration>| {
        all.sort();
        let pct = |q: f64| all[((all.len() - 1) as f64 * q) as usize].as_secs_f64() * 1e6;
        let mean = all.iter().sum::<Duration>().as_secs_f64() * 1e6 / all.len() as f64;
        eprintln!(
            "paced press to serial, {name}: {} presses, p50 {:.1} µs, p90 {:.1} µs, p99 {:.1} µs, mean {:.1} µs",
            all.len(),
            pct(0.5),
            pct(0.9),
            pct(0.99),
            mean
        );
    };
    summary("alone", &mut alone);
    summary("while the room is recorded", &mut recorded);
    drop(session);
    sim.shutdown();
}

criterion_group!(
    benches,
    press_to_serial,
    press_to_serial_while_recording,
    paced_press_with_and_without_recording
);
criterion_main!(benches);
