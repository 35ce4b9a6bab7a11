//! A safe robot when the program does not end normally: every running session registers its stop path and
//! its recorder here, and on Ctrl-C, SIGTERM or a panic the robot goes to its stop behaviour and the recording
//! gets its `Ended` with the reason, before the process goes.
//!
//! Installed by the binary only ([`install`]): a test process keeps the default panic behaviour, so one failing
//! test never stops the robots of the others.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

use crate::robot::StopHandle;
use crate::stop::StopCause;
use crate::timeline::{GuardedRecorder, ended};

/// What a part does when the program goes without its normal end (the IrisTK client says goodbye), with the
/// recording's end reason.
pub type Leave = std::sync::Arc<dyn Fn(&str) + Send + Sync>;

struct Active {
    id: u64,
    stop: StopHandle,
    recorder: GuardedRecorder,
    leave: Vec<Leave>,
}

static ACTIVE: Mutex<Vec<Active>> = Mutex::new(Vec::new());
/// Files to remove when the program is interrupted (a simulator's links).
static REMOVE: Mutex<Vec<std::path::PathBuf>> = Mutex::new(Vec::new());

/// Removes `path` when the program is interrupted or panics (a normal end removes it itself).
pub fn remove_on_exit(path: &std::path::Path) {
    REMOVE
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .push(path.to_path_buf());
}

fn remove_files() {
    if let Ok(paths) = REMOVE.try_lock() {
        for p in paths.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
}
static NEXT: AtomicU64 = AtomicU64::new(1);

/// Locks the registry, waiting at most 200 ms (a panic hook must never hang on it).
fn active() -> Option<MutexGuard<'static, Vec<Active>>> {
    let deadline = std::time::Instant::now() + Duration::from_millis(200);
    loop {
        match ACTIVE.try_lock() {
            Ok(g) => return Some(g),
            Err(std::sync::TryLockError::Poisoned(p)) => return Some(p.into_inner()),
            Err(std::sync::TryLockError::WouldBlock) => {
                if std::time::Instant::now() > deadline {
                    return None;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        }
    }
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
        });
    }
    Registration(id)
}

impl Registration {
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
/// `reason` and `detail`. Returns how many sessions were reached.
pub fn stop_all(reason: &str, detail: &str, end: bool) -> usize {
    let Some(a) = active() else {
        return 0;
    };
    // the program goes on after a panic of a thread that is not the main one: that is a fault, not an exit
    let cause = if end {
        StopCause::Exit(format!("{reason}: {detail}"))
    } else {
        StopCause::Fault(format!("a thread {reason}: {detail}"))
    };
    for s in a.iter() {
        if let Err(e) = s.stop.stop(cause.clone()) {
            eprintln!("kaspar-teach: stopping the robot failed: {e}");
        }
        if end && let Err(e) = s.recorder.end(reason, detail) {
            eprintln!("kaspar-teach: ending the recording failed: {e}");
        }
        if end {
            for leave in &s.leave {
                leave(reason);
            }
        }
    }
    a.len()
}

/// Installs the panic hook and the SIGINT/SIGTERM handler. A panic anywhere stops every robot; a panic of
/// the main thread (the window, a headless run) also ends the recordings as `crashed`, since the process goes
/// with it (a session thread that panics ends its own recording). A signal ends them as `interrupted` and
/// exits with 128 + the signal's number.
pub fn install() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        previous(info);
        let message = panic_message(info.payload());
        let main = std::thread::current().name() == Some("main");
        stop_all(
            ended::CRASHED,
            &format!(
                "{message} ({})",
                info.location().map_or_else(String::new, |l| l.to_string())
            ),
            main,
        );
        if main {
            remove_files();
        }
    }));
    use signal_hook::consts::{SIGINT, SIGTERM};
    match signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) {
        Ok(mut signals) => {
            let spawned = std::thread::Builder::new()
                .name("signals".into())
                .spawn(move || {
                    if let Some(sig) = signals.forever().next() {
                        let name = if sig == SIGINT { "SIGINT" } else { "SIGTERM" };
                        let sessions = stop_all(ended::INTERRUPTED, name, true);
                        remove_files();
                        if sessions > 0 {
                            eprintln!(
                                "kaspar-teach: {name}: the robot was stopped and the recording ended"
                            );
                        }
                        std::process::exit(128 + sig);
                    }
                });
            if let Err(e) = spawned {
                tracing::warn!("no handler for Ctrl-C and SIGTERM: {e}");
            }
        }
        Err(e) => tracing::warn!("no handler for Ctrl-C and SIGTERM: {e}"),
    }
}

/// The text of a panic's payload.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic".into())
}
