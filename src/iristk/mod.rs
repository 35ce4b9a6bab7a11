//! kaspar-teach as a module of an IrisTK system: a client of the IrisTK broker that publishes what the session
//! decides and does, and passes on the presses and commands other modules send. The session never waits for
//! the broker: recorded events reach the client through a bounded queue, the client has its own thread,
//! reconnects every second, and records the broker's state as it does a robot's. `broker.rs` is a broker of
//! the same protocol for tests and for a machine without IrisTK.

pub mod broker;
pub mod events;
pub mod wire;

use std::collections::HashSet;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{Shutdown, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde_json::{Map, Value};

use crate::buttons::{Buttons, Debouncer, press_command};
use crate::game::FeedbackSource;
use crate::session::Command;
use crate::timeline::{EventKind, Recorder};
pub use events::{Asked, Publisher, SUBSCRIBES};
use wire::{Header, NameFilter};

/// The part's name in the timeline and on the status line.
pub const PART: &str = "iristk broker";

/// How often a broker that is not there is tried again.
pub const RECONNECT_EVERY: Duration = Duration::from_secs(1);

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

enum FromBroker {
    Subscribe(String),
    Connected,
    Event(String, Vec<u8>),
    /// A line or body that could not be read: (what kind of fault, the message).
    Malformed(String, String),
    Gone(String),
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
    /// `debounce`; the broker's state and malformed events as parts' messages).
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
            recorded_connected: None,
            session_started: false,
            next_id: 0,
            connection: 0,
        };
        let thread = std::thread::Builder::new()
            .name("iristk".into())
            .spawn(move || client.run(rx))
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
            let mut c = current.lock().unwrap_or_else(|p| p.into_inner());
            if let Some((stream, filter)) = c.as_mut() {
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
        self.state.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// The status line's words for the broker.
    pub fn describe(&self) -> (bool, String) {
        let state = self.state();
        let dropped = self.dropped.load(Ordering::Relaxed);
        let mut detail = format!("{} {state}", self.address);
        if dropped > 0 {
            detail.push_str(&format!(
                " ({dropped} events not published: the queue was full)"
            ));
        }
        (state == LinkState::Connected, detail)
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

/// The client thread's state.
struct Client {
    current: Current,
    opts: IristkOptions,
    publisher: Publisher,
    debouncer: Debouncer,
    started: Instant,
    sink: Box<dyn Fn(Command) + Send>,
    state: Arc<Mutex<LinkState>>,
    stop: Arc<AtomicBool>,
    tx: SyncSender<Input>,
    /// The kinds of malformed input already recorded (each is recorded once).
    warned: HashSet<String>,
    /// What the timeline last heard of the broker (connected or not), to record changes only.
    recorded_connected: Option<bool>,
    session_started: bool,
    next_id: u64,
    connection: u64,
}

/// One connection to the broker.
struct Connection {
    stream: TcpStream,
    filter: NameFilter,
    connected: bool,
}

impl Client {
    fn run(&mut self, rx: Receiver<Input>) {
        let mut conn: Option<Connection> = None;
        let mut next_try = Instant::now();
        while !self.stop.load(Ordering::SeqCst) {
            if conn.is_none() && Instant::now() >= next_try {
                next_try = Instant::now() + RECONNECT_EVERY;
                match self.connect() {
                    Ok(c) => conn = Some(c),
                    Err(why) => self.set_lost(why),
                }
            }
            let input = match rx.recv_timeout(Duration::from_millis(100)) {
                Ok(i) => i,
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => break,
            };
            match input {
                Input::Recorded(kind) => {
                    if matches!(kind, EventKind::Started) {
                        self.session_started = true;
                    }
                    let out = self.publisher.publish(&kind);
                    if let Some(c) = conn.as_mut()
                        && c.connected
                        && let Err(why) = self.send_all(c, out)
                    {
                        drop_connection(&mut conn);
                        self.set_lost(why);
                    }
                }
                Input::Broker {
                    connection,
                    message,
                } if connection == self.connection => {
                    if let Err(why) = self.on_broker(&mut conn, message) {
                        drop_connection(&mut conn);
                        self.set_lost(why);
                    }
                }
                Input::Broker { .. } => {} // from a connection already replaced
            }
        }
        // what the session recorded last (its end) still goes out, then leave as IrisTK's own modules do
        while let Ok(Input::Recorded(kind)) = rx.try_recv() {
            let out = self.publisher.publish(&kind);
            if let Some(c) = conn.as_mut()
                && c.connected
                && self.send_all(c, out).is_err()
            {
                break;
            }
        }
        if let Some(c) = conn.as_mut() {
            let _ = c.stream.write_all(Header::Close.line().as_bytes());
        }
        drop_connection(&mut conn);
    }

    fn connect(&mut self) -> Result<Connection, String> {
        let addrs: Vec<_> = self
            .opts
            .address
            .to_socket_addrs()
            .map_err(|e| format!("{}: {e}", self.opts.address))?
            .collect();
        let mut last = format!("{}: no address", self.opts.address);
        for addr in addrs {
            match TcpStream::connect_timeout(&addr, Duration::from_secs(1)) {
                Ok(stream) => {
                    let _ = stream.set_nodelay(true);
                    let _ = stream.set_write_timeout(Some(Duration::from_secs(2)));
                    let mut stream = stream;
                    let hello = format!(
                        "{}{}",
                        Header::Connect {
                            ticket: self.opts.ticket.clone(),
                            name: self.opts.name.clone(),
                        }
                        .line(),
                        Header::Subscribe(SUBSCRIBES.into()).line()
                    );
                    stream
                        .write_all(hello.as_bytes())
                        .map_err(|e| format!("{addr}: {e}"))?;
                    let reader = stream.try_clone().map_err(|e| format!("{addr}: {e}"))?;
                    self.connection += 1;
                    spawn_reader(reader, self.connection, self.tx.clone());
                    *self.current.lock().unwrap_or_else(|p| p.into_inner()) =
                        stream.try_clone().ok().map(|s| (s, NameFilter::default()));
                    return Ok(Connection {
                        stream,
                        filter: NameFilter::default(),
                        connected: false,
                    });
                }
                Err(e) => last = format!("{addr}: {e}"),
            }
        }
        Err(last)
    }

    fn on_broker(
        &mut self,
        conn: &mut Option<Connection>,
        message: FromBroker,
    ) -> Result<(), String> {
        let Some(c) = conn.as_mut() else {
            return Ok(());
        };
        match message {
            FromBroker::Subscribe(filter) => {
                c.filter = NameFilter::parse(&filter);
                if let Some((_, f)) = self
                    .current
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .as_mut()
                {
                    *f = c.filter.clone();
                }
            }
            FromBroker::Connected => {
                c.connected = true;
                self.set_state(LinkState::Connected);
                if self.recorded_connected != Some(true) {
                    self.recorded_connected = Some(true);
                    (self.sink)(Command::PartStatus {
                        part: PART.into(),
                        connected: true,
                        detail: format!("{} (ticket {})", self.opts.address, self.opts.ticket),
                    });
                }
                // a module that joined while the broker was away learns which session this is
                if self.session_started {
                    self.send_all(c, vec![self.publisher.started()])?;
                }
            }
            FromBroker::Event(name, body) => self.on_event(&name, &body),
            FromBroker::Malformed(kind, message) => self.warn_once(&kind, message),
            FromBroker::Gone(why) => return Err(why),
        }
        Ok(())
    }

    fn on_event(&mut self, name: &str, body: &[u8]) {
        let obj = match wire::parse_event_body(name, body) {
            Ok(o) => o,
            Err(e) => return self.warn_once(&format!("{name}: {}", e.kind()), e.to_string()),
        };
        match events::asked(name, &obj) {
            Ok(None) => {}
            Ok(Some(Asked::Press(value))) => {
                // a press is the button going down and up again, through the box's debounce
                let now = self.started.elapsed();
                let down = match value {
                    crate::game::Feedback::Green => Buttons {
                        green: true,
                        ..Buttons::default()
                    },
                    crate::game::Feedback::Red => Buttons {
                        red: true,
                        ..Buttons::default()
                    },
                };
                let mut presses = self.debouncer.update(now, down);
                presses.extend(self.debouncer.update(now, Buttons::default()));
                for p in presses {
                    (self.sink)(from_broker(press_command(&p)));
                }
            }
            Ok(Some(Asked::Stop)) => (self.sink)(Command::Stop),
            Ok(Some(Asked::Command(c))) => (self.sink)(c),
            Err(e) => self.warn_once(&format!("{name}: fields"), e.to_string()),
        }
    }

    fn warn_once(&mut self, kind: &str, message: String) {
        if self.warned.insert(kind.to_string()) {
            (self.sink)(Command::PartWarning {
                part: PART.into(),
                message: format!("{message} (ignored; said once for this kind)"),
            });
        }
    }

    fn send_all(&mut self, c: &mut Connection, out: Vec<events::Outgoing>) -> Result<(), String> {
        for (name, params) in out {
            // as IrisTK's own clients do: only what some module of the ticket subscribes to
            if !c.filter.accepts(&name) {
                continue;
            }
            let json = wire::event_json(
                &name,
                &self.opts.name,
                &format!("{}.{}", self.opts.name, self.next_id),
                &timestamp(),
                params,
            );
            self.next_id += 1;
            // one writer at a time: the leaver of a signal may write on this socket too
            let _one = self.current.lock().unwrap_or_else(|p| p.into_inner());
            c.stream
                .write_all(&wire::event_bytes(&name, &json))
                .map_err(|e| format!("sending {name}: {e}"))?;
        }
        Ok(())
    }

    fn set_state(&self, s: LinkState) {
        *self.state.lock().unwrap_or_else(|p| p.into_inner()) = s;
    }

    fn set_lost(&mut self, why: String) {
        self.set_state(LinkState::Lost(why.clone()));
        if self.recorded_connected != Some(false) {
            self.recorded_connected = Some(false);
            (self.sink)(Command::PartStatus {
                part: PART.into(),
                connected: false,
                detail: format!("{why}; trying again every second"),
            });
        }
    }
}

/// The box's press command with the broker as its source.
fn from_broker(c: Command) -> Command {
    match c {
        Command::Game(crate::game::Input::Feedback { value, .. }) => {
            Command::Game(crate::game::Input::Feedback {
                value,
                source: FeedbackSource::Broker,
            })
        }
        Command::PressIgnored { value, reason, .. } => Command::PressIgnored {
            value,
            source: FeedbackSource::Broker,
            reason,
        },
        c => c,
    }
}

fn drop_connection(conn: &mut Option<Connection>) {
    if let Some(c) = conn.take() {
        let _ = c.stream.shutdown(Shutdown::Both);
    }
}

/// The time of an event as IrisTK writes it (`2026-12-15 10:00:00.123`, here in UTC).
fn timestamp() -> String {
    let t = humantime::format_rfc3339_millis(std::time::SystemTime::now()).to_string();
    t.replacen('T', " ", 1).trim_end_matches('Z').to_string()
}

/// Reads one connection's messages on its own thread until the broker goes.
fn spawn_reader(stream: TcpStream, connection: u64, tx: SyncSender<Input>) {
    let _ = std::thread::Builder::new()
        .name("iristk reader".into())
        .spawn(move || {
            let mut reader = BufReader::new(stream);
            let send = |message| {
                tx.send(Input::Broker {
                    connection,
                    message,
                })
                .is_ok()
            };
            loop {
                let message = match read_message(&mut reader) {
                    Ok(m) => m,
                    Err(why) => {
                        let _ = send(FromBroker::Gone(why));
                        return;
                    }
                };
                if !send(message) {
                    return;
                }
            }
        });
}

/// One message from a broker: a header line and, for an event, its body. A line that cannot be read is a
/// `Malformed` message; only the connection's end (or an unreadable stream) is an error.
fn read_message(reader: &mut impl BufRead) -> Result<FromBroker, String> {
    let mut line = Vec::new();
    let n = reader
        .by_ref()
        .take(wire::MAX_LINE_BYTES as u64)
        .read_until(b'\n', &mut line)
        .map_err(|e| format!("the broker's connection failed: {e}"))?;
    if n == 0 {
        return Err("the broker closed the connection".into());
    }
    if line.last() != Some(&b'\n') {
        return Err(format!(
            "a line of more than {} bytes from the broker",
            wire::MAX_LINE_BYTES
        ));
    }
    line.pop();
    let text = String::from_utf8_lossy(&line);
    Ok(match Header::parse(&text) {
        Ok(Header::Subscribe(f)) => FromBroker::Subscribe(f),
        Ok(Header::Connected) => FromBroker::Connected,
        Ok(Header::Event { name, length }) => {
            let mut body = vec![0; length];
            reader
                .read_exact(&mut body)
                .map_err(|e| format!("the broker's connection ended inside {name}: {e}"))?;
            FromBroker::Event(name, body)
        }
        Ok(other) => FromBroker::Malformed(
            "an unexpected line".into(),
            format!("the broker sent {:?}", other.line().trim_end()),
        ),
        Err(e) => FromBroker::Malformed("a broker line".into(), e.to_string()),
    })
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
            matches!(&first, Command::PartStatus { part, connected: true, .. } if part == PART),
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
