//! The live session's thread: it owns the session and its clock, runs it through the one runner loop
//! ([`crate::run::runner`]) with the window's commands as its inputs, and publishes a snapshot after each
//! change; at the end it records the close and writes the voice's tape.

use super::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;

use crate::run::driver::{Agent, RealClock};
use crate::run::runner::{Hooks, Runner};
use crate::run::setup::RobotSetup;
use crate::session::RecordError;

/// Everything the session's thread takes over when it starts.
pub(super) struct SessionThread {
    pub opts: LiveOptions,
    pub recorder: Box<dyn Recorder + Send>,
    pub handle: RobotSetup,
    /// The window's commands, the box's presses, the broker's requests.
    pub rx: Receiver<Command>,
    pub path: PathBuf,
    /// The events as recorded, for the window's view.
    pub mirror: Arc<Mutex<Vec<Event>>>,
    /// Where the snapshot is published, and how the window is asked to draw it.
    pub shared: Arc<Mutex<Arc<Snapshot>>>,
    pub repaint: Box<dyn Fn() + Send>,
    /// The session's clock, started when the recording was created (the room's video is mapped on it).
    pub clock: RealClock,
    pub parts: Readers,
    /// Why the recording ends when the window lets the session go, and that it does.
    pub close: CloseReason,
    pub closing: Arc<AtomicBool>,
}

/// The parts that read on their own threads: the button box's reader and the IrisTK broker's link.
pub(super) struct Readers {
    pub hid: Option<crate::buttons::hid::HidButtonBox>,
    pub broker: Option<crate::iristk::BrokerLink>,
}

/// What the console sets before the game starts: the supervision and the true toys.
struct Console {
    begin: Vec<Command>,
}

impl Agent for Console {
    fn begin(&mut self) -> Vec<Command> {
        std::mem::take(&mut self.begin)
    }

    fn on_notice(&mut self, _notice: &Notice) -> Vec<(Duration, Command)> {
        Vec::new()
    }
}

/// The window's side of the runner.
struct Window<'a> {
    view: ViewState,
    /// The recording's failure, shown in the window.
    error: Option<String>,
    mirror: &'a Arc<Mutex<Vec<Event>>>,
    shared: &'a Arc<Mutex<Arc<Snapshot>>>,
    repaint: &'a (dyn Fn() + Send),
    hid: Option<&'a crate::buttons::hid::HidButtonBox>,
    broker: Option<&'a crate::iristk::BrokerLink>,
    button_box: Option<&'a ButtonBoxOptions>,
    closing: &'a AtomicBool,
}

impl Hooks for Window<'_> {
    fn publish(&mut self, session: &Session, now: Duration, countdown: Option<(Duration, u64)>) {
        let mut snap = self
            .view
            .snapshot(session, self.mirror, countdown, now, &self.error);
        if let Some(p) = snap.parts.iter_mut().find(|p| p.part == Part::ButtonBox) {
            let health = box_health(self.hid, self.button_box);
            p.ok = health.ok;
            p.detail = health.detail;
        }
        if let Some(b) = self.broker {
            let health = b.describe();
            snap.parts.push(PartState {
                part: Part::Broker,
                ok: health.ok,
                detail: health.detail,
            });
        }
        *self.shared.lock() = Arc::new(snap);
        (self.repaint)();
    }

    fn closing(&self) -> bool {
        self.closing.load(Ordering::SeqCst)
    }

    fn outlives_game(&self) -> bool {
        true
    }

    fn supervised(&self) -> bool {
        true
    }

    fn failed(&mut self, e: RecordError) -> Result<(), RecordError> {
        self.error = Some(e.to_string());
        Ok(())
    }

    fn intercept(&mut self, command: &Command) -> bool {
        #[cfg(debug_assertions)]
        if let Command::InjectFault(fault) = command {
            inject(fault);
            return true;
        }
        let _ = command;
        false
    }
}

impl SessionThread {
    /// Runs the session until the window lets it go, then ends its recording with the close's reason.
    pub fn run(self) {
        let mut this = self;
        let (opts, path, handle) = (&this.opts, &this.path, this.handle);
        let (body, sim, stop, body_view) = (handle.body, handle.sim, handle.stop, handle.view);
        // the clips are decoded and the sound card opened here, never in a frame of the window
        let (voice, tape) = opts.audio.build(&opts.config);
        let mut clock = this.clock;
        let mut session = Session::new(
            opts.config.clone(),
            opts.seed.unwrap_or_default(),
            None,
            this.recorder,
            body,
            voice,
        )
        .with_latch(stop.latch().clone())
        .with_pace(clock.speed())
        .with_stopwatch(crate::run::driver::real_stopwatch());
        let mut console = Console {
            begin: std::iter::once(Command::SetSupervision(opts.supervision))
                .chain(opts.placement.clone().map(Command::SetPlacement))
                .collect(),
        };
        let mut window = Window {
            view: ViewState::new(&opts.config, path).with_body(body_view),
            error: None,
            mirror: &this.mirror,
            shared: &this.shared,
            repaint: &*this.repaint,
            hid: this.parts.hid.as_ref(),
            broker: this.parts.broker.as_ref(),
            button_box: opts.button_box.as_ref(),
            closing: &this.closing,
        };
        let ran =
            Runner::new(&mut clock, &mut console, Some(&this.rx), &mut window).run(&mut session);
        if let Err(e) = ran {
            tracing::error!("the session's recording failed: {e}");
        }
        let (reason, detail) = this.close.lock().clone();
        // the session's own end, unless a signal's exit path has begun (it then ends the session with the
        // signal's reason while the buses are open, and this thread waits for the process to go)
        let ending = crate::exit::begin_normal_end();
        if let Err(e) = session.exit(clock.now(), reason, &detail) {
            tracing::error!("recording the end of the session failed: {e}");
        }
        if let Some(tape) = tape {
            write_tape(&tape.lock(), &opts.audio, path, clock.now());
        }
        // the box's reader first, then the session and its robot, then the simulator behind it
        drop(window);
        drop(this.parts.hid.take());
        drop(session);
        drop(sim);
        drop(ending);
    }
}

/// Writes what the voice said to `--wav`, if asked, at the session's end.
fn write_tape(
    tape: &crate::audio::Tape,
    audio: &crate::audio::AudioOptions,
    path: &Path,
    end: Duration,
) {
    if let Some(wav) = &audio.wav {
        let inputs = crate::run::headless::wav_inputs(audio, Some(path));
        if let Err(e) = tape.write_wav(wav, end, &inputs, audio.force) {
            tracing::error!("{e:#}");
        }
    }
}

/// The button box's line for the status bar.
fn box_health(
    hid: Option<&crate::buttons::hid::HidButtonBox>,
    button_box: Option<&ButtonBoxOptions>,
) -> crate::session::parts::PartHealth {
    use crate::session::parts::PartHealth;
    match (hid, button_box) {
        (Some(h), _) => match h.state() {
            crate::buttons::hid::BoxState::Connected => PartHealth {
                ok: true,
                detail: "connected".into(),
            },
            crate::buttons::hid::BoxState::Lost(why) => PartHealth {
                ok: false,
                detail: format!("not connected, retrying: {why}"),
            },
        },
        (None, Some(b)) => PartHealth {
            ok: true,
            detail: format!("a box that types keys: {:?}", b.mapping),
        },
        (None, None) => PartHealth {
            ok: false,
            detail: "no button box: use the Green/Red buttons or the G/R keys".into(),
        },
    }
}

/// A test's fault, in the session's thread as if the session had it: a block or a panic.
#[cfg(debug_assertions)]
fn inject(fault: &crate::session::InjectedFault) {
    match fault {
        crate::session::InjectedFault::Block(d) => std::thread::sleep(*d),
        crate::session::InjectedFault::Panic => panic!("injected fault: the session panics"),
    }
}
