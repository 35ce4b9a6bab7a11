//! `media align` on long files: a camcorder's sound of 1 hour and of 8 hours (48 kHz, 16-bit mono WAV, room
//! noise as loud as Kaspar's sound throughout) with a recorded session's own sound 10 minutes in. Each run is
//! the release binary as a user types it (`kaspar-teach media align s.ron room-1h.wav --json --force`), a
//! process of its own: its wall time is what criterion measures, and its peak resident memory (its own
//! high-water mark, `VmHWM`, read from `/proc` as it runs) is printed for every run, with the offset it found.
//!
//! `KASPAR_ALIGN_HOURS=1` (or `8`, or `1,8`, the default) chooses the files; `KASPAR_ALIGN_BIN` runs another
//! build of the program instead (an earlier commit's, to compare). The session is one of about 2 minutes
//! (`headless --fast --seed 3`); `KASPAR_ALIGN_SESSION=long` plays one of about 35 minutes instead
//! (`benches/long-session.ron`), whose side of the alignment needs memory by its length. The files are made once, faster than real
//! time, and kept in `target/bench-align/` (the 8-hour one is 2.8 GB). Run as a test
//! (`cargo test --all-targets`) it aligns a 3-minute file once, with the test build, and checks the offset.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};

const RATE: u32 = 48_000;
/// Where the session's sound starts in the long files, seconds.
const AT_S: f64 = 600.0;

/// Whether criterion measures (`cargo bench`), rather than running each benchmark once as a test.
fn measuring() -> bool {
    std::env::args().any(|a| a == "--bench")
}

fn program() -> PathBuf {
    std::env::var_os("KASPAR_ALIGN_BIN").map_or_else(
        || PathBuf::from(env!("CARGO_BIN_EXE_kaspar-teach")),
        PathBuf::from,
    )
}

/// Whether the long session was asked for.
fn long_session() -> bool {
    std::env::var("KASPAR_ALIGN_SESSION").is_ok_and(|s| s == "long")
}

fn folder() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(if long_session() {
        "target/bench-align-long"
    } else {
        "target/bench-align"
    });
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A recorded session (`headless --fast`, seed 3) and the sound Kaspar played in it (`--wav`), made once.
fn session(dir: &Path) -> Vec<f32> {
    let wav = dir.join("kaspar.wav");
    if !wav.exists() || !dir.join("s.ron").exists() {
        let _ = std::fs::remove_file(dir.join("s.ron"));
        let _ = std::fs::remove_file(&wav);
        let mut headless = Command::new(env!("CARGO_BIN_EXE_kaspar-teach"));
        if long_session() {
            headless
                .arg("--config")
                .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/long-session.ron"));
        }
        let out = headless
            .args([
                "headless",
                "--fast",
                "--seed",
                "3",
                "--out",
                "s.ron",
                "--wav",
                "kaspar.wav",
            ])
            .current_dir(dir)
            .output()
            .unwrap();
        assert!(out.status.success(), "{out:?}");
    }
    let bytes = std::fs::read(&wav).unwrap();
    let kaspar: Vec<f32> = bytes[44..]
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    kaspar_teach::audio::resample(&kaspar, kaspar_teach::audio::RATE, RATE)
}

/// The generator of the room's noise (the same every run).
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-12), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// Writes `seconds` of 16-bit mono WAV at 48 kHz to `path`, piece by piece: noise as loud as Kaspar's
/// sound, and Kaspar's sound from `at` seconds on. Kept when it is there already with its length.
fn room(path: &Path, kaspar: &[f32], seconds: u64, at: f64) {
    let n = seconds * u64::from(RATE);
    let data = n * 2;
    if std::fs::metadata(path).is_ok_and(|m| m.len() == 44 + data) {
        return;
    }
    let power = (kaspar.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>()
        / kaspar.len().max(1) as f64)
        .sqrt();
    let scale = 0.25 / (power.max(1e-6) * 4.0);
    let part = path.with_extension("part");
    let mut out = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&part).unwrap());
    let riff = u32::try_from(36 + data).expect("the WAV fits its 4 GB header");
    out.write_all(b"RIFF").unwrap();
    out.write_all(&riff.to_le_bytes()).unwrap();
    out.write_all(b"WAVEfmt ").unwrap();
    out.write_all(&16u32.to_le_bytes()).unwrap();
    out.write_all(&1u16.to_le_bytes()).unwrap();
    out.write_all(&1u16.to_le_bytes()).unwrap();
    out.write_all(&RATE.to_le_bytes()).unwrap();
    out.write_all(&(RATE * 2).to_le_bytes()).unwrap();
    out.write_all(&2u16.to_le_bytes()).unwrap();
    out.write_all(&16u16.to_le_bytes()).unwrap();
    out.write_all(b"data").unwrap();
    out.write_all(&((data) as u32).to_le_bytes()).unwrap();
    let start = (at * f64::from(RATE)).round() as u64;
    let mut rng = Lcg(7);
    for i in 0..n {
        let k = i
            .checked_sub(start)
            .and_then(|k| kaspar.get(k as usize))
            .map_or(0.0, |v| f64::from(*v));
        let v = (k + rng.gauss() * power) * scale;
        let v = (v * 32_767.0).round().clamp(-32_768.0, 32_767.0) as i16;
        out.write_all(&v.to_le_bytes()).unwrap();
    }
    out.into_inner().unwrap().sync_all().unwrap();
    std::fs::rename(&part, path).unwrap();
}

/// The peak resident memory of process `pid` so far (`VmHWM`, KiB): its own, counted from its exec.
fn high_water_kib(pid: u32) -> Option<i64> {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()?
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// One `media align` run: its wall time, its peak resident memory in KiB, and the offset it printed. The
/// peak is the process's own high-water mark, read from `/proc` every 2 ms while it runs (its value just
/// before it exits): the kernel's `ru_maxrss` of a child, read here with `wait4`, gave twice what the same
/// run gives under `/usr/bin/time` or Python's `os.wait4` for a long session.
fn align_once(dir: &Path, media: &str) -> (Duration, i64, f64) {
    let t = Instant::now();
    let mut child = Command::new(program())
        .args(["media", "align", "s.ron", media, "--json", "--force"])
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut peak = 0;
    let status = loop {
        // read before the exit is looked for: a process that ended has no memory left to show
        if let Some(kib) = high_water_kib(child.id()) {
            peak = peak.max(kib);
        }
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let wall = t.elapsed();
    let mut stdout = String::new();
    std::io::Read::read_to_string(&mut child.stdout.take().unwrap(), &mut stdout).unwrap();
    assert!(status.success(), "media align {media}: {status}");
    let json: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let offset = json["offset_s"].as_f64().unwrap();
    (wall, peak, offset)
}

fn hours() -> Vec<u64> {
    std::env::var("KASPAR_ALIGN_HOURS").ok().map_or_else(
        || vec![1, 8],
        |h| h.split(',').filter_map(|x| x.trim().parse().ok()).collect(),
    )
}

fn long_files(c: &mut Criterion) {
    let dir = folder();
    let kaspar = session(&dir);
    if !measuring() {
        // once, as a test: a 3-minute file with the session a minute in
        let seconds = 60 + (kaspar.len() as u64).div_ceil(u64::from(RATE)) + 30;
        room(&dir.join("room-test.wav"), &kaspar, seconds, 60.0);
        let (_, _, offset) = align_once(&dir, "room-test.wav");
        assert!((offset - 60.0).abs() < 0.01, "offset {offset}, not 60 s");
        return;
    }
    let hours = hours();
    for h in &hours {
        room(&dir.join(format!("room-{h}h.wav")), &kaspar, h * 3600, AT_S);
    }
    // the session's sound let go before any run: a child's peak memory counts the pages it shares with
    // this process between its fork and its exec
    let session_s = kaspar.len() as f64 / f64::from(RATE);
    drop(kaspar);
    let mut group = c.benchmark_group("media align");
    group.sampling_mode(SamplingMode::Flat);
    group.sample_size(10);
    for h in hours {
        let name = format!("room-{h}h.wav");
        group.measurement_time(Duration::from_secs(h * 60));
        group.bench_function(format!("{h} h, 48 kHz WAV"), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let (wall, rss, offset) = align_once(&dir, &name);
                    total += wall;
                    eprintln!(
                        "{name}: {:.2} s, peak RSS {:.1} MB, offset {offset:.4} s (true {AT_S} s), session {session_s:.0} s",
                        wall.as_secs_f64(),
                        rss as f64 / 1024.0,
                    );
                    assert!((offset - AT_S).abs() < 0.01, "offset {offset}");
                }
                total
            });
        });
    }
    group.finish();
}

criterion_group!(benches, long_files);
criterion_main!(benches);
