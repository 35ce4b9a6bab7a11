//! The live session's thread: it owns the session and its clock, runs the timed inputs, applies the
//! commands that arrive, records, and publishes a snapshot after each change.

use super::*;
use std::sync::mpsc::{Receiver, RecvTimeoutError};

use crate::run::driver::{HEALTH_EVERY, RealClock};
use crate::run::headless::RobotSetup;
use crate::run::queue::TimedQueue;

#[allow(clippy::too_many_arguments)]
pub(super) fn run_thread(
    opts: LiveOptions,
    recorder: Box<dyn Recorder + Send>,
    mirror: Arc<Mutex<Vec<Event>>>,
    handle: RobotSetup,
    voice: Box<dyn Voice>,
    tape: Option<Arc<Mutex<crate::audio::Tape>>>,
    rx: Receiver<Command>,
    shared: Arc<Mutex<Arc<Snapshot>>>,
    repaint: Box<dyn Fn() + Send>,
    path: PathBuf,
    hid: Option<crate::buttons::hid::HidButtonBox>,
    broker: Option<crate::iristk::BrokerLink>,
    close: CloseReason,
    closing: Arc<std::sync::atomic::AtomicBool>,
) {
    let RobotSetup {
        body,
        sim,
        stop,
        view: body_view,
        ..
    } = handle;
    let clock = RealClock::new(opts.speed);
    let mut session = Session::new(
        opts.config.clone(),
        opts.seed.unwrap_or_default(),
        None,
        recorder,
        body,
        voice,
    )
    .with_latch(stop.latch().clone())
    .with_pace(clock.speed())
    .with_stopwatch(crate::run::driver::real_stopwatch());
    let mut timed = TimedQueue::default();
    let mut view = ViewState::new(&opts.config, &path).with_body(body_view);
    let mut countdown: Option<(Duration, u64)> = None;
    let mut error: Option<String> = None;
    let mut notices = Vec::new();
    // false while only quiet commands (the mouth's steps) ran: nothing to show anew
    let mut changed = true;
    let run = |session: &mut Session,
               cmd: Command,
               notices: &mut Vec<Notice>,
               error: &mut Option<String>,
               changed: &mut bool| {
        #[cfg(debug_assertions)]
        if let Command::InjectFault(fault) = &cmd {
            inject(fault);
            return;
        }
        let quiet = cmd.is_quiet();
        let stops = session.latch().engagements();
        match session.command(clock.now(), cmd) {
            Ok(n) => {
                *changed |= !quiet || !n.is_empty() || session.latch().engagements() != stops;
                notices.extend(n)
            }
            Err(e) => {
                *changed = true;
                *error = Some(e.to_string())
            }
        }
    };
    // the idle health check: a dead bus shows within about a second, not at the next motion
    let health_every = clock.session(HEALTH_EVERY);
    timed.push(
        clock.now().saturating_add(health_every),
        Command::CheckParts,
    );
    run(
        &mut session,
        Command::SetSupervision(opts.supervision),
        &mut notices,
        &mut error,
        &mut changed,
    );
    if let Some(p) = &opts.placement {
        run(
            &mut session,
            Command::SetPlacement(p.clone()),
            &mut notices,
            &mut error,
            &mut changed,
        );
    }
    match session.start(clock.now()) {
        Ok(n) => notices.extend(n),
        Err(e) => error = Some(e.to_string()),
    }
    loop {
        let now = clock.now();
        for n in notices.drain(..) {
            match n {
                n if timed.take_notice(now, &n) => {}
                Notice::AwaitingGo {
                    countdown: c,
                    token,
                } => {
                    countdown = None;
                    if let Some(d) = c {
                        let at = now.saturating_add(d);
                        countdown = Some((at, token));
                        timed.push(at, Command::Go { token: Some(token) });
                    }
                }
                _ => {}
            }
        }
        if session.next_guess().is_none_or(|n| !n.awaiting_go) {
            countdown = None;
        }
        let box_state = match (&hid, &opts.button_box) {
            (Some(h), _) => match h.state() {
                crate::buttons::hid::BoxState::Connected => (true, "connected".to_string()),
                crate::buttons::hid::BoxState::Lost(why) => {
                    (false, format!("not connected, retrying: {why}"))
                }
            },
            (None, Some(b)) => (true, format!("a box that types keys: {:?}", b.mapping)),
            (None, None) => (
                false,
                "no button box: use the Green/Red buttons or the G/R keys".to_string(),
            ),
        };
        if changed {
            let mut snap = view.snapshot(&session, &mirror, countdown, now, &error);
            if let Some(p) = snap.parts.iter_mut().find(|p| p.part == Part::ButtonBox) {
                p.ok = box_state.0;
                p.detail = box_state.1;
            }
            if let Some(b) = &broker {
                let health = b.describe();
                snap.parts.push(PartState {
                    part: Part::Broker,
                    ok: health.ok,
                    detail: health.detail,
                });
            }
            publish(&shared, &snap);
            repaint();
        }
        changed = false;
        // wait for a command, the next timed input, or a countdown tick for the window
        let mut wait = timed
            .next_at()
            .map(|at| clock.real(at.saturating_sub(now)))
            .unwrap_or(Duration::from_secs(3600));
        if countdown.is_some() {
            wait = wait.min(Duration::from_millis(100));
        }
        let got = rx.recv_timeout(wait);
        if closing.load(std::sync::atomic::Ordering::SeqCst) {
            break;
        }
        match got {
            Ok(cmd) => {
                if cmd == Command::Veto {
                    countdown = None;
                }
                run(&mut session, cmd, &mut notices, &mut error, &mut changed);
                // take everything the window sent meanwhile in one go
                while let Ok(cmd) = rx.try_recv() {
                    run(&mut session, cmd, &mut notices, &mut error, &mut changed);
                }
            }
            Err(RecvTimeoutError::Timeout) => {
                while let Some(cmd) = timed.pop_due(clock.now()) {
                    if cmd == Command::CheckParts {
                        timed.push(
                            clock.now().saturating_add(health_every),
                            Command::CheckParts,
                        );
                    }
                    run(&mut session, cmd, &mut notices, &mut error, &mut changed);
                }
                changed |= countdown.is_some();
            }
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    let (reason, detail) = close.lock().clone();
    if let Err(e) = session.exit(clock.now(), reason, &detail) {
        tracing::error!("recording the end of the session failed: {e}");
    }
    if let (Some(tape), Some(wav)) = (tape, &opts.audio.wav) {
        let tape = tape.lock();
        let inputs = crate::run::headless::wav_inputs(&opts.audio, Some(&path));
        if let Err(e) = tape.write_wav(wav, clock.now(), &inputs, opts.audio.force) {
            tracing::error!("{e:#}");
        }
    }
    drop(hid);
    drop(session);
    drop(sim);
}

fn publish(shared: &Arc<Mutex<Arc<Snapshot>>>, snapshot: &Snapshot) {
    *shared.lock() = Arc::new(snapshot.clone());
}

/// A test's fault, in the session's thread as if the session had it: a block or a panic.
#[cfg(debug_assertions)]
fn inject(fault: &crate::session::InjectedFault) {
    match fault {
        crate::session::InjectedFault::Block(d) => std::thread::sleep(*d),
        crate::session::InjectedFault::Panic => panic!("injected fault: the session panics"),
    }
}
