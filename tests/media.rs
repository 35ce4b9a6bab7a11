//! Lining a separate camera's file up with a recorded session by Kaspar's own sound: media files are built
//! from a session's sound delayed by known offsets, at 44.1 and 48 kHz, with room noise at 0 dB SNR and a
//! second voice talking over it, as WAV and as Matroska with a video track (made by GStreamer), and
//! `media align` must find each offset within 10 ms; unrelated sound is refused as too weak; hostile media
//! gets a clear message and exit 2.

mod common;

use std::path::{Path, PathBuf};

use common::{bin, run, stdout};
use gstreamer::prelude::*;

/// Mono float samples of a 32-bit float WAV file as `--wav` writes it.
fn read_float_wav(path: &Path) -> Vec<f32> {
    let bytes = std::fs::read(path).unwrap();
    bytes[44..]
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

/// Writes 16-bit PCM mono WAV at `rate`.
fn write_pcm_wav(path: &Path, samples: &[f32], rate: u32) {
    let mut out = Vec::with_capacity(44 + samples.len() * 2);
    let data = (samples.len() * 2) as u32;
    out.extend_from_slice(b"RIFF");
    out.extend_from_slice(&(36 + data).to_le_bytes());
    out.extend_from_slice(b"WAVEfmt ");
    out.extend_from_slice(&16u32.to_le_bytes());
    out.extend_from_slice(&1u16.to_le_bytes());
    out.extend_from_slice(&1u16.to_le_bytes());
    out.extend_from_slice(&rate.to_le_bytes());
    out.extend_from_slice(&(rate * 2).to_le_bytes());
    out.extend_from_slice(&2u16.to_le_bytes());
    out.extend_from_slice(&16u16.to_le_bytes());
    out.extend_from_slice(b"data");
    out.extend_from_slice(&data.to_le_bytes());
    let peak = samples.iter().fold(0.0f32, |m, s| m.max(s.abs())).max(1e-6);
    for s in samples {
        let v = (s / peak * 30_000.0).round() as i16;
        out.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(path, out).unwrap();
}

/// A small deterministic generator (the test's own, so that the noise is the same every run).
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

/// Another talker: syllables of a few hundred milliseconds on a wandering pitch with its harmonics, at
/// speech rate, at `rate`.
fn second_voice(n: usize, rate: u32, rng: &mut Lcg) -> Vec<f32> {
    let mut out = vec![0.0f32; n];
    let mut t = 0usize;
    let r = f64::from(rate);
    while t < n {
        let len = (r * (0.12 + 0.3 * rng.uniform())) as usize;
        let pitch = 110.0 + 120.0 * rng.uniform();
        for (i, out) in out.iter_mut().enumerate().take((t + len).min(n)).skip(t) {
            let x = (i - t) as f64 / len as f64;
            let shape = (std::f64::consts::PI * x).sin();
            let ph = std::f64::consts::TAU * pitch * i as f64 / r;
            let v: f64 = (1..8)
                .map(|h| (ph * f64::from(h)).sin() / f64::from(h))
                .sum();
            *out = (shape * v) as f32;
        }
        t += len + (r * (0.05 + 0.25 * rng.uniform())) as usize;
    }
    out
}

fn power(x: &[f32]) -> f64 {
    x.iter().map(|v| f64::from(*v) * f64::from(*v)).sum::<f64>() / x.len().max(1) as f64
}

/// The session's sound at `rate`, starting `offset` seconds into the file, with room noise and a second
/// voice each as loud as Kaspar's sound (0 dB), and a few seconds of room after it.
fn media_samples(kaspar: &[f32], rate: u32, offset: f64, seed: u64) -> Vec<f32> {
    let moved = kaspar_teach::audio::resample(kaspar, kaspar_teach::audio::RATE, rate);
    let pad = (offset * f64::from(rate)).round() as usize;
    let n = pad + moved.len() + 3 * rate as usize;
    let mut rng = Lcg(seed);
    let p = power(&moved).sqrt();
    let mut voice = second_voice(n, rate, &mut rng);
    let scale = (p / power(&voice).sqrt()) as f32;
    for v in &mut voice {
        *v *= scale;
    }
    (0..n)
        .map(|i| {
            let k = if i >= pad {
                moved.get(i - pad).copied().unwrap_or(0.0)
            } else {
                0.0
            };
            k + (rng.gauss() * p) as f32 + voice[i]
        })
        .collect()
}

/// The WAV at `wav` as Matroska with Vorbis sound and a VP8 picture (GStreamer's free plugins).
fn to_mkv(wav: &Path, mkv: &Path, seconds: f64) {
    gstreamer::init().unwrap();
    let frames = (seconds * 5.0).ceil() as u64 + 5;
    let description = format!(
        "filesrc location={} ! wavparse ! audioconvert ! vorbisenc ! queue ! matroskamux name=mux ! \
         filesink location={} videotestsrc num-buffers={frames} ! \
         video/x-raw,width=160,height=120,framerate=5/1 ! vp8enc deadline=1 ! queue ! mux.",
        wav.display(),
        mkv.display()
    );
    let pipeline = gstreamer::parse::launch(&description).unwrap();
    pipeline.set_state(gstreamer::State::Playing).unwrap();
    let bus = pipeline.bus().unwrap();
    for msg in bus.iter_timed(gstreamer::ClockTime::from_seconds(120)) {
        match msg.view() {
            gstreamer::MessageView::Eos(_) => break,
            gstreamer::MessageView::Error(e) => panic!("encoding failed: {}", e.error()),
            _ => {}
        }
    }
    pipeline.set_state(gstreamer::State::Null).unwrap();
    assert!(std::fs::metadata(mkv).unwrap().len() > 1000);
}

/// A recorded session and what Kaspar played in it (`--wav`).
fn session(dir: &Path) -> (PathBuf, Vec<f32>) {
    run(
        &[
            "headless",
            "--fast",
            "--seed",
            "3",
            "--out",
            "s.ron",
            "--wav",
            "kaspar.wav",
        ],
        dir,
    );
    (dir.join("s.ron"), read_float_wav(&dir.join("kaspar.wav")))
}

fn aligned(dir: &Path, media: &str) -> serde_json::Value {
    let out = run(
        &["media", "align", "s.ron", media, "--json", "--force"],
        dir,
    );
    serde_json::from_str(stdout(&out).trim()).unwrap()
}

#[test]
fn media_align_finds_the_offset_within_10_ms_through_noise_and_a_second_voice_in_wav_and_mkv() {
    let _alone = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, kaspar) = session(d);
    assert!(kaspar.len() > 44_100 * 30, "a session of some length");
    let mut seed = 1;
    for offset in [0.8, 3.217, 61.5] {
        for rate in [44_100u32, 48_000] {
            seed += 1;
            let samples = media_samples(&kaspar, rate, offset, seed);
            let wav = format!("room-{offset}-{rate}.wav");
            write_pcm_wav(&d.join(&wav), &samples, rate);
            let mut files = vec![wav.clone()];
            // one container with a picture for each offset
            if rate == 48_000 {
                let mkv = format!("room-{offset}.mkv");
                to_mkv(
                    &d.join(&wav),
                    &d.join(&mkv),
                    samples.len() as f64 / f64::from(rate),
                );
                files.push(mkv);
            }
            for f in files {
                let got = aligned(d, &f);
                let found = got["offset_s"].as_f64().unwrap();
                assert!(
                    (found - offset).abs() <= 0.010,
                    "{f}: found {found} s for {offset} s ({got})"
                );
                assert_eq!(got["method"], "audio");
                assert_eq!(got["file"], f);
                let side = std::fs::read_to_string(d.join("s.media.ron")).unwrap();
                let link: kaspar_teach::timeline::media::MediaLink = ron::from_str(&side).unwrap();
                assert_eq!(link.offset_s, found);
            }
        }
    }
}

#[test]
fn unrelated_sound_is_refused_as_too_weak_and_the_side_file_is_never_overwritten_unasked() {
    let _alone = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    session(d);
    let mut rng = Lcg(5);
    let talk = second_voice(48_000 * 120, 48_000, &mut rng);
    write_pcm_wav(&d.join("other.wav"), &talk, 48_000);
    let out = bin()
        .args(["media", "align", "s.ron", "other.wav"])
        .current_dir(d)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("too weak to trust (confidence"), "{err}");
    assert!(!d.join("s.media.ron").exists());
    // by hand
    run(
        &["media", "align", "s.ron", "other.wav", "--offset", "-1.5"],
        d,
    );
    let side = std::fs::read_to_string(d.join("s.media.ron")).unwrap();
    assert!(
        side.contains("offset_s:-1.5") && side.contains("\"manual\""),
        "{side}"
    );
    let out = bin()
        .args(["media", "align", "s.ron", "other.wav", "--offset", "2"])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("add --force"));
    assert_eq!(
        std::fs::read_to_string(d.join("s.media.ron")).unwrap(),
        side
    );
    // a negative infinity is a number refused as such, not a flag; a huge one is said briefly
    for (bad, says) in [
        ("-inf", "--offset -inf: a finite"),
        ("-1e308", "--offset -1e308: a finite"),
    ] {
        let out = bin()
            .args([
                "media",
                "align",
                "s.ron",
                "other.wav",
                "--force",
                "--offset",
                bad,
            ])
            .current_dir(d)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(says), "{bad}: {err}");
    }
}

#[test]
fn hostile_media_gets_a_clear_message_and_exit_2() {
    let _alone = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    session(d);
    std::fs::write(d.join("empty.mkv"), b"").unwrap();
    std::fs::write(
        d.join("notes.mkv"),
        "this is a text file, not a video\n".repeat(100),
    )
    .unwrap();
    let sparse = std::fs::File::create(d.join("sparse.mkv")).unwrap();
    sparse.set_len(10 * 1024 * 1024 * 1024).unwrap();
    drop(sparse);
    // a video without sound
    gstreamer::init().unwrap();
    let silent = d.join("silent.mkv");
    let pipeline = gstreamer::parse::launch(&format!(
        "videotestsrc num-buffers=20 ! video/x-raw,width=160,height=120,framerate=5/1 ! vp8enc ! \
         matroskamux ! filesink location={}",
        silent.display()
    ))
    .unwrap();
    pipeline.set_state(gstreamer::State::Playing).unwrap();
    for msg in pipeline
        .bus()
        .unwrap()
        .iter_timed(gstreamer::ClockTime::from_seconds(60))
    {
        if matches!(
            msg.view(),
            gstreamer::MessageView::Eos(_) | gstreamer::MessageView::Error(_)
        ) {
            break;
        }
    }
    pipeline.set_state(gstreamer::State::Null).unwrap();
    for (file, says) in [
        ("empty.mkv", "empty"),
        ("notes.mkv", "cannot decode"),
        ("sparse.mkv", "cannot decode"),
        ("silent.mkv", "no sound"),
        ("missing.mkv", "no such media file"),
        ("s.ron", "the recording itself"),
    ] {
        let out = bin()
            .args(["media", "align", "s.ron", file])
            .current_dir(d)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains(says), "{file}: {err}");
        assert!(!err.contains("panicked"), "{file}: {err}");
    }
    assert!(!d.join("s.media.ron").exists());
    // a file that is no recording
    let out = bin()
        .args(["media", "align", "kaspar.wav", "silent.mkv"])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// What a session played, rendered again from its timeline alone, is the track its `--wav` wrote: the
/// reference `media align` lines a camera's sound up with.
#[test]
fn the_sound_rendered_from_a_timeline_is_the_sessions_own_wav() {
    let _alone = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let (path, wav) = session(dir.path());
    let rec = kaspar_teach::timeline::read_timeline(&path).unwrap();
    let (tape, warnings) = kaspar_teach::audio::tape_of(&rec);
    assert!(warnings.is_empty(), "{warnings:?}");
    let rendered = tape.render(kaspar_teach::audio::length_of(&rec, &tape));
    let n = wav.len().min(rendered.len());
    assert!(
        n + 44_100 > wav.len(),
        "{} against {}",
        rendered.len(),
        wav.len()
    );
    let loud = wav[..n].iter().filter(|s| s.abs() > 0.01).count();
    assert!(loud > 44_100, "the session spoke");
    // the timeline keeps microseconds, the session its clock's nanoseconds: a clip may land one sample
    // (23 us) apart, never more
    let off = (1..n - 1)
        .filter(|&i| (0..3).all(|k| (wav[i] - rendered[i + k - 1]).abs() > 1e-4))
        .count();
    assert!(
        off * 1000 < n,
        "{off} of {n} samples differ by more than a sample's shift"
    );
}

/// The test camera records the session's clock into every frame: the file lasts as long as the recording,
/// the picture at a media time shows the session time that the recorded mapping gives (within one frame
/// period), and a copy cut off mid-recording (what a kill leaves) still shows its frames up to the cut.
#[test]
fn the_test_camera_records_the_session_clock_that_the_mapping_gives_and_a_cut_file_still_plays() {
    let _alone = one_at_a_time();
    use kaspar_teach::media::clock_picture;
    use kaspar_teach::media::frames::FrameReader;
    use kaspar_teach::media::record::{MediaRecorder, RecordOptions};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.video.mkv");
    let origin = std::time::Instant::now();
    // the session started 12.5 s before the camera
    let clock =
        std::sync::Arc::new(move || origin.elapsed() + std::time::Duration::from_millis(12_500));
    let opts = RecordOptions::default();
    let clock: kaspar_teach::media::record::SessionClock = clock;
    let rec = MediaRecorder::start(&path, &opts, &clock, &Default::default()).unwrap();
    let zero = rec.session_us_at_media_zero();
    assert!((12_400_000..13_500_000).contains(&zero), "{zero}");
    std::thread::sleep(std::time::Duration::from_millis(2500));
    let cut = dir.path().join("cut.mkv");
    std::fs::copy(&path, &cut).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    rec.stop().unwrap();
    use std::os::unix::fs::PermissionsExt;
    assert_eq!(
        std::fs::metadata(&path).unwrap().permissions().mode() & 0o777,
        0o600
    );
    let reader = FrameReader::open(&path, opts.width, opts.height).unwrap();
    let duration = reader
        .duration()
        .expect("a finished file says its duration");
    assert!((duration.as_secs_f64() - 4.0).abs() < 0.5, "{duration:?}");
    let period_ms = 1000 / u64::from(opts.fps);
    for t in [0.5, 1.25, 2.0, 3.1, 3.7] {
        let frame = reader
            .frame_at(std::time::Duration::from_secs_f64(t))
            .unwrap();
        let drawn = clock_picture::read(&frame.rgb, frame.width, frame.height)
            .unwrap_or_else(|| panic!("no clock in the frame at {t} s"));
        let expected = (zero / 1000) + (frame.pts.as_millis() as u64);
        assert!(
            drawn.abs_diff(expected) <= period_ms + 5,
            "at {t} s: drawn {drawn} ms, the mapping gives {expected} ms"
        );
        assert!(
            (frame.pts.as_secs_f64() - t).abs() < 0.1,
            "{:?} for {t}",
            frame.pts
        );
    }
    // the pictures are all there: one every period, none missing
    let pts = video_time_stamps(&path);
    let expected = duration.as_secs_f64() * f64::from(opts.fps);
    assert!(
        pts.len() as f64 >= expected * 0.97,
        "{} pictures in {duration:?} at {} a second",
        pts.len(),
        opts.fps
    );
    let longest = pts
        .windows(2)
        .map(|w| w[1].saturating_sub(w[0]))
        .max()
        .unwrap();
    assert!(
        longest < std::time::Duration::from_secs(2) / opts.fps,
        "a gap of {longest:?} between two pictures"
    );
    // the copy taken mid-way plays up to where it was cut
    let reader = FrameReader::open(&cut, opts.width, opts.height).unwrap();
    let frame = reader
        .frame_at(std::time::Duration::from_secs_f64(1.5))
        .unwrap();
    assert!(clock_picture::read(&frame.rgb, frame.width, frame.height).is_some());
}

/// The time stamps of every picture in a recording, in order, as its container holds them.
fn video_time_stamps(path: &Path) -> Vec<std::time::Duration> {
    track_time_stamps(path, "video/x-vp8")
}

/// The time stamps of every packet of a recording's track of `caps`, in order.
fn track_time_stamps(path: &Path, caps: &str) -> Vec<std::time::Duration> {
    use gstreamer as gst;
    use gstreamer::prelude::*;
    gst::init().unwrap();
    let pipeline = gst::parse::launch(&format!(
        "filesrc location=\"{}\" ! matroskademux ! {caps} ! appsink name=sink sync=false",
        path.display()
    ))
    .unwrap()
    .downcast::<gst::Pipeline>()
    .unwrap();
    let sink = pipeline
        .by_name("sink")
        .unwrap()
        .downcast::<gstreamer_app::AppSink>()
        .unwrap();
    pipeline.set_state(gst::State::Playing).unwrap();
    let mut all = Vec::new();
    while let Ok(sample) = sink.pull_sample() {
        if let Some(p) = sample.buffer().and_then(gst::BufferRef::pts) {
            all.push(std::time::Duration::from_nanos(p.nseconds()));
        }
    }
    pipeline.set_state(gst::State::Null).unwrap();
    all.sort();
    all
}

/// A microphone pulled out while the room is recorded ends the sound there, is told once (to the sound's
/// watcher, not as the recording's loss), and the picture goes on to the end: the file's pictures run to the
/// stop, its sound to the moment the microphone went.
#[test]
fn a_microphone_pulled_out_ends_the_sound_and_the_picture_goes_on_to_the_end() {
    let _alone = one_at_a_time();
    use kaspar_teach::media::record::{MediaRecorder, RecordOptions, Watchers};
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.video.mkv");
    let origin = std::time::Instant::now();
    let clock: kaspar_teach::media::record::SessionClock = Arc::new(move || origin.elapsed());
    let lost = Arc::new(parking_lot::Mutex::new(Vec::<String>::new()));
    let failed = Arc::new(parking_lot::Mutex::new(Vec::<String>::new()));
    let unplug = Arc::new(AtomicBool::new(false));
    let watchers = Watchers {
        sound_lost: Some({
            let lost = lost.clone();
            Arc::new(move |why: String| lost.lock().push(why))
        }),
        failed: Some({
            let failed = failed.clone();
            Arc::new(move |why: String| failed.lock().push(why))
        }),
        unplug_microphone: Some(unplug.clone()),
        ..Default::default()
    };
    let rec = MediaRecorder::start(&path, &RecordOptions::default(), &clock, &watchers).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    unplug.store(true, std::sync::atomic::Ordering::SeqCst);
    std::thread::sleep(std::time::Duration::from_secs(3));
    rec.stop().unwrap();
    assert_eq!(lost.lock().len(), 1, "{:?}", lost.lock());
    assert!(lost.lock()[0].contains("pulled out"), "{:?}", lost.lock());
    assert!(failed.lock().is_empty(), "{:?}", failed.lock());
    let pictures = video_time_stamps(&path);
    let sound = track_time_stamps(&path, "audio/x-opus");
    let last_picture = pictures.last().copied().unwrap_or_default().as_secs_f64();
    let last_sound = sound.last().copied().unwrap_or_default().as_secs_f64();
    assert!(
        last_picture > 4.0,
        "the pictures end at {last_picture:.2} s, the stop came at 4.5 s"
    );
    assert!(
        last_sound > 1.0 && last_sound < 2.5,
        "the sound ends at {last_sound:.2} s, the microphone went at 1.5 s"
    );
}

/// The cores a thread of this process may run on, from `/proc`, by the thread's name.
fn threads_and_their_cores() -> Vec<(String, Vec<usize>)> {
    let mut all = Vec::new();
    for task in std::fs::read_dir("/proc/self/task").unwrap().flatten() {
        let name = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
        let status = std::fs::read_to_string(task.path().join("status")).unwrap_or_default();
        if let Some(cores) = allowed_cores(&status) {
            all.push((name.trim().to_string(), cores));
        }
    }
    all
}

/// The cores of a `/proc/…/status`'s `Cpus_allowed_list`.
fn allowed_cores(status: &str) -> Option<Vec<usize>> {
    let list = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))?;
    let mut cores = Vec::new();
    for part in list.trim().split(',') {
        let (a, b) = part.split_once('-').unwrap_or((part, part));
        cores.extend(a.parse::<usize>().unwrap()..=b.parse::<usize>().unwrap());
    }
    Some(cores)
}

/// The cores the calling thread may run on, read from its own `/proc/thread-self` (not found by a name).
fn this_threads_cores() -> Vec<usize> {
    allowed_cores(&std::fs::read_to_string("/proc/thread-self/status").unwrap()).unwrap()
}

/// The recording's threads (the test picture's, GStreamer's streaming threads and the encoders they start)
/// stay off the first core the process may use, so a press always finds a core the encoders do not hold;
/// the session's threads keep every core. On a machine with one core nothing changes.
#[test]
fn the_recordings_threads_keep_off_the_first_core_and_the_sessions_keep_every_core() {
    let _alone = one_at_a_time();
    use kaspar_teach::media::record::{MediaRecorder, RecordOptions, SessionClock};
    let before = threads_and_their_cores();
    let mine: Vec<usize> = before
        .iter()
        .map(|(_, c)| c.clone())
        .max_by_key(Vec::len)
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let origin = std::time::Instant::now();
    let clock: SessionClock = std::sync::Arc::new(move || origin.elapsed());
    let rec = MediaRecorder::start(
        &dir.path().join("s.video.mkv"),
        &RecordOptions::default(),
        &clock,
        &Default::default(),
    )
    .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(800));
    let during = threads_and_their_cores();
    let this = this_threads_cores();
    rec.stop().unwrap();
    let new: Vec<&(String, Vec<usize>)> = during
        .iter()
        .filter(|(name, _)| !before.iter().any(|(n, _)| n == name))
        .collect();
    let camera = new
        .iter()
        .find(|(n, _)| n == "test-camera")
        .unwrap_or_else(|| panic!("no test-camera thread among {new:?}"));
    let streaming: Vec<&(String, Vec<usize>)> = new
        .iter()
        .copied()
        .filter(|(n, _)| n.contains(':'))
        .collect();
    assert!(
        streaming.len() >= 2,
        "GStreamer's streaming threads: {new:?}"
    );
    if mine.len() < 2 {
        assert!(new.iter().all(|(_, c)| *c == mine), "{new:?}");
        return;
    }
    for (name, cores) in streaming.iter().copied().chain([*camera]) {
        assert!(
            !cores.contains(&mine[0])
                && cores.iter().all(|c| mine.contains(c))
                && !cores.is_empty(),
            "{name} may run on {cores:?} (the process on {mine:?})"
        );
    }
    assert_eq!(this, mine, "the test's own thread keeps every core");
}

/// A paced `headless --camera test --microphone test` session records the room beside it: the video lasts as
/// long as the session (at its pace), the timeline's `MediaStarted` maps a press's session time onto the
/// frame showing it (its drawn clock that press's time within one frame period), `MediaEnded` comes before
/// `Ended`; killed with SIGKILL mid-session, the video still plays up to the kill; `--fast` is refused.
#[test]
fn a_paced_session_with_the_test_camera_records_frames_that_the_timeline_maps_onto_its_presses() {
    let _alone = one_at_a_time();
    use kaspar_teach::media::clock_picture;
    use kaspar_teach::media::frames::FrameReader;
    use kaspar_teach::timeline::{EventKind, read_timeline};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let speed = 20.0;
    run(
        &[
            "headless",
            "--speed",
            "20",
            "--seed",
            "3",
            "--camera",
            "test",
            "--microphone",
            "test",
            "--out",
            "s.ron",
        ],
        d,
    );
    let rec = read_timeline(&d.join("s.ron")).unwrap();
    let kinds: Vec<&EventKind> = rec.events.iter().map(|e| &e.kind).collect();
    let (file, zero_us, recorded_speed) = kinds
        .iter()
        .find_map(|k| match k {
            EventKind::MediaStarted {
                file,
                session_us_at_media_zero,
                speed,
            } => Some((file.clone(), *session_us_at_media_zero, *speed)),
            _ => None,
        })
        .expect("MediaStarted");
    assert_eq!(file, "s.video.mkv");
    assert_eq!(recorded_speed, speed);
    let ended = kinds
        .iter()
        .position(|k| matches!(k, EventKind::MediaEnded { .. }))
        .expect("MediaEnded");
    assert!(
        matches!(kinds[ended + 1..], [EventKind::Ended { .. }]),
        "{:?}",
        &kinds[ended..]
    );
    let video = d.join(&file);
    let reader = FrameReader::open(&video, 640, 480).unwrap();
    let session_s = rec.events.last().unwrap().t_us as f64 / 1e6;
    let expected = (session_s - zero_us as f64 / 1e6) / speed;
    let duration = reader.duration().unwrap().as_secs_f64();
    assert!(
        (duration - expected).abs() < 0.5,
        "{duration} s of video for {expected} s"
    );
    let presses: Vec<u64> = rec
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Feedback { accepted: true, .. }))
        .map(|e| e.t_us)
        .collect();
    assert!(presses.len() >= 5);
    // one frame period of the video, in session time (and up to a tenth of one more: the picture's thread
    // may draw a frame a little late, which makes the frame before it last that much longer)
    let period_ms = (1000.0 / 15.0 * speed * 1.1) as u64 + 1;
    for &t in presses.iter().step_by(presses.len() / 5).take(5) {
        let media = (t.saturating_sub(zero_us)) as f64 / 1e6 / speed;
        let frame = reader
            .frame_at(std::time::Duration::from_secs_f64(media))
            .unwrap();
        let drawn = clock_picture::read(&frame.rgb, frame.width, frame.height).expect("a clock");
        assert!(
            drawn.abs_diff(t / 1000) <= period_ms,
            "the press at {} ms shows {drawn} ms",
            t / 1000
        );
    }
    // killed mid-session: the video plays up to the kill
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_kaspar-teach"))
        .args([
            "headless", "--speed", "5", "--seed", "4", "--camera", "test", "--out", "k.ron",
        ])
        .current_dir(d)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(4));
    child.kill().unwrap();
    child.wait().unwrap();
    let reader = FrameReader::open(&d.join("k.video.mkv"), 640, 480).unwrap();
    let frame = reader.frame_at(std::time::Duration::from_secs(2)).unwrap();
    assert!(clock_picture::read(&frame.rgb, frame.width, frame.height).is_some());
    let out = bin()
        .args(["headless", "--fast", "--camera", "test"])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// A signal mid-session ends the video as the session's end does: `MediaEnded` just before `Ended`, and the
/// video as long as the session up to the signal (it used to lose the last seconds in the file sink's buffer
/// and the encoder, with no `MediaEnded`).
#[test]
fn sigterm_mid_session_finishes_the_video_to_the_signal_and_records_its_end() {
    let _alone = one_at_a_time();
    use kaspar_teach::media::frames::FrameReader;
    use kaspar_teach::timeline::{EventKind, read_timeline};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_kaspar-teach"))
        .args([
            "headless",
            "--speed",
            "5",
            "--seed",
            "4",
            "--camera",
            "test",
            "--microphone",
            "test",
            "--out",
            "t.ron",
        ])
        .current_dir(d)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(5));
    common::signal(&child, nix::sys::signal::Signal::SIGTERM).unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(128 + 15));
    let rec = read_timeline(&d.join("t.ron")).unwrap();
    let kinds: Vec<&EventKind> = rec.events.iter().map(|e| &e.kind).collect();
    let ended = kinds
        .iter()
        .position(|k| matches!(k, EventKind::MediaEnded { .. }))
        .expect("MediaEnded after a signal");
    assert!(
        matches!(kinds[ended + 1..], [EventKind::Ended { reason, .. }] if reason == "terminated"),
        "{:?}",
        &kinds[ended..]
    );
    let zero_us = kinds
        .iter()
        .find_map(|k| match k {
            EventKind::MediaStarted {
                session_us_at_media_zero,
                ..
            } => Some(*session_us_at_media_zero),
            _ => None,
        })
        .unwrap();
    let session_s = rec.events.last().unwrap().t_us as f64 / 1e6;
    let expected = (session_s - zero_us as f64 / 1e6) / 5.0;
    let duration = FrameReader::open(&d.join("t.video.mkv"), 640, 480)
        .unwrap()
        .duration()
        .unwrap()
        .as_secs_f64();
    assert!(
        (duration - expected).abs() < 0.5,
        "{duration} s of video for {expected} s of session up to the signal"
    );
}

/// A disk nearly full stops the video (finished, playable, `MediaEnded`) and keeps the rest of the disk for
/// the session's own recording, which goes on to its normal end; a disk without room for a video does not
/// start one.
#[test]
fn a_disk_nearly_full_stops_the_video_and_the_session_goes_on_to_its_end() {
    let _alone = one_at_a_time();
    use kaspar_teach::media::frames::FrameReader;
    use kaspar_teach::run::camera::{CameraState, room_for_video};
    use kaspar_teach::run::live::{LiveHandle, LiveOptions};
    use kaspar_teach::timeline::{EndReason, EventKind, read_timeline};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let e = room_for_video(d, u64::MAX / 4).unwrap_err();
    assert!(e.contains("free on the disk of"), "{e}");
    room_for_video(d, 0).unwrap();

    let robot = kaspar_teach::run::headless::RobotOptions {
        choice: kaspar_teach::run::headless::RobotChoice::None,
        ..Default::default()
    };
    let opts = LiveOptions {
        seed: Some(3),
        out: Some(d.join("full.ron")),
        speed: 5.0,
        media: Some(kaspar_teach::media::record::RecordOptions {
            microphone: None,
            ..Default::default()
        }),
        ..common::live_options(d, robot)
    };
    let live = LiveHandle::start(opts, Box::new(|| {})).unwrap();
    let camera = live.camera().unwrap().clone();
    assert_eq!(camera.state(), CameraState::Recording);
    std::thread::sleep(std::time::Duration::from_secs(2));
    camera.fill_disk_for_test();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while !matches!(camera.state(), CameraState::Lost(ref why) if why.contains("nearly full")) {
        assert!(std::time::Instant::now() < deadline, "{:?}", camera.state());
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    // the session goes on: its next guesses come after the video stopped
    let trials = live.snapshot().total_trials;
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while live.snapshot().entropy_history.len() <= trials as usize + 1 {
        assert!(std::time::Instant::now() < deadline, "the session stalled");
        live.send(kaspar_teach::session::Command::Game(
            kaspar_teach::game::Input::Feedback {
                value: kaspar_teach::game::Feedback::Red,
                source: kaspar_teach::game::FeedbackSource::Window,
            },
        ));
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    let path = live.timeline().to_path_buf();
    live.close(EndReason::Normal, "the test's end");
    let rec = read_timeline(&path).unwrap();
    let kinds: Vec<&EventKind> = rec.events.iter().map(|e| &e.kind).collect();
    let warned = kinds
        .iter()
        .position(
            |k| matches!(k, EventKind::MediaWarning { message } if message.contains("nearly full")),
        )
        .expect("the disk's warning");
    let media_ended = kinds
        .iter()
        .position(|k| matches!(k, EventKind::MediaEnded { .. }))
        .expect("MediaEnded");
    assert!(media_ended > warned);
    assert!(
        kinds[media_ended + 1..]
            .iter()
            .any(|k| matches!(k, EventKind::Feedback { accepted: true, .. })),
        "presses after the video stopped"
    );
    assert!(matches!(kinds.last(), Some(EventKind::Ended { reason, .. }) if reason == "normal"));
    let video = FrameReader::open(&d.join("full.video.mkv"), 640, 480).unwrap();
    assert!(video.duration().unwrap().as_secs_f64() > 0.2);
}

/// Found when tried as a hostile user: a few seconds cut from the session (which repeats its sentences)
/// are refused as too short rather than placed at a wrong copy; the recording's side files, a folder and a
/// session that played no sound are refused before anything is decoded; the session's own video recorded at
/// another pace is said; a camera that cannot start leaves no empty video, records why, and the session
/// goes on; an existing video is never written over.
#[test]
fn what_cannot_be_aligned_or_recorded_is_said_and_nothing_is_left_behind() {
    let _alone = one_at_a_time();
    use kaspar_teach::timeline::{EventKind, read_timeline};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, kaspar) = session(d);
    let start = 75 * 44_100;
    write_pcm_wav(
        &d.join("excerpt.wav"),
        &kaspar[start..start + 3 * 44_100],
        44_100,
    );
    std::fs::write(d.join("s.notes.ron"), "").unwrap();
    std::fs::create_dir(d.join("folder.mkv")).unwrap();
    for (media, says) in [
        ("excerpt.wav", "at least 10 s are needed"),
        ("s.notes.ron", "a side file of the recording"),
        ("folder.mkv", "not a regular file"),
    ] {
        let out = bin()
            .args(["media", "align", "s.ron", media])
            .current_dir(d)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{media}: {err}");
        assert!(err.contains(says), "{media}: {err}");
    }
    run(
        &[
            "headless", "--fast", "--seed", "3", "--audio", "text", "--out", "t.ron",
        ],
        d,
    );
    let out = bin()
        .args(["media", "align", "t.ron", "kaspar.wav"])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("played no sound"));
    // the session's own video at 20 times live: one offset cannot say it
    run(
        &[
            "headless", "--speed", "20", "--seed", "3", "--camera", "test", "--out", "v.ron",
        ],
        d,
    );
    let out = bin()
        .args(["media", "align", "v.ron", "v.video.mkv"])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("paced at 20 times live"));
    // nor is an offset by hand put over the exact mapping the recording holds
    let out = bin()
        .args(["media", "align", "v.ron", "v.video.mkv", "--offset", "3"])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("the session's own video"));
    assert!(!d.join("v.media.ron").exists());
    // a camera that is not there: the session goes on, says why, leaves no empty video
    run(
        &[
            "headless",
            "--speed",
            "40",
            "--seed",
            "3",
            "--camera",
            "/dev/nonexistent-camera",
            "--microphone",
            "none",
            "--out",
            "c.ron",
        ],
        d,
    );
    assert!(!d.join("c.video.mkv").exists());
    let rec = read_timeline(&d.join("c.ron")).unwrap();
    assert!(
        rec.events
            .iter()
            .any(|e| matches!(&e.kind, EventKind::MediaWarning { message } if message.contains("not recorded")
                && message.contains("the camera /dev/nonexistent-camera") && message.contains("plugged in")))
    );
    assert!(rec.is_complete());
}

/// A new recording never starts where an earlier session's side files are (its media link, its video), nor
/// under a name its video could not follow; and no export is written over the media a session links.
#[test]
fn a_new_recording_never_starts_over_an_earlier_ones_side_files_nor_an_export_over_linked_media() {
    let _alone = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run(&["headless", "--fast", "--seed", "3", "--out", "t.ron"], d);
    std::fs::write(d.join("excerpt.wav"), b"a camcorder's file").unwrap();
    // an existing video is never written over: the session does not start over it
    std::fs::write(d.join("e.video.mkv"), b"kept").unwrap();
    let out = bin()
        .args([
            "headless", "--speed", "40", "--seed", "3", "--camera", "test", "--out", "e.ron",
        ])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("e.video.mkv is there already"));
    assert!(!d.join("e.ron").exists());
    assert_eq!(std::fs::read(d.join("e.video.mkv")).unwrap(), b"kept");
    // an earlier session's side file where a new one would record: refused, untouched, nothing made
    std::fs::write(d.join("w.media.ron"), "(file: \"old.mkv\")").unwrap();
    let out = bin()
        .args(["headless", "--fast", "--seed", "3", "--out", "w.ron"])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("w.media.ron is there already"));
    assert!(!d.join("w.ron").exists());
    assert_eq!(
        std::fs::read_to_string(d.join("w.media.ron")).unwrap(),
        "(file: \"old.mkv\")"
    );
    // a recording whose name is not UTF-8 text: its video could not follow it
    {
        use std::os::unix::ffi::OsStrExt;
        let name = std::ffi::OsStr::from_bytes(b"s\xe9.ron");
        let out = bin()
            .args(["headless", "--fast", "--seed", "3", "--out"])
            .arg(name)
            .current_dir(d)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&out.stderr).contains("must be UTF-8 text"));
        assert!(!d.join(name).exists());
    }
    // the media a session's side file links is an input: no export is written over it, not even with --force
    run(
        &["media", "align", "t.ron", "excerpt.wav", "--offset", "2"],
        d,
    );
    let before = std::fs::read(d.join("excerpt.wav")).unwrap();
    let out = bin()
        .args([
            "export",
            "t.ron",
            "--format",
            "eaf",
            "-o",
            "excerpt.wav",
            "--force",
        ])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("one of the inputs"));
    assert_eq!(std::fs::read(d.join("excerpt.wav")).unwrap(), before);
    // the room's own video beside the session, reached through a link of another name: an input too
    std::fs::write(d.join("t.video.mkv"), b"the room's video").unwrap();
    std::os::unix::fs::symlink("t.video.mkv", d.join("room.eaf")).unwrap();
    let out = bin()
        .args([
            "export", "t.ron", "--format", "eaf", "-o", "room.eaf", "--force",
        ])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("one of the inputs"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read(d.join("t.video.mkv")).unwrap(),
        b"the room's video"
    );
}

/// The tests of this file run one at a time: a recording starved by a sibling test's computation (aligning,
/// rendering, decoding) drops frames, which is a camera's behaviour on a machine too busy, not what these
/// tests check (the recording keeps to the cores the session's thread does not use, one of two here).
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static ONE: std::sync::Mutex<()> = std::sync::Mutex::new(());
    ONE.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// SIGTERM at many moments of a `--camera test` session's first half second (the video being created, its
/// pipeline starting): every run ends `terminated`, and leaves either no video at all or one that is not
/// empty and whose `MediaStarted` the timeline holds; never an empty, unplayable `X.video.mkv`.
#[test]
fn a_signal_as_the_video_starts_leaves_no_empty_video() {
    let _alone = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut videos = 0;
    for i in 0..16u64 {
        let name = format!("s{i}.ron");
        let mut child = bin()
            .args([
                "headless", "--speed", "20", "--camera", "test", "--out", &name,
            ])
            .current_dir(d)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(10 + i * 12));
        common::signal(&child, nix::sys::signal::Signal::SIGTERM).unwrap();
        let status = child.wait().unwrap();
        let timeline = d.join(&name);
        let video = d.join(format!("s{i}.video.mkv"));
        if !timeline.exists() {
            // ended before the recording was made: nothing of it anywhere
            assert!(!video.exists(), "{name}: a video without a recording");
            continue;
        }
        assert_eq!(status.code(), Some(143), "{name}");
        let text = std::fs::read_to_string(&timeline).unwrap();
        assert!(
            text.lines()
                .last()
                .unwrap()
                .contains("Ended(reason:\"terminated\""),
            "{name}: {text}"
        );
        if video.exists() {
            videos += 1;
            assert!(
                std::fs::metadata(&video).unwrap().len() > 0,
                "{name}: an empty video"
            );
            assert!(
                text.contains("kind:MediaStarted("),
                "{name}: a video the timeline does not name"
            );
        }
    }
    // the later moments reach a started video
    assert!(videos > 0, "no run reached its video");
}
