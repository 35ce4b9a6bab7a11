//! The console's own work per frame during a live simulated session: the window is drawn in a test harness
//! (no pixels) while the session plays at 20 times live pace with presses from the window.

use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use kaspar_teach::config::Config;
use kaspar_teach::run::live::LiveOptions;
use kaspar_teach::ui::ConsoleApp;

fn console_frames(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let app = ConsoleApp::new(LiveOptions {
        config: Config::default(),
        seed: Some(3),
        meta: Default::default(),
        robot: Default::default(),
        out: Some(dir.path().join("bench.ron")),
        sessions_dir: dir.path().to_path_buf(),
        speed: 20.0,
        placement: None,
        supervision: Default::default(),
        button_box: None,
        audio: Default::default(),
        stop_switch: None,
        iristk: None,
        study: None,
        media: None,
    });
    let mut h = Harness::builder()
        .with_size(egui::vec2(1400.0, 900.0))
        .build_ui_state(|ui, app: &mut ConsoleApp| app.draw(ui), app);
    h.get_by_label("Start session").click();
    h.step();
    let mut presses = 0u64;
    c.bench_function("console frame during a live session", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for i in 0..iters {
                if i % 50 == 0 {
                    // a press now and then, alternating, so the game moves on
                    let label = if presses.is_multiple_of(3) {
                        "Green"
                    } else {
                        "Red"
                    };
                    if let Some(n) = h.query_by_label(label) {
                        n.click();
                        presses += 1;
                    }
                }
                let started = Instant::now();
                h.step();
                total += started.elapsed();
            }
            total
        });
    });
    let s = h.state().frames.summary();
    eprintln!(
        "console draw over {} frames: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        s.frames, s.p50_ms, s.p99_ms, s.max_ms
    );
}

criterion_group!(benches, console_frames);
criterion_main!(benches);
