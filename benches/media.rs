//! The room's recording and its video in the review:
//! - what recording 640x480 at 15 frames a second with sound costs: the process's CPU time (every thread's,
//!   GStreamer's among them) over each second of a recording by the real recorder, the test picture drawn
//!   and encoded as a camera's would be (its time is reported as the CPU time per second recorded, so 250 ms
//!   is a quarter of one core);
//! - a frame at a new cursor in a 30-minute recording (VP8 and Opus in Matroska as the recorder writes them):
//!   the decoder's accurate seek and the frame's conversion to the review's 640 pixels, at random positions,
//!   with its p50, p99 and worst printed beside criterion's figures;
//! - memory over a long recording, when asked for: `KASPAR_MEDIA_MEMORY_MINUTES=60 cargo bench --bench media
//!   -- memory` records that long and prints the process's resident memory every 30 s.
//!
//! The 30-minute file is made once, faster than real time (the test picture with the time stamps a camera's
//! frames would have), and kept in `target/bench-media/`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use gstreamer as gst;
use gstreamer::prelude::*;
use gstreamer_app as gst_app;
use kaspar_teach::media::frames::FrameReader;
use kaspar_teach::media::record::{MediaRecorder, RecordOptions, SessionClock};

const WIDTH: usize = 640;
const HEIGHT: usize = 480;
const FPS: u32 = 15;
const THIRTY_MINUTES: Duration = Duration::from_mins(30);

/// The CPU time the whole process has used.
fn cpu_time() -> Duration {
    use nix::sys::resource::{UsageWho, getrusage};
    getrusage(UsageWho::RUSAGE_SELF).map_or(Duration::ZERO, |u| {
        let tv = |t: nix::sys::time::TimeVal| {
            Duration::from_secs(u64::try_from(t.tv_sec()).unwrap_or(0))
                + Duration::from_micros(u64::try_from(t.tv_usec()).unwrap_or(0))
        };
        tv(u.user_time()) + tv(u.system_time())
    })
}

/// The process's resident memory, in KiB.
fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0)
}

fn session_clock() -> SessionClock {
    let origin = Instant::now();
    Arc::new(move || origin.elapsed())
}

/// Whether criterion measures (`cargo bench`), rather than running each benchmark once as a test
/// (`cargo test --all-targets`, which gets a 20-second recording and a few positions instead).
fn measuring() -> bool {
    std::env::args().any(|a| a == "--bench")
}

/// Whether only the long memory run was asked for.
fn memory_run() -> Option<u64> {
    std::env::var("KASPAR_MEDIA_MEMORY_MINUTES")
        .ok()
        .and_then(|m| m.parse::<u64>().ok())
}

fn recording_cpu(c: &mut Criterion) {
    if memory_run().is_some() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let opts = RecordOptions::default();
    let rec = MediaRecorder::start(
        &dir.path().join("cpu.video.mkv"),
        &opts,
        &session_clock(),
        &Default::default(),
    )
    .unwrap();
    if measuring() {
        std::thread::sleep(Duration::from_secs(2));
    }
    let mut group = c.benchmark_group("record");
    group.sampling_mode(SamplingMode::Flat);
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(10));
    group.bench_function(
        "CPU time per second recorded (640x480 at 15 fps, VP8 and Opus)",
        |b| {
            b.iter_custom(|iters| {
                let before = cpu_time();
                std::thread::sleep(Duration::from_secs(iters));
                cpu_time().saturating_sub(before)
            });
        },
    );
    group.finish();
    rec.stop().unwrap();
}

/// A recording of `length` as the recorder writes it (the test picture, VP8, the test tone in Opus, Matroska),
/// made as fast as the encoder goes.
fn make_recording(path: &Path, length: Duration) {
    gst::init().unwrap();
    let frames = u64::from(FPS) * length.as_secs();
    let pipeline = gst::Pipeline::new();
    let src = gst_app::AppSrc::builder()
        .caps(
            &gst::Caps::builder("video/x-raw")
                .field("format", "RGB")
                .field("width", WIDTH as i32)
                .field("height", HEIGHT as i32)
                .field("framerate", gst::Fraction::new(FPS as i32, 1))
                .build(),
        )
        .format(gst::Format::Time)
        .block(true)
        .build();
    let make = |name: &str| gst::ElementFactory::make(name).build().unwrap();
    let (convert, enc, vq, mux, sink) = (
        make("videoconvert"),
        make("vp8enc"),
        make("queue"),
        make("matroskamux"),
        make("filesink"),
    );
    enc.set_property("deadline", 1i64);
    enc.set_property("cpu-used", 8i32);
    enc.set_property("threads", 2i32);
    enc.set_property("keyframe-max-dist", FPS as i32);
    sink.set_property("location", path.to_string_lossy().as_ref());
    let tone = make("audiotestsrc");
    tone.set_property("volume", 0.2f64);
    tone.set_property("samplesperbuffer", 960i32);
    // 20 ms a buffer at 48 kHz
    tone.set_property(
        "num-buffers",
        i32::try_from(length.as_millis() / 20).unwrap(),
    );
    let caps = gst::ElementFactory::make("capsfilter")
        .property(
            "caps",
            gst::Caps::builder("audio/x-raw")
                .field("rate", 48_000i32)
                .build(),
        )
        .build()
        .unwrap();
    let (aconv, opus, aq) = (make("audioconvert"), make("opusenc"), make("queue"));
    pipeline
        .add_many([
            src.upcast_ref(),
            &convert,
            &enc,
            &vq,
            &mux,
            &sink,
            &tone,
            &caps,
            &aconv,
            &opus,
            &aq,
        ])
        .unwrap();
    gst::Element::link_many([src.upcast_ref(), &convert, &enc, &vq, &mux, &sink]).unwrap();
    gst::Element::link_many([&tone, &caps, &aconv, &opus, &aq, &mux]).unwrap();
    pipeline.set_state(gst::State::Playing).unwrap();
    let period = gst::ClockTime::SECOND / u64::from(FPS);
    for n in 0..frames {
        let ms = n * 1000 / u64::from(FPS);
        let mut buffer = gst::Buffer::from_mut_slice(kaspar_teach::media::clock_picture::draw(
            ms, WIDTH, HEIGHT,
        ));
        {
            let b = buffer.get_mut().unwrap();
            b.set_pts(period * n);
            b.set_duration(period);
        }
        src.push_buffer(buffer).unwrap();
    }
    src.end_of_stream().unwrap();
    let bus = pipeline.bus().unwrap();
    for msg in bus.iter_timed(gst::ClockTime::NONE) {
        match msg.view() {
            gst::MessageView::Eos(_) => break,
            gst::MessageView::Error(e) => panic!("making the recording: {}", e.error()),
            _ => {}
        }
    }
    pipeline.set_state(gst::State::Null).unwrap();
}

/// The recording of `length`, made once.
fn recording_of(length: Duration) -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-media");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{}-seconds.video.mkv", length.as_secs()));
    if !path.exists() {
        let part = dir.join(format!("{}-seconds.part.mkv", length.as_secs()));
        let started = Instant::now();
        make_recording(&part, length);
        std::fs::rename(&part, &path).unwrap();
        eprintln!(
            "made a recording of {} s in {:.0} s: {} MB",
            length.as_secs(),
            started.elapsed().as_secs_f64(),
            std::fs::metadata(&path).unwrap().len() / 1_000_000
        );
    }
    path
}

fn next(x: &mut u64) -> u64 {
    *x = x
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    *x >> 11
}

fn frame_at_cursor(c: &mut Criterion) {
    if memory_run().is_some() {
        return;
    }
    let (recording, positions) = if measuring() {
        (THIRTY_MINUTES, 300)
    } else {
        (Duration::from_secs(20), 10)
    };
    let path = recording_of(recording);
    let reader = FrameReader::open_width(&path, WIDTH).unwrap();
    let length = u64::try_from(recording.as_micros()).unwrap();
    let mut x = 99u64;
    let mut at = || Duration::from_micros(next(&mut x) % length);
    // the percentiles: criterion gives a mean and its interval
    let mut times: Vec<Duration> = (0..positions)
        .map(|_| {
            let t = at();
            let started = Instant::now();
            let frame = reader.frame_at(t).unwrap();
            assert!(frame.width == WIDTH);
            started.elapsed()
        })
        .collect();
    times.sort();
    let pick = |q: f64| times[((times.len() - 1) as f64 * q) as usize];
    eprintln!(
        "a frame at a new cursor in a recording of {} s, {positions} random positions: p50 {:.1} ms, p99 {:.1} ms, worst {:.1} ms",
        recording.as_secs(),
        pick(0.5).as_secs_f64() * 1e3,
        pick(0.99).as_secs_f64() * 1e3,
        times[times.len() - 1].as_secs_f64() * 1e3
    );
    let mut group = c.benchmark_group("review video");
    group.sample_size(30);
    group.bench_function("a frame at a new cursor (30-minute recording)", |b| {
        b.iter(|| reader.frame_at(at()).unwrap());
    });
    group.finish();
}

/// Memory over a long recording, when `KASPAR_MEDIA_MEMORY_MINUTES` asks for one.
fn memory(c: &mut Criterion) {
    let _ = c;
    let Some(minutes) = memory_run() else {
        eprintln!(
            "memory over a long recording: KASPAR_MEDIA_MEMORY_MINUTES=60 cargo bench --bench media -- memory"
        );
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("long.video.mkv");
    let rec = MediaRecorder::start(
        &path,
        &RecordOptions::default(),
        &session_clock(),
        &Default::default(),
    )
    .unwrap();
    let started = Instant::now();
    println!("minute,rss_kib,file_mb");
    while started.elapsed() < Duration::from_mins(minutes) {
        std::thread::sleep(Duration::from_secs(30));
        println!(
            "{:.1},{},{}",
            started.elapsed().as_secs_f64() / 60.0,
            rss_kib(),
            std::fs::metadata(&path).map_or(0, |m| m.len() / 1_000_000)
        );
    }
    rec.stop().unwrap();
}

criterion_group!(benches, recording_cpu, frame_at_cursor, memory);
criterion_main!(benches);
