//! Kaspar's voice: recorded clips (one file per phrase key), the synthesised feedback beep, and the loudness
//! envelope of each clip that moves the mouth.
//!
//! The clips are decoded once, when the voice is loaded, to mono samples at [`RATE`]; a sentence is played as
//! the sequence of its clips, and its length is the sum of theirs. Where sound goes is an [`AudioOutput`]: the
//! sound card through rodio ([`device::DeviceOutput`]), nothing ([`NullOutput`], for a machine without one),
//! or a recorder of what was played that can write a WAV file ([`RecordingOutput`], for tests and checks).

pub mod device;

use std::collections::{HashMap, HashSet};
use std::io::Cursor;
use std::num::NonZero;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use rodio::Source;
use std::time::Duration;

use crate::config::{Config, Utterance};
use crate::session::PartError;
use crate::session::parts::{ClipSpan, Spoken, Voice};

/// The sample rate of decoded clips and of the beep.
pub const RATE: u32 = 44_100;
pub use crate::session::parts::ENVELOPE_HZ;
/// Extensions tried for a clip file, in order.
pub const EXTENSIONS: [&str; 4] = ["ogg", "wav", "flac", "mp3"];

/// The default voice, generated at development time by tools/make-voice.sh and built into the program.
const BUILTIN: &[(&str, &[u8])] = &[
    ("no_idea", include_bytes!("../../assets/sounds/no_idea.ogg")),
    (
        "not_sure",
        include_bytes!("../../assets/sounds/not_sure.ogg"),
    ),
    (
        "think_i_know",
        include_bytes!("../../assets/sounds/think_i_know.ogg"),
    ),
    (
        "question_monkey",
        include_bytes!("../../assets/sounds/question_monkey.ogg"),
    ),
    (
        "question_tiger",
        include_bytes!("../../assets/sounds/question_tiger.ogg"),
    ),
    (
        "question_cat",
        include_bytes!("../../assets/sounds/question_cat.ogg"),
    ),
    (
        "question_elephant",
        include_bytes!("../../assets/sounds/question_elephant.ogg"),
    ),
    (
        "question_pig",
        include_bytes!("../../assets/sounds/question_pig.ogg"),
    ),
    (
        "question_dog",
        include_bytes!("../../assets/sounds/question_dog.ogg"),
    ),
    (
        "greeting",
        include_bytes!("../../assets/sounds/greeting.ogg"),
    ),
    ("solved", include_bytes!("../../assets/sounds/solved.ogg")),
    (
        "green_reaction",
        include_bytes!("../../assets/sounds/green_reaction.ogg"),
    ),
    (
        "red_reaction",
        include_bytes!("../../assets/sounds/red_reaction.ogg"),
    ),
    (
        "swap_request",
        include_bytes!("../../assets/sounds/swap_request.ogg"),
    ),
    ("give_up", include_bytes!("../../assets/sounds/give_up.ogg")),
    (
        "farewell",
        include_bytes!("../../assets/sounds/farewell.ogg"),
    ),
    (
        "teach_pointing",
        include_bytes!("../../assets/sounds/teach_pointing.ogg"),
    ),
    (
        "pointing_logged",
        include_bytes!("../../assets/sounds/pointing_logged.ogg"),
    ),
    (
        "sound_monkey",
        include_bytes!("../../assets/sounds/sound_monkey.ogg"),
    ),
    (
        "sound_tiger",
        include_bytes!("../../assets/sounds/sound_tiger.ogg"),
    ),
    (
        "sound_cat",
        include_bytes!("../../assets/sounds/sound_cat.ogg"),
    ),
    (
        "sound_elephant",
        include_bytes!("../../assets/sounds/sound_elephant.ogg"),
    ),
    (
        "sound_pig",
        include_bytes!("../../assets/sounds/sound_pig.ogg"),
    ),
    (
        "sound_dog",
        include_bytes!("../../assets/sounds/sound_dog.ogg"),
    ),
];

/// The keys of the built-in voice.
pub fn builtin_keys() -> impl Iterator<Item = &'static str> {
    BUILTIN.iter().map(|(k, _)| *k)
}

/// One decoded clip.
#[derive(Debug, Clone)]
pub struct Clip {
    pub key: String,
    /// Where it came from: a file path, or `builtin:<key>.ogg`.
    pub source: String,
    /// Mono samples at [`RATE`].
    pub samples: Arc<[f32]>,
    /// Loudness per [`ENVELOPE_HZ`] frame, 0 (closed) to 1 (the clip's loud parts).
    pub envelope: Arc<[f32]>,
}

impl Clip {
    pub fn duration(&self) -> Duration {
        samples_duration(self.samples.len())
    }
}

fn samples_duration(n: usize) -> Duration {
    Duration::from_secs_f64(n as f64 / RATE as f64)
}

const MONO: NonZero<u16> = NonZero::<u16>::MIN;

fn rate() -> NonZero<u32> {
    NonZero::new(RATE).unwrap_or(NonZero::<u32>::MIN)
}

/// Decodes an audio file's bytes to mono samples at [`RATE`]. Never panics on a broken file.
pub fn decode(bytes: Vec<u8>) -> Result<Vec<f32>, String> {
    let decoded = std::panic::catch_unwind(move || {
        let decoder = rodio::Decoder::new(Cursor::new(bytes)).map_err(|e| e.to_string())?;
        let channels = usize::from(decoder.channels().get());
        let from = decoder.sample_rate().get();
        let interleaved: Vec<f32> = decoder.collect();
        let mono: Vec<f32> = interleaved
            .chunks(channels)
            .map(|frame| frame.iter().sum::<f32>() / frame.len() as f32)
            .collect();
        Ok::<Vec<f32>, String>(resample(&mono, from, RATE))
    })
    .map_err(|_| "the decoder failed on this file".to_string())??;
    if decoded.is_empty() {
        return Err("the file holds no audio".into());
    }
    if decoded.iter().any(|s| !s.is_finite()) {
        return Err("the file decodes to invalid samples".into());
    }
    Ok(decoded)
}

/// Linear-interpolation resampling of a mono track (ample for speech and for the mouth's envelope).
pub fn resample(samples: &[f32], from: u32, to: u32) -> Vec<f32> {
    if from == to || samples.is_empty() {
        return samples.to_vec();
    }
    let n = (samples.len() as u64 * u64::from(to) / u64::from(from.max(1))) as usize;
    let step = f64::from(from) / f64::from(to);
    (0..n)
        .map(|i| {
            let x = i as f64 * step;
            let j = x as usize;
            let frac = (x - j as f64) as f32;
            let a = samples.get(j).copied().unwrap_or(0.0);
            let b = samples.get(j + 1).copied().unwrap_or(a);
            a + (b - a) * frac
        })
        .collect()
}

/// The loudness envelope: RMS per frame, scaled so that the clip's loud frames (its 90th percentile) open
/// the mouth fully, with frames under a tenth of that closed.
pub fn envelope(samples: &[f32]) -> Vec<f32> {
    let frame = (RATE / ENVELOPE_HZ) as usize;
    let rms: Vec<f32> = samples
        .chunks(frame)
        .map(|c| (c.iter().map(|s| s * s).sum::<f32>() / c.len() as f32).sqrt())
        .collect();
    let mut sorted = rms.clone();
    sorted.sort_by(f32::total_cmp);
    let reference = sorted
        .get((sorted.len() * 9 / 10).min(sorted.len().saturating_sub(1)))
        .copied()
        .unwrap_or(0.0);
    if reference <= 1e-6 {
        return vec![0.0; rms.len()];
    }
    rms.iter()
        .map(|r| {
            let v = r / reference;
            if v < 0.1 { 0.0 } else { v.min(1.0) }
        })
        .collect()
}

/// The feedback beep: a short 1.2 kHz tone with soft edges, synthesised (no file to go missing or to load).
pub fn beep_samples() -> Arc<[f32]> {
    let n = (RATE as f64 * 0.08) as usize;
    let ramp = (RATE as f64 * 0.004) as usize;
    (0..n)
        .map(|i| {
            let t = i as f64 / RATE as f64;
            let edge = (i.min(n - 1 - i) as f64 / ramp as f64).min(1.0);
            (0.5 * edge * (2.0 * std::f64::consts::PI * 1200.0 * t).sin()) as f32
        })
        .collect()
}

/// Every clip of a voice: a researcher's folder first, the built-in voice for what it lacks.
#[derive(Debug, Clone, Default)]
pub struct ClipBank {
    clips: HashMap<String, Clip>,
    pub folder: Option<PathBuf>,
}

/// The file of `key` in `folder`, if there is one.
fn file_in(folder: &Path, key: &str) -> Option<PathBuf> {
    EXTENSIONS
        .iter()
        .map(|ext| folder.join(format!("{key}.{ext}")))
        .find(|p| p.is_file())
}

impl ClipBank {
    /// Loads a clip for each phrase. Returns one message per phrase without a usable clip: a broken file
    /// (named, with the decoder's reason) or no file at all; those phrases are timed from their text.
    pub fn load(phrases: &[Utterance], folder: Option<&Path>) -> (Self, Vec<PartError>) {
        let mut bank = Self {
            clips: HashMap::new(),
            folder: folder.map(Path::to_path_buf),
        };
        let mut problems = Vec::new();
        for u in phrases {
            if bank.clips.contains_key(&u.key) {
                continue;
            }
            match bank.find(&u.key) {
                Ok(clip) => {
                    bank.clips.insert(u.key.clone(), clip);
                }
                Err(message) => problems.push(bank.problem(u, &message)),
            }
        }
        (bank, problems)
    }

    /// The message for a phrase without a usable clip.
    fn problem(&self, u: &Utterance, message: &str) -> PartError {
        PartError::new(
            "audio",
            format!(
                "{message}, for the phrase {:?} ({}): its text is shown instead",
                u.text, u.key
            ),
        )
    }

    fn find(&self, key: &str) -> Result<Clip, String> {
        if let Some(path) = self.folder.as_deref().and_then(|f| file_in(f, key)) {
            let bytes =
                std::fs::read(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            let samples =
                decode(bytes).map_err(|e| format!("cannot play {}: {e}", path.display()))?;
            return Ok(Self::clip(key, path.display().to_string(), samples));
        }
        if let Some(decoded) = builtin_decoded().get(key) {
            return decoded.clone();
        }
        Err(match &self.folder {
            Some(f) => format!(
                "no clip {key}.ogg (or .wav, .flac, .mp3) in {} nor in the built-in voice",
                f.display()
            ),
            None => format!("no clip {key} in the built-in voice"),
        })
    }

    fn clip(key: &str, source: String, samples: Vec<f32>) -> Clip {
        Clip {
            key: key.to_string(),
            source,
            envelope: envelope(&samples).into(),
            samples: samples.into(),
        }
    }

    pub fn get(&self, key: &str) -> Option<&Clip> {
        self.clips.get(key)
    }

    pub fn len(&self) -> usize {
        self.clips.len()
    }

    pub fn is_empty(&self) -> bool {
        self.clips.is_empty()
    }
}

/// The built-in voice, decoded once per process (every session of a run shares it).
fn builtin_decoded() -> &'static HashMap<&'static str, Result<Clip, String>> {
    static DECODED: std::sync::OnceLock<HashMap<&'static str, Result<Clip, String>>> =
        std::sync::OnceLock::new();
    DECODED.get_or_init(|| {
        BUILTIN
            .iter()
            .map(|(key, bytes)| {
                let clip = decode(bytes.to_vec())
                    .map(|samples| ClipBank::clip(key, format!("builtin:{key}.ogg"), samples))
                    .map_err(|e| format!("cannot play builtin:{key}.ogg: {e}"));
                (*key, clip)
            })
            .collect()
    })
}

/// One piece of a sentence handed to an output: a clip, or the silence that stands for a missing one.
#[derive(Debug, Clone)]
pub struct Segment {
    pub key: String,
    pub samples: Arc<[f32]>,
    /// True for the silence of a phrase without a clip.
    pub silent: bool,
}

/// What an output says of itself, for the window.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputStatus {
    pub ok: bool,
    pub detail: String,
}

/// Where sound goes.
pub trait AudioOutput: Send {
    /// Starts a sentence (its segments one after the other) at session time `now`.
    fn play(&mut self, now: Duration, segments: &[Segment]);
    /// Starts the feedback beep at once, over whatever is playing.
    fn beep(&mut self, now: Duration);
    /// 0 (mute) to 1 (full).
    fn set_volume(&mut self, volume: f32);
    /// Stops every sentence still playing.
    fn silence(&mut self, now: Duration);
    fn status(&self) -> OutputStatus;
}

/// No sound card: nothing is heard, the session keeps the clips' timing.
#[derive(Debug, Clone)]
pub struct NullOutput {
    pub reason: String,
}

impl AudioOutput for NullOutput {
    fn play(&mut self, _now: Duration, _segments: &[Segment]) {}
    fn beep(&mut self, _now: Duration) {}
    fn set_volume(&mut self, _volume: f32) {}
    fn silence(&mut self, _now: Duration) {}
    fn status(&self) -> OutputStatus {
        OutputStatus {
            ok: false,
            detail: format!("silent: {}", self.reason),
        }
    }
}

/// A played segment, as the recording output keeps it.
#[derive(Debug, Clone)]
pub struct Played {
    pub at: Duration,
    pub key: String,
    pub silent: bool,
    pub volume: f32,
    pub samples: Arc<[f32]>,
}

/// What a [`RecordingOutput`] has heard.
#[derive(Debug, Default)]
pub struct Tape {
    pub played: Vec<Played>,
    pub silenced_at: Vec<Duration>,
}

impl Tape {
    /// The keys of the clips that sounded, in order (the beep is `beep`; silences for missing clips left out).
    pub fn keys(&self) -> Vec<String> {
        self.played
            .iter()
            .filter(|p| !p.silent)
            .map(|p| p.key.clone())
            .collect()
    }

    /// Mixes everything that played into one track of `length`, each piece at its time (a sentence cut off by
    /// a stop is cut there too).
    pub fn render(&self, length: Duration) -> Vec<f32> {
        let n = (length.as_secs_f64() * RATE as f64).round() as usize;
        let mut track = vec![0.0f32; n];
        for p in &self.played {
            let start = (p.at.as_secs_f64() * RATE as f64).round() as usize;
            let cut = self
                .silenced_at
                .iter()
                .filter(|s| **s >= p.at && p.key != "beep")
                .map(|s| (s.as_secs_f64() * RATE as f64).round() as usize)
                .min()
                .unwrap_or(usize::MAX);
            for (i, s) in p.samples.iter().enumerate() {
                let at = start + i;
                if at >= n || at >= cut {
                    break;
                }
                track[at] += s * p.volume;
            }
        }
        track
    }

    /// Writes the rendered track as a 32-bit float mono WAV file.
    pub fn write_wav(&self, path: &Path, length: Duration) -> anyhow::Result<()> {
        let track = self.render(length);
        let source = rodio::buffer::SamplesBuffer::new(MONO, rate(), track);
        rodio::wav_to_file(source, path)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
    }
}

/// An output that keeps what was played and when (session time), to check or to write as a WAV file.
#[derive(Debug, Clone, Default)]
pub struct RecordingOutput {
    pub tape: Arc<Mutex<Tape>>,
    volume: f32,
}

impl RecordingOutput {
    pub fn new() -> Self {
        Self {
            tape: Arc::default(),
            volume: 1.0,
        }
    }

    fn push(&self, p: Played) {
        self.tape
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .played
            .push(p);
    }
}

impl AudioOutput for RecordingOutput {
    fn play(&mut self, now: Duration, segments: &[Segment]) {
        let mut at = now;
        for s in segments {
            self.push(Played {
                at,
                key: s.key.clone(),
                silent: s.silent,
                volume: self.volume,
                samples: s.samples.clone(),
            });
            at += samples_duration(s.samples.len());
        }
    }

    fn beep(&mut self, now: Duration) {
        self.push(Played {
            at: now,
            key: "beep".into(),
            silent: false,
            volume: self.volume,
            samples: beep_samples(),
        });
    }

    fn set_volume(&mut self, volume: f32) {
        self.volume = volume.clamp(0.0, 1.0);
    }

    fn silence(&mut self, now: Duration) {
        self.tape
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .silenced_at
            .push(now);
    }

    fn status(&self) -> OutputStatus {
        OutputStatus {
            ok: true,
            detail: "recording what is played".into(),
        }
    }
}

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
        match self.bank.clips.get(&u.key) {
            Some(clip) => (
                Segment {
                    key: u.key.clone(),
                    samples: clip.samples.clone(),
                    silent: false,
                },
                Some(clip),
            ),
            None => {
                if self.reported.insert(u.key.clone()) {
                    let message = self.bank.find(&u.key).err().unwrap_or_default();
                    self.warnings.push(self.bank.problem(u, &message));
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
            match clip {
                Some(c) => {
                    spans.push(ClipSpan {
                        key: u.key.clone(),
                        file: c.source.clone(),
                        start: at,
                        end: at + length,
                    });
                    mouth.extend(
                        c.envelope
                            .iter()
                            .copied()
                            .chain(std::iter::repeat(0.0))
                            .take(frames),
                    );
                }
                None => {
                    spans.push(ClipSpan {
                        key: u.key.clone(),
                        file: String::new(),
                        start: at,
                        end: at + length,
                    });
                    mouth.extend(std::iter::repeat_n(0.0, frames));
                }
            }
            at += length;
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
                (u.clone(), Duration::from_secs_f64(estimate.max(0.0)))
            })
            .collect();
        Ok(self.speak(now, &parts))
    }

    fn play(&mut self, now: Duration, key: &str) -> Result<Spoken, PartError> {
        let toy = key.strip_prefix("sound_").unwrap_or(key);
        let u = Utterance::new(key, format!("the {toy}'s sound"));
        let fallback = Duration::from_secs_f64(self.config.pacing.sound_s.max(0.0));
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

    fn status(&self) -> (bool, String) {
        let s = self.output.status();
        let voice = match &self.bank.folder {
            Some(f) => format!("{} clips ({} first)", self.bank.len(), f.display()),
            None => format!("{} built-in clips", self.bank.len()),
        };
        (s.ok, format!("{}; {voice}", s.detail))
    }

    fn describe(&self) -> String {
        self.status().1
    }
}

/// Where a session's sound goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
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
                Err(reason) => {
                    tracing::warn!("audio: {reason}; the session runs silently");
                    Box::new(NullOutput { reason })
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
        assert!((r[2001] - (s[1000] + s[1001]) / 2.0).abs() < 1e-6);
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
        assert_eq!(
            tape.lock().unwrap().keys(),
            ["no_idea", "question_cat", "beep"]
        );
    }

    #[test]
    fn the_beep_is_short_loud_enough_and_starts_at_once() {
        let b = beep_samples();
        assert!(b.len() < RATE as usize / 10);
        assert!(b.iter().take(64).any(|s| s.abs() > 0.01));
        assert!(b.iter().all(|s| s.abs() <= 0.5));
    }
}
