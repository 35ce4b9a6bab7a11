//! From an accepted press to the feedback beep's first samples leaving the mixer, through the real session
//! (game, learner, recording to a file) and the real rodio output:
//! - "in the mixer": the samples are pulled as soon as the press returns (the software's share);
//! - "leaving a 256-frame buffer": a thread pulls 256-frame buffers every 5.8 ms (44.1 kHz), as a sound card
//!   does, and the press comes at a random point of its period; this is what the children hear, less the
//!   card's own output delay.

use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use kaspar_teach::audio::device::{BUFFER_FRAMES, DeviceOutput};
use kaspar_teach::audio::{ClipVoice, RATE};
use kaspar_teach::config::Config;
use kaspar_teach::game::{Feedback, FeedbackSource, Input};
use kaspar_teach::session::parts::TimingOnlyBody;
use kaspar_teach::session::{Command, Notice, Session};
use rodio::mixer::MixerSource;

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

const RED: Command = Command::Game(Input::Feedback {
    value: Feedback::Red,
    source: FeedbackSource::ButtonBox,
});

/// Plays everything queued (the questions) through at once, until the mixer gives silence.
fn drain(mix: &mut MixerSource) {
    let mut quiet = 0;
    while quiet < 4096 {
        match mix.next() {
            Some(s) if s != 0.0 => quiet = 0,
            _ => quiet += 1,
        }
    }
}

fn session(dir: &std::path::Path) -> (Session, Arc<Mutex<MixerSource>>) {
    let mut config = Config::default();
    config.protocol.max_trials_per_problem = u32::MAX; // never ends: a red every time
    config.speech.red_reaction = String::new(); // nothing but the beep after the press
    let (_, writer) = kaspar_teach::run::headless::create_timeline(
        Some(&dir.join("bench.ron")),
        dir,
        1,
        Default::default(),
        &config,
        None,
    )
    .unwrap();
    let mono = std::num::NonZero::new(1u16).unwrap();
    let rate = std::num::NonZero::new(RATE).unwrap();
    let (mixer, source) = rodio::mixer::mixer(mono, rate);
    mixer.add(rodio::source::Zero::new(mono, rate));
    let voice = ClipVoice::load(&config, None, Box::new(DeviceOutput::on_mixer(mixer)));
    let mut session = Session::new(
        config.clone(),
        1,
        None,
        Box::new(writer),
        Box::new(TimingOnlyBody::new(&config)),
        Box::new(voice),
    );
    let notices = session.start(Duration::ZERO).unwrap();
    until_waiting(&mut session, notices);
    (session, Arc::new(Mutex::new(source)))
}

fn press_to_mixer(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let (mut session, mix) = session(dir.path());
    c.bench_function("press to the beep's first samples in the mixer", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut mix = mix.lock().unwrap();
            for _ in 0..iters {
                drain(&mut mix);
                let started = Instant::now();
                let notices = session.command(Duration::ZERO, RED).unwrap();
                while mix.next().is_some_and(|s| s == 0.0) {}
                total += started.elapsed();
                until_waiting(&mut session, notices);
            }
            total
        });
    });
}

fn press_to_card(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let (mut session, mix) = session(dir.path());
    let period = Duration::from_secs_f64(f64::from(BUFFER_FRAMES) / f64::from(RATE));
    let armed = Arc::new(std::sync::atomic::AtomicBool::new(false));
    // the card stops when told (it used to wait for a failed send, which needs an armed press: for ever)
    let running = Arc::new(std::sync::atomic::AtomicBool::new(true));
    let (tx, rx) = mpsc::channel::<Instant>();
    let card = {
        let mix = mix.clone();
        let armed = armed.clone();
        let running = running.clone();
        std::thread::spawn(move || {
            let mut next = Instant::now();
            let mut buffer = vec![0.0f32; BUFFER_FRAMES as usize];
            while running.load(std::sync::atomic::Ordering::SeqCst) {
                {
                    let mut mix = mix.lock().unwrap();
                    for s in &mut buffer {
                        *s = mix.next().unwrap_or(0.0);
                    }
                }
                if buffer.iter().any(|s| *s != 0.0)
                    && armed.swap(false, std::sync::atomic::Ordering::SeqCst)
                    && tx.send(Instant::now()).is_err()
                {
                    return;
                }
                next += period;
                if let Some(wait) = next.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
            }
        })
    };
    let mut all = Vec::new();
    let mut phase = 0u64;
    c.bench_function(
        "press to the beep leaving a 256-frame buffer (44.1 kHz)",
        |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    drain(&mut mix.lock().unwrap());
                    // a press at any point of the card's period
                    phase = (phase * 6364136223846793005 + 1442695040888963407) % 1_000_003;
                    std::thread::sleep(period.mul_f64(phase as f64 / 1_000_003.0));
                    armed.store(true, std::sync::atomic::Ordering::SeqCst);
                    let started = Instant::now();
                    let notices = session.command(Duration::ZERO, RED).unwrap();
                    let heard = rx.recv_timeout(Duration::from_secs(1)).unwrap();
                    let latency = heard.duration_since(started);
                    all.push(latency);
                    total += latency;
                    until_waiting(&mut session, notices);
                }
                total
            });
        },
    );
    all.sort();
    if all.is_empty() {
        // filtered out on the command line
        running.store(false, std::sync::atomic::Ordering::SeqCst);
        drop(rx);
        let _ = card.join();
        return;
    }
    let pct = |q: f64| all[((all.len() - 1) as f64 * q) as usize].as_secs_f64() * 1e3;
    eprintln!(
        "press to beep leaving the buffer over {} presses: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms (period {:.2} ms)",
        all.len(),
        pct(0.5),
        pct(0.99),
        pct(1.0),
        period.as_secs_f64() * 1e3
    );
    running.store(false, std::sync::atomic::Ordering::SeqCst);
    drop(rx);
    let _ = card.join();
}

criterion_group!(benches, press_to_mixer, press_to_card);
criterion_main!(benches);
