//! Kaspar's voice through the real session: the clips a scripted session plays, the WAV of it, lip-sync on
//! the simulated servos, a broken clip, and the stop button silencing speech.

// a test here is one scenario told from start to end: its length is the story's, not a function's
#![allow(clippy::too_many_lines, clippy::cognitive_complexity)]

use std::path::Path;
use std::process::Command as Process;
use std::time::Duration;

use kaspar_teach::audio::{ClipVoice, RATE, RecordingOutput};
use kaspar_teach::config::{Config, Utterance};
use kaspar_teach::robot::body::BodyConfig;
use kaspar_teach::robot::sim::SimKaspar;
use kaspar_teach::robot::{Robot, RobotBody, serial_opener};
use kaspar_teach::run::driver::{self, Script, ScriptAgent, VirtualClock};
use kaspar_teach::session::parts::TimingOnlyBody;
use kaspar_teach::session::{Command, Session};
use kaspar_teach::timeline::{Act, Event, EventKind, SharedRecorder, read_timeline};

fn table1() -> Script {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/table1.ron"),
    )
    .unwrap();
    Script::from_ron(&text).unwrap()
}

/// What Kaspar plays in the paper's Table 1, clip by clip, with the beep of each accepted press.
const TABLE1_CLIPS: &[&str] = &[
    "greeting",
    "no_idea",
    "question_pig",
    "beep",
    "red_reaction",
    "no_idea",
    "question_tiger",
    "beep",
    "green_reaction",
    "think_i_know",
    "question_tiger",
    "beep",
    "red_reaction",
    "no_idea",
    "question_elephant",
    "beep",
    "red_reaction",
    "not_sure",
    "question_dog",
    "beep",
    "red_reaction",
    "not_sure",
    "question_cat",
    "beep",
    "green_reaction",
    "think_i_know",
    "question_cat",
    "beep",
    "solved",
    "sound_cat",
    "farewell",
];

fn decode_wav(path: &Path) -> Vec<f32> {
    let file = std::fs::File::open(path).unwrap();
    rodio::Decoder::new(std::io::BufReader::new(file))
        .unwrap()
        .collect()
}

fn rms(s: &[f32]) -> f32 {
    if s.is_empty() {
        return 0.0;
    }
    (s.iter().map(|x| x * x).sum::<f32>() / s.len() as f32).sqrt()
}

fn at(us: u64) -> usize {
    (us as f64 * RATE as f64 / 1e6).round() as usize
}

#[test]
fn a_scripted_session_plays_its_clips_in_order_and_writes_a_wav_of_them() {
    let body = BodyConfig::kaspar_1c().unwrap();
    let sim = SimKaspar::start(&body, None).unwrap();
    let robot = Robot::connect(sim.body_on_ports(), serial_opener());
    let config = Config::default();
    let script = table1();
    let output = RecordingOutput::new();
    let tape = output.tape.clone();
    let recorder = SharedRecorder::default();
    let mut session = Session::new(
        config.clone(),
        1,
        Some(script.trials.len() as u32),
        Box::new(recorder.clone()),
        Box::new(RobotBody::new(robot)),
        Box::new(ClipVoice::load(&config, None, Box::new(output))),
    );
    let mut agent = ScriptAgent::new(&config, &script).unwrap();
    let mut clock = VirtualClock::default();
    driver::run(&mut session, &mut clock, &mut agent).unwrap();
    assert!(session.is_finished());
    let events = recorder.events();

    // the exact clips, in order, as the output received them
    let tape = tape.lock();
    assert_eq!(tape.keys(), TABLE1_CLIPS);
    // and as the timeline records them, each with its file and its begin and end
    let clips: Vec<(&str, &str, u64, u64)> = events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Clip {
                key,
                file,
                begin_us,
                end_us,
                ..
            } => Some((key.as_str(), file.as_str(), *begin_us, *end_us)),
            _ => None,
        })
        .collect();
    let spoken: Vec<&str> = TABLE1_CLIPS
        .iter()
        .copied()
        .filter(|k| *k != "beep")
        .collect();
    assert_eq!(clips.iter().map(|c| c.0).collect::<Vec<_>>(), spoken);
    for (key, file, begin, end) in &clips {
        assert_eq!(*file, format!("builtin:{key}.ogg"));
        assert!(end > begin);
    }
    // the clip durations drive the game: nothing is asked before the question ends
    for w in events.windows(2) {
        if let EventKind::AwaitFeedback { .. } = w[1].kind {
            let question_end = clips
                .iter()
                .filter(|c| c.0.starts_with("question_") && c.2 <= w[1].t_us)
                .map(|c| c.3)
                .max()
                .unwrap();
            assert!(
                w[1].t_us >= question_end,
                "feedback awaited before the question ended"
            );
        }
    }

    // the WAV: as long as the session, sound where the clips and beeps are, silence elsewhere
    let end = clock_end(&events);
    let dir = tempfile::tempdir().unwrap();
    let wav = dir.path().join("session.wav");
    tape.write_wav(&wav, Duration::from_micros(end), &[], false)
        .unwrap();
    let track = decode_wav(&wav);
    assert_eq!(
        track.len(),
        at(end),
        "one sample per 1/{RATE} s of the session"
    );
    assert!(rms(&track) > 0.02, "the WAV is silent");
    let beeps: Vec<u64> = events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Act(Act::Beep)))
        .map(|e| e.t_us)
        .collect();
    assert_eq!(beeps.len(), 7);
    let mut heard = vec![false; track.len()];
    for (key, _, begin, end) in &clips {
        let part = &track[at(*begin)..at(*end).min(track.len())];
        assert!(rms(part) > 0.02, "{key} is silent in the WAV");
        heard[at(*begin)..at(*end).min(track.len())].fill(true);
    }
    for b in &beeps {
        let part = &track[at(*b)..at(*b + 80_000)];
        assert!(rms(part) > 0.1, "the beep at {b} us is missing");
        heard[at(*b)..at(*b + 80_000)].fill(true);
    }
    let stray = track
        .iter()
        .zip(&heard)
        .filter(|(s, h)| !**h && s.abs() > 1e-6)
        .count();
    assert_eq!(stray, 0, "sound outside every clip and beep");

    // lip-sync: the mouth servo followed the speech, within its range, and closed at the end
    std::thread::sleep(Duration::from_millis(50));
    let log = sim.log();
    assert!(log.out_of_range.is_empty(), "{:?}", log.out_of_range);
    let mouth = body.joints.iter().find(|j| j.name == "MOUTH_OPEN").unwrap();
    let steps: Vec<f64> = log
        .batches
        .iter()
        .filter(|(_, bus, batch)| *bus == 0 && batch.len() == 1 && batch[0].0 == mouth.id)
        .map(|(_, _, batch)| mouth.model.raw_to_degrees(batch[0].1))
        .collect();
    assert!(steps.len() > 100, "only {} mouth steps", steps.len());
    let widest = steps.iter().copied().fold(f64::MIN, f64::max);
    assert!(
        widest > mouth.max_deg - 1.0 && widest <= mouth.max_deg + 0.5,
        "widest {widest}"
    );
    assert!(steps.iter().all(|d| *d >= mouth.min_deg - 0.5));
    assert!(steps.last().unwrap().abs() < 0.5, "the mouth stays open");
    sim.shutdown();
}

fn clock_end(events: &[Event]) -> u64 {
    events.last().map(|e| e.t_us).unwrap()
}

#[test]
fn headless_writes_the_wav_and_a_broken_clip_is_one_message_while_the_session_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let voice = dir.path().join("voice");
    std::fs::create_dir(&voice).unwrap();
    std::fs::write(voice.join("question_cat.ogg"), b"this is no audio file").unwrap();
    let out = dir.path().join("t.ron");
    let wav = dir.path().join("t.wav");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/table1.ron");
    let status = Process::new(env!("CARGO_BIN_EXE_kaspar-teach"))
        .args(["headless", "--fast", "--seed", "2"])
        .arg("--script")
        .arg(&script)
        .arg("--voice")
        .arg(&voice)
        .arg("--out")
        .arg(&out)
        .arg("--wav")
        .arg(&wav)
        .status()
        .unwrap();
    assert!(status.success());
    let rec = read_timeline(&out).unwrap();
    assert!(rec.is_complete());
    assert_eq!(rec.trials().count(), 7, "the session went on");
    let warnings: Vec<String> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Warning { part, message } if part == "audio" => Some(message.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("question_cat.ogg"), "{}", warnings[0]);
    assert!(
        warnings[0].contains("\"Is that the cat?\""),
        "{}",
        warnings[0]
    );
    // the cat's question is timed from its text, the rest still plays from the built-in voice
    let cat: Vec<String> = rec
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Clip { key, file, .. } if key == "question_cat" => Some(file.clone()),
            EventKind::Clip { key, file, .. } if key == "question_pig" => {
                assert_eq!(file, "builtin:question_pig.ogg");
                None
            }
            _ => None,
        })
        .collect();
    assert_eq!(cat, ["", ""]);
    let track = decode_wav(&wav);
    let end = rec.events.last().unwrap().t_us;
    assert_eq!(track.len(), at(end));
    assert!(rms(&track) > 0.02);
}

#[test]
fn stop_silences_kaspar_mid_sentence_and_the_timeline_says_so() {
    let config = Config::default();
    let output = RecordingOutput::new();
    let tape = output.tape.clone();
    let recorder = SharedRecorder::default();
    let mut session = Session::new(
        config.clone(),
        1,
        None,
        Box::new(recorder.clone()),
        Box::new(TimingOnlyBody::new(&config)),
        Box::new(ClipVoice::load(&config, None, Box::new(output))),
    );
    session.start(Duration::ZERO).unwrap();
    let stop = Duration::from_millis(700);
    session.command(stop, Command::Stop).unwrap();
    session.command(stop, Command::SetVolume(0.25)).unwrap();
    // nothing is said while stopped: the sentence is refused and recorded so
    let farewell = || {
        Command::Say(vec![Utterance::new(
            "farewell",
            "Thank you for teaching me. Goodbye!",
        )])
    };
    session.command(Duration::from_secs(2), farewell()).unwrap();
    assert!(recorder.events().iter().any(|e| matches!(
        &e.kind,
        EventKind::Refused { what, reason } if what.contains("Goodbye") && reason == "stopped"
    )));
    session
        .command(Duration::from_secs(5), Command::ReleaseStop)
        .unwrap();
    let notices = session
        .command(
            Duration::from_secs(5),
            Command::Game(kaspar_teach::game::Input::Resume),
        )
        .unwrap();
    // the trial is taken up once Kaspar is back at rest
    for n in notices {
        if let kaspar_teach::session::Notice::After { delay, command } = n {
            session
                .command(Duration::from_secs(5) + delay, command)
                .unwrap();
        }
    }
    session
        .command(
            Duration::from_secs(10),
            Command::Say(vec![Utterance::new(
                "farewell",
                "Thank you for teaching me. Goodbye!",
            )]),
        )
        .unwrap();
    let tape = tape.lock();
    assert_eq!(tape.keys(), ["greeting", "farewell"]);
    assert_eq!(tape.silenced_at, [stop]);
    let track = tape.render(Duration::from_secs(12));
    let greeting = &track[..at(700_000)];
    assert!(rms(greeting) > 0.02);
    assert!(
        track[at(700_000)..at(10_000_000)].iter().all(|s| *s == 0.0),
        "speech after the stop"
    );
    // the volume applies to what is said next
    let farewell = &track[at(10_000_000)..];
    let full = kaspar_teach::audio::ClipBank::load(&config.voice_phrases(), None).0;
    let original = full.get("farewell").unwrap();
    let n = original.samples.len().min(farewell.len());
    assert!((rms(&farewell[..n]) / rms(&original.samples[..n]) - 0.25).abs() < 0.01);
    let events = recorder.events();
    let stop_at = events
        .iter()
        .position(|e| matches!(e.kind, EventKind::Act(Act::Silence)))
        .unwrap();
    assert_eq!(events[stop_at].t_us, 700_000);
    assert!(events.iter().any(|e| matches!(
        e.kind,
        EventKind::Operator(kaspar_teach::timeline::OperatorAction::Volume { percent: 25 })
    )));
}
