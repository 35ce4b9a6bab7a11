//! Reviewing a one-hour session: opening it (reading, parsing, replaying it once with checkpoints) and
//! moving the cursor anywhere in it (the console's view rebuilt from the nearest checkpoint).

use std::path::{Path, PathBuf};

use criterion::{Criterion, criterion_group, criterion_main};
use kaspar_teach::config::Config;
use kaspar_teach::review::Review;
use kaspar_teach::run::headless::{self, HeadlessOptions, RobotChoice, RobotOptions};

/// A session of at least an hour: the study's game with as many swap rounds as it takes, with simulated
/// children, recorded by the real session code (the clips' timing, no robot).
fn one_hour_session(dir: &Path) -> PathBuf {
    let mut rounds = 22;
    loop {
        let mut config = Config::default();
        config.protocol.swap_rounds = rounds;
        let out = dir.join(format!("hour-{rounds}.ron"));
        headless::run(&HeadlessOptions {
            config,
            seed: 1,
            script: None,
            out: Some(out.clone()),
            sessions_dir: "sessions".into(),
            study: None,
            media: None,
            fast: true,
            speed: 1.0,
            meta: Default::default(),
            narrate: false,
            robot: RobotOptions {
                choice: RobotChoice::None,
                ..Default::default()
            },
            audio: Default::default(),
            children: Default::default(),
            iristk: None,
            debounce: Default::default(),
            inject_panic_after_trials: None,
        })
        .unwrap();
        let review = Review::open(&out).unwrap();
        if review.duration_us() >= 3_600_000_000 {
            eprintln!(
                "one-hour session: {:.0} s, {} events, {} trials, {} KB",
                review.duration_us() as f64 / 1e6,
                review.times.len(),
                review.trials.len(),
                std::fs::metadata(&out).unwrap().len() / 1024
            );
            return out;
        }
        rounds += 2;
    }
}

fn review(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let path = one_hour_session(dir.path());
    let mut group = c.benchmark_group("review");
    group.sample_size(20);
    group.bench_function("open a one-hour session", |b| {
        b.iter(|| Review::open(&path).unwrap());
    });
    let review = Review::open(&path).unwrap();
    let duration = review.duration_us();
    let mut x = 12345u64;
    group.bench_function("move the cursor anywhere in a one-hour session", |b| {
        b.iter(|| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            review.view_at((x >> 11) % duration)
        });
    });
    group.finish();
}

criterion_group!(benches, review);
criterion_main!(benches);
