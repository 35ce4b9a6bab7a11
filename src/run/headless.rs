//! A whole session without a window: the real session code (game, learner, recorder) with simulated children
//! or a script, paced like a live session or as fast as possible.

use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use crate::config::Config;
use crate::run::RunError;
use crate::run::driver::{
    self, Agent, Clock, RealClock, Script, ScriptAgent, SimulatedChildren, VirtualClock,
};
pub use crate::run::setup::{RobotChoice, RobotOptions, RobotSetup, build_body};
use crate::session::Session;
use crate::timeline::{
    EventKind, FORMAT_NAME, FORMAT_VERSION, GuardedRecorder, Header, Recorder, SessionMeta,
    TimelineWriter,
};

/// Who presses the buttons in a headless run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Children {
    /// Simulated children who answer every guess.
    #[default]
    Sim,
    /// Nobody simulated: the session waits for presses from the IrisTK broker.
    None,
}

/// What `headless` runs.
#[derive(Debug, Clone)]
pub struct HeadlessOptions {
    pub config: Config,
    pub seed: u64,
    pub script: Option<Script>,
    /// The timeline file; by default a new file under `sessions/`.
    pub out: Option<PathBuf>,
    /// Where a new timeline goes when there is no `out` (`sessions/`, or a study's `DIR/sessions/`).
    pub sessions_dir: PathBuf,
    /// The study, arm and settings the session is run under (recorded in its header).
    pub study: Option<crate::timeline::StudyInfo>,
    /// No waiting at all: time jumps from event to event.
    pub fast: bool,
    /// Real-time speed factor for paced runs (1 = live pace).
    pub speed: f64,
    pub meta: SessionMeta,
    /// Print what Kaspar says and what the children press.
    pub narrate: bool,
    pub robot: RobotOptions,
    pub audio: crate::audio::AudioOptions,
    /// Who presses (ignored with a script, which presses itself).
    pub children: Children,
    /// Join an IrisTK system: publish to its broker and take presses and commands from it.
    pub iristk: Option<crate::iristk::IristkOptions>,
    /// The debounce of presses that come from the broker (as the button box's).
    pub debounce: Duration,
    /// Record the room (a camera or the test picture, a microphone or the test tone) beside the session, as
    /// `X.video.mkv`; paced runs only.
    pub media: Option<crate::media::record::RecordOptions>,
    /// Fault injection for the tests of the crash path: the run panics once this many trials are recorded.
    #[doc(hidden)]
    pub inject_panic_after_trials: Option<u32>,
}

/// The run's clock (virtual for `--fast`, else real at its pace, which also stamps a signal's end) and the
/// room's recording when asked for (paced runs only).
fn clock_and_camera(
    opts: &HeadlessOptions,
    timeline: &Path,
    guarded: &GuardedRecorder,
) -> (Box<dyn Clock>, Option<crate::run::camera::Camera>) {
    if opts.fast {
        return (Box::new(VirtualClock::default()), None);
    }
    let real = RealClock::new(opts.speed);
    guarded.set_clock(std::sync::Arc::new(move || real.now()));
    let camera = opts.media.as_ref().and_then(|media| {
        crate::run::camera::start(
            media,
            timeline,
            &(std::sync::Arc::new(move || real.now()) as crate::media::record::SessionClock),
            opts.speed,
            guarded,
        )
        .0
    });
    (Box::new(real), camera)
}

/// Panics after the n-th trial is recorded (the crash-path tests' fault).
struct PanicAfterTrials {
    inner: Box<dyn Recorder + Send>,
    left: u32,
}

impl Recorder for PanicAfterTrials {
    fn record(&mut self, t: Duration, kind: EventKind) -> std::io::Result<()> {
        let trial = matches!(kind, EventKind::Trial(_));
        self.inner.record(t, kind)?;
        if trial {
            self.left = self.left.saturating_sub(1);
            assert!(
                self.left != 0,
                "injected fault: a panic after a recorded trial"
            );
        }
        Ok(())
    }
}

/// A session id from the wall-clock start and the seed, e.g. `20261214T093012Z-s3`.
pub fn session_id(start: SystemTime, seed: u64) -> String {
    let stamp = humantime::format_rfc3339_seconds(start).to_string();
    let compact: String = stamp.chars().filter(|c| *c != '-' && *c != ':').collect();
    format!("{compact}-s{seed}")
}

/// A path under `dir` that does not exist yet.
pub fn fresh_path(dir: &Path, id: &str) -> PathBuf {
    let mut path = dir.join(format!("{id}.ron"));
    let mut n = 2;
    while path.exists() || crate::files::check_new_recording(&path).is_err() {
        path = dir.join(format!("{id}-{n}.ron"));
        n += 1;
    }
    path
}

/// Creates a session's timeline: at `out`, or a new file under `dir` named after the start and the seed.
pub fn create_timeline(
    out: Option<&Path>,
    dir: &Path,
    seed: u64,
    meta: SessionMeta,
    config: &Config,
    study_info: Option<crate::timeline::StudyInfo>,
) -> Result<(PathBuf, TimelineWriter), RunError> {
    // a study's group: nobody else starts it until this recording exists (and holds its own lock)
    let _claim = match dir.parent() {
        Some(study) if study_info.is_some() && crate::study::StudyDir::is_study(study) => {
            Some(crate::run::claim::claim(study, &meta.group_id)?)
        }
        _ => None,
    };
    let study = study_info;
    let start = SystemTime::now();
    let id = session_id(start, seed);
    let path = match out {
        Some(p) => p.to_path_buf(),
        None => fresh_path(dir, &id),
    };
    let header = Header {
        format: FORMAT_NAME.into(),
        version: FORMAT_VERSION,
        session_id: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or(id),
        started_wall: humantime::format_rfc3339_micros(start).to_string(),
        seed,
        software: format!("kaspar-teach {}", env!("CARGO_PKG_VERSION")),
        meta,
        config: config.clone(),
        study,
    };
    // the output guard's refusals (an existing file, a side file's name, a link) before the file is made
    if path
        .parent()
        .is_none_or(|d| d.as_os_str().is_empty() || d.is_dir())
    {
        crate::files::check(&path, &[], false).map_err(|e| {
            RunError::Out(match e {
                crate::files::OutputError::Exists(p) => {
                    crate::files::OutputError::RecordingExists(p)
                }
                e => e,
            })
        })?;
    }
    crate::files::check_new_recording(&path).map_err(RunError::Out)?;
    let writer = match TimelineWriter::create(&path, &header) {
        Ok(w) => w,
        Err(source) => return Err(RunError::CreateTimeline { path, source }),
    };
    Ok((path, writer))
}

/// Prints what a person following the session wants to see as it is recorded (what Kaspar says, the presses,
/// the problems, the parts, the stop), in the narrator's words ([`crate::timeline::describe`]).
struct Narrator<R> {
    inner: R,
}

impl<R: Recorder> Recorder for Narrator<R> {
    fn record(&mut self, t: Duration, kind: EventKind) -> std::io::Result<()> {
        let told = match &kind {
            EventKind::Act(crate::timeline::Act::Say { .. }) => Some("Kaspar "),
            EventKind::Feedback { .. }
            | EventKind::PartStatus { .. }
            | EventKind::Warning { .. }
            | EventKind::ProblemEnded(_)
            | EventKind::Stopped { .. }
            | EventKind::Refused { .. }
            | EventKind::Ended { .. } => Some(""),
            _ => None,
        };
        if let Some(who) = told {
            let line = crate::timeline::describe::describe(&kind);
            // a terminal that went away (SIGHUP) is no reason to stop recording
            let _ = std::io::Write::write_fmt(
                &mut std::io::stderr(),
                format_args!("{:8.1}s  {who}{line}\n", t.as_secs_f64()),
            );
        }
        self.inner.record(t, kind)
    }
}

/// What a `--wav` file may never be written over: the files given as inputs, and the recording.
pub fn wav_inputs<'a>(
    audio: &'a crate::audio::AudioOptions,
    out: Option<&'a Path>,
) -> Vec<&'a Path> {
    audio
        .inputs
        .iter()
        .map(PathBuf::as_path)
        .chain(out)
        .collect()
}

/// The run's recorder: the guarded file, narrated with `--narrate`, published to the broker, and with the
/// crash tests' fault when asked.
fn recorder_for(
    opts: &HeadlessOptions,
    guarded: &GuardedRecorder,
    link: Option<&crate::iristk::BrokerLink>,
) -> Box<dyn Recorder + Send> {
    let mut recorder: Box<dyn Recorder + Send> = if opts.narrate {
        Box::new(Narrator {
            inner: guarded.clone(),
        })
    } else {
        Box::new(guarded.clone())
    };
    if let Some(link) = link {
        recorder = Box::new(link.recorder(recorder));
    }
    if let Some(n) = opts.inject_panic_after_trials {
        recorder = Box::new(PanicAfterTrials {
            inner: recorder,
            left: n,
        });
    }
    recorder
}

/// The voice's `--wav` file is one the output guard lets the run write (checked before anything is made).
pub fn check_wav(audio: &crate::audio::AudioOptions, out: Option<&Path>) -> Result<(), RunError> {
    match &audio.wav {
        Some(wav) => {
            crate::files::check(wav, &wav_inputs(audio, out), audio.force).map_err(RunError::Wav)
        }
        None => Ok(()),
    }
}

/// Who answers Kaspar in the run: a script, simulated children, or nobody (another module presses).
fn agent_for(opts: &HeadlessOptions) -> Result<Box<dyn Agent>, RunError> {
    Ok(match (&opts.script, opts.children) {
        (Some(script), _) => Box::new(ScriptAgent::new(&opts.config, script)?),
        (None, Children::Sim) => Box::new(SimulatedChildren::new(&opts.config, opts.seed, 0)),
        (None, Children::None) => Box::new(driver::NoChildren),
    })
}

/// `--wav` written when a signal ends the run (after its recording's end): what Kaspar played up to the
/// signal, through the output guard as the normal end writes it; what became of it is said on stderr.
fn wav_on_signal(
    tape: std::sync::Arc<parking_lot::Mutex<crate::audio::Tape>>,
    wav: &Path,
    opts: &HeadlessOptions,
    out: &Path,
    recorder: &GuardedRecorder,
) -> crate::exit::Leave {
    use std::io::Write;
    let wav = wav.to_path_buf();
    let inputs: Vec<PathBuf> = wav_inputs(&opts.audio, Some(out))
        .into_iter()
        .map(Path::to_path_buf)
        .collect();
    let force = opts.audio.force;
    let recorder = recorder.clone();
    std::sync::Arc::new(move |_reason: &str| {
        let length = recorder.now();
        let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
        let said = match tape.try_lock_for(std::time::Duration::from_millis(200)) {
            Some(t) => match t.write_wav(&wav, length, &inputs, force) {
                Ok(()) => format!(
                    "kaspar-teach: {} written up to the signal ({:.1} s)",
                    wav.display(),
                    length.as_secs_f64()
                ),
                Err(e) => format!("kaspar-teach: {e}"),
            },
            None => format!(
                "kaspar-teach: {} not written: the voice's recording was busy",
                wav.display()
            ),
        };
        let _ = writeln!(std::io::stderr(), "{said}");
    })
}

/// Runs one session and returns the timeline's path.
pub fn run(opts: &HeadlessOptions) -> Result<PathBuf, RunError> {
    let mut meta = opts.meta.clone();
    if meta.mode.is_empty() {
        meta.mode = if opts.script.is_some() {
            "script"
        } else {
            "headless"
        }
        .into();
    }
    // everything is checked before the recording is created: a start that fails leaves no file behind
    let mut agent = agent_for(opts)?;
    let trial_limit = opts.script.as_ref().map(|s| s.trials.len() as u32);
    check_wav(&opts.audio, opts.out.as_deref())?;
    let handle = build_body(&opts.config, &opts.robot)?;
    if opts.robot.choice != RobotChoice::Sim
        && let Some(why) = handle.unreachable.as_ref()
    {
        // nobody is there to plug the adapter in: say so rather than wait for ever
        return Err(RunError::Unreachable(why.clone()));
    }
    // a signal while the file is made (and the room's video started) waits until their exit paths are
    // registered, and then ends them
    let creating = crate::exit::begin_recording();
    let (path, writer) = create_timeline(
        opts.out.as_deref(),
        &opts.sessions_dir,
        opts.seed,
        meta,
        &opts.config,
        opts.study.clone(),
    )?;
    let guarded = GuardedRecorder::for_file(writer);
    // Ctrl-C, SIGTERM and a panic stop the robot and end the recording (when the binary installed them),
    // from the moment the recording exists: a signal before the session's first event still ends it
    let registration = crate::exit::register(handle.stop.clone(), guarded.clone());
    // another module's presses and commands come in here; its stop reaches the servos first
    let (inputs_tx, inputs) = std::sync::mpsc::channel();
    let link = opts.iristk.clone().map(|o| {
        crate::iristk::BrokerLink::spawn(
            o,
            crate::iristk::Publisher::for_timeline(&opts.config, &path, &opts.meta),
            opts.debounce,
            crate::run::live::part_sink_for(
                inputs_tx.clone(),
                handle.stop.clone(),
                "IrisTK action.kaspar.stop",
            ),
        )
    });
    drop(inputs_tx);
    let recorder = recorder_for(opts, &guarded, link.as_ref());
    if let Some(link) = &link {
        registration.also_leave(link.leaver());
    }
    // after the exit paths: a signal while the camera starts still ends the recording
    let (clock, camera) = clock_and_camera(opts, &path, &guarded);
    // the room's video is finished just before the session's end is recorded
    let recorder = crate::run::camera::ends_camera(recorder, camera, &guarded, &registration);
    // from here a signal's exit path finds the recording and the room's video to end
    drop(creating);
    let (voice, tape) = opts.audio.build(&opts.config);
    if let (Some(tape), Some(wav)) = (&tape, &opts.audio.wav) {
        registration.also_leave(wav_on_signal(tape.clone(), wav, opts, &path, &guarded));
    }
    let mut session = Session::new(
        opts.config.clone(),
        opts.seed,
        trial_limit,
        recorder,
        handle.body,
        voice,
    )
    .with_latch(handle.stop.latch().clone())
    .with_pace(if opts.fast { 1.0 } else { opts.speed })
    .with_stopwatch(crate::run::driver::real_stopwatch());
    let mut clock = clock;
    let recording = |source| RunError::Recording {
        path: path.clone(),
        source,
    };
    let outside = link.as_ref().map(|_| &inputs);
    let driven = driver::run_with_inputs(&mut session, clock.as_mut(), agent.as_mut(), outside);
    // the run's own end from here, unless a signal's exit path has begun: then that path stops the robot
    // while its buses are open and ends the recording with the signal's reason, and this thread waits for
    // the process to go
    let ending = crate::exit::begin_normal_end();
    let ended = driven.map_err(recording).and_then(|()| {
        if let Some(left) = agent.left_over() {
            eprintln!("warning: {left}");
        }
        // the normal end: the robot in its stop behaviour before the process goes (the game's end did it
        // already; a run whose agent fell silent ends here)
        session
            .exit(
                clock.now(),
                crate::timeline::EndReason::Normal,
                "the run ended",
            )
            .map_err(recording)?;
        if let (Some(tape), Some(wav)) = (&tape, &opts.audio.wav) {
            tape.lock().write_wav(
                wav,
                clock.now(),
                &wav_inputs(&opts.audio, Some(&path)),
                opts.audio.force,
            )?;
        }
        Ok(())
    });
    drop(session);
    drop(link);
    drop(handle.sim);
    drop(registration);
    drop(ending);
    ended.map(|()| path)
}
