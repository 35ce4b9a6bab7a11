//! kaspar-teach as a module of an IrisTK system: a client of the IrisTK broker that publishes what the session
//! decides and does, and passes on the presses and commands other modules send. The session never waits for
//! the broker: recorded events reach the client through a bounded queue, the client has its own thread,
//! reconnects every second, and records the broker's state as it does a robot's. What the broker sends is
//! bounded in rate, size and time before it reaches the session (`reader.rs`). `broker.rs` is a broker of the
//! same protocol for tests and for a machine without IrisTK.

pub mod broker;
mod client;
mod error;
pub mod events;
mod reader;
pub mod wire;

pub use error::LinkError;

use parking_lot::Mutex;
use std::collections::HashSet;
use std::io::{Read, Write};
use std::net::{Shutdown, TcpStream, ToSocketAddrs};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde_json::{Map, Value};

use crate::buttons::{Buttons, Debouncer, press_command};
use crate::game::FeedbackSource;
use crate::session::Command;
use crate::session::parts::{Part, PartHealth};
use crate::timeline::{EventKind, Recorder};
use client::{Client, timestamp};
pub use events::{Asked, Publisher, SUBSCRIBES};
use wire::{Header, NameFilter};

/// The part's name in the timeline and on the status line.
/// The broker as a part of the session.
pub const PART: Part = Part::Broker;

/// How often a broker that is not there is tried again.
pub const RECONNECT_EVERY: Duration = Duration::from_secs(1);

/// How long a broker that took the connection has to say CONNECTED before the link is dropped and tried again.
pub const HANDSHAKE_DEADLINE: Duration = Duration::from_secs(5);

pub use reader::MESSAGE_DEADLINE;

/// How many recorded events wait for the client at most; more are dropped (and counted), never waited for.
const QUEUE: usize = 4096;

/// Where the broker is and who kaspar-teach is there.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IristkOptions {
    /// HOST:PORT (IrisTK's default port is 1932).
    pub address: String,
    /// The system's ticket: only modules with the same ticket hear each other.
    pub ticket: String,
    /// The module's name on the broker.
    pub name: String,
}

impl IristkOptions {
    pub fn new(address: &str, ticket: &str) -> Self {
        Self {
            address: address.to_string(),
            ticket: ticket.to_string(),
            name: "kaspar-teach".into(),
        }
    }
}

/// The broker as the status line shows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkState {
    Connecting,
    Connected,
    Lost(String),
}

impl std::fmt::Display for LinkState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinkState::Connecting => f.write_str("connecting"),
            LinkState::Connected => f.write_str("connected"),
            LinkState::Lost(why) => write!(f, "LOST: {why}"),
        }
    }
}

/// What the client thread hears: an event the session recorded, or a message of one connection's reader.
enum Input {
    Recorded(EventKind),
    Broker {
        connection: u64,
        message: FromBroker,
    },
}

#[derive(Debug)]
enum FromBroker {
    Subscribe(String),
    Connected,
    Event(String, Vec<u8>),
    /// A line or body that could not be read: (what kind of fault, the message).
    Malformed(String, String),
    Gone(LinkError),
}

/// The client of one session: its thread, and the queue recorded events reach it by.
pub struct BrokerLink {
    tx: SyncSender<Input>,
    current: Current,
    state: Arc<Mutex<LinkState>>,
    stop: Arc<AtomicBool>,
    dropped: Arc<AtomicU64>,
    thread: Option<JoinHandle<()>>,
    address: String,
    name: String,
}

/// The connection in use, with the broker's last filter, for the leaver on another thread.
type Current = Arc<Mutex<Option<(TcpStream, NameFilter)>>>;

impl BrokerLink {
    /// Starts the client: it connects (and reconnects) to the broker, publishes the events given to
    /// [`BrokerLink::recorder`], and sends what other modules ask to `sink` (a press debounced like the box's,
    /// `debounce`; the broker's state, malformed events and the count of what the rate limits dropped as
    /// parts' messages).
    pub fn spawn(
        opts: IristkOptions,
        publisher: Publisher,
        debounce: Duration,
        sink: Box<dyn Fn(Command) + Send>,
    ) -> Self {
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
        let state = Arc::new(Mutex::new(LinkState::Connecting));
        let stop = Arc::new(AtomicBool::new(false));
        let dropped = Arc::new(AtomicU64::new(0));
        let current: Current = Arc::default();
        let mut client = Client {
            current: current.clone(),
            opts: opts.clone(),
            publisher,
            debouncer: Debouncer::new(debounce),
            started: Instant::now(),
            sink,
            state: state.clone(),
            stop: stop.clone(),
            tx: tx.clone(),
            warned: HashSet::new(),
            limits: Arc::default(),
            recorded_connected: None,
            session_started: false,
            next_id: 0,
            connection: 0,
        };
        let thread = std::thread::Builder::new()
            .name("iristk".into())
            .spawn(move || client.run(&rx))
            .ok();
        Self {
            tx,
            current,
            state,
            stop,
            dropped,
            thread,
            name: opts.name.clone(),
            address: opts.address,
        }
    }

    /// What to do when the program goes without its normal end (a signal, a crash), from any thread: tell
    /// the broker `monitor.session.ended` with the reason when someone subscribes to it, then `CLOSE`, so that
    /// neither the other modules nor IrisTK's broker are left waiting on a module that vanished.
    pub fn leaver(&self) -> Arc<dyn Fn(&str) + Send + Sync> {
        let current = self.current.clone();
        let name = self.name.clone();
        Arc::new(move |reason: &str| {
            // a client thread stuck in a write holds the connection: the program's end waits for it at most
            // 300 ms, then goes without the goodbye
            let Some(mut c) = current.try_lock_for(Duration::from_millis(300)) else {
                return;
            };
            if let Some((stream, filter)) = c.as_mut() {
                let _ = stream.set_write_timeout(Some(Duration::from_millis(200)));
                if filter.accepts("monitor.session.ended") {
                    let mut params = Map::new();
                    params.insert("reason".into(), reason.into());
                    let json = wire::event_json(
                        "monitor.session.ended",
                        &name,
                        &format!("{name}.end"),
                        &timestamp(),
                        params,
                    );
                    let _ = stream.write_all(&wire::event_bytes("monitor.session.ended", &json));
                }
                let _ = stream.write_all(Header::Close.line().as_bytes());
                let _ = stream.shutdown(Shutdown::Both);
            }
            *c = None;
        })
    }

    /// A recorder that records into `inner` and then hands the event to this client (never waiting).
    pub fn recorder<R: Recorder>(&self, inner: R) -> PublishingRecorder<R> {
        PublishingRecorder {
            inner,
            tx: self.tx.clone(),
            dropped: self.dropped.clone(),
        }
    }

    pub fn state(&self) -> LinkState {
        self.state.lock().clone()
    }

    /// The status line's words for the broker.
    pub fn describe(&self) -> PartHealth {
        let state = self.state();
        let dropped = self.dropped.load(Ordering::Relaxed);
        let mut detail = format!("{} {state}", self.address);
        if dropped > 0 {
            detail.push_str(&format!(
                " ({dropped} events not published: the queue was full)"
            ));
        }
        PartHealth {
            ok: state == LinkState::Connected,
            detail,
        }
    }
}

impl Drop for BrokerLink {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Records, then publishes: the recording comes first, and a full queue drops the publication, not the event.
pub struct PublishingRecorder<R> {
    inner: R,
    tx: SyncSender<Input>,
    dropped: Arc<AtomicU64>,
}

impl<R: Recorder> Recorder for PublishingRecorder<R> {
    fn record(&mut self, t: Duration, kind: EventKind) -> std::io::Result<()> {
        let published = matches!(
            kind,
            EventKind::Started
                | EventKind::Decision(_)
                | EventKind::Act(_)
                | EventKind::AwaitFeedback { .. }
                | EventKind::Trial(_)
                | EventKind::ProblemEnded(_)
                | EventKind::Stopped { .. }
                | EventKind::Refused { .. }
                | EventKind::Operator(_)
                | EventKind::Ended { .. }
        )
        .then(|| kind.clone());
        self.inner.record(t, kind)?;
        if let Some(kind) = published {
            match self.tx.try_send(Input::Recorded(kind)) {
                Ok(()) | Err(TrySendError::Disconnected(_)) => {}
                Err(TrySendError::Full(_)) => {
                    self.dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        Ok(())
    }
}

/// The parameters of an event as JSON, for tests and modules written in Rust.
pub fn params_of(v: Value) -> Map<String, Value> {
    match v {
        Value::Object(m) => m,
        _ => Map::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::game::{Feedback, Input};

    /// Two presses of one button within the debounce window: the first counts, the second is recorded as
    /// ignored, both from the broker; a stop is passed on as the stop; the broker's state is recorded once.
    #[test]
    fn presses_from_the_broker_are_debounced_like_the_boxs() {
        let broker = broker::Broker::start("127.0.0.1:0").unwrap();
        let address = broker.address.to_string();
        let (tx, rx) = std::sync::mpsc::channel();
        let sink: Box<dyn Fn(Command) + Send> = Box::new(move |c| {
            let _ = tx.send(c);
        });
        let link = BrokerLink::spawn(
            IristkOptions::new(&address, "kaspar"),
            Publisher::new(crate::config::Config::default(), "S", "G", "C"),
            Duration::from_millis(500),
            sink,
        );
        let first = rx.recv_timeout(Duration::from_secs(5)).unwrap();
        assert!(
            matches!(&first, Command::PartStatus { part, connected: true, .. } if *part == PART),
            "{first:?}"
        );
        assert_eq!(link.state(), LinkState::Connected);
        let mut module = broker::Module::connect(&address, "kaspar", "box", "").unwrap();
        for _ in 0..2 {
            module
                .send(
                    "sense.button",
                    params_of(serde_json::json!({"button": "green"})),
                )
                .unwrap();
        }
        module.send("action.kaspar.stop", Map::new()).unwrap();
        let got: Vec<Command> = (0..3)
            .map(|_| rx.recv_timeout(Duration::from_secs(5)).unwrap())
            .collect();
        assert_eq!(
            got[0],
            Command::Game(Input::Feedback {
                value: Feedback::Green,
                source: FeedbackSource::Broker
            })
        );
        assert!(
            matches!(
                &got[1],
                Command::PressIgnored {
                    value: Feedback::Green,
                    source: FeedbackSource::Broker,
                    ..
                }
            ),
            "{:?}",
            got[1]
        );
        assert_eq!(got[2], Command::Stop);
        drop(broker);
        let lost = rx.recv_timeout(Duration::from_secs(5)).unwrap();
        assert!(
            matches!(
                &lost,
                Command::PartStatus {
                    connected: false,
                    ..
                }
            ),
            "{lost:?}"
        );
        assert!(matches!(link.state(), LinkState::Lost(_)));
    }
}
