//! From STOP (the window's Esc calls the same stop path) to the torque-off bytes written on the servo bus: a
//! simulated Kaspar 1C on a pseudo-terminal through the real Dynamixel driver, with the bus idle, and with
//! another thread (the session) writing goal after goal on it, so that the stop must wait for the packet in
//! flight. Prints p50, p99 and the maximum over many stops, then criterion's mean.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use kaspar_teach::robot::body::BodyConfig;
use kaspar_teach::robot::sim::SimKaspar;
use kaspar_teach::robot::{Robot, StopHandle, serial_opener};
use kaspar_teach::stop::{StopCause, StopLatch};

fn percentiles(mut v: Vec<Duration>) -> String {
    v.sort();
    let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    format!(
        "p50 {:.1} us, p99 {:.1} us, max {:.1} us over {} stops",
        at(0.5).as_secs_f64() * 1e6,
        at(0.99).as_secs_f64() * 1e6,
        v[v.len() - 1].as_secs_f64() * 1e6,
        v.len()
    )
}

fn stop_once(stop: &StopHandle) -> Duration {
    let started = Instant::now();
    stop.stop(StopCause::Operator("bench".into())).unwrap();
    started.elapsed()
}

fn stop_to_bytes(c: &mut Criterion) {
    let body = BodyConfig::kaspar_1c().unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let latch = Arc::new(StopLatch::new());
    let mut robot = Robot::connect_gated(sim.body_on_ports(), serial_opener(), latch.clone());
    let stop = robot.stop_handle();
    let idle: Vec<Duration> = (0..2000)
        .map(|_| {
            std::thread::sleep(Duration::from_micros(300));
            stop_once(&stop)
        })
        .collect();
    println!("stop to torque-off bytes, bus idle: {}", percentiles(idle));

    // the session's thread keeps the bus busy with goals (the latch reopened after each stop)
    let running = Arc::new(AtomicBool::new(true));
    let busy = {
        let running = running.clone();
        std::thread::spawn(move || {
            let mut k = 0u32;
            while running.load(Ordering::Relaxed) {
                k += 1;
                let deg = if k.is_multiple_of(2) { 10.0 } else { -10.0 };
                let targets: Vec<(usize, f64)> = (0..17).map(|j| (j, deg)).collect();
                let _ = robot.command(&targets, 1.0);
            }
        })
    };
    let mut rng = 12345u64;
    let busy_stops: Vec<Duration> = (0..2000)
        .map(|_| {
            latch.release();
            latch.open();
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            std::thread::sleep(Duration::from_micros(200 + rng % 800));
            stop_once(&stop)
        })
        .collect();
    println!(
        "stop to torque-off bytes, session writing goals: {}",
        percentiles(busy_stops)
    );
    running.store(false, Ordering::Relaxed);
    latch.release();
    latch.open();
    let _ = busy.join();
    c.bench_function("stop to torque-off bytes (Kaspar 1C, pty, idle)", |b| {
        b.iter(|| stop_once(&stop));
    });
    sim.shutdown();
}

criterion_group!(benches, stop_to_bytes);
criterion_main!(benches);
