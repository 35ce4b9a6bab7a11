//! Kaspar's voice: recorded clips (one file per phrase key), the synthesised feedback beep, and the loudness
//! envelope of each clip that moves the mouth.
//!
//! The clips are decoded once, when the voice is loaded, to mono samples at [`RATE`]; a sentence is played as
//! the sequence of its clips, and its length is the sum of theirs. Where sound goes is an [`AudioOutput`]: the
//! sound card through rodio ([`device::DeviceOutput`]), nothing ([`NullOutput`], for a machine without one),
//! or a recorder of what was played that can write a WAV file ([`RecordingOutput`], for tests and checks).

mod bank;
mod clips;
pub mod device;
mod output;
mod replay;
mod signal;
mod tape;

pub use bank::ClipBank;
use clips::{BUILTIN, samples_duration};
pub use clips::{Clip, builtin_keys};
pub use output::{AudioOutput, NullOutput, OutputStatus, Segment};
pub use replay::{length_of, tape_of};
pub use signal::{DecodeError, beep_samples, decode, envelope, resample};
use signal::{MONO, rate};
pub use tape::{Played, RecordingOutput, Tape, WavError};

use parking_lot::Mutex;
use std::collections::{HashMap, HashSet};
use std::io::Cursor;
use std::num::NonZero;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rodio::Source;
use std::time::Duration;

use crate::config::{Config, Utterance};
use crate::session::parts::{ClipSpan, ENVELOPE_HZ, PartHealth, Spoken, Voice};
use crate::session::{Part, PartError};

/// The sample rate of decoded clips and of the beep.
pub const RATE: u32 = 44_100;
/// Extensions tried for a clip file, in order.
pub const EXTENSIONS: [&str; 4] = ["ogg", "wav", "flac", "mp3"];

/// Kaspar's voice from clips: each sentence lasts as long as its clips; a phrase without a clip is silent for
/// as long as its text would take to say, and was reported once.
pub struct ClipVoice {
    bank: ClipBank,
    output: Box<dyn AudioOutput>,
    config: Config,
    warnings: Vec<PartError>,
    reported: HashSet<String>,
}

impl ClipVoice {
    /// Loads the clips of every phrase of `config` (from `folder`, then the built-in voice); the problems
    /// are the first warnings the session records.
    pub fn load(config: &Config, folder: Option<&Path>, output: Box<dyn AudioOutput>) -> Self {
        let phrases = config.voice_phrases();
        let (bank, warnings) = ClipBank::load(&phrases, folder);
        let reported = phrases
            .iter()
            .filter(|u| bank.get(&u.key).is_none())
            .map(|u| u.key.clone())
            .collect();
        Self {
            bank,
            output,
            config: config.clone(),
            warnings,
            reported,
        }
    }

    pub fn bank(&self) -> &ClipBank {
        &self.bank
    }

    fn segment(&mut self, u: &Utterance, fallback: Duration) -> (Segment, Option<&Clip>) {
        if let Some(clip) = self.bank.clips.get(&u.key) {
            (
                Segment {
                    key: u.key.clone(),
                    samples: clip.samples.clone(),
                    silent: false,
                },
                Some(clip),
            )
        } else {
            if self.reported.insert(u.key.clone()) {
                let message = self.bank.find(&u.key).err();
                let message: &dyn std::fmt::Display = match &message {
                    Some(e) => e,
                    None => &"",
                };
                self.warnings.push(self.bank.problem(u, message));
            }
            let n = (fallback.as_secs_f64() * RATE as f64) as usize;
            (
                Segment {
                    key: u.key.clone(),
                    samples: vec![0.0; n].into(),
                    silent: true,
                },
                None,
            )
        }
    }

    fn speak(&mut self, now: Duration, parts: &[(Utterance, Duration)]) -> Spoken {
        let mut segments = Vec::with_capacity(parts.len());
        let mut spans = Vec::with_capacity(parts.len());
        let mut mouth = Vec::new();
        let mut at = Duration::ZERO;
        for (u, fallback) in parts {
            let (segment, clip) = self.segment(u, *fallback);
            let length = samples_duration(segment.samples.len());
            let frames = (length.as_secs_f64() * ENVELOPE_HZ as f64).round() as usize;
            if let Some(c) = clip {
                spans.push(ClipSpan {
                    key: u.key.clone(),
                    file: c.source.clone(),
                    start: at,
                    end: at.saturating_add(length),
                });
                mouth.extend(
                    c.envelope
                        .iter()
                        .copied()
                        .chain(std::iter::repeat(0.0))
                        .take(frames),
                );
            } else {
                spans.push(ClipSpan {
                    key: u.key.clone(),
                    file: String::new(),
                    start: at,
                    end: at.saturating_add(length),
                });
                mouth.extend(std::iter::repeat_n(0.0, frames));
            }
            at = at.saturating_add(length);
            segments.push(segment);
        }
        self.output.play(now, &segments);
        Spoken {
            duration: at,
            clips: spans,
            mouth: mouth.into(),
        }
    }
}

impl Voice for ClipVoice {
    fn say(&mut self, now: Duration, sentence: &[Utterance]) -> Result<Spoken, PartError> {
        let parts: Vec<(Utterance, Duration)> = sentence
            .iter()
            .map(|u| {
                let estimate = self.config.speech_duration_s(std::slice::from_ref(u));
                (u.clone(), crate::bounds::seconds(estimate))
            })
            .collect();
        Ok(self.speak(now, &parts))
    }

    fn play(&mut self, now: Duration, key: &str) -> Result<Spoken, PartError> {
        let toy = key.strip_prefix("sound_").unwrap_or(key);
        let u = Utterance::new(key, format!("the {toy}'s sound"));
        let fallback = crate::bounds::seconds(self.config.pacing.sound_s);
        Ok(self.speak(now, &[(u, fallback)]))
    }

    fn beep(&mut self, now: Duration) -> Result<(), PartError> {
        self.output.beep(now);
        Ok(())
    }

    fn set_volume(&mut self, volume: f32) {
        self.output.set_volume(volume.clamp(0.0, 1.0));
    }

    fn silence(&mut self, now: Duration) {
        self.output.silence(now);
    }

    fn take_warnings(&mut self) -> Vec<PartError> {
        std::mem::take(&mut self.warnings)
    }

    fn status(&self) -> PartHealth {
        let s = self.output.status();
        let voice = match &self.bank.folder {
            Some(f) => format!("{} clips ({} first)", self.bank.len(), f.display()),
            None => format!("{} built-in clips", self.bank.len()),
        };
        PartHealth {
            ok: s.ok,
            detail: format!("{}; {voice}", s.detail),
        }
    }

    fn describe(&self) -> String {
        self.status().detail
    }
}

/// Where a session's sound goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AudioChoice {
    /// The sound card (a machine without one runs silently and says so).
    Device,
    /// Nothing is played; sentences keep the clips' lengths.
    #[default]
    None,
    /// No clips at all: sentences are timed from their text.
    Text,
}

/// How a session speaks.
#[derive(Debug, Clone, Default)]
pub struct AudioOptions {
    pub output: AudioChoice,
    /// A folder of clips (named after the phrase keys) that replace the built-in voice's.
    pub voice: Option<PathBuf>,
    /// Record what is played and write it to this WAV file when the session ends (instead of a sound card).
    pub wav: Option<PathBuf>,
    /// Replace an existing WAV file (never one of `inputs`).
    pub force: bool,
    /// Files the WAV file must never be written over (the recording, the configuration, the body, a script).
    pub inputs: Vec<PathBuf>,
}

impl AudioOptions {
    /// The voice, and the tape it records to when a WAV file is asked for.
    pub fn build(&self, config: &Config) -> (Box<dyn Voice>, Option<Arc<Mutex<Tape>>>) {
        if self.wav.is_some() {
            let out = RecordingOutput::new();
            let tape = out.tape.clone();
            let voice = ClipVoice::load(config, self.voice.as_deref(), Box::new(out));
            return (Box::new(voice), Some(tape));
        }
        let output: Box<dyn AudioOutput> = match self.output {
            AudioChoice::Text => {
                return (
                    Box::new(crate::session::parts::SilentVoice::new(config)),
                    None,
                );
            }
            AudioChoice::None => Box::new(NullOutput {
                reason: "sound is off (--audio none)".into(),
            }),
            AudioChoice::Device => match device::DeviceOutput::open() {
                Ok(d) => Box::new(d),
                Err(e) => {
                    tracing::warn!("audio: {e}; the session runs silently");
                    Box::new(NullOutput {
                        reason: e.to_string(),
                    })
                }
            },
        };
        (
            Box::new(ClipVoice::load(config, self.voice.as_deref(), output)),
            None,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_builtin_voice_covers_every_phrase_of_the_default_configuration() {
        let cfg = Config::default();
        let (bank, problems) = ClipBank::load(&cfg.voice_phrases(), None);
        assert!(problems.is_empty(), "{problems:?}");
        assert_eq!(bank.len(), cfg.voice_phrases().len());
        for u in cfg.voice_phrases() {
            let clip = bank.get(&u.key).unwrap();
            let secs = clip.duration().as_secs_f64();
            assert!((0.3..6.0).contains(&secs), "{}: {secs} s", u.key);
            assert!(
                clip.envelope.iter().any(|&e| e > 0.9),
                "{} never opens the mouth",
                u.key
            );
        }
    }

    #[test]
    fn every_file_under_assets_sounds_is_built_in() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sounds");
        let mut files: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        files.sort();
        let mut keys: Vec<String> = builtin_keys().map(|k| format!("{k}.ogg")).collect();
        keys.sort();
        assert_eq!(files, keys);
    }

    #[test]
    fn envelope_follows_loudness_within_zero_and_one() {
        let frame = (RATE / ENVELOPE_HZ) as usize;
        let mut s = vec![0.0f32; frame * 10];
        for (i, x) in s.iter_mut().enumerate().skip(frame * 3).take(frame * 4) {
            *x = (i as f32 * 0.1).sin() * 0.8;
        }
        let e = envelope(&s);
        assert_eq!(e.len(), 10);
        assert_eq!(e[0], 0.0);
        assert!(e[3..7].iter().all(|&v| v > 0.9 && v <= 1.0), "{e:?}");
        assert_eq!(e[9], 0.0);
        assert!(envelope(&vec![0.0; frame * 3]).iter().all(|&v| v == 0.0));
    }

    #[test]
    fn a_broken_or_missing_clip_is_named_with_its_phrase_and_the_rest_loads() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("question_cat.ogg"), b"not really vorbis").unwrap();
        let phrases = vec![
            Utterance::new("question_cat", "Is that the cat?"),
            Utterance::new("question_zebra", "Is that the zebra?"),
            Utterance::new("no_idea", "I have no idea."),
        ];
        let (bank, problems) = ClipBank::load(&phrases, Some(dir.path()));
        assert_eq!(problems.len(), 2, "{problems:?}");
        let broken = problems[0].to_string();
        assert!(
            broken.contains("question_cat.ogg") && broken.contains("Is that the cat?"),
            "{broken}"
        );
        let missing = problems[1].to_string();
        assert!(
            missing.contains("question_zebra.ogg") && missing.contains("Is that the zebra?"),
            "{missing}"
        );
        assert!(bank.get("no_idea").is_some());
        assert!(bank.get("question_cat").is_none());
    }

    #[test]
    fn resampling_keeps_the_length_in_time() {
        let s: Vec<f32> = (0..22050).map(|i| (i as f32 * 0.01).sin()).collect();
        let r = resample(&s, 22050, RATE);
        assert_eq!(r.len(), 44100);
        assert!((r[2000] - s[1000]).abs() < 1e-6);
        assert!((r[2001] - f32::midpoint(s[1000], s[1001])).abs() < 1e-6);
    }

    #[test]
    fn decoding_garbage_never_panics() {
        for bytes in [
            vec![],
            vec![0u8; 3],
            b"OggS\0\0\0\0garbage".to_vec(),
            vec![0xff; 4096],
        ] {
            assert!(decode(bytes).is_err());
        }
    }

    #[test]
    fn a_sentence_lasts_as_long_as_its_clips_and_a_missing_clip_its_text() {
        let cfg = Config::default();
        let out = RecordingOutput::new();
        let tape = out.tape.clone();
        let mut voice = ClipVoice::load(&cfg, None, Box::new(out));
        assert!(voice.take_warnings().is_empty());
        let sentence = cfg.speech.guess_sentence(2.585, "cat");
        let spoken = voice.say(Duration::from_secs(1), &sentence).unwrap();
        let no_idea = voice.bank().get("no_idea").unwrap().duration();
        let cat = voice.bank().get("question_cat").unwrap().duration();
        assert_eq!(spoken.duration, no_idea + cat);
        assert_eq!(spoken.clips[1].start, no_idea);
        assert_eq!(spoken.clips[1].file, "builtin:question_cat.ogg");
        let frames = (spoken.duration.as_secs_f64() * ENVELOPE_HZ as f64) as usize;
        assert!(spoken.mouth.len().abs_diff(frames) <= 2);
        let extra = voice
            .say(
                Duration::from_secs(5),
                &[Utterance::new("well_done", "well done")],
            )
            .unwrap();
        let expected = cfg.speech_duration_s(&[Utterance::new("well_done", "well done")]);
        assert!((extra.duration.as_secs_f64() - expected).abs() < 1e-3);
        assert!(extra.clips[0].file.is_empty());
        let warnings = voice.take_warnings();
        assert_eq!(warnings.len(), 1);
        assert!(warnings[0].message.contains("well done"));
        // said again: no second message
        voice
            .say(
                Duration::from_secs(9),
                &[Utterance::new("well_done", "well done")],
            )
            .unwrap();
        assert!(voice.take_warnings().is_empty());
        voice.beep(Duration::from_secs(10)).unwrap();
        assert_eq!(tape.lock().keys(), ["no_idea", "question_cat", "beep"]);
    }

    #[test]
    fn the_beep_is_short_loud_enough_and_starts_at_once() {
        let b = beep_samples();
        assert!(b.len() < RATE as usize / 10);
        assert!(b.iter().take(64).any(|s| s.abs() > 0.01));
        assert!(b.iter().all(|s| s.abs() <= 0.5));
    }
}
