//! A live session on its own thread: it owns the session, its clock and its timed inputs, takes commands
//! from the window (or any other caller) through a channel, and publishes a snapshot after each change, so a
//! minimised or busy window never stalls Kaspar and the window never touches hardware.

mod thread;
use thread::SessionThread;

use parking_lot::Mutex;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{self, Sender};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::config::Config;
use crate::robot::StopHandle;
use crate::run::driver::Clock;
use crate::run::headless::{RobotOptions, build_body, create_timeline};
use crate::session::{Command, Notice, Session};
use crate::stop::{StopCause, StopState};
use crate::timeline::{
    EndReason, Event, EventKind, GuardedRecorder, Recorder, SessionMeta, Supervision,
};
use crate::view::{Part, PartState, Snapshot, ViewState};

/// What a live session needs to start.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    pub config: Config,
    /// The learner's seed; none: from the clock at each start (and recorded).
    pub seed: Option<u64>,
    pub meta: SessionMeta,
    pub robot: RobotOptions,
    /// The timeline file (default: a new file under `sessions/`).
    pub out: Option<PathBuf>,
    /// The folder for default timelines.
    pub sessions_dir: PathBuf,
    /// Real-time speed factor (1 = live; tests run faster).
    pub speed: f64,
    /// The true toys at the locations, when the researcher entered them.
    pub placement: Option<Vec<usize>>,
    pub supervision: Supervision,
    /// The children's button box: USB ids, the learned mapping and the debounce.
    pub button_box: Option<ButtonBoxOptions>,
    /// Kaspar's voice: where sound goes and which clips.
    pub audio: crate::audio::AudioOptions,
    /// A physical stop: a learned HID stop switch (read here) or the stop key of a device that types keys
    /// (read by the window).
    pub stop_switch: Option<ButtonBoxOptions>,
    /// Join an IrisTK system through its broker.
    pub iristk: Option<crate::iristk::IristkOptions>,
    /// The study, arm and settings the session is run under (recorded in its header).
    pub study: Option<crate::timeline::StudyInfo>,
    /// Record the room (a camera or the test picture, a microphone or the test tone) beside the session, as
    /// `X.video.mkv`.
    pub media: Option<crate::media::record::RecordOptions>,
}

/// Which HID box to read, and how.
#[derive(Debug, Clone)]
pub struct ButtonBoxOptions {
    pub vendor_id: u16,
    pub product_id: u16,
    pub mapping: crate::buttons::BoxMapping,
    pub debounce: Duration,
}

/// Keeps the events for the snapshot as well as writing them.
struct MirroringRecorder {
    inner: GuardedRecorder,
    mirror: Arc<Mutex<Vec<Event>>>,
}

impl Recorder for MirroringRecorder {
    fn record(&mut self, t: Duration, kind: EventKind) -> std::io::Result<()> {
        self.mirror.lock().push(Event::at(t, kind.clone()));
        self.inner.record(t, kind)
    }
}

/// Why a session's recording ends when its handle goes: the reason and what lies behind it.
type CloseReason = Arc<Mutex<(EndReason, String)>>;

/// The window's handle on a running session.
pub struct LiveHandle {
    tx: Sender<Command>,
    snapshot: Arc<Mutex<Arc<Snapshot>>>,
    thread: Option<JoinHandle<()>>,
    pub timeline: PathBuf,
    /// The stop path: its own handle on every bus, used before the session is told.
    stop: StopHandle,
    /// Set when the session thread panicked: the message.
    died: Arc<Mutex<Option<String>>>,
    close: CloseReason,
    /// Set when the window lets the session go: the thread ends even while a part (a button box's or the
    /// broker's reader) still holds a sender of its channel.
    closing: Arc<std::sync::atomic::AtomicBool>,
    /// The HID stop switch's reader, when one is used.
    stop_switch: Option<crate::buttons::hid::HidButtonBox>,
    /// The room's recording, when one was asked for: how it goes, and its preview.
    camera: Option<crate::run::camera::CameraWatch>,
    _registration: crate::exit::Registration,
}

/// Where a part's commands go (a button box, a stop switch): a stop reaches the servos from the part's own
/// thread first, whatever the session thread is doing, and then the session hears of it.
pub fn part_sink(tx: Sender<Command>, stop: StopHandle) -> Box<dyn Fn(Command) + Send> {
    part_sink_for(tx, stop, "the stop button")
}

/// As [`part_sink`], naming who stopped the robot.
pub fn part_sink_for(
    tx: Sender<Command>,
    stop: StopHandle,
    by: &'static str,
) -> Box<dyn Fn(Command) + Send> {
    Box::new(move |c| {
        if c == Command::Stop
            && let Err(e) = stop.stop(StopCause::Operator(by.into()))
        {
            tracing::warn!("stop: {e}");
        }
        let _ = tx.send(c);
    })
}

impl LiveHandle {
    /// Starts a session on its own thread; `repaint` is called after each change.
    pub fn start(
        mut opts: LiveOptions,
        repaint: Box<dyn Fn() + Send + Sync>,
    ) -> Result<Self, crate::run::RunError> {
        opts.config.validate()?;
        let seed = *opts.seed.get_or_insert_with(crate::run::driver::clock_seed);
        // everything is checked, and the robot's side built, before the recording is created: a start that
        // fails leaves no file behind
        crate::run::headless::check_wav(&opts.audio, opts.out.as_deref())?;
        let handle = build_body(&opts.config, &opts.robot)?;
        let mut meta = opts.meta.clone();
        meta.mode = "live".into();
        // a signal while the file is made (and the room's video started) waits until their exit paths are
        // registered, and then ends them
        let creating = crate::exit::begin_recording();
        let (path, writer) = create_timeline(
            opts.out.as_deref(),
            &opts.sessions_dir,
            seed,
            meta,
            &opts.config,
            opts.study.clone(),
        )?;
        let mirror = Arc::new(Mutex::new(Vec::new()));
        let guarded = GuardedRecorder::for_file(writer);
        // a signal's or a crash's end is stamped when it came (the session thread's clock starts with it)
        let real = crate::run::clock::RealClock::new(opts.speed);
        guarded.set_clock(Arc::new(move || crate::run::clock::Clock::now(&real)));
        // the exit paths from the moment the recording exists: a signal while the broker's link starts
        // still ends it
        let registration = crate::exit::register(handle.stop.clone(), guarded.clone());
        let recorder = MirroringRecorder {
            inner: guarded.clone(),
            mirror: mirror.clone(),
        };
        let stop = handle.stop.clone();
        let (tx, rx) = mpsc::channel();
        let broker = opts.iristk.clone().map(|o| {
            crate::iristk::BrokerLink::spawn(
                o,
                crate::iristk::Publisher::for_timeline(&opts.config, &path, &opts.meta),
                opts.button_box
                    .as_ref()
                    .map_or(Duration::from_millis(30), |b| b.debounce),
                part_sink_for(tx.clone(), stop.clone(), "IrisTK action.kaspar.stop"),
            )
        });
        let recorder: Box<dyn Recorder + Send> = match &broker {
            Some(b) => Box::new(b.recorder(recorder)),
            None => Box::new(recorder),
        };
        if let Some(b) = &broker {
            registration.also_leave(b.leaver());
        }
        // after the exit paths (a signal while the camera starts still ends the recording); the video's
        // mapping read on the session's own clock, and the video finished just before the session's end
        let (camera, camera_watch) = opts.media.as_ref().map_or((None, None), |media| {
            let clock: crate::media::record::SessionClock =
                Arc::new(move || crate::run::clock::Clock::now(&real));
            let (camera, watch) =
                crate::run::camera::start(media, &path, &clock, real.speed(), &guarded);
            (camera, Some(watch))
        });
        let recorder = crate::run::camera::ends_camera(recorder, camera, &guarded, &registration);
        // from here a signal's exit path finds the recording and the room's video to end
        drop(creating);
        let died = Arc::new(Mutex::new(None));
        let close: CloseReason = Arc::new(Mutex::new((
            EndReason::WindowClosed,
            "the console closed the session".to_string(),
        )));
        let snapshot = Arc::new(Mutex::new(Arc::new(Snapshot::default())));
        let shared = snapshot.clone();
        let timeline = path.clone();
        let (hid, stop_switch) = box_readers(&opts, &tx, &stop);
        let closing = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let thread = spawn(
            SessionThread {
                opts,
                recorder,
                handle,
                rx,
                path,
                mirror,
                shared,
                repaint: Box::new(|| {}),
                clock: real,
                parts: thread::Readers { hid, broker },
                close: close.clone(),
                closing: closing.clone(),
            },
            repaint,
            Crash {
                guarded,
                stop: stop.clone(),
                died: died.clone(),
            },
        )
        .map_err(crate::run::RunError::Thread)?;
        Ok(Self {
            tx,
            snapshot,
            thread: Some(thread),
            timeline,
            stop,
            died,
            close,
            closing,
            stop_switch,
            camera: camera_watch,
            _registration: registration,
        })
    }

    /// The sink a part (a button box, a stop switch) sends its commands to.
    pub fn part_sink(&self) -> Box<dyn Fn(Command) + Send> {
        part_sink(self.tx.clone(), self.stop.clone())
    }

    /// The HID stop switch: None when none is used, else whether it is connected and why not.
    pub fn stop_switch_state(&self) -> Option<crate::buttons::hid::BoxState> {
        self.stop_switch
            .as_ref()
            .map(super::super::buttons::hid::HidButtonBox::state)
    }

    /// The room's recording: None when none was asked for, else how it goes and its latest preview.
    pub fn camera(&self) -> Option<&crate::run::camera::CameraWatch> {
        self.camera.as_ref()
    }

    /// STOP: engages the latch and sends the stop behaviour to every bus from the caller's thread, then
    /// tells the session. Works when the session thread is busy, blocked or dead.
    pub fn stop(&self, by: &str) {
        if let Err(e) = self.stop.stop(StopCause::Operator(by.to_string())) {
            tracing::warn!("stop: {e}");
        }
        let _ = self.tx.send(Command::Stop);
    }

    /// Where the stop stands, from the latch itself (not the last snapshot).
    pub fn stop_state(&self) -> StopState {
        self.stop.latch().state()
    }

    /// Why the session thread ended while the session was still open, if it did: its panic, or that it
    /// ended without a word.
    pub fn died(&self) -> Option<String> {
        if let Some(m) = self.died.lock().clone() {
            return Some(m);
        }
        self.thread
            .as_ref()
            .filter(|t| t.is_finished())
            .map(|_| "the session thread ended unexpectedly".to_string())
    }

    /// Ends the session with this reason and detail.
    pub fn close(self, reason: EndReason, detail: &str) {
        *self.close.lock() = (reason, detail.to_string());
    }

    /// Sends a command; returns false when the session thread is gone.
    pub fn send(&self, command: Command) -> bool {
        self.tx.send(command).is_ok()
    }

    pub fn snapshot(&self) -> Arc<Snapshot> {
        self.snapshot.lock().clone()
    }

    pub fn timeline(&self) -> &Path {
        &self.timeline
    }
}

impl Drop for LiveHandle {
    fn drop(&mut self) {
        // the thread ends at its next command (this one wakes it) and records the end of the session
        self.closing
            .store(true, std::sync::atomic::Ordering::SeqCst);
        let _ = self.tx.send(Command::CheckParts);
        let (dead_tx, _) = mpsc::channel();
        drop(std::mem::replace(&mut self.tx, dead_tx));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// What the session thread's crash takes care of: the robot stopped, the recording ended, the window told.
struct Crash {
    guarded: GuardedRecorder,
    stop: StopHandle,
    died: Arc<Mutex<Option<String>>>,
}

/// Starts the session's thread: a panic in it stops the robot, ends the recording as crashed (what it holds
/// stays) and is shown in the window.
fn spawn(
    mut thread: SessionThread,
    repaint: Box<dyn Fn() + Send + Sync>,
    crash: Crash,
) -> std::io::Result<JoinHandle<()>> {
    std::thread::Builder::new()
        .name("session".into())
        .spawn(move || {
            let repaint: Arc<dyn Fn() + Send + Sync> = Arc::from(repaint);
            let repaint_in = repaint.clone();
            thread.repaint = Box::new(move || repaint_in());
            let ran = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || thread.run()));
            if let Err(payload) = ran {
                let message = crate::exit::panic_message(payload.as_ref());
                let _ = crash.stop.stop(StopCause::Fault(format!(
                    "the session thread crashed: {message}"
                )));
                if let Err(e) = crash.guarded.end(EndReason::Crashed, &message) {
                    tracing::error!("ending the recording after the crash failed: {e}");
                }
                *crash.died.lock() = Some(message);
                repaint();
            }
        })
}

/// The button box's and the stop switch's readers: the box's presses come into the same channel as the
/// window's commands; the stop switch stops the servos from its own reader thread, then tells the session.
fn box_readers(
    opts: &LiveOptions,
    tx: &Sender<Command>,
    stop: &StopHandle,
) -> (
    Option<crate::buttons::hid::HidButtonBox>,
    Option<crate::buttons::hid::HidButtonBox>,
) {
    let read = |b: &Option<ButtonBoxOptions>, wanted: fn(&crate::buttons::BoxMapping) -> bool| {
        b.as_ref().filter(|b| wanted(&b.mapping)).map(|b| {
            crate::buttons::hid::HidButtonBox::spawn(
                b.vendor_id,
                b.product_id,
                b.mapping.clone(),
                b.debounce,
                part_sink(tx.clone(), stop.clone()),
            )
        })
    };
    let hid = read(&opts.button_box, |m| {
        matches!(m, crate::buttons::BoxMapping::Report { .. })
    });
    let stop_switch = read(&opts.stop_switch, |m| {
        matches!(m, crate::buttons::BoxMapping::StopSwitch { .. })
    });
    (hid, stop_switch)
}
