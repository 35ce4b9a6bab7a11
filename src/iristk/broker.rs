//! A broker of IrisTK's protocol, and a plain module that talks to one, for the tests (and for a machine
//! without IrisTK's Java broker). Like IrisTK's broker it relays each event to the other clients of the same
//! ticket that subscribe to it (the length plus one, a newline after the body), tells each client the union of
//! what the others subscribe to whenever that changes, and forgets a client that closes or vanishes.

use parking_lot::Mutex;
use std::io::{BufReader, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde_json::{Map, Value};

use super::wire::{self, Header, NameFilter};

struct Client {
    id: u64,
    ticket: String,
    name: String,
    subscribes: NameFilter,
    /// The union last sent to this client, to send only changes.
    told: Option<String>,
    out: TcpStream,
}

#[derive(Default)]
struct Clients {
    next: u64,
    all: Vec<Client>,
}

impl Clients {
    /// Tells every client of `ticket` what the others subscribe to, when that changed.
    fn update(&mut self, ticket: &str) {
        let filters: Vec<(u64, NameFilter)> = self
            .all
            .iter()
            .filter(|c| c.ticket == ticket)
            .map(|c| (c.id, c.subscribes.clone()))
            .collect();
        for c in self.all.iter_mut().filter(|c| c.ticket == ticket) {
            let union = filters
                .iter()
                .filter(|(id, _)| *id != c.id)
                .fold(NameFilter::default(), |u, (_, f)| u.union(f))
                .to_string();
            if c.told.as_deref() != Some(&union) {
                let _ = c
                    .out
                    .write_all(Header::Subscribe(union.clone()).line().as_bytes());
                c.told = Some(union);
            }
        }
    }

    fn relay(&mut self, from: u64, name: &str, body: &[u8]) {
        let Some(ticket) = self
            .all
            .iter()
            .find(|c| c.id == from)
            .map(|c| c.ticket.clone())
        else {
            return;
        };
        let mut bytes = Header::Event {
            name: name.to_string(),
            length: body.len() + 1,
        }
        .line()
        .into_bytes();
        bytes.extend_from_slice(body);
        bytes.push(b'\n');
        for c in self
            .all
            .iter_mut()
            .filter(|c| c.id != from && c.ticket == ticket && c.subscribes.accepts(name))
        {
            let _ = c.out.write_all(&bytes);
        }
    }

    fn remove(&mut self, id: u64) {
        let Some(i) = self.all.iter().position(|c| c.id == id) else {
            return;
        };
        let gone = self.all.remove(i);
        self.update(&gone.ticket);
        let mut params = Map::new();
        params.insert("system".into(), gone.name.clone().into());
        let json = wire::event_json("monitor.system.disconnected", "broker", "", "", params);
        let bytes = wire::event_bytes("monitor.system.disconnected", &json);
        for c in self.all.iter_mut().filter(|c| c.ticket == gone.ticket) {
            let _ = c.out.write_all(&bytes);
        }
    }
}

/// A running broker; dropping it closes every connection, as a broker that is killed does.
pub struct Broker {
    pub address: SocketAddr,
    stop: Arc<AtomicBool>,
    clients: Arc<Mutex<Clients>>,
    thread: Option<JoinHandle<()>>,
}

impl Broker {
    /// Listens on `address` (port 0 for any free port).
    pub fn start(address: &str) -> std::io::Result<Self> {
        let listener = TcpListener::bind(address)?;
        listener.set_nonblocking(true)?;
        let address = listener.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let clients = Arc::new(Mutex::new(Clients::default()));
        let (s, cl) = (stop.clone(), clients.clone());
        let thread = std::thread::Builder::new()
            .name("broker".into())
            .spawn(move || {
                while !s.load(Ordering::SeqCst) {
                    match listener.accept() {
                        Ok((stream, _)) => {
                            let cl = cl.clone();
                            let _ = std::thread::Builder::new()
                                .name("broker client".into())
                                .spawn(move || serve(stream, &cl));
                        }
                        Err(_) => std::thread::sleep(Duration::from_millis(10)),
                    }
                }
            })?;
        Ok(Self {
            address,
            stop,
            clients,
            thread: Some(thread),
        })
    }

    /// The names of the clients connected now.
    pub fn clients(&self) -> Vec<String> {
        let c = self.clients.lock();
        c.all.iter().map(|c| c.name.clone()).collect()
    }
}

impl Drop for Broker {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let mut c = self.clients.lock();
        for client in c.all.drain(..) {
            let _ = client.out.shutdown(Shutdown::Both);
        }
    }
}

fn serve(stream: TcpStream, clients: &Mutex<Clients>) {
    let Ok(out) = stream.try_clone() else {
        return;
    };
    let mut reader = BufReader::new(stream);
    let mut me: Option<u64> = None;
    let lock = || clients.lock();
    loop {
        let mut line = Vec::new();
        match std::io::BufRead::read_until(&mut reader, b'\n', &mut line) {
            Ok(0) | Err(_) => break,
            Ok(_) => {}
        }
        let text = String::from_utf8_lossy(&line);
        match Header::parse(text.trim_end_matches('\n')) {
            Ok(Header::Connect { ticket, name }) if me.is_none() => {
                let Ok(out) = out.try_clone() else {
                    break;
                };
                let mut c = lock();
                let id = c.next;
                c.next += 1;
                c.all.push(Client {
                    id,
                    ticket: ticket.clone(),
                    name,
                    subscribes: NameFilter::default(),
                    told: None,
                    out,
                });
                c.update(&ticket);
                if let Some(me) = c.all.iter_mut().find(|c| c.id == id) {
                    let _ = me.out.write_all(Header::Connected.line().as_bytes());
                }
                me = Some(id);
            }
            Ok(Header::Subscribe(pattern)) => {
                let pattern = if pattern.is_empty() {
                    "**".into()
                } else {
                    pattern
                };
                if let Some(id) = me {
                    let mut c = lock();
                    let ticket = c.all.iter_mut().find(|c| c.id == id).map(|client| {
                        client.subscribes = NameFilter::parse(&pattern);
                        client.ticket.clone()
                    });
                    if let Some(t) = ticket {
                        c.update(&t);
                    }
                }
            }
            Ok(Header::Event { name, length }) => {
                let mut body = vec![0; length];
                if reader.read_exact(&mut body).is_err() {
                    break;
                }
                if let Some(id) = me {
                    lock().relay(id, &name, &body);
                }
            }
            Ok(Header::Close) => break,
            Ok(_) | Err(_) => {} // a broker logs an illegal command and goes on
        }
    }
    if let Some(id) = me {
        lock().remove(id);
    }
}

/// Events as a module received them: name and body.
pub type Received = Vec<(String, Map<String, Value>)>;

/// A plain IrisTK module: connects, subscribes, sends events and collects what the broker relays.
pub struct Module {
    out: TcpStream,
    received: Arc<Mutex<Received>>,
    subscribed: Arc<Mutex<String>>,
    name: String,
    next_id: u64,
}

impl Module {
    /// Connects as `name` with `ticket`, subscribing to `filter`; waits for the broker's CONNECTED.
    pub fn connect(address: &str, ticket: &str, name: &str, filter: &str) -> std::io::Result<Self> {
        let mut out = TcpStream::connect(address)?;
        let lines = format!(
            "{}{}",
            Header::Connect {
                ticket: ticket.into(),
                name: name.into()
            }
            .line(),
            Header::Subscribe(filter.into()).line()
        );
        out.write_all(lines.as_bytes())?;
        let received = Arc::new(Mutex::new(Vec::new()));
        let subscribed = Arc::new(Mutex::new(String::new()));
        let connected = Arc::new(AtomicBool::new(false));
        let mut reader = BufReader::new(out.try_clone()?);
        let (r, s, c) = (received.clone(), subscribed.clone(), connected.clone());
        std::thread::spawn(move || {
            loop {
                let mut line = Vec::new();
                match std::io::BufRead::read_until(&mut reader, b'\n', &mut line) {
                    Ok(0) | Err(_) => return,
                    Ok(_) => {}
                }
                let text = String::from_utf8_lossy(&line);
                match Header::parse(text.trim_end_matches('\n')) {
                    Ok(Header::Connected) => c.store(true, Ordering::SeqCst),
                    Ok(Header::Subscribe(f)) => *s.lock() = f,
                    Ok(Header::Event { name, length }) => {
                        let mut body = vec![0; length];
                        if reader.read_exact(&mut body).is_err() {
                            return;
                        }
                        if let Ok(obj) = wire::parse_event_body(&name, &body) {
                            r.lock().push((name, obj));
                        }
                    }
                    _ => {}
                }
            }
        });
        let deadline = Instant::now() + Duration::from_secs(5);
        while !connected.load(Ordering::SeqCst) {
            if Instant::now() > deadline {
                return Err(std::io::Error::other("the broker did not say CONNECTED"));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(Self {
            out,
            received,
            subscribed,
            name: name.into(),
            next_id: 0,
        })
    }

    /// Sends an event with these parameters (with its class, sender, id and time, as IrisTK's modules do).
    pub fn send(&mut self, name: &str, params: Map<String, Value>) -> std::io::Result<()> {
        let id = format!("{}.{}", self.name, self.next_id);
        self.next_id += 1;
        let json = wire::event_json(name, &self.name, &id, "", params);
        self.out.write_all(&wire::event_bytes(name, &json))
    }

    /// Sends raw bytes (a test's malformed event).
    pub fn send_raw(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.out.write_all(bytes)
    }

    /// What the broker relayed so far.
    pub fn received(&self) -> Received {
        self.received.lock().clone()
    }

    /// What the broker last said the other modules subscribe to.
    pub fn others_subscribe(&self) -> String {
        self.subscribed.lock().clone()
    }

    /// Leaves as IrisTK's modules do (dropping the module does the same).
    pub fn close(self) {}
}

impl Drop for Module {
    fn drop(&mut self) {
        // IrisTK's Java broker keeps a thread spinning on a client that vanished without CLOSE
        let _ = self.out.write_all(Header::Close.line().as_bytes());
        let _ = self.out.shutdown(Shutdown::Both);
    }
}
