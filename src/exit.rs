//! A safe robot when the program does not end normally: every running session registers its stop path and
//! its recorder here, and on any ending signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT) or a panic the robot goes to
//! its stop behaviour and the recording gets its one `Ended` with the reason, before the process goes. SIGPIPE
//! never kills the program (the Rust runtime ignores it; a closed pipe is an error where it is written), nor
//! does SIGXFSZ: a file that reaches the process's file-size limit (`ulimit -f`) is an error where it is
//! written (`File too large`), which the recording meets as it meets a full disk and says so.
//!
//! Installed by the binary only ([`install`]): a test process keeps the default panic behaviour, so one failing
//! test never stops the robots of the others.

use parking_lot::{Mutex, MutexGuard};
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::time::Duration;

use crate::robot::StopHandle;
use crate::stop::StopCause;
use crate::timeline::{EndReason, GuardedRecorder};

/// What a part does when the program goes without its normal end (the IrisTK client says goodbye), with the
/// recording's end reason.
pub type Leave = std::sync::Arc<dyn Fn(&str) + Send + Sync>;

struct Active {
    id: u64,
    stop: StopHandle,
    recorder: GuardedRecorder,
    leave: Vec<Leave>,
    /// What is finished between the robot's stop and the recording's end (the room's video).
    before_end: Vec<BeforeEnd>,
}

/// A part's end, between the robot's stop and the recording's `Ended` (the room's video, its `MediaEnded`).
pub type BeforeEnd = std::sync::Arc<dyn Fn() + Send + Sync>;

static ACTIVE: Mutex<Vec<Active>> = Mutex::new(Vec::new());
/// Files to remove when the program is interrupted (a simulator's links), and whether only while empty.
static REMOVE: Mutex<Vec<(std::path::PathBuf, bool)>> = Mutex::new(Vec::new());

/// Removes `path` when the program is interrupted or panics (a normal end removes it itself).
pub fn remove_on_exit(path: &std::path::Path) {
    REMOVE.lock().push((path.to_path_buf(), false));
}

/// Removes `path` when the program is interrupted or panics, unless [`keep_if`] keeps it first: a video
/// created when a signal came before the timeline named its start plays nothing anyone can place (and may be
/// empty), so it is removed, and said.
pub fn remove_on_exit_unless_kept(path: &std::path::Path) {
    REMOVE.lock().push((path.to_path_buf(), true));
}

/// Keeps `path` (registered with [`remove_on_exit_unless_kept`]) if `done` says what makes it worth keeping
/// was done; the exit path waits for `done` to finish, so the two never cross.
pub fn keep_if(path: &std::path::Path, done: impl FnOnce() -> bool) {
    let mut paths = REMOVE.lock();
    if done() {
        paths.retain(|(p, said)| !(*said && p == path));
    }
}

fn remove_files() {
    if let Some(paths) = REMOVE.try_lock_for(Duration::from_millis(100)) {
        for (p, said) in paths.iter() {
            if std::fs::remove_file(p).is_ok() && *said {
                say(&format!(
                    "kaspar-teach: {} removed: the recording ended before the video's start was recorded",
                    p.display()
                ));
            }
        }
    }
}
static NEXT: AtomicU64 = AtomicU64::new(1);

/// Who ends the sessions now: nobody, a run's own end ([`begin_normal_end`]), or the exit path of a signal.
/// The two never run at once: a run's end and a signal that come together would each stop the robot and end
/// the recording, one closing the buses under the other's stop.
static ENDING: AtomicU8 = AtomicU8::new(RUNNING);
const RUNNING: u8 = 0;
const NORMAL_END: u8 = 1;
const EXITING: u8 = 2;

/// A run's own end under way: the exit path of a signal waits for it to finish (at most half the exit
/// deadline) before it takes over; dropped when the run has ended its recording and closed its buses.
#[must_use = "the run's end lasts as long as this is held"]
pub struct NormalEnd(());

impl Drop for NormalEnd {
    fn drop(&mut self) {
        let _ = ENDING.compare_exchange(NORMAL_END, RUNNING, Ordering::SeqCst, Ordering::SeqCst);
    }
}

/// A run begins its own end (its robot's stop, its recording's `Ended`, its buses closed): hold the value
/// until the buses are closed and the run's registration dropped. When the exit path of a signal has begun,
/// it owns the end (its stop reaches the buses while they are open, its reason ends the recording) and this
/// never returns: the calling thread waits for the process to go, which the exit path makes it do within
/// [`EXIT_DEADLINE`].
pub fn begin_normal_end() -> NormalEnd {
    loop {
        match ENDING.compare_exchange(RUNNING, NORMAL_END, Ordering::SeqCst, Ordering::SeqCst) {
            Ok(_) => return NormalEnd(()),
            Err(EXITING) => loop {
                std::thread::park();
            },
            // another run's end (another thread's session) is under way
            Err(_) => std::thread::sleep(Duration::from_millis(1)),
        }
    }
}

/// A recording being created (its file made, its header written, its exit paths registered): the exit path
/// of a signal waits for it as for a run's own end, so that a signal in between still finds the recording and
/// ends it. Hold the value until [`register`] has returned; the same rules as [`begin_normal_end`].
pub fn begin_recording() -> NormalEnd {
    begin_normal_end()
}

/// The exit path takes the end over: at once, or once a run's own end under way has finished (waiting at
/// most `wait`, after which it goes on regardless).
fn claim_exit(wait: Duration) {
    let until = std::time::Instant::now() + wait;
    loop {
        match ENDING.compare_exchange(RUNNING, EXITING, Ordering::SeqCst, Ordering::SeqCst) {
            Ok(_) | Err(EXITING) => return,
            Err(_) if std::time::Instant::now() >= until => {
                ENDING.store(EXITING, Ordering::SeqCst);
                return;
            }
            Err(_) => std::thread::sleep(Duration::from_millis(1)),
        }
    }
}

/// Locks the registry, waiting at most 200 ms (a panic hook must never hang on it).
fn active() -> Option<MutexGuard<'static, Vec<Active>>> {
    ACTIVE.try_lock_for(Duration::from_millis(200))
}

/// A session's place in the registry; dropping it takes the session out.
#[must_use]
pub struct Registration(u64);

impl Drop for Registration {
    fn drop(&mut self) {
        if let Some(mut a) = active() {
            a.retain(|x| x.id != self.0);
        }
    }
}

/// Registers a running session's stop path and recorder.
pub fn register(stop: StopHandle, recorder: GuardedRecorder) -> Registration {
    let id = NEXT.fetch_add(1, Ordering::Relaxed);
    if let Some(mut a) = active() {
        a.push(Active {
            id,
            stop,
            recorder,
            leave: Vec::new(),
            before_end: Vec::new(),
        });
    }
    Registration(id)
}

impl Registration {
    /// Also calls `f` when the program ends by a signal or a panic of its main thread, after the robot
    /// stopped and before the recording's end (it must keep within a few hundred milliseconds).
    pub fn also_before_end(&self, f: BeforeEnd) {
        if let Some(mut a) = active()
            && let Some(s) = a.iter_mut().find(|s| s.id == self.0)
        {
            s.before_end.push(f);
        }
    }

    /// Also calls `leave` when the program ends by a signal or a panic of its main thread (after the robot
    /// stopped and the recording ended).
    pub fn also_leave(&self, leave: Leave) {
        if let Some(mut a) = active()
            && let Some(s) = a.iter_mut().find(|s| s.id == self.0)
        {
            s.leave.push(leave);
        }
    }
}

/// Stops every registered robot (its body's stop behaviour) and, with `end`, ends every recording with
/// `reason` and `detail`; a stop that did not reach every bus is recorded as a warning before the end.
/// Returns how many sessions were reached, and whether every stop reached every bus.
pub fn stop_all(reason: EndReason, detail: &str, end: bool) -> (usize, bool) {
    let Some(a) = active() else {
        return (0, false);
    };
    // the program goes on after a panic of a thread that is not the main one: that is a fault, not an exit
    let cause = if end {
        StopCause::Exit(format!("{reason}: {detail}"))
    } else {
        StopCause::Fault(format!("a thread {reason}: {detail}"))
    };
    let mut all_stopped = true;
    for s in a.iter() {
        if let Err(e) = s.stop.stop(cause.clone()) {
            all_stopped = false;
            say(&format!("kaspar-teach: stopping the robot failed: {e}"));
            if end {
                let _ = s.recorder.warn_before_end(
                    "robot",
                    &format!("the stop as the program ends did not reach every bus: {e}"),
                );
            }
        }
        if end {
            for f in &s.before_end {
                f();
            }
        }
        if end && let Err(e) = s.recorder.end(reason, detail) {
            say(&format!("kaspar-teach: ending the recording failed: {e}"));
        }
        if end {
            for leave in &s.leave {
                leave(reason.as_str());
            }
        }
    }
    (a.len(), all_stopped)
}

/// Writes a line to standard error if it can: a terminal that went away (SIGHUP) must not turn the exit path
/// into a panic, as `eprintln!` would.
fn say(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// The signals that end the program, each with the reason its recording ends with.
pub const ENDING_SIGNALS: [(i32, &str, EndReason); 4] = [
    (
        signal_hook::consts::SIGINT,
        "SIGINT",
        EndReason::Interrupted,
    ),
    (
        signal_hook::consts::SIGTERM,
        "SIGTERM",
        EndReason::Terminated,
    ),
    (signal_hook::consts::SIGHUP, "SIGHUP", EndReason::Hangup),
    (signal_hook::consts::SIGQUIT, "SIGQUIT", EndReason::Quit),
];

/// Every other signal whose default is to end the process (or, for SIGTSTP, to stop it), with its name:
/// they take the same path as the four above, with the reason `signalled`. SIGKILL and SIGSTOP cannot be
/// caught; SIGILL, SIGFPE and SIGSEGV are a fault of the program's own (a panic's path covers Rust's).
fn other_signals() -> Vec<(i32, String)> {
    use signal_hook::consts::signal::*;
    let mut out: Vec<(i32, String)> = [
        (SIGUSR1, "SIGUSR1"),
        (SIGUSR2, "SIGUSR2"),
        (SIGALRM, "SIGALRM"),
        (SIGVTALRM, "SIGVTALRM"),
        (SIGPROF, "SIGPROF"),
        (SIGIO, "SIGIO"),
        (nix::libc::SIGPWR, "SIGPWR"),
        (SIGXCPU, "SIGXCPU"),
        (nix::libc::SIGSTKFLT, "SIGSTKFLT"),
        (SIGABRT, "SIGABRT"),
        (SIGTRAP, "SIGTRAP"),
        (SIGSYS, "SIGSYS"),
        (SIGBUS, "SIGBUS"),
        (SIGTSTP, "SIGTSTP"),
        (SIGTTIN, "SIGTTIN"),
        (SIGTTOU, "SIGTTOU"),
    ]
    .into_iter()
    .map(|(n, s)| (n, s.to_string()))
    .collect();
    for n in nix::libc::SIGRTMIN()..=nix::libc::SIGRTMAX() {
        out.push((n, format!("SIGRT{n}")));
    }
    out
}

/// How long the exit path may take before the process goes regardless (a part that hangs in its goodbye
/// must not keep a signalled program alive).
pub const EXIT_DEADLINE: Duration = Duration::from_millis(900);

/// Installs the panic hook and the handler of every ending signal. A panic anywhere stops every robot; a
/// panic of the main thread (the window, a headless run) also ends the recordings as `crashed`, since the
/// process goes with it (a session thread that panics ends its own recording). An ending signal takes the
/// same path whichever it is: the robot stops first, then every recording gets its one `Ended` with the
/// signal's reason ([`ENDING_SIGNALS`]), and the process exits with 128 + the signal's number within
/// [`EXIT_DEADLINE`], whatever a part is doing.
pub fn install() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = panic_message(info.payload());
        let main = std::thread::current().name() == Some("main");
        if main && in_window_library(info.location()) {
            WINDOW_LOST.store(true, Ordering::SeqCst);
            // the window destroyed from outside (a window manager's kill, `xdotool windowclose`) or its
            // display gone: the windowing library gives up on the window it no longer has. Nobody watches
            // the robot any more: it is stopped and the recording ended, as for a closed window, and the
            // window's code returns the loss as an error ([`crate::ui::run`])
            let (sessions, stopped) = stop_all(
                EndReason::WindowClosed,
                &format!(
                    "the window was lost (destroyed from outside, or its display went away): {message}"
                ),
                true,
            );
            remove_files();
            say(&format!(
                "kaspar-teach: the window was lost (destroyed from outside, or its display went away){}",
                match (sessions, stopped) {
                    (0, _) => String::new(),
                    (_, true) => ": the robot was stopped and the recording ended".into(),
                    (_, false) => ": the stop did NOT reach every bus (see above; switch the servos' supply off); the recording ended".into(),
                }
            ));
            return;
        }
        previous(info);
        stop_all(
            EndReason::Crashed,
            &format!(
                "{message} ({})",
                info.location()
                    .map_or_else(String::new, std::string::ToString::to_string)
            ),
            main,
        );
        if main {
            remove_files();
        }
    }));
    let mut signals_named: Vec<(i32, String, EndReason)> = ENDING_SIGNALS
        .iter()
        .map(|(n, name, reason)| (*n, name.to_string(), *reason))
        .collect();
    signals_named.extend(
        other_signals()
            .into_iter()
            .map(|(n, name)| (n, name, EndReason::Signalled)),
    );
    // those the platform will not let a handler take (none of the above on Linux) are left out
    let numbers: Vec<i32> = signals_named
        .iter()
        .map(|(n, _, _)| *n)
        .filter(|n| !signal_hook::consts::FORBIDDEN.contains(n))
        .collect();
    // SIGXFSZ taken by a flag nobody reads: the write that passed the limit fails with EFBIG instead of
    // killing the process mid-line, and its writer says why
    if let Err(e) = signal_hook::flag::register(
        signal_hook::consts::SIGXFSZ,
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    ) {
        tracing::warn!("SIGXFSZ not taken (a file-size limit would end the program): {e}");
    }
    match signal_hook::iterator::Signals::new(&numbers) {
        Ok(mut signals) => {
            let spawned = std::thread::Builder::new()
                .name("signals".into())
                .spawn(move || {
                    if let Some(sig) = signals.forever().next() {
                        let (name, reason) = signals_named
                            .iter()
                            .find(|(n, _, _)| *n == sig)
                            .map_or(("a signal".to_string(), EndReason::Signalled), |(_, n, r)| {
                                (n.clone(), *r)
                            });
                        // the watchdog: the process goes by the deadline even if a part hangs
                        let late = name.clone();
                        let _ = std::thread::Builder::new()
                            .name("exit deadline".into())
                            .spawn(move || {
                                std::thread::sleep(EXIT_DEADLINE);
                                say(&format!("kaspar-teach: {late}: exiting by the deadline"));
                                std::process::exit(128 + sig);
                            });
                        // a run's own end under way finishes first; from here none begins
                        claim_exit(EXIT_DEADLINE / 2);
                        let (sessions, stopped) = stop_all(reason, &name, true);
                        remove_files();
                        if sessions > 0 {
                            say(&format!(
                                "kaspar-teach: {name}: {} and the recording ended",
                                if stopped {
                                    "the robot was stopped"
                                } else {
                                    "the stop did NOT reach every bus (see above; switch the servos' supply off)"
                                }
                            ));
                        }
                        std::process::exit(128 + sig);
                    }
                });
            if let Err(e) = spawned {
                tracing::warn!("no handler for the ending signals: {e}");
            }
        }
        Err(e) => tracing::warn!("no handler for the ending signals: {e}"),
    }
}

/// Set when the windowing library panicked on the main thread: the window is gone.
static WINDOW_LOST: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether the window was lost ([`in_window_library`]): the panic under way is its loss.
pub fn window_lost() -> bool {
    WINDOW_LOST.load(Ordering::SeqCst)
}

/// Whether a panic was raised inside the windowing library (winit), which panics when the window it drives
/// is gone from under it: that is the window's loss, not a fault of the program's.
pub fn in_window_library(location: Option<&std::panic::Location<'_>>) -> bool {
    location.is_some_and(|l| {
        let file = l.file().replace('\\', "/");
        file.contains("/winit-") && file.contains("/src/")
    })
}

/// The text of a panic's payload.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(std::string::ToString::to_string)
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic".into())
}
